"""The paper's experiment (Section 5.2) end to end on the MuJoCo prototype: dwmr run paper."""
import csv
import json

import numpy as np
import pytest
import rerun as rr

from dwmr.model.kinematics import step_exact, wheel_speeds
from dwmr.views.recording import SIGNALS
from dwmr.runs.registry import make_reference
from dwmr.runs.spec import RunSpec, execute
from rrdtools import seconds, temporal


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "run"
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    try:
        metrics = execute(RunSpec(), out)  # the defaults are the paper's experiment on MuJoCo
    finally:
        rr.set_strict_mode(before)
    with open(out / "signals.csv") as fh:
        rows = list(csv.DictReader(fh))
    return out, metrics, rows


@pytest.mark.slow
def test_paper_run_meets_the_targets(paper_run):
    out, m, rows = paper_run
    assert m["plant"] == "mujoco" and m["failure"] is None and m["samples"] == 142
    # The testbed's targets: the true position within 1 cm of the reference at every sample
    # and |e3| within 0.01 rad. On a perfect plant both are ~1e-14 (test_tracking). What is left:
    # (a) the inner loop's lag at each change of setpoint: the sin^2 bells change u1 by at most
    # 0.2 pi / 40 = 0.016 m/s per sample, and a ~20 ms speed-loop lag loses 0.3 mm of travel per
    # sample; against the slowest pole acting along the path (0.989 of law w~) that settles to at
    # most 0.3 / (1 - 0.989) = 29 mm if the loss kept one sign; it changes sign with the
    # acceleration, which is why the 1 cm target can hold; (b) odometry against truth: 0.067 %
    # rolling-radius loss over the 6.4 m path = 4 mm, plus quantisation (0.014 mm a count).
    assert m["max_position_error_true"] <= 0.01
    assert m["max_abs_error"]["e3"] <= 0.01
    assert m["max_heading_error_true"] <= 0.01
    law = np.array([r["law"] for r in rows])
    t = np.array([float(r["t"]) for r in rows])
    # eq. 21's pattern: w~ on the straight lines, w in the middle of the arc
    assert set(law[t < 20]) == {"w_tilde"} and set(law[t >= 50]) == {"w_tilde"}
    assert set(law[(t >= 30) & (t < 40)]) == {"w"}
    assert m["versions"]["mujoco"] and m["versions"]["rerun-sdk"].startswith("0.41")
    assert m["realtime_factor"] > 1


@pytest.mark.slow
def test_the_laws_commute_where_the_reference_says_sample_by_sample(paper_run):
    """Eq. 21 on the MuJoCo run, each sample's law predicted from the reference alone.

    Derivation. w2 = (nabla2 - theta0 - T xi2) / T with nabla2 = theta0d[k+2] - m2 e2'' - m1 e2' - m0 e2
    (eq. 14), and theta0 + T xi2 = theta0d[k+1] + e2'', so w2 = u2d[k+1] - ((1 + m2) e2'' + m1 e2' + m0 e2) / T;
    xi2 is the previous sample's w2. Hence |xi2 + w2 - (u2d[k] + u2d[k+1])| <= 2 C E / T with
    C = |1 + m2| + |m1| + |m0| and E the largest heading error the law sees: the odometric |e3| plus the
    one-sample odometry heading residual (e2'' is a prediction). Away from that margin around eps,
    the law at k is w~ exactly where |u2d[k] + u2d[k+1]| < eps (2 u2d within eps of 0) and w elsewhere."""
    out, m, rows = paper_run
    T, eps = m["T"], m["eps"]
    g = m["gains"]
    ref = make_reference("paper", T)
    n = len(rows)
    u2d = ref.inputs[:, 1]
    predicted = np.abs(u2d[:n] + u2d[1: n + 1])
    law = np.array([r["law"] for r in rows])
    theta = np.array([float(r["theta0"]) for r in rows])
    u2 = np.array([float(r["u2"]) for r in rows])
    residual = np.abs(theta[1:] - theta[:-1] - T * u2[:-1]).max()
    C = abs(1 + g["m2"]) + abs(g["m1"]) + abs(g["m0"])
    margin = 2 * C * (np.abs([float(r["e3"]) for r in rows]).max() + residual) / T
    assert margin < 0.1 * eps  # the run follows the reference closely enough for the check to mean something
    decided = np.abs(predicted - eps) > margin
    assert decided.sum() >= n - 2  # at most the samples that pass eps within the margin are left out
    np.testing.assert_array_equal(law[decided], np.where(predicted < eps, "w_tilde", "w")[decided])
    assert {"w", "w_tilde"} <= set(law[decided])


