"""Hostile input and hostile user code: one line naming the parameter or the part, exit status 2
for bad input (nothing created), exit 1 for a run that failed (its rows kept, the sample named),
never a traceback."""
from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from dwmr.model.bounds import FLOOR_M, MAX_LENGTH_M, MAX_SAMPLES
from dwmr.runs.config import read_grid
from dwmr.runs.registry import make_reference
from clitools import run_cli

FAST = ["--plant", "kinematic", "--ensemble", "1", "--no-rrd", "--no-figures"]

CONTROLLERS = textwrap.dedent('''
    import sys
    import numpy as np
    from dwmr.controllers.base import Action

    class Still:
        name = "still"
        columns = ("c",)
        def __init__(self, T, fail_at=3, how="raise"):
            self.T, self.fail_at, self.how = T, fail_at, how
        def describe(self):
            return {}
        def reset(self, reference, pose):
            pass
        def act(self, k, pose):
            if k < self.fail_at:
                return Action(0.0, 0.0, {"c": 1.0})
            if self.how == "raise":
                raise RuntimeError("boom")
            if self.how == "exit":
                sys.exit(0)
            return {"nan": Action(float("nan"), 0.0, {"c": 1.0}), "infinite": Action(0.0, float("inf"), {"c": 1.0}),
                    "array": Action(np.array([0.1, 0.2]), 0.0, {"c": 1.0}), "none": None,
                    "column": Action(0.0, 0.0, {"c": [1, 2]})}[self.how]

    def number(T):
        return 42

    class Broken:
        name = "broken"
        trace_columns = ()
        def __init__(self, T, fail="hold"):
            self.T, self.fail = T, fail
        def describe(self):
            return {}
        def reset(self, pose):
            if self.fail == "reset":
                raise RuntimeError("no floor")
            return np.array(pose, float), np.array(pose, float)
        def hold(self, u1, u2):
            raise KeyError("no motor")
''')


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "laws.py").write_text(CONTROLLERS)
    return tmp_path


def rows(folder: Path) -> list[dict]:
    with open(folder / "signals.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("how, why", [
    ("raise", "controller still raised RuntimeError: boom"),
    ("exit", "controller still raised SystemExit: 0"),  # never dwmr's own exit status 0
    ("nan", "u1 = nan: it must be a finite number"),
    ("infinite", "u2 = inf: it must be a finite number"),
    ("array", "u1 = array([0.1, 0.2]): it must be a finite number"),
    ("none", "returned NoneType None, not an Action"),
    ("column", "c = [1, 2]: a column's value must be a number or a string"),
])
def test_a_controller_that_raises_or_returns_garbage_is_a_failed_run_at_that_sample(cwd, capsys, how, why):
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", "--controller", "laws.py:Still",
                             "--controller-option", f"how={how}")
    assert code == 1 and err == "", err
    assert "FAILED, sample 3: " in out and why in out, out
    assert [int(r["k"]) for r in rows(cwd / "r")] == [0, 1, 2]  # what was logged until then is kept
    assert json.loads((cwd / "r" / "metrics.json").read_text())["failure"].startswith("sample 3: ")


@pytest.mark.parametrize("fail, why", [("reset", "plant broken's reset raised RuntimeError: no floor"),
                                       ("hold", "plant broken raised KeyError: 'no motor'")])
def test_a_plant_that_raises_is_a_failed_run(cwd, capsys, fail, why):
    code, out, err = run_cli(capsys, "run", "circle", "--ensemble", "1", "--no-rrd", "--no-figures", "--out", "r",
                             "--plant", "laws.py:Broken", "--plant-option", f"fail={fail}")
    assert code == 1 and err == "" and f"FAILED, sample 0: {why}" in out, out
    assert rows(cwd / "r") == []


@pytest.mark.parametrize("controller, why", [
    ("os:getcwd", "controller os:getcwd: building it raised TypeError"),
    ("laws.py:number", "gave a int, which has no 'act': not a controller"),
])
def test_a_factory_that_is_not_a_controller_is_bad_input(cwd, capsys, controller, why):
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", "--controller", controller)
    assert code == 2 and why in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in cwd.iterdir()) == ["laws.py"]


