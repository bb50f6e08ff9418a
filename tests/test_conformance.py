"""Every registered controller on every registered plant, held to the contract of dwmr.controllers.base
(in the style of dm_control's suite_test.py: one test run over every registered component).

A controller joins these tests by registering in dwmr.runs.registry.CONTROLLERS. Each is built with
its default options, `Factory(T)`, and run on the circle at T = 0.5 s (30 samples, speeds up to
0.45 m/s and 0.9 rad/s: every controller turns and stops).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from dwmr.controllers.base import ControlFailure
from dwmr.runs.loop import GENERIC_COLUMNS
from dwmr.logs.metrics import compute_metrics
from dwmr.runs.registry import make_reference
from dwmr.runs.registry import CONTROLLERS, PLANTS
from dwmr.runs.spec import RunSpec, simulate

T = 0.5
PAIRS = [(c, p) for c in CONTROLLERS for p in PLANTS]
_runs: dict = {}


def log_of(controller: str, plant: str, again: bool = False):
    key = (controller, plant, again)
    if key not in _runs:
        _runs[key] = simulate(RunSpec(path="circle", plant=plant, controller=controller, T=T))
    return _runs[key]


@pytest.mark.parametrize("controller, plant", PAIRS)
def test_declared_columns_are_present_finite_and_nothing_else_is_added(controller, plant):
    log = log_of(controller, plant)
    assert log.failure is None, log.failure
    ctl = CONTROLLERS.create(controller, T)
    assert log.controller_columns == tuple(ctl.columns)
    assert not set(ctl.columns) & set(GENERIC_COLUMNS)
    assert set(GENERIC_COLUMNS) <= set(log.signals)
    plant_extras = set(log.signals) - set(GENERIC_COLUMNS) - set(ctl.columns)
    assert plant_extras <= {"u1_meas", "u2_meas", "v_r", "v_l", "omega_r", "omega_l", "sat"}
    for c in ctl.columns:
        values = np.asarray(log.signals[c])
        assert len(values) == log.samples
        if values.dtype.kind in "fiub":
            assert np.all(np.isfinite(values)), c
        else:
            assert values.dtype.kind == "U" and all(values), c  # a mode's name, never empty


@pytest.mark.parametrize("controller, plant", PAIRS)
def test_paper_outputs_only_with_the_papers_columns(controller, plant):
    log = log_of(controller, plant)
    metrics = compute_metrics(log)
    has_law = "law" in log.controller_columns
    assert ("law_counts" in metrics) == has_law and ("switches" in metrics) == has_law
    assert any(e.kind == "commutation" for e in log.events) <= has_law


@pytest.mark.parametrize("controller, plant", PAIRS)
def test_runs_are_deterministic(controller, plant):
    a, b = log_of(controller, plant), log_of(controller, plant, again=True)
    assert list(a.signals) == list(b.signals)
    for c in a.signals:
        np.testing.assert_array_equal(a.signals[c], b.signals[c], err_msg=c)
    if a.trace is not None:
        np.testing.assert_array_equal(a.trace, b.trace)


@pytest.mark.parametrize("controller, plant", PAIRS)
def test_a_lost_measurement_ends_the_run_with_a_control_failure(controller, plant):
    log = simulate(RunSpec(path="circle", plant=plant, controller=controller, T=T, sensor_dropout=5))
    assert log.failure is not None and log.failure.startswith("sample 5: "), log.failure
    assert log.samples == 5  # what came before is kept


@pytest.mark.parametrize("controller", list(CONTROLLERS))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_pose_raises_control_failure(controller, bad):
    ctl = CONTROLLERS.create(controller, T)
    ref = make_reference("circle", T)
    ctl.reset(ref, ref.poses[0])
    ctl.act(0, ref.poses[0])
    for pose in ([bad, 0.0, 0.0], [0.0, bad, 0.0], [0.0, 0.0, bad]):
        with pytest.raises(ControlFailure, match="sample 1: "):
            ctl.act(1, np.array(pose))


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_describe_is_json_and_the_factory_refuses_unknown_options(controller):
    ctl = CONTROLLERS.create(controller, T)
    assert ctl.T == T
    json.dumps(ctl.describe(), allow_nan=False)
    with pytest.raises(ValueError, match="no_such_option"):
        CONTROLLERS.create(controller, T, {"no_such_option": 1.0})


class _Declares:
    """A minimal controller (holds still) whose declared and returned columns can be set."""

    name = "declares"

    def __init__(self, T, columns=("a",), returns=("a",)):
        self.T, self.columns, self.returns = T, columns, returns

    def describe(self):
        return {}

    def reset(self, reference, pose):
        pass

    def act(self, k, pose):
        from dwmr.controllers.base import Action

        return Action(0.0, 0.0, columns={c: 1.0 for c in self.returns})


def test_the_loop_holds_a_controller_to_its_declared_columns():
    from dwmr.runs.loop import run
    from dwmr.plants.base import KinematicPlant

    ref = make_reference("circle", T)
    log = run(_Declares(T, columns=("a",), returns=("a", "b")), KinematicPlant(T), ref)
    assert log.failure == "sample 0: controller declares returned columns ['a', 'b'], it declares ['a']"
    assert log.samples == 0 and "a" in log.signals  # the declared column, empty
    log = run(_Declares(T, columns=("a", "b"), returns=("b", "a")), KinematicPlant(T), ref)
    assert log.failure is None and list(log.signals)[5:7] == ["a", "b"]  # declared order, after the pose
    for columns, match in [(("u1",), "not generic \\(u1\\)"), (("a", "a"), "repeated"), ("a", "a tuple"),
                           ((), None), (("u1_meas",), "declares plant column")]:
        ctl = _Declares(T, columns=columns, returns=columns if isinstance(columns, tuple) else ())
        if match is None:
            assert run(ctl, KinematicPlant(T), ref).failure is None  # no columns of its own is fine
            continue
        with pytest.raises(ValueError, match=match):
            run(ctl, KinematicPlant(T), ref)


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_every_built_in_controller_gives_each_numeric_column_a_unit(controller):
    """The figures label a controller's columns from its `units`: every built-in declares one for
    each of its columns, and the run records them in config.controller.units."""
    from dwmr.runs.loop import run
    from dwmr.plants.base import KinematicPlant

    ctl = CONTROLLERS.create(controller, T, {})
    assert set(getattr(ctl, "units", {})) == set(ctl.columns), controller
    log = run(ctl, KinematicPlant(T), make_reference("circle", T))
    assert log.part("controller", "units") == ctl.units


def test_the_loop_holds_a_controller_to_its_units():
    from dwmr.runs.loop import run
    from dwmr.plants.base import KinematicPlant

    ref = make_reference("circle", T)
    for units, match in [({"b": "m"}, "names columns it does not declare: b"), (["m"], "must be a dict"),
                         ({"a": 1.0}, "must be a dict")]:
        ctl = _Declares(T)
        ctl.units = units
        with pytest.raises(ValueError, match=match):
            run(ctl, KinematicPlant(T), ref)
    ctl = _Declares(T)
    assert "units" not in run(ctl, KinematicPlant(T), ref).config["controller"]  # none declared: none recorded
