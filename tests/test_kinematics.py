"""The exact discrete model (eqs. 5-6) against a numerical solution of eq. 1 under a ZOH."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dwmr.model.extended import lemma46, lemma46_inverse
from dwmr.model.kinematics import (body_velocities, body_velocity_pair, integrate_exact, psi, step_euler, step_exact,
                                   wheel_speed_pair, wheel_speeds)
from dwmr.runs.registry import PATHS


def ode_step(pose, u, T):
    """Eq. 1 with u held over [0, T], integrated by DOP853 at tolerances near machine precision."""
    rhs = lambda t, s: [u[0] * np.cos(s[2]), u[0] * np.sin(s[2]), u[1]]
    return solve_ivp(rhs, (0.0, T), pose, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]


def cases():
    rng = np.random.default_rng(0)
    poses = rng.uniform([-5, -5, -10], [5, 5, 10], size=(40, 3))
    u = np.column_stack([rng.uniform(-1, 1, 40), rng.uniform(-3, 3, 40)])
    u[:4, 1] = [0.0, 1e-9, -1e-9, 0.0]  # straight lines, and psi's removable singularity
    u[4:8, 1] = [40.0, -40.0, 4 * np.pi, 13.0]  # large turn rates, T u2 past 2 pi
    return poses, u


@pytest.mark.parametrize("T", [0.01, 0.5, 1.0])
def test_step_exact_matches_ode_solution(T):
    poses, u = cases()
    exact = step_exact(poses, u, T)
    ode = np.array([ode_step(p, v, T) for p, v in zip(poses, u)])
    # the ODE solver's own error at rtol = atol = 1e-13 over <= 40 rad of heading is ~1e-11
    np.testing.assert_allclose(exact, ode, rtol=0, atol=1e-10)


def test_step_exact_broadcasts_and_keeps_heading_unwrapped():
    pose = np.array([0.0, 0.0, 3.0])
    out = step_exact(np.broadcast_to(pose, (5, 3)), np.array([[1.0, 2.0]] * 5), 1.0)
    assert out.shape == (5, 3)
    np.testing.assert_array_equal(out[:, 2], 5.0)  # 3 + 2, beyond pi: never wrapped


def test_step_euler_converges_to_exact_at_first_order():
    """Over a fixed 2 s horizon, forward Euler's global error halves when T halves."""
    pose0, u = np.array([0.3, -0.2, 0.4]), np.array([0.5, 0.8])
    exact = step_exact(pose0, u, 2.0)
    errors = []
    for n in (20, 40, 80, 160):
        p = pose0
        for _ in range(n):
            p = step_euler(p, u, 2.0 / n)
        errors.append(np.linalg.norm(p - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(np.abs(ratios - 2.0) < 0.1), ratios


def test_psi_is_exact_and_smooth_through_zero():
    T = 0.5
    u = np.array([-1e-3, -1e-9, 0.0, 1e-9, 1e-3])
    series = T / 2 - T**3 * u**2 / 48 + T**5 * u**4 / 3840  # Taylor series of sin(T u / 2) / u
    np.testing.assert_allclose(psi(u, T), series, rtol=1e-15)
    big = np.array([0.1, 2.0, -7.0])
    np.testing.assert_allclose(psi(big, T), np.sin(T * big / 2) / big, rtol=1e-14)
    # smooth: the second difference across 0 matches psi'' = -T^3 / 24 there
    h = 1e-3
    d2 = (psi(h, T) - 2 * psi(0.0, T) + psi(-h, T)) / h**2
    assert abs(d2 - (-(T**3) / 24)) < 1e-6


def test_wheel_speed_relations_invert_each_other_and_follow_section_5_1():
    r, l = 0.065, 0.144
    u = np.array([[0.2, 0.0], [0.0, 1.0], [0.3, -0.5]])
    w = wheel_speeds(u, r, l)
    np.testing.assert_allclose(body_velocities(w, r, l), u, rtol=0, atol=1e-15)
    # turning left in place: the right wheel forward, the left backward
    assert w[1, 0] > 0 > w[1, 1] and w[1, 0] == l / r


def test_lemma_4_6_change_of_coordinates_round_trips():
    rng = np.random.default_rng(1)
    x = rng.uniform([-3, -3, -6, -6, -2], [3, 3, 6, 6, 2], size=(100, 5))
    np.testing.assert_allclose(lemma46_inverse(lemma46(x, 0.5), 0.5), x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("T", [0.0, -0.1, np.inf, np.nan])
def test_bad_period_is_rejected(T):
    with pytest.raises(ValueError, match="T must be"):
        step_exact(np.zeros(3), np.zeros(2), T)


@pytest.mark.parametrize("pose, u, match", [
    ([0.0, 0.0, np.nan], [0.1, 0.0], "pose must be finite"),
    ([0.0, 0.0, 0.0], [np.inf, 0.0], "u must be finite"),
    ([0.0, 0.0, 0.0, 1.0], [0.1, 0.0], r"pose must have 3 components .* got shape \(4,\)"),
    ([0.0, 0.0, 0.0], [0.1, 0.0, 5.0], r"u must have 2 components .* got shape \(3,\)"),
    ([[0.0, 0.0, 0.0]] * 2, [[0.1, 0.0]] * 3, "do not broadcast"),
    ("abc", [0.1, 0.0], "pose must be an array of numbers"),
    (0.0, [0.1, 0.0], "pose must have 3 components"),
])
@pytest.mark.parametrize("step", [step_exact, step_euler])
def test_a_bad_pose_or_input_is_refused_never_carried_forward(step, pose, u, match):
    with pytest.raises(ValueError, match=match):
        step(pose, u, 0.5)


def test_numpy_scalars_and_0d_arrays_are_periods_bools_are_not():
    ref = step_exact([0.0, 0.0, 0.0], [0.2, 0.3], 0.5)
    for T in (np.float64(0.5), np.float32(0.5), np.array(0.5)):
        np.testing.assert_array_equal(step_exact([0.0, 0.0, 0.0], [0.2, 0.3], T), ref)
    for T in (True, np.bool_(True), np.array([0.5]), "0.5"):
        with pytest.raises(ValueError, match="T must be a finite period > 0 s"):
            step_exact([0.0, 0.0, 0.0], [0.2, 0.3], T)


def _stepped(start, inputs, T):
    """The poses of holding inputs in turn, one step_exact call each: the readable definition."""
    poses = [np.asarray(start, dtype=float)]
    for u in inputs:
        poses.append(step_exact(poses[-1], u, T))
    return np.array(poses)


@pytest.mark.parametrize("T", [0.005, 0.1, 1.0])
def test_integrate_exact_is_step_exact_bit_for_bit(T):
    """The references' integration in arrays gives the poses of the step-by-step calls, exactly
    (the same operations, the cumulative sums made in order), on straight and turning inputs."""
    poses, u = cases()
    np.testing.assert_array_equal(integrate_exact(poses[0], u, T), _stepped(poses[0], u, T))


@pytest.mark.parametrize("path, T", [("paper", 0.005), ("figure8", 0.1), ("sine", 0.05), ("umbmark_cw", 0.2)])
def test_references_are_the_stepped_poses(path, T):
    ref = PATHS.create(path, T, {})
    np.testing.assert_array_equal(ref.poses, _stepped(ref.poses[0], ref.inputs, T))


def test_pair_forms_are_the_array_forms():
    _, u = cases()
    w = wheel_speeds(u, 0.06, 0.2)
    for (u1, u2), (wr, wl) in zip(u.tolist(), w.tolist()):
        assert wheel_speed_pair(u1, u2, 0.06, 0.2) == (wr, wl)
    b = body_velocities(w, 0.06, 0.2)
    for (wr, wl), pair in zip(w.tolist(), b.tolist()):
        assert body_velocity_pair(wr, wl, 0.06, 0.2) == tuple(pair)


@pytest.mark.parametrize("T", [0.005, 0.5, 1.0])
def test_psi_of_one_number_is_psi_of_its_array(T):
    """A controller's psi(float) skips the array steps; its value is the 0-d array's, bit for bit."""
    _, u = cases()
    for u2 in [*u[:, 1].tolist(), 0.0, -0.0, 1e-300, 5e-324, 2 * np.pi / T]:
        assert psi(u2, T) == float(psi(np.asarray(u2), T)), u2


def test_step_exact_of_one_pose_is_step_exact_bit_for_bit():
    """The kinematic plant's one step a sample on plain floats: the array form's value, bit for
    bit, on turns, straight lines and psi's removable singularity."""
    from dwmr.model.kinematics import step_exact_one

    rng = np.random.default_rng(11)
    pose = rng.uniform([-5, -5, -20], [5, 5, 20], (2000, 3))
    u = np.column_stack([rng.uniform(-1, 1, 2000), rng.uniform(-6, 6, 2000)])
    u[:10, 1] = [0.0, -0.0, 1e-9, -1e-9, 1e-300, 0.0, 0.0, 3e-8, 0.0, 0.0]
    for T in (0.05, 0.5, 1.0):
        arrays = step_exact(pose, u, T)
        for p, (u1, u2), want in zip(pose.tolist(), u.tolist(), arrays):
            assert np.array(step_exact_one(p, u1, u2, T)).tobytes() == want.tobytes()  # signed zeros too
