"""The trackers study (dwmr/studies/trackers.py) end to end on its quick grid: what its rows must show
on the kinematic plant, where the maths is exact, and that its table is the CSV's numbers."""
import csv
import math

import pytest

from dwmr.studies import trackers as trackers_study

ROUND_OFF = 1e-12  # m: a few hundred samples of double-precision arithmetic on poses of about 1 m


@pytest.mark.slow
def test_quick_trackers_study(tmp_path):
    """On an ensemble of two: the round-off checks on member 0 (the runs as specified; member 1
    starts 1e-9 off), the table's cells the median and range of both."""
    study = trackers_study
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "1", "--ensemble", "2"]) == 0
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    members = {(r["tracker"], r["variant"], r["plant"], r["scenario"], r["member"]): r for r in rows}
    by = {key[:4]: r for key, r in members.items() if key[4] == "0"}
    expected = {(name, label, plant, scenario) for name in study.QUICK["trackers"]
                for label, plants, _ in study.variants(name) for plant in plants for scenario in study.SCENARIOS}
    assert set(by) == expected and len(rows) == 2 * len(expected)
    assert {key[4] for key in members} == {"0", "1"} and not any(r["failure"] for r in rows)

    def err(key, metric="max_position_error_true"):
        return float(by[key][metric])

    # on a circle at constant curvature pure pursuit's arc through the goal point is the circle
    # itself: with the sample's mean speed (held) the kinematic robot stays on the reference to
    # round-off; with the speed at kT (instantaneous) the speed ramp's first-order error remains
    assert err(("pure_pursuit", "default", "kinematic", "zero_error")) < ROUND_OFF
    assert err(("pure_pursuit", "default, instantaneous", "kinematic", "zero_error")) > 1e3 * ROUND_OFF
    # the MPC's model is the exact discrete model: at zero error its first move is the reference input
    for label in ("default", "matched"):
        assert err(("mpc", label, "kinematic", "zero_error")) < ROUND_OFF
    # from the initial error every design with an exact feed-forward (held speed, or the MPC's model)
    # converges on the kinematic plant
    init = math.hypot(*study.INIT_ERROR[:2])
    for name, label, plant, scenario in by:
        if plant == "kinematic" and scenario == "initial_error" and label != "default, instantaneous":
            assert err((name, label, plant, scenario), "final_position_error_true") < 1e-3 * init, (name, label)
    # the table shows the CSV's numbers (zero error: the max; initial error: the end error, in mm),
    # as the median of the two members and their range
    md = (tmp_path / "results.md").read_text()
    for (name, label, plant, scenario), r in by.items():
        metric = "max_position_error_true" if scenario == "zero_error" else "final_position_error_true"
        a, b = sorted(1000 * float(members[(name, label, plant, scenario, m)][metric]) for m in "01")
        f = lambda v: f"{v:.3g}"
        mark = "*" if (b - a) > 0.05 * abs((a + b) / 2) and (b - a) > 1e-5 else ""  # mm: 10x the 1e-9 m offsets
        shown = f(a) if f(a) == f(b) else f"{f((a + b) / 2)} ({f(a)}-{f(b)}){mark}"
        assert f"| {name} | {label} | {shown} |" in md
    from dwmr.versions import produced_by

    assert produced_by(r["versions"] for r in rows) in md and md.count("Produced with python ") == 1
    # --report rewrites results.md from results.csv alone: the same bytes
    (tmp_path / "results.md").unlink()
    assert study.main(["--out", str(tmp_path), "--report"]) == 0
    assert (tmp_path / "results.md").read_text() == md
