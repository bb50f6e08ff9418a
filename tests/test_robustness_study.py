"""The robustness study and the sweep under failure and interruption."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dwmr.runs.spec import RunSpec, simulate
from dwmr.runs.sweep import sweep
from dwmr.studies import robustness as robustness_study

STUDY = Path(__file__).resolve().parents[1] / "experiments" / "robustness.py"


def read_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_an_injected_failure_ends_the_run_cleanly_with_its_data(tmp_path):
    log = simulate(RunSpec(path="paper", plant="kinematic", sensor_dropout=10))
    assert log.failure == "sample 10: non-finite measured pose (nan, nan, nan)"
    assert log.samples == 10 and log.events[-1].kind == "failure"
    rows = sweep([RunSpec(sensor_dropout=10), RunSpec(path="circle")], tmp_path, workers=2, progress=False)
    assert rows[0]["failure"].startswith("sample 10: non-finite") and rows[0]["samples"] == 10
    assert rows[1]["failure"] == "" and rows[1]["samples"] > 10  # the study went on
    run_dir = tmp_path / rows[0]["run"]
    assert (run_dir / "signals.csv").read_text().count("\n") == 11  # header + the 10 samples kept
    assert (run_dir / "run.rrd").exists() is False  # sweeps record no rrd unless asked


@pytest.mark.slow
def test_a_run_reaching_a_singular_state_is_a_failed_row_and_the_sweep_goes_on(tmp_path):
    """The printed gains drive the prototype's xi2 onto S~ (eq. 17): a genuine singular state."""
    rows = sweep([RunSpec(printed_gains=True), RunSpec(path="circle")], tmp_path, workers=2, progress=False)
    assert "singular manifold S~" in rows[0]["failure"] and rows[0]["failure"].startswith("sample ")
    assert rows[0]["samples"] > 0 and rows[1]["failure"] == ""


def finished_runs(runs: Path) -> list[Path]:
    """metrics.json of completed runs; Path.glob also matches the hidden temporaries being written."""
    return [p for p in runs.glob("*/metrics.json") if not p.parent.name.startswith(".")]


@pytest.fixture(scope="module")
def resumed_quick_study(tmp_path_factory):
    """The quick study killed (SIGKILL) after 3 finished runs, then run again to the end: the
    study folder, the finished runs' mtimes before the restart, and the restart's exit status.
    Both tests below assert on this one study (it costs a whole quick grid of MuJoCo runs)."""
    out = tmp_path_factory.mktemp("quick")
    cmd = [sys.executable, str(STUDY), "--out", str(out), "--quick", "--ensemble", "2", "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    runs = out / "runs"
    deadline = time.monotonic() + 120
    while len(finished_runs(runs)) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = {p: p.stat().st_mtime_ns for p in finished_runs(runs)}
    # the restart: the same command, two workers (the worker count is not part of a run's identity)
    restart = subprocess.run([*cmd[:-1], "2"], capture_output=True)
    return out, finished, restart.returncode


@pytest.mark.slow
def test_a_killed_sweep_restarts_without_recomputing_finished_runs(resumed_quick_study):
    out, finished, returncode = resumed_quick_study
    runs = out / "runs"
    assert len(finished) >= 3
    assert returncode == 0
    after = {p: p.stat().st_mtime_ns for p in finished_runs(runs)}
    assert all(after[p] == t for p, t in finished.items())  # nothing finished was recomputed
    assert [p.name for p in runs.glob(".*")] == [".dwmr-sweep.json"]  # no half-written run is left behind
    assert len(read_rows(out / "results.csv")) == 2 * len(robustness_study.grid(robustness_study.QUICK))


@pytest.mark.slow
def test_the_quick_study_writes_its_tables_and_figures(resumed_quick_study):
    """The tables and figures of the quick study (the restarted one above: its tables are written
    once, at the end, from every run's row, reused or not), on an ensemble of two: every run twice
    (members 0 and 1), a cell the median and range of its runs (the seeds of each member), as
    summary.csv says and numpy computes here."""
    tmp_path, _, returncode = resumed_quick_study
    study = robustness_study
    assert returncode == 0
    rows = read_rows(tmp_path / "results.csv")
    n = len(study.grid(study.QUICK))
    assert len(rows) == 2 * n and sorted(r["member"] for r in rows) == ["0"] * n + ["1"] * n
    assert {"fault", "level", "seed", "member", "max_position_error_true", "failure", "versions"} <= set(rows[0])
    md = (tmp_path / "results.md").read_text()
    assert "## encoder_noise" in md and "## delay" in md and "| median | min | p95 | max | failed |" in md
    for fault in study.QUICK["faults"]:
        assert (tmp_path / f"fault_{fault}.png").stat().st_size > 10_000
    # seeds draw different realisations of a random fault, one run per level for the others
    noise = [r for r in rows if r["fault"] == "encoder_noise" and r["controller"] == "exact" and r["level"] == "0.5"]
    first = [r for r in noise if r["member"] == "0"]
    assert len(first) == study.QUICK["seeds"] and len({r["max_position_error_true"] for r in first}) == 2
    # summary.csv: each cell over its seeds x members
    errors = np.array([float(r["max_position_error_true"]) for r in noise])
    (cell,) = [s for s in read_rows(tmp_path / "summary.csv")
               if (s["fault"], s["level"], s["design"]) == ("encoder_noise", "0.5", study.PAPER)]
    assert int(cell["runs"]) == len(errors) == 2 * study.QUICK["seeds"]
    assert (float(cell["median"]), float(cell["min"]), float(cell["max"])) == (
        np.median(errors), errors.min(), errors.max())


@pytest.mark.slow
def test_a_run_failing_in_its_first_sample_keeps_a_run_directory(tmp_path):
    """A 10 kg payload 12 cm behind the axle tips the robot onto its back (castors only in front)."""
    from dwmr.runs.spec import execute

    spec = RunSpec(plant_options={"faults": {"payload_mass": 10.0, "payload_pos": [-0.12, 0.0, 0.17]}})
    m = execute(spec, tmp_path / "run")
    assert m["failure"].startswith("sample 0: robot left the floor") and m["samples"] == 0
    header = (tmp_path / "run" / "signals.csv").read_text().strip().split(",")
    assert {"k", "x1", "law", "w1", "e1", "x1_true"} <= set(header)
