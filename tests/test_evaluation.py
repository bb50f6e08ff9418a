"""Performance figures against closed-form geometry."""
import numpy as np
import pytest

from dwmr.logs.evaluation import SETTLE_M, TRANSIENT_S, model_step_error, path_deviation, performance, \
    position_error, transient
from dwmr.model.kinematics import step_euler, step_exact
from dwmr.logs.runlog import RunLog
from dwmr.runs.spec import RunSpec, simulate


def two_sample_log(true_theta0, u1, u2, T=1.0):
    """Reference: a straight unit chord along +x1; robot: same end points, its own held arc."""
    sig = {
        "k": np.array([0, 1]), "t": np.array([0.0, T]),
        "x1_d": np.array([0.0, 1.0]), "x2_d": np.zeros(2), "theta0_d": np.zeros(2),
        "u1_d": np.array([1.0 / T, 0.0]), "u2_d": np.zeros(2),
        "x1_true": np.array([0.0, 1.0]), "x2_true": np.zeros(2), "theta0_true": np.array([true_theta0, 0.0]),
        "u1": np.array([u1, 0.0]), "u2": np.array([u2, 0.0]),
    }
    sig.update(x1=sig["x1_true"], x2=sig["x2_true"], theta0=sig["theta0_true"])  # exact odometry
    return RunLog(config={}, signals=sig, T=T)


@pytest.mark.parametrize("phi", [0.1, 0.3, 0.6])
def test_path_deviation_between_samples_is_the_sagitta_of_the_robots_arc(phi):
    """An arc through both chord ends, turning by 2 phi: radius c / (2 sin phi), sagitta R (1 - cos phi)."""
    T, c = 1.0, 1.0
    R = c / (2 * np.sin(phi))
    log = two_sample_log(true_theta0=-phi, u1=R * 2 * phi / T, u2=2 * phi / T, T=T)
    sagitta = R * (1 - np.cos(phi))
    # sampled at T / 20 the arc's extreme is missed by at most R (1 - cos(phi / 20)) < 1e-3 sagitta
    assert path_deviation(log) == pytest.approx(sagitta, rel=2e-3)
    perf = performance(log)
    assert perf["max_position_error_true"] == 0.0  # at the samples the robot is exactly on the path


@pytest.mark.parametrize("T", [1.0, 0.5])
def test_a_parallel_offset_is_measured_as_such(T):
    """3 cm off the path at both samples: IAE = T (0.03 + 0.03) m s; effort = T sum(u1^2 + (l u2)^2)."""
    log = two_sample_log(true_theta0=0.0, u1=1.0 / T, u2=0.0, T=T)
    log.signals["x2_true"] = log.signals["x2_true"] + 0.03
    assert path_deviation(log) == pytest.approx(0.03, abs=1e-12)
    perf = performance(log)
    assert perf["iae"] == pytest.approx(T * 2 * 0.03, abs=1e-12)
    assert perf["effort"] == pytest.approx(T * (1.0 / T) ** 2, abs=1e-12)


@pytest.mark.slow
def test_arc_distance_matches_a_dense_sampling_of_the_arc():
    """Closed form against brute force: 20 000 points along each arc (spacing <= 2.5e-5 m)."""
    from dwmr.logs.evaluation import arc_distance
    from dwmr.model.kinematics import step_exact

    rng = np.random.default_rng(3)
    n, T = 40, 0.5
    pose = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], (n, 3))
    u = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-4, 4, n)])  # turns of up to 2 rad
    u[:4, 1] = [0.0, 1e-9, -1e-9, 3e-8]  # straight and all but straight
    u[4] = [0.0, 2.0]  # turning on the spot: the arc is a point
    p = pose[:, :2] + rng.uniform(-0.6, 0.6, (n, 2))
    tau = np.linspace(0.0, T, 20_001)
    fine = np.stack([pose[:, :2]] + [step_exact(pose, u, float(t))[:, :2] for t in tau[1:]], axis=1)
    brute = np.min(np.hypot(*(fine - p[:, None, :]).transpose(2, 0, 1)), axis=1)
    spacing = np.max(np.abs(u[:, 0])) * T / (len(tau) - 1)  # arc length between brute-force points
    np.testing.assert_allclose(arc_distance(p, pose, u, T), brute, atol=spacing, rtol=0)