@pytest.fixture(scope="module")
def ideal_friction_run(tmp_path_factory):
    """The paper run with the friction idealised (Coulomb-only gearboxes, exact compensation)."""
    from dwmr.plants.prototype.faults import IDEALISED_FRICTION

    out = tmp_path_factory.mktemp("paper-ideal") / "run"
    metrics = execute(RunSpec(plant_options={"faults": dict(IDEALISED_FRICTION)}), out, rrd=False, figures=False)
    with open(out / "signals.csv") as fh:
        rows = list(csv.DictReader(fh))
    return out, metrics, rows


@pytest.mark.slow
def test_each_sample_moves_the_odometry_by_the_commanded_arc(ideal_friction_run):
    """The error budget of one sample: the inner loop makes the encoders travel the exact arc
    (eq. 5) of the held command, plus the speed estimate's lag, to the encoders' quantisation.

    Derivation. Within a sample the PI integrates e = omega* - w_hat, and the window estimate sums to
    count differences, so at the end (wheel settled, integrator back where the feed-forward leaves
    it: at 0 if the feed-forward inverts the motor) the wheel angle, delayed by the estimate's lag
    d = (W + 1) dt / 2 = 3 ms (a W-tick window centred (W - 1) dt / 2 back, used one tick later),
    has advanced by omega* T: the true advance is omega* T + d (omega*[k] - omega*[k-1]). In body terms
    the odometry's step exceeds the exact arc by d (u1[k] - u1[k-1]) along the heading and by
    d (u2[k] - u2[k-1]) in heading, up to the counts' floors at both ends: less than 2 counts of
    (dr + dl), i.e. 2 r / (2 cpw) m, and 2 counts of (dr - dl), 2 r / (2 l cpw) rad. It holds where the
    estimate resolves the speed (each wheel's setpoint at least one count per window, before and
    during the sample); nearer rest the wheels stick and slip on Coulomb friction.
    On the friction idealised (exact compensation, no stiction): with the default calibrated
    compensation and breakaway the integrator's hold moves with the friction the feed-forward
    misses, and a change dV of it costs dV / ki of wheel angle (after each breakaway
    (tau_s - tau_c) / (N Kt/R ki) = 7.5e-4 rad, 3.6 counts), which this budget leaves out."""
    out, m, rows = ideal_friction_run
    T = m["T"]
    r, l, cpw, W, dt = 0.065, 0.144, 30 * 1000 / (2 * np.pi), 5, 0.001
    pose = np.array([[float(row[c]) for c in ("x1", "x2", "theta0")] for row in rows])
    u = np.array([[float(row["u1"]), float(row["u2"])] for row in rows])
    arc = step_exact(pose[:-1], u[:-1], T)
    d = pose[1:] - arc
    along = d[:, 0] * np.cos(arc[:, 2]) + d[:, 1] * np.sin(arc[:, 2])
    du = np.diff(np.vstack([np.zeros(2), u]), axis=0)[:-1]
    lag = (W + 1) * dt / 2
    setpoints = np.abs(wheel_speeds(u, r, l)).min(axis=1)
    resolved = np.minimum(setpoints[:-1], np.r_[0.0, setpoints[:-2]]) >= 1 / (cpw * W * dt)
    assert resolved.sum() > 0.8 * len(resolved)
    count_s, count_th = r / (2 * cpw), r / (2 * l * cpw)
    assert np.abs(along - lag * du[:, 0])[resolved].max() < 2 * count_s
    assert np.abs(d[:, 2] - lag * du[:, 1])[resolved].max() < 2 * count_th
    assert np.abs(lag * du[:, 0]).max() > 5 * count_s  # the lag term is measured, not lost in the counts
    # the encoders' own account of each sample (signals.csv's u1_meas, u2_meas: the counts' arc
    # length and turn over T) obeys the same budget
    meas = np.array([[float(row["u1_meas"]), float(row["u2_meas"])] for row in rows])[:-1]
    assert np.abs((meas[:, 0] - u[:-1, 0]) * T - lag * du[:, 0])[resolved].max() < 2 * count_s
    assert np.abs((meas[:, 1] - u[:-1, 1]) * T - lag * du[:, 1])[resolved].max() < 2 * count_th


