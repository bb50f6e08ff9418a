"""Path files on the command line and in RunSpecs: CSV and TOML paths run on both plants; every bad
file is one line naming the file, the row and the reason, with exit status 2."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dwmr.runs.spec import RunSpec, execute, simulate
from clitools import run_cli

CSV = "x,y,v\n0,0,0.3\n1,0.4,0.3\n2,0,0.2\n3,-0.4,0.3\n4,0,0.3\n"
TOML = """# a closed loop, twice round
waypoints = [[0, 0], [2, 0], [2.5, 1], [1, 1.8], [-0.5, 1]]
closed = true
laps = 2
v_max = 0.25
"""


def write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
@pytest.mark.parametrize("name, text", [("wave.csv", CSV), ("loop.toml", TOML)])
def test_a_csv_and_a_toml_path_run_on_both_plants(tmp_path, capsys, plant, name, text):
    path = write(tmp_path, name, text)
    out = tmp_path / "run"
    code, stdout, err = run_cli(capsys, "run", path, "--plant", plant, "--out", str(out), "--no-rrd", "--no-figures")
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["samples"] > 20 and metrics["failure"] is None
    ref = metrics["config"]["reference"]["geometry"]
    assert ref["file"] == path
    assert ref["max_heading_offset_rad"] == pytest.approx(metrics["max_reference_heading_offset"], rel=0, abs=1e-12)
    if name.endswith(".toml"):
        assert ref["closed"] and ref["laps"] == 2 and ref["limits"]["v_max"] == 0.25
    if plant == "kinematic":  # the exact design follows a file's path at round-off
        assert metrics["max_position_error_true"] < 1e-9
        assert metrics["max_cross_track_error"] < 1e-9
    else:  # the prototype stays near it (the paper path's errors are of a cm at T = 0.5 s)
        assert metrics["max_cross_track_error"] < 0.1


def test_path_options_on_the_command_line_are_the_runspecs(tmp_path, capsys):
    path = write(tmp_path, "wave.csv", CSV)
    out = tmp_path / "run"
    code, _, err = run_cli(capsys, "run", path, "--plant", "kinematic", "--out", str(out), "--no-rrd", "--no-figures",
                           "--path-option", "v_max=0.2", "--path-option", "omega_max=0.5")
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    log = simulate(RunSpec(path=path, plant="kinematic", path_options={"v_max": 0.2, "omega_max": 0.5}))
    assert metrics["samples"] == log.samples
    assert metrics["config"]["reference"]["geometry"] == log.reference.geometry
    assert metrics["config"]["reference"]["geometry"]["limits"]["v_max"] == 0.2


def test_a_track_runs_from_a_runspec_and_its_options_reach_the_path(tmp_path):
    metrics = execute(RunSpec(path="umbmark_cw", plant="kinematic", path_options={"side": 3.0}), tmp_path / "r",
                      rrd=False, figures=False)
    assert metrics["config"]["reference"]["geometry"]["side"] == 3.0
    assert metrics["max_position_error_true"] < 1e-9


BAD = [
    ("one.csv", "x,y\n0,0\n", "at least 2"),
    ("nocol.csv", "x\n0\n1\n", "missing column 'y'"),
    ("nan.csv", "x,y\n0,0\n1,nan\n2,0\n", "row 3: y must be finite"),
    ("inf.csv", "x,y\n0,0\n1,inf\n2,0\n", "row 3: y must be finite"),
    ("text.csv", "x,y\n0,0\n1,abc\n", "row 3: y must be a number"),
    ("repeat.csv", "x,y\n0,0\n1,0\n1,0\n2,1\n", "row 4: repeats the waypoint of row 3"),
    ("cusp.csv", "x,y\n0,0\n1,0\n0,0.1\n", "row 3: a cusp"),
    ("short.csv", "x,y\n0,0\n1\n", "row 3: 1 values"),
    ("zero_v.csv", "x,y,v\n0,0,1\n1,0,0\n", "row 3: v must be > 0"),
    ("column.csv", "x,y,z\n0,0,0\n", "column 'z'"),
    ("empty.csv", "", "empty"),
    ("broken.toml", "waypoints = [[0,0],[1", "not valid TOML"),
    ("nowaypoints.toml", "v_max = 1\n", "missing 'waypoints'"),
    ("row.toml", "waypoints = [[0,0],[1,1],[2]]\n", "row 3"),
    ("option.toml", "waypoints = [[0,0],[1,1]]\nspeed = 1\n", "no option 'speed'"),
    ("value.json", '{"waypoints": [[0,0],[1,1]],\n "v_max": -1}', "v_max"),
    ("broken.json", '{"waypoints": [[0,0],\n [1,1]', "row 2: not valid JSON"),
    ("cusp.json", '{"waypoints": [[0,0],[1,0],[0,0.05],[1,0.1]]}', "row 2: a cusp"),
]


@pytest.mark.parametrize("name, text, reason", BAD, ids=[b[0] for b in BAD])
def test_every_bad_file_is_one_line_naming_file_row_and_reason_and_exit_2(tmp_path, capsys, name, text, reason):
    path = write(tmp_path, name, text)
    code, out, err = run_cli(capsys, "run", path, "--plant", "kinematic", "--out", str(tmp_path / "run"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"path file {path}" in lines[0] and reason in lines[0], err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("args, reason", [
    (["nothere.csv"], "no such file"),
    (["sine", "--path-option", "v_max=abc"], "v_max"),
    (["sine", "--path-option", "v_max"], "KEY=VALUE"),
    (["sine", "--path-option", "laps=2"], "laps"),
    (["circle", "--path-option", "v_max=1"], "no option 'v_max'"),
    (["sine", "--path-option", "amplitude=-1"], "amplitude"),
    (["sine", "--path-option", "j_max=0"], "j_max"),
    (["s_curve", "--path-option", "duration=2"], "duration must be >="),
    (["umbmark_ccw", "--path-option", "corner_radius=3"], "corner_radius"),
])
def test_bad_path_options_are_one_line_and_exit_2(tmp_path, capsys, args, reason):
    code, _, err = run_cli(capsys, "run", *args, "--plant", "kinematic", "--out", str(tmp_path / "run"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0], err


@pytest.mark.slow
def test_the_command_line_itself_exits_2_with_one_line_on_a_bad_file(tmp_path):
    path = write(tmp_path, "cusp.csv", "x,y\n0,0\n1,0\n0,0.1\n")
    res = subprocess.run([sys.executable, "-m", "dwmr", "run", path, "--plant", "kinematic"], capture_output=True,
                         text=True, cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "row 3" in res.stderr
    assert "Traceback" not in res.stderr


def test_help_describes_every_track_in_one_line():
    from dwmr.model.paths.tracks import TRACKS
    from dwmr.runs.registry import PATHS

    listing = PATHS.listing()
    for name in TRACKS:
        summary = PATHS.summary(name)
        assert summary and "\n" not in summary and f"{name} (" in listing and summary in listing


def test_a_path_file_is_a_user_source_and_an_edited_one_is_a_new_sweep_run(tmp_path):
    from pathlib import Path

    from dwmr.runs.sweep import run_id

    path = write(tmp_path, "wave.csv", CSV)
    spec = RunSpec(path=path, plant="kinematic")
    assert list(spec.user_sources()) == [str(Path(path).resolve())]
    before = run_id(spec)
    assert before.startswith("wave-kinematic-exact_point-")  # a user's path: exact_point by default
    write(tmp_path, "wave.csv", CSV.replace("1,0.4", "1,0.5"))
    assert run_id(spec) != before
