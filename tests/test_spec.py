"""RunSpec as data: typed, checked and normalised on construction; options of its parts by name."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwmr.model.gains import PAPER_POLES, Poles
from dwmr.runs.spec import RunSpec, build


@pytest.mark.parametrize("kwargs, match", [
    (dict(T=True), "--T must be a finite number"),
    (dict(T="0.5"), "--T must be a finite number"),
    (dict(T=np.array(0.5)), "not a numpy array\\), got 0.5$"),
    (dict(T=np.array([0.5])), "--T"),
    (dict(T=0.0), "--T must be a finite number > 0 s, got 0.0"),
    (dict(T=float("nan")), "--T"),
    (dict(eps=-1.0), "--eps"),
    (dict(eps=False), "--eps"),
    (dict(poles={}), "poles must be a dwmr.model.gains.Poles or a table with e1, e2, et1, got \\{\\}"),
    (dict(poles=[0.9, 0.8]), "poles must be"),
    (dict(poles={"e1": [0.9, 0.8], "e2": [0.9, 0.8, 0.7], "et1": [1.5]}), "--poles-et1"),
    (dict(plant_options=[("faults", {})]), "plant_options must be a table \\(dict\\) of options, got list"),
    (dict(controller_options="eps=0.1"), "controller_options must be a table"),
    (dict(path_options=None), "path_options must be a table"),
    (dict(printed_gains="no"), "--printed-gains must be true or false, got 'no'"),
    (dict(printed_gains=1), "--printed-gains must be true or false"),
    (dict(init_error="0,0,0"), "--init-error must be three finite numbers"),
    (dict(init_error=(0.0, 0.0)), "--init-error"),
    (dict(init_error=(0.0, True, 0.0)), "--init-error"),
    (dict(sensor_dropout=2.5), "sensor_dropout must be None or a sample index >= 1, got 2.5"),
    (dict(sensor_dropout=True), "sensor_dropout"),
    (dict(controller=3), "--controller must be a name"),
    (dict(controller="pid"), "--controller must be one of exact, .*got 'pid'"),
    (dict(plant="hovercraft"), "--plant must be one of mujoco, kinematic"),
    (dict(path="square"), "--path must be one of paper, circle, figure8"),
    (dict(controller_options={1: 2.0}), "option names must be strings"),
    (dict(controller_options={"eps": object()}), "controller_options.eps must be a number"),
    (dict(controller_options={"epsilon": 0.1}), "controller exact has no option 'epsilon' \\(its options: eps, "),
    (dict(controller="kanayama", eps=0.1), "controller kanayama has no option 'eps'"),
    (dict(eps=0.1, controller_options={"eps": 0.2}), "option eps is given twice"),
    (dict(path_options={"diameter": 1.0}), "path paper has no option 'diameter' \\(its options: line1, radius, line2\\)"),
    (dict(plant_options={"encoder_noise_counts": 1.0}), "plant mujoco has no option 'encoder_noise_counts' "
                                                        "\\(its options: model, inner_loop, faults\\)"),
    (dict(plant="kinematic", plant_options={"faults": {}}), "plant kinematic has no option 'faults'"),
])
def test_bad_fields_are_refused_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RunSpec(**kwargs)


def test_numpy_scalars_are_accepted_as_plain_numbers():
    spec = RunSpec(T=np.float64(0.5), eps=np.float32(0.25), init_error=np.array([0.01, 0.0, -0.02]),
                   sensor_dropout=np.int64(4), printed_gains=np.bool_(False),
                   controller_options={"mode": "commuted", "poles_e1": np.array([0.99, 0.98])},
                   plant_options={"faults": {"seed": np.int64(3), "encoder_noise_counts": np.float64(1.0)}})
    assert type(spec.T) is float and spec.T == 0.5 and type(spec.eps) is float
    assert spec.init_error == (0.01, 0.0, -0.02) and all(type(v) is float for v in spec.init_error)
    assert type(spec.sensor_dropout) is int and type(spec.printed_gains) is bool
    assert spec.controller_options["poles_e1"] == [0.99, 0.98]
    assert type(spec.plant_options["faults"]["seed"]) is int
    controller, plant, _ = build(spec)
    assert controller.poles.e1 == (0.99, 0.98) and plant.describe()["faults"]["seed"] == 3


def test_a_spec_is_hashable_and_equal_specs_hash_alike():
    a = RunSpec(path="circle", controller="exact", plant_options={"faults": {"seed": 2}}, controller_options={"eps": 0.1})
    b = RunSpec(path="circle", controller="exact", plant_options={"faults": {"seed": 2}}, controller_options={"eps": 0.1})
    assert a == b and hash(a) == hash(b) and len({a, b, RunSpec()}) == 2
    assert hash(RunSpec()) == hash(RunSpec(T=np.float64(0.5)))


def test_the_config_round_trips():
    spec = RunSpec(path="figure8", plant="kinematic", controller="exact", T=0.2, eps=0.1,
                   poles=Poles(e1=(0.9, 0.8), e2=(0.9, 0.8, 0.1), et1=(0.7,)), init_error=(0.01, 0.02, 0.03),
                   plant_options={"model": "euler"}, sensor_dropout=7, printed_gains=True,
                   controller_options={"mode": "commuted"})
    assert RunSpec.from_config(spec.as_config()) == spec
    with pytest.raises(ValueError, match="RunSpec has no field 'period'"):
        RunSpec.from_config({"period": 0.5})


def test_the_shortcuts_are_the_exact_designs_options():
    """eps, poles and printed_gains are passed as the exact design's options: the same controller."""
    short = RunSpec(eps=0.08, poles=replace(PAPER_POLES, et1=(0.9,)), printed_gains=True)
    long = RunSpec(controller_options={"eps": 0.08, "poles_e1": [0.999, 0.99], "poles_e2": [0.95, 0.94, 0.1],
                                       "poles_et1": 0.9, "printed_gains": True})
    assert build(short)[0].describe() == build(long)[0].describe()
    assert build(short)[0].describe()["printed_gains"] is True