@pytest.mark.slow
def test_signals_hold_the_plant_columns(paper_run):
    out, m, rows = paper_run
    for col in ("v_r", "v_l", "omega_r", "omega_l", "sat", "x1_true", "u1_meas"):
        assert col in rows[0]
    v = np.array([[float(r["v_r"]), float(r["v_l"])] for r in rows])
    assert np.all(np.abs(v) <= 12.0) and np.abs(v).max() > 0.1  # the motors were driven, within the battery
    # odometry (x1) and truth differ on MuJoCo, but by millimetres
    d = np.array([float(r["x1"]) - float(r["x1_true"]) for r in rows])
    assert 0 < np.abs(d).max() < 0.005


@pytest.mark.slow
def test_recording_holds_every_signal_once_per_sample_equal_to_the_csv(paper_run):
    out, m, rows = paper_run
    k = np.array([int(r["k"]) for r in rows])
    for column, _, _ in SIGNALS:
        table = temporal(out / "run.rrd", f"signals/{column}", "Scalars:scalars")
        np.testing.assert_array_equal(table.column("sample").to_numpy(), k)
        np.testing.assert_allclose(seconds(table.column("sim_time")), [float(r["t"]) for r in rows], rtol=0, atol=1e-9)
        values = np.array([v[0] for v in table.column("Scalars:scalars").to_pylist()])
        np.testing.assert_array_equal(values, [float(r[column]) for r in rows])


@pytest.mark.slow
def test_figures_are_written(paper_run):
    out, _, _ = paper_run
    for name in ("fig5_path", "fig6_commutation", "fig7_inputs", "fig8_voltages", "fig9_errors"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.slow
def test_metrics_json_round_trips(paper_run):
    out, m, _ = paper_run
    assert json.loads((out / "metrics.json").read_text())["max_abs_error"] == m["max_abs_error"]


def test_the_experiment_script_is_the_default_run():
    """The paper study (dwmr/studies/paper.py) spells out Section 5.2; it must be exactly what `dwmr run paper` runs."""
    from dwmr.studies import paper as module
    from dataclasses import replace

    from dwmr.runs.spec import build

    paper, default = module.SECTION_5_2, RunSpec()
    assert build(paper)[0].describe() == build(default)[0].describe()  # its eps and poles are the defaults
    assert replace(paper, eps=None, poles=None) == default


@pytest.mark.slow
def test_printed_gains_diverge_on_the_prototype():
    """Section 5.2's gains used literally (all positive, roots at -1 and near -1): on the MuJoCo
    prototype, whose inner loop never follows a command exactly, the paper run diverges (xi2
    grows without bound until the state reaches S~), where the signed gains stay within 1 cm."""
    from dwmr.model.gains import PRINTED_GAINS
    from dwmr.controllers.paper import CommutedController
    from dwmr.runs.loop import run
    from dwmr.runs.spec import build

    _, plant, reference = build(RunSpec())
    log = run(CommutedController(0.5, gains=PRINTED_GAINS), plant, reference)
    s = log.signals
    error = np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"]).max()
    assert log.failure is not None or error > 1.0
    assert np.abs(s["xi2"]).max() > 100.0  # rad/s: far beyond anything the path asks (0.1 rad/s)
