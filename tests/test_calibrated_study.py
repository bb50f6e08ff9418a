"""The calibrated robustness study (dwmr/studies/calibrated.py) end to end on its quick grid."""
import csv

import numpy as np
import pytest

from dwmr.studies import calibrated as calibrated_study


@pytest.mark.slow
def test_quick_calibrated_study_on_an_ensemble_of_two(tmp_path):
    """Every evaluation run twice (members 0 and 1), nominal and calibrated odometry; a cell's
    median and range are those of its runs; the calibration recovers a radius fault: with the
    nominal odometry the robot with wheels up to 1 % off drifts by more than 1 % of the path's
    3.5 m reach (35 mm), calibrated it tracks within the paper's 1 cm."""
    study = calibrated_study
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "2", "--ensemble", "2"]) == 0
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    robots = len(study.robots(study.QUICK))
    assert len(rows) == robots * len(study.QUICK["controllers"]) * 2 * 2 and not any(r["failure"] for r in rows)
    with open(tmp_path / "summary.csv") as fh:
        summary = list(csv.DictReader(fh))
    for s in summary:
        runs = [float(r["max_position_error_true"]) for r in rows
                if (r["fault"], r["level"], r["design"], r["calibrated"]) == (s["fault"], s["level"], s["design"],
                                                                              s["calibrated"])]
        assert len(runs) == int(s["runs"]) == 2
        assert (float(s["median"]), float(s["min"]), float(s["max"])) == (np.median(runs), min(runs), max(runs))
    faulted = {(s["design"], s["calibrated"]): float(s["median"]) for s in summary if s["fault"] == "wheel_radius"}
    for design in study.QUICK["controllers"]:
        assert faulted[(design, "True")] < 0.01 < 0.035 < faulted[(design, "False")], design
    md = (tmp_path / "results.md").read_text()
    assert "Produced with python " in md and "| wheel_radius | 0.01 |" in md
    # --report rewrites summary.csv and results.md from results.csv alone: the same bytes
    before = {f: (tmp_path / f).read_bytes() for f in ("summary.csv", "results.md")}
    for f in before:
        (tmp_path / f).unlink()
    assert study.main(["--out", str(tmp_path), "--report"]) == 0
    assert {f: (tmp_path / f).read_bytes() for f in before} == before
