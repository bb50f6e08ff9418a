"""The controller of a run that names none: the paper's design for the paper's experiment, a design
that tracks on any other path (a user's own path file included)."""
from __future__ import annotations

import json

import pytest

from dwmr.logs.evaluation import LOST_PATH_M
from dwmr.runs.spec import RunSpec, simulate
from dwmr.logs.metrics import compute_metrics
from tests.clitools import run_cli

ZIGZAG = "x,y\n0,0\n1,0.5\n2,0\n3,0.5\n4,0\n5,0.5\n"


@pytest.fixture
def zigzag(tmp_path):
    f = tmp_path / "zigzag.csv"
    f.write_text(ZIGZAG)
    return f


def test_the_paper_path_keeps_the_papers_design_and_every_other_path_gets_exact_point(zigzag):
    assert RunSpec().controller == "exact"
    assert RunSpec(path="paper", T=0.05).controller == "exact"
    for path in ("circle", "figure8", "sine", str(zigzag)):
        assert RunSpec(path=path).controller == "exact_point"
    # the shortcuts of the paper's design name it, whatever the path
    assert RunSpec(path="circle", eps=0.05).controller == "exact"
    assert RunSpec(path="circle", printed_gains=True).controller == "exact"
    # a controller given is kept, and the default is recorded by name: a spec round-trips
    assert RunSpec(path="circle", controller="kanayama").controller == "kanayama"
    spec = RunSpec(path="circle")
    assert RunSpec.from_config(spec.as_config()) == spec


def test_the_default_tracks_a_user_path_exactly_on_the_exact_model(zigzag):
    # on the kinematic plant (the exact model, eqs. 5-6) exact_point's point error obeys
    # e[k+1] = z e[k] from zero: the position error stays at round-off of the path's size (5 m)
    for T in (0.05, 0.5):
        metrics = compute_metrics(simulate(RunSpec(path=str(zigzag), plant="kinematic", T=T)))
        assert metrics["max_position_error_true"] < 1e-12, T
        assert not metrics["lost_path"]


@pytest.mark.slow
def test_dwmr_run_on_a_user_path_with_the_defaults_tracks_it_on_the_prototype(capsys, tmp_path, zigzag):
    # the paper's design drifts metres off such a path; the default must stay well inside the
    # lost-path threshold (a tenth of it: 25 mm, five times the odometry floor of a path this long)
    code, out, err = run_cli(capsys, "run", str(zigzag), "--no-rrd", "--no-figures", "--ensemble", "1",
                             "--out", str(tmp_path / "r"))
    assert code == 0, err
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["config"]["spec"]["controller"] == "exact_point"
    assert metrics["failure"] is None and not metrics["lost_path"]
    assert metrics["max_position_error_true"] < 0.1 * LOST_PATH_M
