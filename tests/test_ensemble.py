"""Round-off ensembles (dwmr.runs.ensemble): the members' offsets, the spread of a figure, and a run's
ensemble.csv and metrics.json `ensemble` against each other."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from dwmr.runs.ensemble import FLOOR, MARK, ROUNDOFF, SENSITIVE, Spread, check_members, offset, spread
from dwmr.logs.metrics import FIGURES
from dwmr.runs.spec import RunSpec, execute

SHORT = {"line1": 1.0, "radius": 0.5, "line2": 1.0}  # the paper's path shape, a few samples long


def test_member_zero_is_the_run_and_the_others_are_distinct_offsets_of_about_the_roundoff_scale():
    assert offset(0) == (0.0, 0.0, 0.0)
    offsets = np.array([offset(m) for m in range(1, 200)])
    assert len({tuple(o) for o in offsets}) == len(offsets)
    assert offset(7) == offset(7)  # seeded: the same draw every call (and on every machine: PCG64)
    # standard normal draws times ROUNDOFF: the sample deviation within 15 % of it (199 x 3 draws)
    assert abs(np.std(offsets) / ROUNDOFF - 1.0) < 0.15 and np.max(np.abs(offsets)) < 6 * ROUNDOFF


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2", None])
def test_a_bad_member_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="member must be an integer >= 0"):
        RunSpec(plant="kinematic", member=bad)


@pytest.mark.parametrize("bad", [0, 1001, 2.0, True])
def test_a_bad_ensemble_size_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="--ensemble must be a whole number of runs from 1 to 1000"):
        check_members(bad)


def test_spread_is_median_min_max_of_the_finite_values():
    s = spread([3.0, None, 1.0, math.nan, 2.0, 10.0])
    assert (s.median, s.lo, s.hi, s.n) == (2.5, 1.0, 10.0, 4)
    assert s.relative == 9.0 / 2.5 and s.sensitive
    assert spread([None, math.nan]) is None
    assert spread([2.0, 2.0]).relative == 0.0 and not spread([2.0, 2.0]).sensitive
    edge = Spread(1.0, 1.0, 1.0 + 0.9 * SENSITIVE, 5)
    assert not edge.sensitive and Spread(1.0, 1.0, 1.0 + 2 * SENSITIVE, 5).sensitive
    assert Spread(0.0, -1.0, 1.0, 3).relative == math.inf
    # an exact design on the kinematic plant: member 0 at round-off, the others at their own offset
    offsets = Spread(1.3e-9, 1e-16, 2.7e-9, 5)
    assert offsets.relative > 1 and not offsets.sensitive and Spread(1e-7, 1e-16, 2e-7, 5).sensitive


def test_ties_are_overlapping_ranges():
    a, b, c = Spread(1.0, 0.9, 1.1, 5), Spread(1.2, 1.1, 1.3, 5), Spread(1.3, 1.2, 1.4, 5)
    assert a.tie(b) and b.tie(a) and b.tie(c) and not a.tie(c) and not c.tie(a)


def test_a_cell_reads_median_then_range_and_is_marked_when_sensitive():
    assert Spread(8.46e-3, 8.11e-3, 10.69e-3, 5).text(1e3) == f"8.46 (8.11-10.7){MARK}"
    assert Spread(8.46e-3, 8.45e-3, 8.47e-3, 5).text(1e3) == "8.46 (8.45-8.47)"
    assert Spread(4.0, 4.0, 4.0, 5).text() == "4" and Spread(4.0, 3.0, 5.0, 1).text() == "4"
    assert Spread(4.0, 3.9999, 4.0001, 5).text() == "4"  # a range that does not show at 3 digits


def test_a_runs_ensemble_files_agree_with_each_member_run_alone(tmp_path):
    """execute(ensemble=3): ensemble.csv holds members 0, 1, 2 with their initial errors; member 0's
    row is the run directory's own metrics; each other row is the same spec run alone with that
    member; metrics.json's spread is the median, min and max of the rows (computed here by numpy)."""
    spec = RunSpec(plant="kinematic", path_options=SHORT, init_error=(0.01, 0.0, 0.0))
    m = execute(spec, tmp_path / "run", rrd=False, figures=False, ensemble=3)
    with open(tmp_path / "run" / "ensemble.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["member"]) for r in rows] == [0, 1, 2]
    for r in rows:
        got = [float(v) for v in r["init_error"].split(",")]
        assert got == [e + d for e, d in zip(spec.init_error, offset(int(r["member"])))]
    assert float(rows[0]["max_position_error_true"]) == m["max_position_error_true"]
    alone = execute(RunSpec(**{**spec.as_config(), "member": 2}), tmp_path / "two", rrd=False, figures=False)
    assert float(rows[2]["max_position_error_true"]) == alone["max_position_error_true"]
    written = json.loads((tmp_path / "run" / "metrics.json").read_text())["ensemble"]
    assert written["members"] == 3 and written["failures"] == 0 and written["roundoff"] == ROUNDOFF
    for key in ("max_position_error_true", "iae", "final_position_error_true"):
        values = [float(r[key]) for r in rows]
        fig = written["figures"][key]
        assert (fig["median"], fig["min"], fig["max"]) == (np.median(values), min(values), max(values))
    assert set(written["figures"]) <= set(FIGURES)


@pytest.mark.slow
def test_dwmr_run_reports_the_ensemble_by_default_and_refuses_a_bad_size(tmp_path):
    run = [sys.executable, "-m", "dwmr", "run", "paper", "--plant", "kinematic", "--no-rrd", "--no-figures"]
    for option in ("line1=1", "radius=0.5", "line2=1"):
        run += ["--path-option", option]
    done = subprocess.run(run + ["--out", str(tmp_path / "r")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "Round-off ensemble of 5 runs" in done.stdout
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["ensemble"]["members"] == 5
    alone = subprocess.run(run + ["--ensemble", "1", "--out", str(tmp_path / "one")], capture_output=True, text=True)
    assert alone.returncode == 0 and "ensemble" not in alone.stdout
    assert not (tmp_path / "one" / "ensemble.csv").exists()
    bad = subprocess.run(run + ["--ensemble", "0", "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) <= 2 and "--ensemble" in bad.stderr
    assert not (tmp_path / "bad").exists()
