"""The command line: a run directory from `dwmr run`, and one-line errors with exit status 2."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dwmr.runs.registry import make_reference

SIGNAL_COLUMNS = ["k", "t", "x1", "x2", "theta0", "xi1", "xi2", "x1_d", "x2_d", "theta0_d", "w1", "w2", "law",
                  "e1", "e2", "e3", "x1_true", "x2_true", "theta0_true"]
METRIC_KEYS = ["plant", "path", "T", "eps", "samples", "duration_s", "poles", "gains", "law_counts", "switches",
               "max_abs_error", "rms_error", "wall_s"]


def dwmr(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dwmr", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_run_paper_on_the_kinematic_plant_writes_the_run_directory(tmp_path):
    out = tmp_path / "run"
    res = dwmr("run", "paper", "--plant", "kinematic", "--out", str(out), "--no-rrd")
    assert res.returncode == 0, res.stderr
    assert str(out) in res.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_KEYS) <= set(metrics)
    assert set(metrics["gains"]) == {"k1", "k0", "m2", "m1", "m0", "kt0"}
    assert metrics["plant"] == "kinematic" and metrics["path"] == "paper" and metrics["T"] == 0.5
    assert metrics["samples"] == 142 and metrics["duration_s"] == 71.0  # a sample at rest, 70 s, the extra sample
    assert max(metrics["max_abs_error"].values()) < 1e-9
    assert metrics["law_counts"]["w"] + metrics["law_counts"]["w_tilde"] == metrics["samples"]
    with open(out / "signals.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert set(SIGNAL_COLUMNS) <= set(rows[0])
    assert len(rows) == metrics["samples"]
    assert [int(r["k"]) for r in rows] == list(range(len(rows)))
    e1 = np.array([float(r["e1"]) for r in rows])
    assert np.abs(e1).max() == pytest.approx(metrics["max_abs_error"]["e1"], rel=1e-12)
    # on the kinematic plant the measured pose is the true pose
    assert all(r["x1"] == r["x1_true"] and r["theta0"] == r["theta0_true"] for r in rows)
    # eq. 21 sample by sample from the reference alone: at zero error xi2 + w2 = u2d[k] + u2d[k+1]
    # (the applied and the next reference turn rate) to round-off, so w~ acts exactly where that sum is
    # within eps of 0 (no sample of this path comes within 1e-3 rad/s of eps)
    u2d = make_reference("paper", 0.5).inputs[:, 1]
    predicted = np.abs(u2d[: len(rows)] + u2d[1: len(rows) + 1])
    assert np.abs(predicted - metrics["eps"]).min() > 1e-3
    assert [r["law"] for r in rows] == np.where(predicted < metrics["eps"], "w_tilde", "w").tolist()
    assert sorted(p.name for p in out.glob("fig*.png")) == [
        "fig5_path.png", "fig6_commutation.png", "fig7_inputs.png", "fig8_voltages.png", "fig9_errors.png"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "args, names",
    [
        (["--T", "0"], "--T"),
        (["--T", "-0.5"], "--T"),
        (["--T", "abc"], "--T"),
        (["--T", "nan"], "--T"),
        (["--T", "40"], "--T"),
        (["--eps", "0"], "--eps"),
        (["--eps", "-1"], "--eps"),
        (["--poles-e1", "1.2,0.5"], "--poles-e1"),
        (["--poles-e1", "0.5,0.5"], "--poles-e1"),
        (["--poles-e2", "0.5,0.4"], "--poles-e2"),
        (["--poles-et1", "0"], "--poles-et1"),
        (["--init-error", "0,nan,0"], "--init-error"),
        (["--init-error", "0,0"], "--init-error"),
        (["--out", "/proc/no/such/dir"], "--out"),
        (["--plant", "hovercraft"], "--plant"),
        (["--fault", "delay_s=0.05"], "--fault"),  # on the kinematic plant
        (["--plant", "mujoco", "--fault", "encoder_noise_counts=99"], "encoder_noise_counts"),
        (["--plant", "mujoco", "--fault", "wobble=1"], "wobble"),
        (["--plant", "mujoco", "--fault", "seed=1.5"], "--fault"),
        (["--plant", "mujoco", "--fault", "slip_patch=1,2"], "slip_patch"),
        (["--plant", "mujoco", "--fault", "delay_s=0.0005"], "delay_s"),
    ],
)
def test_bad_input_is_one_line_and_exit_status_2(args, names):
    res = dwmr("run", "paper", "--plant", "kinematic", "--no-rrd", "--no-figures", *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], res.stderr
    assert "Traceback" not in res.stderr


HEAVY = ("mujoco", "dm_control", "scipy", "matplotlib", "rerun")
KINEMATIC = ("run", "paper", "--plant", "kinematic", "--ensemble", "1", "--no-rrd")


@pytest.mark.parametrize("args, heavy", [
    (("--help",), []),
    (("run", "--help"), []),  # it lists every part's options, from dwmr.runs.part_options
    ((*KINEMATIC, "--no-figures"), []),
    ((*KINEMATIC, "--no-figures", "--controller", "lqr"), []),  # its Riccati equation in closed form
    (pytest.param((*KINEMATIC, "--no-figures", "--controller", "mpc"), ["scipy"], marks=pytest.mark.slow)),
    (pytest.param((*KINEMATIC,), ["matplotlib"], marks=pytest.mark.slow)),
    # the nominal robot is compiled from its XML: dm_control.mjcf only for a robot it must edit
    (pytest.param(("run", "paper", "--ensemble", "1", "--no-rrd", "--no-figures"), ["mujoco"],
                  marks=pytest.mark.slow)),
    (pytest.param(("run", "paper", "--ensemble", "1", "--no-rrd", "--no-figures", "--fault", "payload_mass=1"),
                  ["mujoco", "dm_control"], marks=pytest.mark.slow)),
])
def test_a_command_imports_only_what_it_uses(tmp_path, args, heavy):
    """A run imports MuJoCo, SciPy, matplotlib or Rerun only for the part, figure or recording
    that needs it; the help lists the parts without importing them."""
    out = ("--out", str(tmp_path / "run")) if "run" in args and "--help" not in args else ()
    code = ("import sys\nfrom dwmr.cli import main\ntry:\n    status = main(sys.argv[1:])\n"
            "except SystemExit as stop:\n    status = stop.code\n"
            f"print(status, [m for m in {HEAVY!r} if m in sys.modules])\n")
    res = subprocess.run([sys.executable, "-c", code, *args, *out], capture_output=True, text=True, cwd=tmp_path)
    assert res.stdout.endswith(f"\n0 {heavy}\n"), res.stdout[-2000:] + res.stderr
    if args == ("run", "--help"):  # every part, with the options its factory's signature takes
        from dwmr.runs.registry import CONTROLLERS, PATHS, PLANTS

        text = " ".join(res.stdout.split())
        for registry in (CONTROLLERS, PLANTS, PATHS):
            for name in registry:
                assert f"{name} ({', '.join(registry.options(name)) or 'no options'}): " in text, name


def test_unknown_path_is_one_line_and_exit_status_2():
    res = dwmr("run", "square")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "paper" in res.stderr and "figure8" in res.stderr


@pytest.mark.slow
def test_out_that_is_a_file_is_rejected(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    res = dwmr("run", "circle", "--plant", "kinematic", "--out", str(f))
    assert res.returncode == 2 and "--out" in res.stderr


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize(
    "cmd, names",
    [
        ([sys.executable, "-m", "dwmr", "bench", "--repeats", "0"], "--repeats"),
        ([sys.executable, "-m", "dwmr", "bench", "--seconds", "nan"], "--seconds"),
        ([sys.executable, "-m", "dwmr", "bench", "--trace-every", "0"], "--trace-every"),
        ([sys.executable, "-m", "dwmr", "throughput", "--runs", "x"], "--runs"),
        ([sys.executable, "-m", "dwmr", "throughput", "--workers", "0"], "--workers"),
        ([sys.executable, str(ROOT / "experiments" / "robustness.py"), "--workers", "0"], "--workers"),
        ([sys.executable, str(ROOT / "experiments" / "robustness.py"), "--backend", "slurm"], "--backend"),
        ([sys.executable, str(ROOT / "experiments" / "sampling_period.py"), "--workers", "-1"], "--workers"),
        ([sys.executable, str(ROOT / "experiments" / "paper.py"), "--T", "1"], "--T"),
    ],
)
def test_benchmarks_and_studies_reject_bad_input_in_one_line(tmp_path, cmd, names):
    res = subprocess.run([*cmd, "--out", str(tmp_path)] if "experiments" in cmd[1] else cmd,
                         capture_output=True, text=True)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], res.stderr
    assert not any(tmp_path.iterdir())  # nothing ran


@pytest.mark.slow
def test_bench_prints_its_figures():
    """Smoke test of the benchmark command; the speed figures themselves are for people, not asserts."""
    res = dwmr("bench", "--seconds", "0.2", "--repeats", "1", "--paper-repeats", "1", "--scaling-repeats", "1")
    assert res.returncode == 0, res.stderr
    for label in ("raw mj_step", "full plant", "ratio plant/raw", "paper run", "writing run.rrd", "mpc", "lqr",
                  "run cost vs samples", "per-sample cost"):
        assert label in res.stdout


@pytest.mark.slow
def test_throughput_prints_its_figures():
    res = dwmr("throughput", "--runs", "2", "--rounds", "1", "--seconds", "0.05")
    assert res.returncode == 0, res.stderr
    for label in ("serial:", "parallel:", "the plant in", "vectorised inner loop", "batched stepping"):
        assert label in res.stdout


@pytest.mark.slow
def test_a_fault_on_the_command_line_is_the_runs_fault(tmp_path):
    """--fault NAME=VALUE is RunSpec(plant_options={"faults": {NAME: VALUE}}): the same run, number for number."""
    from dwmr.runs.spec import RunSpec, simulate

    out = tmp_path / "run"
    res = dwmr("run", "circle", "--out", str(out), "--no-rrd", "--no-figures",
               "--fault", "encoder_noise_counts=1.5", "--fault", "seed=7", "--fault", "payload_pos=0.05,0,0.2",
               "--fault", "payload_mass=2")
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    options = {"faults": {"encoder_noise_counts": 1.5, "seed": 7, "payload_pos": [0.05, 0.0, 0.2], "payload_mass": 2.0}}
    assert metrics["config"]["spec"]["plant_options"] == options
    log = simulate(RunSpec(path="circle", plant_options=options))
    assert metrics["max_position_error_true"] == pytest.approx(float(np.max(np.hypot(
        log.signals["x1_true"] - log.signals["x1_d"], log.signals["x2_true"] - log.signals["x2_d"]))), rel=1e-15)