def test_arcs_measured_once_are_the_arcs_measured_per_point_bit_for_bit():
    """Arcs computes each arc's end, chord and centre once: points measured against arcs picked by
    index get exactly what arc_distance gives on the arcs gathered per point, and the all-curved
    and all-straight shortcuts exactly what the mixed formula gives."""
    from dwmr.logs.evaluation import Arcs, arc_distance

    rng = np.random.default_rng(5)
    n, T = 30, 0.5
    pose = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], (n, 3))
    u = np.column_stack([rng.uniform(0, 1, n), rng.uniform(-4, 4, n)])
    u[::3, 1] = 0.0  # straight arcs among the curved
    arcs = Arcs(pose, u, T)
    j = rng.integers(0, n, 600)
    p = pose[j, :2] + rng.uniform(-0.5, 0.5, (len(j), 2))
    mixed = arcs.distance(p, j)
    np.testing.assert_array_equal(mixed, arc_distance(p, pose[j], u[j], T))
    for subset in (u[j, 1] != 0, u[j, 1] == 0):
        assert 0 < subset.sum() < len(j)
        np.testing.assert_array_equal(arcs.distance(p[subset], j[subset]), mixed[subset])


def test_a_dense_trace_on_the_path_is_at_zero_deviation():
    """A 1 kHz trace lying on the reference's arcs is on the path, wherever it falls between their points."""
    from dwmr.model.kinematics import step_exact

    T, n = 0.5, 12
    u_d = np.column_stack([np.full(n, 0.4), np.linspace(0.0, 1.2, n)])
    ref = np.zeros((n, 3))
    for k in range(1, n):
        ref[k] = step_exact(ref[k - 1], u_d[k - 1], T)
    t = np.arange(0, n * T, 0.001)
    k = (t // T).astype(int)
    trace_xy = np.array([step_exact(ref[i], u_d[i], ti - i * T)[:2] if ti > i * T else ref[i, :2]
                         for i, ti in zip(k, t)])
    sig = {"k": np.arange(n), "x1_d": ref[:, 0], "x2_d": ref[:, 1], "theta0_d": ref[:, 2], "u1_d": u_d[:, 0], "u2_d": u_d[:, 1]}
    log = RunLog(config={}, signals=sig, T=T, trace=np.column_stack([t, trace_xy]), trace_columns=("t", "x1", "x2"))
    assert path_deviation(log) < 1e-12


def brute_force_deviation(log: RunLog) -> float:
    """The definition, tried in full: every trace point against every arc of its window."""
    from dwmr.logs.evaluation import SUBSAMPLES, WINDOW_S, _arcs, arc_distance

    s, T, n = log.signals, log.T, log.samples
    ref_pose = np.column_stack([s["x1_d"], s["x2_d"], s["theta0_d"]])
    ref_u = np.column_stack([s["u1_d"], s["u2_d"]])
    if log.trace is not None:
        cols = log.trace_columns
        tr_t, tr_xy = log.trace[:, cols.index("t")], log.trace[:, [cols.index("x1"), cols.index("x2")]]
    else:
        true_pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
        tr_xy = _arcs(true_pose, np.column_stack([s["u1"], s["u2"]]), T, SUBSAMPLES)
        tr_t = (np.arange(n)[:, None] * T + np.arange(SUBSAMPLES) / SUBSAMPLES * T).reshape(-1)
    k0 = np.clip(np.floor(tr_t / T + 1e-9).astype(int), 0, n - 1)
    w = max(2, int(np.ceil(WINDOW_S / T)))
    best = np.full(len(tr_t), np.inf)
    for o in range(-w, w + 1):
        k = k0 + o
        ok = (k >= 0) & (k < n)
        d = np.full(len(tr_t), np.inf)
        d[ok] = arc_distance(tr_xy[ok], ref_pose[k[ok]], ref_u[k[ok]], T)
        np.minimum(best, d, out=best)
    return float(best.max())


@pytest.mark.parametrize("path, plant, T, init_error, lag", [
    ("figure8", "kinematic", 0.05, (0.05, -0.05, 0.1), 0),  # errors decaying over many samples
    ("paper", "kinematic", 0.1, (0.0, 0.02, 0.0), 0),
    pytest.param("figure8", "kinematic", 0.02, (0.0, 0.0, 0.0), 7, marks=pytest.mark.slow),  # the motion 7 samples behind its reference
    ("circle", "mujoco", 0.1, (0.0, 0.0, 0.0), 0),  # a 1 kHz trace lagging the reference
    pytest.param("figure8", "mujoco", 0.05, (0.02, 0.0, 0.0), 0, marks=pytest.mark.slow),
])
def test_the_pruned_deviation_is_the_brute_force_one_exactly(path, plant, T, init_error, lag):
    from dwmr.runs.spec import RunSpec, simulate

    log = simulate(RunSpec(path=path, plant=plant, T=T, init_error=init_error))
    if lag:  # the reference as the robot would see it `lag` samples late: far from its own sample
        for c in ("x1_d", "x2_d", "theta0_d", "u1_d", "u2_d"):
            log.signals[c] = np.concatenate([log.signals[c][lag:], np.repeat(log.signals[c][-1:], lag)])
    assert path_deviation(log) == brute_force_deviation(log)


@pytest.mark.parametrize("model", ["exact", "euler"])
def test_model_step_error_is_the_plants_departure_from_eq_6_over_one_hold(model):
    """On the kinematic plant stepping eq. 6 the one-step error is round-off; on the one stepping
    forward Euler it is, sample by sample, the closed-form difference of the two steps
    (|2 psi(u2) u1 e(theta + T u2 / 2) - T u1 e(theta)|), from an initial error with turning
    commands (the figure-eight, T = 0.5 s)."""
    log = simulate(RunSpec(path="figure8", plant="kinematic", controller="exact_point", T=0.5,
                           init_error=(0.05, -0.05, 0.1), plant_options={"model": model}))
    s = log.signals
    pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
    u = np.column_stack([s["u1"], s["u2"]])
    if model == "exact":
        assert model_step_error(log) <= 1e-15
    else:
        gap = np.hypot(*(step_euler(pose[:-1], u[:-1], 0.5) - step_exact(pose[:-1], u[:-1], 0.5))[:, :2].T)
        assert gap.max() > 0.01  # the commands turn: the two models differ by centimetres
        assert model_step_error(log) == pytest.approx(gap.max(), rel=0, abs=1e-12)


BAND = SETTLE_M


@pytest.mark.parametrize("pos, settled_at", [
    # dips into the band, leaves it again at sample 4 (twice the band), stays from sample 5
    ([3 * BAND, 1.5 * BAND, 0.5 * BAND, BAND, 2 * BAND, 0.5 * BAND, BAND, 0.0], 5),
    ([0.5 * BAND, BAND, 0.0], 0),  # within the band (its edge included) from the first sample
    ([3 * BAND, 3 * BAND, 0.5 * BAND], 2),  # enters it at the last sample
    ([3 * BAND, 0.5 * BAND, 0.5 * BAND, 2 * BAND], None),  # outside at the last sample: it never settles
    ([3 * BAND, 1.5 * BAND], None),
])
@pytest.mark.parametrize("T", [0.5, 0.1])
def test_settling_time_is_the_first_sample_from_which_the_error_stays_in_the_band(pos, settled_at, T):
    """Hand-made error sequences whose settling sample is known: the first k with |e_j| <= SETTLE_M
    for every j >= k, reported as k T; None when the last sample is outside."""
    got = transient(np.array(pos), T)
    assert got["settling_time_s"] == (None if settled_at is None else settled_at * T)
    assert got["final_position_error_true"] == pos[-1]


def test_the_largest_error_after_the_transient_starts_at_transient_s():
    """From sample TRANSIENT_S / T on (the sample at 10 s included), and None for a shorter run."""
    T = 0.5
    n = round(TRANSIENT_S / T)
    pos = np.zeros(n + 4)
    pos[n - 1], pos[n], pos[n + 2] = 5 * BAND, 0.5 * BAND, 0.25 * BAND  # just before 10 s, at 10 s, after
    assert transient(pos, T)["max_position_error_after_transient"] == 0.5 * BAND
    assert transient(pos[:n], T)["max_position_error_after_transient"] is None


def test_the_true_error_splits_into_odometrys_and_the_one_the_controller_sees():
    """Odometry offset from the true position by a constant (3, 4) mm and the reference by a known
    lateral error: odometry's error is that offset's length, the error the controller sees the
    lateral one, each as the geometry gives it, and together they bound the true error."""
    n = 5
    x = np.linspace(0.0, 1.0, n)
    lateral = np.array([0.0, 0.01, -0.02, 0.005, 0.0])
    sig = {"k": np.arange(n), "t": np.arange(n) * 0.5, "x1_d": x, "x2_d": np.zeros(n), "theta0_d": np.zeros(n),
           "x1_true": x + 0.003, "x2_true": lateral + 0.004, "theta0_true": np.zeros(n),
           "x1": x, "x2": lateral, "theta0": np.zeros(n), "u1": np.full(n, 0.5), "u2": np.zeros(n)}
    log = RunLog(config={}, signals=sig, T=0.5)
    np.testing.assert_allclose(position_error(log, "odometry", "true"), 0.005, rtol=0, atol=1e-15)
    np.testing.assert_allclose(position_error(log, "odometry"), np.abs(lateral), rtol=0, atol=1e-15)
    assert np.all(position_error(log) <= position_error(log, "odometry", "true") + position_error(log, "odometry"))


@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
def test_on_a_run_the_split_bounds_the_true_error(plant):
    """On the kinematic plant odometry is the true pose (its error is zero, the controller sees the
    true error); on MuJoCo the encoders' odometry drifts, and the two parts bound the true error."""
    log = simulate(RunSpec(path="circle", plant=plant, T=0.5, init_error=(0.02, -0.01, 0.05)))
    m = performance(log)
    if plant == "kinematic":
        assert m["max_odometry_error"] == 0.0
        assert m["max_tracking_error_odometry"] == m["max_position_error_true"]
    else:
        assert m["max_odometry_error"] > 0.0
        assert m["max_position_error_true"] <= m["max_odometry_error"] + m["max_tracking_error_odometry"]


@pytest.mark.parametrize("late, lost", [(0.2, False), (0.3, True)])
def test_a_run_has_lost_its_path_when_it_is_far_off_after_the_transient(late, lost):
    """Far off during the transient (an initial error of a metre) is not lost; far off after it is.
    A run shorter than the transient is judged by its end."""
    from dwmr.logs.evaluation import LOST_PATH_M

    T = 0.5
    n = int(TRANSIENT_S / T) + 4
    pos = np.full(n, 0.01)
    pos[0] = 1.0  # the transient
    pos[-2] = late
    assert transient(pos, T)["lost_path"] is (late > LOST_PATH_M) is lost
    assert transient(np.array([1.0, late]), T)["lost_path"] is lost  # shorter than the transient


@pytest.mark.slow
def test_a_lost_path_is_said_in_the_runs_summary_and_metrics(tmp_path):
    """The paper's design on the figure-eight on MuJoCo at T = 0.05 s ends metres off (the sampling
    study's finding); the same run on the kinematic plant tracks at round-off."""
    from dwmr.runs.spec import execute, summary

    for plant, lost in (("mujoco", True), ("kinematic", False)):
        m = execute(RunSpec(path="figure8", plant=plant, controller="exact", T=0.05), tmp_path / plant, rrd=False,
                    figures=False)
        assert m["lost_path"] is lost and m["failure"] is None
        assert ("LOST ITS PATH" in summary(m, m.run_dir)) is lost