def test_a_file_calling_sys_exit_on_import_is_bad_input(cwd, capsys):
    (cwd / "quits.py").write_text("import sys\nsys.exit(0)\n")
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", "--controller", "quits.py:X")
    assert code == 2 and "importing quits.py raised SystemExit: 0" in err, err


@pytest.mark.parametrize("path, option, names", [
    ("paper", "radius=0", "path option radius of 'paper' must be a finite number >= 1e-06 m, got 0"),
    ("paper", "radius=big", "path option radius of 'paper' must be a finite number >= 1e-06 m, got 'big'"),
    ("circle", "radius=1e-300", "path option radius of 'circle' must be a finite number >= 1e-06 m"),
    ("paper", "radius=1e300", f"the paper path is 1.5708e+300 m long (all its laps): allowed at most {MAX_LENGTH_M:g} m"),
    ("circle", "radius=-1", "path option radius of 'circle'"),
    ("circle", "duration=true", "path option duration of 'circle'"),
    ("figure8", "a=0", "path option a of 'figure8'"),
    ("circle", "radius=０.５", "path option radius of 'circle'"),  # not an ASCII number: a string
    ("circle", "duration=1e9", f"allowed at most {MAX_SAMPLES} samples"),
    ("figure8", "duration=1e9", f"allowed at most {MAX_SAMPLES} samples"),
    ("sine", "duration=1e9", f"allowed at most {MAX_SAMPLES} samples"),
    ("sine", "v_max=1e-300", "speeds (v_max = 1e-300 m/s) are too small"),
    ("umbmark_ccw", "laps=1000", f"allowed at most {MAX_LENGTH_M:g} m"),
])
def test_a_path_option_out_of_range_is_one_line_before_anything_is_allocated(cwd, capsys, path, option, names):
    code, out, err = run_cli(capsys, "run", path, *FAST, "--out", "r", "--path-option", option)
    assert code == 2 and names in err and len(err.strip().splitlines()) == 1, err
    assert not (cwd / "r").exists()


def test_the_samples_limit_names_the_period_and_the_duration():
    with pytest.raises(ValueError, match=r"lasts 20 s, 2e\+07 samples at --T = 1e-06 s"):
        make_reference("paper", 1e-6)
    make_reference("paper", 0.001)  # the paper path at the finest period the MuJoCo plant can hold


def test_a_huge_v_max_is_only_a_limit_that_never_binds():
    """A jerk window wider than the path is the whole path, not a padding of 1e300 cells."""
    fast, huge = (make_reference("sine", 0.5, v_max=v, wheel_max="none", omega_max=1e3) for v in (1e3, 1e300))
    np.testing.assert_array_equal(fast.poses, huge.poses)


@pytest.mark.parametrize("name, text, names", [
    ("far.csv", "x,y\n0,0\n1e6,0\n", f"row 3: (1e+06, 0) is more than {FLOOR_M:g} m from the origin"),
    ("long.csv", "x,y\n0,0\n5000,0\n", f"the path is 5000 m long (all its laps): allowed at most {MAX_LENGTH_M:g} m"),
    ("slow.csv", "x,y,v\n0,0,1e-300\n1,0,1e-300\n2,0.5,1e-300\n", "speed profile stops"),
    ("arabic.csv", "x,y\n0,0\n١,0\n", "row 3: x must be a number in plain decimal or scientific notation"),
    ("big.json", '{"waypoints": [[0, 0], [1, 1%s]]}' % ("0" * 400), "row 2: y must be a number, got 1000"),
    ("bigoption.json", '{"waypoints": [[0, 0], [1, 1]], "v_max": 1%s}' % ("0" * 400),
     "path option v_max must be a finite number"),
    ("deep.json", '{"waypoints": %s%s}' % ("[" * 100000, "]" * 100000), "nested too deeply"),
])
def test_a_hostile_path_file_is_one_line(cwd, capsys, name, text, names):
    (cwd / name).write_text(text)
    code, out, err = run_cli(capsys, "run", name, *FAST, "--out", "r")
    assert code == 2 and f"path file {cwd / name}" in err and names in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("args, names", [
    (["--T", "٠.٥"], "--T"), (["--eps", "０.０５"], "--eps"), (["--controller-option", "eps=０.０５"], "eps"),
    (["--init-error", "0,٠,0"], "--init-error"),
])
def test_another_scripts_digits_are_not_numbers(cwd, capsys, args, names):
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", *args)
    assert code == 2 and names in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("name, content, names", [
    ("list.json", '{"config": [1, 2]}', "not a dwmr run's metrics.json"),
    ("deep.json", '{"config": %s%s}' % ("[" * 100000, "]" * 100000), "nested too deeply"),
])
def test_a_hostile_config_is_one_line(cwd, capsys, name, content, names):
    (cwd / name).write_text(content)
    code, out, err = run_cli(capsys, "run", *FAST, "--out", "r", "--config", name)
    assert code == 2 and f"--config {name}" in err and names in err, err


