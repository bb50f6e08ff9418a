"""The trackers people use (pure pursuit, rear-wheel feedback, LQR steering, linear MPC) and the
local projection they share: each law's known property, against an independent computation.

- projection: the closed-form nearest point on the reference's exact arcs equals a brute-force
  search; the local search stays on its branch through the figure-eight's crossing;
- pure pursuit: the commanded arc passes through the goal point, which lies on the path at the
  look-ahead distance;
- rear-wheel feedback: on a circle on the kinematic plant, Samson's Lyapunov function decreases
  at the continuous-time rate -(k_th / k_e) |v| e_th^2, up to a second-order sampling term;
- LQR: the gain equals the one from the Riccati recursion iterated to convergence;
- the three followers: on a straight path, a small error obeys the sampled linear recursion
  x[k+1] = (A + B K) x[k] of their linearised laws (residual quadratic in the error);
- MPC: its linearisation equals finite differences of eq. 6, its first move equals the
  unconstrained time-varying LQ solution (backward Riccati), it respects wheel-speed limits when
  they bind (and is then optimal by the QP's KKT conditions), and tracks at round-off from zero
  error on the exact model;
- each corrects the study's initial error on the kinematic plant.
"""
import math

import numpy as np
import pytest

from dwmr.controllers._path import PathTracker
from dwmr.controllers.lqr import LQRSteering, error_model, lqr_gain
from dwmr.controllers.mpc import LinearMPC, chord_factor, condense, linearise
from dwmr.controllers.pure_pursuit import PurePursuit
from dwmr.controllers.rear_wheel import RearWheelFeedback
from dwmr.model.kinematics import step_exact, wheel_speeds
from dwmr.runs.loop import run
from dwmr.plants.base import KinematicPlant
from dwmr.model.references import Reference
from dwmr.runs.registry import make_reference
from dwmr.model.geometry import NOMINAL

PATHS = ("paper", "circle", "figure8")  # the built-in paths
TRACKERS = {"pure_pursuit": PurePursuit, "rear_wheel": RearWheelFeedback, "lqr": LQRSteering, "mpc": LinearMPC}
STUDY_ERROR = (0.05, -0.05, 0.1)


def constant_reference(T: float, v: float, omega: float, duration: float) -> Reference:
    """A line (omega = 0) or circle at constant speed from the first sample on."""
    n = int(round(duration / T))
    return Reference.from_inputs("constant", T, np.tile([v, omega], (n, 1)), np.zeros(3), {})


def closed_loop(controller, ref, init_error=(0.0, 0.0, 0.0)):
    log = run(controller, KinematicPlant(ref.T), ref, init_error=init_error)
    assert log.failure is None, log.failure
    return log


def true_position_error(log):
    s = log.signals
    return np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"])


# ---------------------------------------------------------------------------------------------
# The local projection


def brute_force_nearest(ref: Reference, segments, x, y, n=4001):
    """Distance from (x, y) to the nearest of n points per exact arc: the pose at fraction sigma
    of arc j is step_exact(pose_j, sigma u_j, T) (holding sigma u for T = holding u for sigma T)."""
    j = np.asarray(list(segments))
    sigma = np.linspace(0.0, 1.0, n)[None, :, None]
    pts = step_exact(ref.poses[j][:, None, :], sigma * ref.inputs[j][:, None, :], ref.T)
    return float(np.hypot(pts[..., 0] - x, pts[..., 1] - y).min())


@pytest.mark.parametrize("path", list(PATHS))
def test_projection_is_the_nearest_point_of_the_exact_arcs(path):
    """Against a brute-force search over the arcs within 8 samples (the figure-eight's other pass
    is 150 samples away at T = 0.1 s)."""
    T = 0.1
    ref = make_reference(path, T)
    tracker = PathTracker(ref)
    rng = np.random.default_rng(7)
    for k in rng.integers(10, ref.last - 10, 8):
        tracker.reset(int(k))
        x, y = ref.poses[k, :2] + rng.uniform(-0.05, 0.05, 2)
        proj = tracker.project(x, y)
        d = brute_force_nearest(ref, range(int(k) - 8, int(k) + 9), x, y)
        # with grid spacing h, the grid's distance exceeds the true one by at most (h / 2)^2 / (2 d)
        h = T * ref.inputs[:, 0].max() / 4000
        dist = math.hypot(x - proj.x, y - proj.y)
        assert d - (h / 2) ** 2 / (2 * dist) - 1e-12 < dist <= d + 1e-12
        # the lateral error is the signed distance
        assert abs(abs(proj.lateral) - math.hypot(x - proj.x, y - proj.y)) < 1e-12