def test_baseline_gains_are_options():
    controller = build(RunSpec(controller="kanayama", controller_options={"kx": 0.3, "ky": 2.0}))[0]
    assert (controller.kx, controller.ky) == (0.3, 2.0)
    with pytest.raises(ValueError, match="kx must be a finite number > 0"):
        build(RunSpec(controller="kanayama", controller_options={"kx": "fast"}))


def test_plant_option_groups_reach_the_mujoco_plant():
    """model, inner_loop (nested motor too) and faults groups become the typed parameters."""
    spec = RunSpec(path="circle", plant_options={
        "model": {"wheel_radius": 0.07, "payload_pos": [0.0, 0.0, 0.2], "motor": {"resistance": 5.0}},
        "inner_loop": {"kp": 20, "speed_window": 4},
        "faults": {"slip_patch": [1.0, 0.0, 0.2, 0.2, 0.1], "seed": 1}})
    _, plant, _ = build(spec)
    assert plant.params.wheel_radius == 0.07 and plant.params.payload_pos == (0.0, 0.0, 0.2)
    assert plant.params.motor.resistance == 5.0 and plant.params.motor.kt == 0.016
    assert plant.loop.kp == 20.0 and type(plant.loop.kp) is float and plant.loop.speed_window == 4
    assert plant.faults.slip_patch == (1.0, 0.0, 0.2, 0.2, 0.1)
    for options, match in [({"model": {"wheel_radius": -1.0}}, "--plant-option model: wheel_radius"),
                           ({"model": {"radius": 0.07}}, "--plant-option model has no field 'radius'"),
                           ({"model": {"motor": {"r": 1}}}, "model.motor has no field 'r'"),
                           ({"inner_loop": 3}, "inner_loop must be a table of InnerLoopParams fields"),
                           ({"faults": {"seed": -1}}, "--fault / --plant-option faults: seed")]:
        with pytest.raises(ValueError, match=match):
            build(RunSpec(plant_options=options))


def test_path_options_reach_the_reference():
    _, _, ref = build(RunSpec(path="circle", plant="kinematic", path_options={"radius": 1.0, "duration": 20.0}))
    assert ref.geometry == {"radius_m": 1.0, "duration_s": 20.0}