@pytest.mark.parametrize("field, names", [
    ("T = 1%s" % ("0" * 400), "--T must be a finite number > 0 s"),  # TOML reads integers of any size
    ('controller = "exact"\n[controller_options]\neps = 1%s' % ("0" * 400), "eps must be a finite number"),
    ("init_error = [1e300, 0, 0]", f"--init-error must be within {FLOOR_M:g}"),
    ("[controller_options]\n" + "a = " + "[" * 40 + "]" * 40, "controller_options.a nests more than"),
])
def test_a_config_field_out_of_any_range_is_one_line(cwd, capsys, field, names):
    (cwd / "run.toml").write_text(field + "\n")
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", "--config", "run.toml")
    assert code == 2 and names in err and len(err.strip().splitlines()) == 1, err


def test_a_binary_calibration_file_is_named(cwd, capsys):
    (cwd / "c.toml").write_bytes(bytes(range(128, 256)))
    code, out, err = run_cli(capsys, "run", "circle", *FAST, "--out", "r", "--calibration", "c.toml")
    assert code == 2 and "--calibration c.toml: not a text file (TOML)" in err, err


@pytest.mark.parametrize("axis, names", [
    ('"controller_options.eps" = [0.05, -1]', "run controller_options.eps = -1: eps must be"),
    ('"path_options.radius" = [0.5, 0]', "run path_options.radius = 0: path option radius"),
    ('"plant_options.model" = ["exact", "wrong"]', "run plant_options.model = 'wrong': model must be"),
])
def test_every_cell_of_a_grid_is_checked_before_the_first_run(tmp_path, axis, names):
    (tmp_path / "g.toml").write_text(f'path = "circle"\nplant = "kinematic"\ncontroller = "exact"\n[grid]\n{axis}\n')
    with pytest.raises(ValueError, match=names):
        read_grid(tmp_path / "g.toml")


def test_the_gymnasium_env_refuses_a_step_before_reset():
    gymnasium = pytest.importorskip("gymnasium")
    from dwmr.gym import TrackingEnv

    env = TrackingEnv(path="circle", plant="kinematic")
    with pytest.raises(gymnasium.error.ResetNeeded, match="before reset"):
        env.step([0.0, 0.0])
    env.reset()
    env.step([0.0, 0.0])


@pytest.mark.slow
@pytest.mark.parametrize("args", [["--T", "0.0015"], ["--fault", "delay_s=0.6"]])
def test_calibrate_checks_its_runs_before_it_creates_its_folder(tmp_path, args):
    res = subprocess.run([sys.executable, "-m", "dwmr", "calibrate", *args, "--rounds", "1", "--runs", "1",
                          "--out", "cal"], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_connecting_to_a_server_that_is_not_rerun_keeps_the_run_and_exits_1(tmp_path):
    with socket.socket() as s:  # a free port for a plain web server
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the web server did not start"
        env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}  # dwmr's default: Rerun's lines left out
        res = subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", *FAST, "--out", "r",
                              f"--connect={port}"], capture_output=True, text=True, cwd=tmp_path, env=env)
    finally:
        server.terminate()
        server.wait()
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and "the live stream broke" in res.stderr
    assert "the run directory is complete" in res.stderr and (tmp_path / "r" / "metrics.json").is_file()