def test_projection_of_a_point_on_the_path_is_itself_with_the_arcs_curvature():
    ref = make_reference("paper", 0.5)
    tracker = PathTracker(ref)
    k = 70  # mid-arc: radius 1.5 m
    px, py, pth = tracker.point(k, 0.3)
    tracker.reset(k)
    proj = tracker.project(px, py)
    assert math.hypot(proj.x - px, proj.y - py) < 1e-12 and abs(proj.theta - pth) < 1e-12
    assert abs(proj.lateral) < 1e-12
    assert proj.kappa == pytest.approx(1 / 1.5, rel=1e-12)
    assert proj.s == pytest.approx(tracker.s[k] + 0.3 * (tracker.s[k + 1] - tracker.s[k]), rel=1e-12)


def test_local_search_keeps_its_branch_through_the_figure_eight_crossing():
    """The figure-eight passes the origin twice; walking along the first pass, the projection must
    stay on the first pass, though the second pass is as near at the crossing."""
    T = 0.1
    ref = make_reference("figure8", T)
    tracker = PathTracker(ref)
    crossings = [k for k in range(1, ref.last) if np.linalg.norm(ref.poses[k, :2]) < 0.05]
    first, second = min(crossings), max(crossings)
    assert second - first > 50  # two distinct passes
    tracker.reset()
    for k in range(0, (first + second) // 2):
        offset = 0.02 * np.array([-math.sin(ref.poses[k, 2]), math.cos(ref.poses[k, 2])])
        proj = tracker.project(*(ref.poses[k, :2] + offset))
        assert abs(proj.segment - k) <= 1, (k, proj.segment)
        assert proj.lateral == pytest.approx(0.02, abs=1e-3)


# ---------------------------------------------------------------------------------------------
# Pure pursuit


@pytest.mark.parametrize("path", ["circle", "figure8"])
def test_pure_pursuit_arc_passes_through_the_lookahead_point(path):
    T = 0.1
    ref = make_reference(path, T)
    pp = PurePursuit(T)
    rng = np.random.default_rng(3)
    for k in (ref.last // 4, ref.last // 2, 3 * ref.last // 4):
        pose = ref.poses[k] + np.array([*rng.uniform(-0.04, 0.04, 2), rng.uniform(-0.2, 0.2)])
        pp.reset(ref, ref.poses[0])
        pp.path.reset(k)
        a = pp.act(k, pose)
        g = np.array([a.columns["goal_x"], a.columns["goal_y"]])
        # the goal is on the path, ahead, at the look-ahead distance k v + Lfc from the robot
        assert abs(np.linalg.norm(g - pose[:2]) - (pp.k * a.u1 + pp.Lfc)) < 1e-12
        pp.path.reset(k)
        for _ in range(10):  # the local search catches up with a point beyond its window over calls
            on_path = pp.path.project(*g)
        assert abs(on_path.lateral) < 1e-9 and on_path.s > a.columns["s"]
        # the commanded arc (curvature u2 / u1, tangent to the heading) reaches g after the arc
        # length 2 alpha / kappa, alpha = the goal's bearing in the robot's frame
        kappa = a.u2 / a.u1
        c, s = math.cos(pose[2]), math.sin(pose[2])
        d = g - pose[:2]
        alpha = math.atan2(-s * d[0] + c * d[1], c * d[0] + s * d[1])
        length = 2 * alpha / kappa
        end = step_exact(pose, np.array([1.0, kappa]), length)
        np.testing.assert_allclose(end[:2], g, rtol=0, atol=1e-12)


def test_pure_pursuit_aims_at_the_end_when_the_path_ends_within_the_lookahead():
    T = 0.1
    ref = make_reference("circle", T)
    pp = PurePursuit(T, Lfc=10.0)
    pp.reset(ref, ref.poses[0])
    a = pp.act(5, ref.poses[5])
    np.testing.assert_allclose([a.columns["goal_x"], a.columns["goal_y"]], ref.poses[-1, :2], rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Rear-wheel feedback


@pytest.mark.slow
def test_rear_wheel_lyapunov_function_decreases_on_a_circle():
    """V = e^2 / 2 + e_th^2 / (2 k_e), V' = -(k_th / k_e) |v| e_th^2 in continuous time. Sampled
    and held on the exact plant, V[k+1] - V[k] is that derivative integrated over the sample
    (trapezoid) plus a term of second order in T: halving T quarters the residual. V falls by
    eight orders of magnitude, and the only samples where it rises are where the predicted
    decrease is smaller than that residual (e_th crossing zero)."""
    residuals = []
    for T in (0.02, 0.01, 0.005):
        ref = constant_reference(T, v=0.3, omega=0.6, duration=20.0)  # radius 0.5 m
        rw = RearWheelFeedback(T)
        log = closed_loop(rw, ref, init_error=(0.0, -0.05, 0.1))
        s = log.signals
        V, e_th, v = s["lyapunov"], s["heading_error"], np.abs(s["u1"])
        np.testing.assert_allclose(V, 0.5 * s["lateral"] ** 2 + 0.5 * e_th**2 / rw.k_e, rtol=1e-12)
        rate = -(rw.k_th / rw.k_e) * v * e_th**2
        dV = np.diff(V)
        predicted = 0.5 * T * (rate[:-1] + rate[1:])
        residual = np.abs(dV - predicted).max()
        residuals.append(residual)
        assert V[-1] < 1e-8 * V[0]
        assert np.all(dV[dV > 0] <= residual)
        assert np.abs(predicted).max() > 100 * residual  # the decrease, not the residual, drives V
    for coarse, fine in zip(residuals, residuals[1:]):
        assert 3.5 < coarse / fine < 4.5


def test_rear_wheel_is_singular_at_the_centre_of_curvature():
    from dwmr.controllers.base import ControlFailure

    T = 0.1
    ref = constant_reference(T, v=0.3, omega=0.6, duration=5.0)  # centre (0, 0.5)
    rw = RearWheelFeedback(T)
    rw.reset(ref, ref.poses[0])
    with pytest.raises(ControlFailure, match="sample 0: .*centre of curvature"):
        rw.act(0, np.array([0.0, 0.5, 0.0]))


# ---------------------------------------------------------------------------------------------
# LQR steering


def riccati_by_iteration(A, B, Q, R):
    """P from P <- A'PA - A'PB (R + B'PB)^-1 B'PA + Q, iterated until it stops changing."""
    P = Q.copy()
    for _ in range(1_000_000):
        S = R + B.T @ P @ B
        nxt = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(S, B.T @ P @ A) + Q
        if np.abs(nxt - P).max() <= 1e-13 * np.abs(nxt).max():
            return nxt
        P = nxt
    raise AssertionError("the Riccati recursion did not converge")


@pytest.mark.parametrize("v", [0.05, 0.2, 0.5])
@pytest.mark.parametrize("T", [0.05, 0.5, 1.0])
def test_lqr_gain_equals_the_converged_riccati_recursion(v, T):
    ctl = LQRSteering(T)
    Q, R = np.diag([ctl.q_e, ctl.q_th]), np.array([[ctl.r]])
    A, B = error_model(v, T)
    P = riccati_by_iteration(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(ctl.gain(v), K.ravel(), rtol=1e-9)
    np.testing.assert_allclose(lqr_gain(v, T, ctl.q_e, ctl.q_th, ctl.r), K.ravel(), rtol=1e-9)
    assert np.abs(np.linalg.eigvals(A - B @ K)).max() < 1  # stabilising


@pytest.mark.parametrize("v", [0.05, 0.2, 0.5, 2.0])
@pytest.mark.parametrize("T", [0.001, 0.01, 0.1, 0.5, 2.0])
@pytest.mark.parametrize("lam", [None, 0.2, 1.0, 5.0, 30.0])
def test_lqr_closed_form_gain_equals_the_schur_solution_of_the_riccati_equation(v, T, lam):
    """lqr_gain's closed form against scipy's DARE solver (a Schur method) with the defaults'
    weights and the matched ones over two decades of bandwidth, poles from |p| = 0.03 to 0.99996.
    Both are backward stable; the gain's sensitivity to the data grows like 1 / (1 - |p|), p the
    slowest closed-loop pole (the Riccati equation's fixed point is reached at that rate): they
    may differ by a few eps / (1 - |p|) (measured at most 17), here allowed 1000."""
    from scipy.linalg import solve_discrete_are

    from dwmr.controllers import lqr

    opts = {"q_e": lqr.Q_E, "q_th": lqr.Q_TH, "r": lqr.R_DELTA} if lam is None else lqr.matched_options(lam, T)
    Q, R = np.diag([opts["q_e"], opts["q_th"]]), np.array([[opts["r"]]])
    A, B = error_model(v, T)
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A).ravel()
    gain = np.array(lqr_gain(v, T, opts["q_e"], opts["q_th"], opts["r"]))
    slowest = np.abs(np.linalg.eigvals(A - B @ K[None, :])).max()
    assert slowest < 1
    np.testing.assert_allclose(gain, K, rtol=1000 * np.finfo(float).eps / (1 - slowest), atol=0)


def test_lqr_error_model_is_the_exact_discretisation_of_the_path_error():
    """e' = v e_th, e_th' = delta with delta held: (A, B) = (expm(Ac T), int expm(Ac t) dt Bc)."""
    from scipy.linalg import expm

    v, T = 0.4, 0.5
    M = np.zeros((3, 3))
    M[0, 1], M[1, 2] = v, 1.0
    E = expm(M * T)
    A, B = error_model(v, T)
    np.testing.assert_allclose(A, E[:2, :2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(B, E[:2, 2:], rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------------------------
# The followers' linear error recursion on a straight path


def linear_gain(ctl, v):
    """delta = K (e, e_th) of each follower's law linearised on a straight path at speed v."""
    if isinstance(ctl, PurePursuit):
        Ld = ctl.k * v + ctl.Lfc
        return np.array([-2 * v / Ld**2, -2 * v / Ld])
    if isinstance(ctl, RearWheelFeedback):
        return np.array([-ctl.k_e * v, -ctl.k_th * v])
    return -np.array(ctl.gain(v))


@pytest.mark.parametrize("name", ["pure_pursuit", "rear_wheel", "lqr"])
@pytest.mark.parametrize("T", [0.1, 0.5])
def test_followers_obey_their_linear_error_recursion_on_a_line(name, T):
    """On a straight path at constant speed v, a small (e, e_th) obeys x[k+1] = (A + B K) x[k]
    with A, B the exact held discretisation (lqr.error_model) and K the law's linearisation.
    The problem is odd (mirroring the robot about the line flips e, e_th and omega), so the
    residual has no quadratic part: it is cubic in the error (doubling the error multiplies it
    by 8), and small."""
    v = 0.3
    residual = []
    for amp in (1e-4, 2e-4):
        ref = constant_reference(T, v=v, omega=0.0, duration=15.0)
        ctl = TRACKERS[name](T)
        s = closed_loop(ctl, ref, init_error=(0.0, amp, amp)).signals
        x = np.column_stack([s["x2"], s["theta0"]])  # the path is the x1 axis
        A, B = error_model(v, T)
        M = A + B @ linear_gain(ctl, v)[None, :]
        r = x[1:] - x[:-1] @ M.T
        residual.append(np.abs(r).max())
        assert residual[-1] < 1e-3 * np.abs(x[1:] - x[:-1]).max()
    assert 7.0 < residual[1] / residual[0] < 9.0


# ---------------------------------------------------------------------------------------------
# MPC


def finite_difference_jacobians(pose, u, T, h=1e-6):
    A, B = np.zeros((3, 3)), np.zeros((3, 2))
    for i in range(3):
        d = np.zeros(3)
        d[i] = h
        A[:, i] = (step_exact(pose + d, u, T) - step_exact(pose - d, u, T)) / (2 * h)
    for i in range(2):
        d = np.zeros(2)
        d[i] = h
        B[:, i] = (step_exact(pose, u + d, T) - step_exact(pose, u - d, T)) / (2 * h)
    return A, B


def test_mpc_linearisation_equals_finite_differences_of_the_exact_model():
    rng = np.random.default_rng(11)
    T = 0.5
    for u2 in (0.0, 1e-7, 1e-4, 0.3, -0.9, 4.0):
        pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-4, 4)])
        u = np.array([rng.uniform(0.05, 0.5), u2])
        A, B = linearise(pose[None], u[None], T)
        A_fd, B_fd = finite_difference_jacobians(pose, u, T)
        np.testing.assert_allclose(A[0], A_fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(B[0], B_fd, rtol=0, atol=1e-8)


def condense_by_products(A, B):
    """Phi and Gamma by the products themselves: phi = A_i phi, each row block A_i times the last."""
    n = len(A)
    Phi, Gamma = np.empty((3 * n, 3)), np.zeros((3 * n, 2 * n))
    phi, row = np.eye(3), np.zeros((3, 2 * n))
    for i in range(n):
        phi, row = A[i] @ phi, A[i] @ row
        row[:, 2 * i:2 * i + 2] += B[i]
        Phi[3 * i:3 * i + 3], Gamma[3 * i:3 * i + 3] = phi, row
    return Phi, Gamma


@pytest.mark.parametrize("path,T", [("figure8", 0.5), ("paper", 0.1), ("circle", 0.02)])
def test_mpc_condensing_by_sums_equals_the_products(path, T):
    """condense's cumulative sums against the products, on every window of the run's linearisation
    (made once at reset, equal to linearising the window). Each entry of either is a sum of at
    most N + 1 terms, its round-off at most N eps times the sum of their sizes (sum |a_m| |B| + |B|)."""
    ref = make_reference(path, T)
    mpc = LinearMPC(T)
    mpc.reset(ref, ref.poses[0])
    n, eps = mpc.horizon, np.finfo(float).eps
    for k in range(0, ref.last, max(1, ref.last // 25)):
        A, B = mpc._A[k:k + n], mpc._B[k:k + n]
        A_window, B_window = linearise(mpc._poses[k:k + n], mpc._inputs[k:k + n], T)
        np.testing.assert_allclose(A, A_window, rtol=4 * eps, atol=0)
        np.testing.assert_allclose(B, B_window, rtol=4 * eps, atol=0)
        Phi, Gamma = condense(A, B)
        Phi_p, Gamma_p = condense_by_products(A, B)
        size = np.abs(A[:, :2, 2]).sum() * np.abs(B).max() + np.abs(B).max()
        np.testing.assert_allclose(Gamma, Gamma_p, rtol=0, atol=2 * (n + 1) * eps * size)
        np.testing.assert_allclose(Phi, Phi_p, rtol=0, atol=2 * (n + 1) * eps * (np.abs(A[:, :2, 2]).sum() + 1))


def test_mpc_plans_as_with_the_products_to_round_off(monkeypatch):
    """Every sample of a run whose wheel-speed bounds bind, planned again from the same pose with
    the products' condensation: the same moves and active bounds, the cost the same. The QP's
    data agree to about N eps (above), so its solution to N eps cond(H), allowed 100 times that."""
    from dwmr.controllers import mpc as mpc_module

    T = 0.1
    ref = make_reference("circle", T)
    limit = 0.8 * np.abs(wheel_speeds(ref.inputs, NOMINAL.wheel_radius, NOMINAL.half_axle)).max()
    s = closed_loop(LinearMPC(T, wheel_speed_max=limit), ref, init_error=STUDY_ERROR).signals
    assert np.asarray(s["qp_active"]).max() > 0
    poses = np.column_stack([s["x1"], s["x2"], s["theta0"]])
    planner = LinearMPC(T, wheel_speed_max=limit)
    planner.reset(ref, ref.poses[0])
    n, eps = planner.horizon, np.finfo(float).eps
    sums = [planner.plan(k, poses[k]) for k in range(ref.last)]
    monkeypatch.setattr(mpc_module, "condense", condense_by_products)
    for k, (dU, active, cost) in enumerate(sums):
        dU_p, active_p, cost_p = planner.plan(k, poses[k])
        _, Gamma = condense_by_products(planner._A[k:k + n], planner._B[k:k + n])
        H = Gamma.T @ (planner._qbar[:, None] * Gamma) + np.diag(planner._rbar)
        tol = 100 * n * eps * np.linalg.cond(H)
        assert active == active_p, k
        np.testing.assert_allclose(dU, dU_p, rtol=0, atol=tol * np.abs(dU_p).max(), err_msg=f"sample {k}")
        assert cost == pytest.approx(cost_p, rel=tol, abs=tol * eps), k


def test_mpc_chord_factor_derivative_is_smooth_through_zero():
    T = 0.5
    u = np.array([-2e-3, -1e-3 * (1 - 1e-12), -1e-3 * (1 + 1e-12), 0.0, 1e-5])
    h = 1e-6
    _, dc = chord_factor(u, T)
    c_plus, _ = chord_factor(u + h, T)
    c_minus, _ = chord_factor(u - h, T)
    np.testing.assert_allclose(dc, (c_plus - c_minus) / (2 * h), rtol=0, atol=1e-9)


def lq_first_move(mpc, ref, k, pose):
    """The unconstrained finite-horizon LQ problem solved by the backward Riccati recursion on
    finite-difference Jacobians: the first move u_d[k] - K_0 dx_0."""
    n = mpc.horizon
    Q, R = np.diag(mpc.q), np.diag(mpc.r)
    idx = [min(k + i, len(ref.inputs) - 1) for i in range(n)]
    jac = [finite_difference_jacobians(ref.poses[i], ref.inputs[i], ref.T) for i in idx]
    P = Q
    for A, B in reversed(jac[1:]):
        P = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    A, B = jac[0]
    K0 = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return ref.inputs[k] - K0 @ (pose - ref.poses[k])


@pytest.mark.parametrize("path,T", [("circle", 0.1), ("figure8", 0.5), ("paper", 0.2)])
def test_mpc_first_move_is_the_unconstrained_lq_solution(path, T):
    ref = make_reference(path, T)
    mpc = LinearMPC(T, horizon=8)
    mpc.reset(ref, ref.poses[0])
    for k in (3, ref.last // 2, ref.last - 4):
        pose = ref.poses[k] + np.array([0.02, -0.015, 0.05])
        a = mpc.act(k, pose)
        assert a.columns["qp_active"] == 0
        np.testing.assert_allclose([a.u1, a.u2], lq_first_move(mpc, ref, k, pose), rtol=0, atol=1e-7)


def test_mpc_respects_binding_wheel_speed_limits_and_is_then_optimal():
    """With the limit at 80 % of what the circle's reference needs at its peak (8.9 rad/s), the
    bounds bind: no commanded wheel speed exceeds them, the limit is reached, and the bounded
    solution meets the QP's KKT conditions (gradient zero on the free variables, pointing out of
    the box on the active ones)."""
    T = 0.1
    ref = make_reference("circle", T)
    need = np.abs(wheel_speeds(ref.inputs, NOMINAL.wheel_radius, NOMINAL.half_axle)).max()
    limit = 0.8 * need
    mpc = LinearMPC(T, wheel_speed_max=limit)
    log = closed_loop(mpc, ref, init_error=STUDY_ERROR)
    s = log.signals
    wheels = np.abs(wheel_speeds(np.column_stack([s["u1"], s["u2"]]), NOMINAL.wheel_radius, NOMINAL.half_axle))
    assert np.asarray(s["qp_active"]).max() > 0
    assert wheels.max() <= limit + 1e-9
    assert wheels.max() > limit - 1e-6  # it binds
    # without the limit, the same run exceeds it
    free = closed_loop(LinearMPC(T), ref, init_error=STUDY_ERROR).signals
    assert np.abs(wheel_speeds(np.column_stack([free["u1"], free["u2"]]), NOMINAL.wheel_radius, NOMINAL.half_axle)).max() > limit
    # KKT at the first binding sample, in the wheel-speed variables
    k = int(np.flatnonzero(np.asarray(s["qp_active"]) > 0)[0])
    pose = np.array([s["x1"][k], s["x2"][k], s["theta0"][k]])
    mpc.reset(ref, ref.poses[0])
    dU, active, _ = mpc.plan(k, pose)
    n = mpc.horizon
    ref_u = mpc._inputs[k:k + n]
    w = ((ref_u + dU) @ mpc._W.T).ravel()
    # the QP's gradient with respect to the wheel speeds, from an independent condensation
    A, B = zip(*(finite_difference_jacobians(mpc._poses[k + i], ref_u[i], T) for i in range(n)))
    dx0 = pose - ref.poses[k]
    grad = np.zeros(2 * n)
    x, xs = dx0, []
    for i in range(n):  # forward: predicted states
        x = A[i] @ x + B[i] @ dU[i]
        xs.append(x)
    lam = np.zeros(3)
    for i in reversed(range(n)):  # adjoint: d cost / d du_i = 2 R du_i + B_i' lam_{i+1}
        lam = 2 * np.diag(mpc.q) @ xs[i] + (A[i + 1].T @ lam if i + 1 < n else 0)
        grad[2 * i:2 * i + 2] = 2 * mpc.r * dU[i] + B[i].T @ lam
    grad_w = np.kron(np.eye(n), np.linalg.inv(mpc._W)).T @ grad
    at_upper, at_lower = w >= limit - 1e-9, w <= -limit + 1e-9
    free_vars = ~(at_upper | at_lower)
    assert active == int(np.sum(~free_vars)) > 0
    scale = np.abs(grad_w).max()
    assert np.abs(grad_w[free_vars]).max() < 1e-6 * scale
    assert np.all(grad_w[at_upper] <= 1e-6 * scale) and np.all(grad_w[at_lower] >= -1e-6 * scale)


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("T", [0.1, 0.5, 1.0])
def test_mpc_tracks_at_round_off_from_zero_error_on_the_exact_model(path, T):
    log = closed_loop(LinearMPC(T), make_reference(path, T))
    assert true_position_error(log).max() < 1e-9


# ---------------------------------------------------------------------------------------------
# All four: the study's initial error is corrected; options are checked


@pytest.mark.parametrize("name", list(TRACKERS))
@pytest.mark.parametrize("path", ["circle", "paper"])
def test_trackers_correct_the_initial_error(name, path):
    T = 0.1
    ref = make_reference(path, T)
    e = true_position_error(closed_loop(TRACKERS[name](T), ref, init_error=STUDY_ERROR))
    e0 = math.hypot(*STUDY_ERROR[:2])
    assert e[0] == pytest.approx(e0, rel=1e-12)
    assert e.max() < 1.5 * e0  # no large transient
    assert e[-1] < 0.1 * e0  # corrected by the end of the path


@pytest.mark.parametrize("name,option,value", [
    ("pure_pursuit", "Lfc", 0.0), ("pure_pursuit", "k", -1.0), ("rear_wheel", "k_e", float("nan")),
    ("rear_wheel", "k_th", "x"), ("lqr", "q_e", 0.0), ("lqr", "r", -1), ("lqr", "k_s", 100.0),
    ("mpc", "horizon", 0), ("mpc", "horizon", 2.5), ("mpc", "wheel_speed_max", 0.0), ("mpc", "r_w", -1.0),
    ("rear_wheel", "feedforward", "mean"),
])
def test_bad_options_are_errors_naming_them(name, option, value):
    with pytest.raises(ValueError, match=option):
        TRACKERS[name](0.1, **{option: value})


@pytest.mark.parametrize("path,T", [("paper", 0.5), ("circle", 0.5), ("figure8", 0.1)])
@pytest.mark.parametrize("name", ["rear_wheel", "lqr"])
def test_held_feedforward_follows_lines_and_arcs_exactly(name, path, T):
    """Held feed-forward moves the robot along the reference's exact arcs at the reference's pace:
    from zero error the followers stay on them to round-off. The circle starts curved from rest
    (the arc read at the start must be the first moving one, not the sample at rest); on the
    figure-eight every arc has its own curvature, and the robot, on the path, is at a junction of
    two arcs at every sample (round-off must not hand it the previous arc's curvature)."""
    log = closed_loop(TRACKERS[name](T), make_reference(path, T))  # held: the default
    assert true_position_error(log).max() < 1e-9
    inst = closed_loop(TRACKERS[name](T, feedforward="instantaneous"), make_reference(path, T))
    assert true_position_error(inst).max() > 1e-3  # the instantaneous speed lags by about half a sample


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
@pytest.mark.parametrize("name", list(TRACKERS))
def test_dwmr_run_with_each_tracker_on_both_plants(name, plant, tmp_path):
    import json

    from dwmr.cli import main

    out = tmp_path / "run"
    extra = [] if (name, plant) == ("mpc", "mujoco") else ["--no-rrd", "--no-figures"]
    assert main(["run", "circle", "--controller", name, "--plant", plant, "--T", "0.5", "--out", str(out), *extra]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["controller"]["controller"] == name and metrics["failure"] is None
    # the odometry floor on MuJoCo is a few mm; the followers' sampling lag at T = 0.5 s a few cm
    assert metrics["max_position_error_true"] < 0.05
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert set(TRACKERS[name].columns) <= set(header)
    if not extra:
        assert (out / "run.rrd").stat().st_size > 0 and (out / "fig5_path.png").exists()


@pytest.mark.parametrize("name", list(TRACKERS))
def test_trackers_describe_themselves_and_fill_their_columns(name):
    import json

    ctl = TRACKERS[name](0.1)
    d = ctl.describe()
    assert d["controller"] == name == ctl.name and d["gains"]
    json.dumps(d)
    ref = make_reference("figure8", 0.1)
    ctl.reset(ref, ref.poses[0])
    for k in (0, 50, ref.last):
        a = ctl.act(k, ref.poses[k])
        assert set(ctl.columns) <= set(a.columns)
        assert all(math.isfinite(a.columns[c]) for c in ctl.columns)


def test_tracker_options_from_the_command_line(tmp_path, capsys):
    import json

    from dwmr.cli import main

    out = tmp_path / "run"
    args = ["run", "circle", "--controller", "pure_pursuit", "--plant", "kinematic", "--T", "0.5", "--no-rrd",
            "--no-figures", "--controller-option", "Lfc=0.3", "--controller-option", "feedforward=held"]
    assert main([*args, "--out", str(out)]) == 0
    described = json.loads((out / "metrics.json").read_text())["config"]["controller"]
    assert described["gains"]["Lfc"] == 0.3 and described["feedforward"] == "held"
    assert main([*args[:-2], "--controller-option", "lookahead=1", "--out", str(tmp_path / "bad")]) == 2
    assert "lookahead" in capsys.readouterr().err


@pytest.mark.parametrize("lam", [0.25, 1.0, 4.0])
def test_matched_options_give_the_stated_continuous_rates_at_the_nominal_speed(lam):
    """Each tracker's `matched_options(lam, T)`: its linearised lateral loop at V_NOM has the roots
    -lam, -1.2 lam (pure pursuit, whose damping is fixed, their product); the discrete LQR with
    the per-sample weights approaches that as T -> 0; the along-track pole is exp(-lam T)."""
    from scipy.linalg import solve_continuous_are

    from dwmr.controllers import lqr, mpc, pure_pursuit, rear_wheel
    from dwmr.controllers.kanayama import V_NOM

    v, want = V_NOM, np.array([-1.2 * lam, -lam])
    Ac, Bc = np.array([[0.0, v], [0.0, 0.0]]), np.array([[0.0], [1.0]])

    def roots(K):  # e' = v e_th, e_th' = K (e, e_th)
        return np.sort(np.linalg.eigvals(Ac + Bc @ K[None, :]).real)

    T = 0.1
    o = rear_wheel.matched_options(lam, T)
    np.testing.assert_allclose(roots(linear_gain(RearWheelFeedback(T, **o), v)), want, rtol=1e-12)
    o = pure_pursuit.matched_options(lam, T)
    K = linear_gain(PurePursuit(T, **o), v)
    assert np.prod(np.linalg.eigvals(Ac + Bc @ K[None, :])).real == pytest.approx(1.2 * lam**2, rel=1e-12)
    for opts, q, r in ((lqr.matched_options(lam, T), ("q_e", "q_th"), "r"),
                       (mpc.matched_options(lam, T), ("q_pos", "q_th"), "r_w")):
        P = solve_continuous_are(Ac, Bc, np.diag([opts[q[0]], opts[q[1]]]), np.array([[opts[r]]]))
        np.testing.assert_allclose(roots(-(Bc.T @ P).ravel() / opts[r]), want, rtol=1e-9)
    o = mpc.matched_options(lam, T)
    assert math.sqrt(o["q_pos"] / o["r_v"]) == pytest.approx(lam, rel=1e-12)
    # the discrete LQR tends to the continuous design: its poles at small T are exp(root T)
    Ts = 0.002
    ctl = LQRSteering(Ts, **lqr.matched_options(lam, Ts))
    A, B = error_model(v, Ts)
    z = np.sort(np.abs(np.linalg.eigvals(A - B @ np.array(ctl.gain(v))[None, :])))
    np.testing.assert_allclose(np.log(z) / Ts, want, rtol=0.02)
    # along track
    for T in (0.05, 0.5, 1.0):
        k_s = rear_wheel.matched_options(lam, T)["k_s"]
        assert 1 - k_s * T == pytest.approx(math.exp(-lam * T), rel=1e-12)
