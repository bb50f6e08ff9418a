"""Paths people bring: curves by arc length, speed profiles within limits, the exact-model reference
of any curve, path files and their errors, and the errors measured against the continuous curve."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import CubicSpline
from scipy.integrate import quad
from scipy.optimize import minimize_scalar, newton

from dwmr.controllers.paper import CommutedController
from dwmr.runs.loop import run
from dwmr.model.paths import tracks
from dwmr.runs.registry import PATHS
from dwmr.model.paths.curve import lines_and_arcs, smooth_turns, spline
from dwmr.logs.deviation import CurveProjection, curve_errors
from dwmr.model.paths.profile import GRID_M, Limits, fastest
from dwmr.model.paths.sampled import on_curve
from dwmr.plants.base import KinematicPlant
from dwmr.model.geometry import NOMINAL

HALF_AXLE, WHEEL_RADIUS = NOMINAL.half_axle, NOMINAL.wheel_radius

WAYPOINTS = np.array([[0.0, 0.0], [1.0, 0.6], [2.0, 0.1], [3.2, -0.5], [4.0, 0.3], [4.6, 1.4]])


def independent_spline(points: np.ndarray) -> CubicSpline:
    """scipy's spline through the waypoints in the chord-length parameter, built here on its own."""
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return CubicSpline(u, points, bc_type="not-a-knot")


def distance_to(cs: CubicSpline, q: np.ndarray, u_guess: float) -> tuple[float, float]:
    """(distance, parameter) of the point of the spline nearest q: the bounded minimum of the squared
    distance (scipy), polished by Newton on its derivative (the minimum alone is only sqrt(eps) sharp)."""
    lo, hi = max(cs.x[0], u_guess - 0.3), min(cs.x[-1], u_guess + 0.3)
    u = minimize_scalar(lambda u: float(np.sum((cs(u) - q) ** 2)), bounds=(lo, hi), method="bounded").x
    if lo < u < hi:
        u = newton(lambda u: np.dot(cs(u) - q, cs(u, 1)), u,
                   fprime=lambda u: np.dot(cs(u, 1), cs(u, 1)) + np.dot(cs(u) - q, cs(u, 2)), tol=1e-15)
    return float(np.hypot(*(cs(u) - q))), float(u)


# --- curves -------------------------------------------------------------------------------------

def test_spline_arc_length_and_its_inverse_match_an_independent_quadrature():
    curve, cs = spline(WAYPOINTS), independent_spline(WAYPOINTS)
    d = cs.derivative()
    for u in (0.3, 1.7, cs.x[-1]):
        expected = quad(lambda v: float(np.hypot(*d(v))), 0.0, u, points=list(cs.x[1:-1]), epsabs=1e-14, limit=200)[0]
        assert abs(curve.s_of_u(np.array([u]))[0] - expected) < 1e-12
    s = np.linspace(0.0, curve.length, 101)
    assert_allclose(curve.s_of_u(curve.u_of_s(s)), s, rtol=0, atol=1e-12)
    assert_allclose(curve.position(s), cs(curve.u_of_s(s)), rtol=0, atol=1e-15)


def test_heading_and_curvature_are_the_derivatives_of_position_by_arc_length():
    for curve in (spline(WAYPOINTS), smooth_turns([(1.0, 0.0), (2.0, 1.2), (1.0, -2.0)]), PATHS.create("sine", 0.5).curve):
        s = np.linspace(0.1, curve.length - 0.1, 37)
        h = 1e-5
        dp = (curve.position(s + h) - curve.position(s - h)) / (2 * h)
        assert_allclose(np.hypot(*dp.T), 1.0, rtol=0, atol=1e-8)  # unit speed: s is arc length
        assert_allclose(np.angle(np.exp(1j * (np.arctan2(dp[:, 1], dp[:, 0]) - curve.heading(s)))), 0, rtol=0, atol=1e-8)
        assert_allclose((curve.heading(s + h) - curve.heading(s - h)) / (2 * h), curve.curvature(s), rtol=0, atol=1e-6)


def test_closed_tracks_close_with_one_full_turn_and_continuous_curvature():
    for name, turn in (("umbmark_ccw", 2 * np.pi), ("umbmark_cw", -2 * np.pi)):
        curve = PATHS.create(name, 0.5).curve
        assert curve.closed
        assert_allclose(curve.position(np.array([curve.length])), curve.position(np.array([0.0])), rtol=0, atol=1e-12)
        assert abs(curve.turn - turn) < 1e-12
        # the square's sides: the straights lie on lines 4 m apart
        p = curve.position(np.linspace(0, curve.length, 4001))
        assert_allclose(np.ptp(p, axis=0), [4.0, 4.0], rtol=0, atol=1e-6)
        s = np.linspace(0, curve.length, 20001)
        # no step of curvature: it changes at most at the smooth turn's peak rate 2 pi A / L^2, A = pi/2, L = pi R
        corner = np.pi * 0.5
        assert np.max(np.abs(np.diff(curve.curvature(s)))) <= np.pi**2 / corner**2 * (s[1] - s[0]) * 1.001
        assert np.max(np.abs(curve.curvature(s))) == pytest.approx(1 / 0.5, rel=1e-6)


def test_lines_and_arcs_are_circles_to_round_off():
    curve = lines_and_arcs([(1.0, 0.0), (np.pi, 1 / 0.5)])
    s = np.linspace(1.0, curve.length, 50)
    assert_allclose(np.hypot(*(curve.position(s) - [1.0, 0.5]).T), 0.5, rtol=0, atol=1e-15)


# --- the exact-model reference of a curve -------------------------------------------------------

@pytest.mark.parametrize("T", [0.05, 0.5, 1.0])
def test_exact_design_tracks_a_spline_path_at_round_off_on_the_kinematic_plant(T):
    ref = tracks.from_points(WAYPOINTS, T)
    log = run(CommutedController(T), KinematicPlant(T), ref)
    s = log.signals
    assert log.failure is None
    assert np.max(np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"])) < 1e-9
    assert np.max(np.abs(s["theta0_true"] - s["theta0_d"])) < 1e-9


@pytest.mark.parametrize("T", [0.05, 0.5, 1.0])
def test_sampled_positions_lie_on_the_curve_and_headings_within_the_reported_bound(T):
    ref = tracks.from_points(WAYPOINTS, T)
    cs = independent_spline(WAYPOINTS)
    bound = ref.geometry["max_heading_offset_rad"]
    u_guess = ref.curve.u_of_s(ref.arc)
    worst_d, worst_h = 0.0, 0.0
    for pose, u0 in zip(ref.poses, u_guess):
        d, u = distance_to(cs, pose[:2], u0)
        tangent = cs(u, 1)
        worst_d = max(worst_d, d)
        worst_h = max(worst_h, abs(np.angle(np.exp(1j * (pose[2] - np.arctan2(tangent[1], tangent[0]))))))
    assert worst_d < 1e-9
    assert worst_h <= bound + 1e-9
    # the bound is the price of exact positions: order T^2 on a smooth curve (measured, not tuned:
    # it shrinks ~100x from T = 0.5 to 0.05 s)
    assert bound < {0.05: 1e-3, 0.5: 2e-2, 1.0: 1e-1}[T]


def test_rates_are_the_continuous_trajectory_at_the_sample_instants():
    T = 0.05
    ref = tracks.from_points(WAYPOINTS, T)
    v, omega = ref.rates[:, 0], ref.rates[:, 1]
    n = ref.last
    # the sampled arc length advances by the trajectory's speed: central difference vs the mean rate
    ds = np.diff(ref.arc[: n + 1])
    # the trapezoid is exact for the profile's piecewise-linear v, but for a change of acceleration
    # inside a sample: at most T^2 (a_max + d_max) / 8 there
    limits = Limits()
    assert_allclose(ds[1:], 0.5 * T * (v[1:n] + v[2 : n + 1]), rtol=0, atol=T**2 * (limits.a_max + limits.decel) / 8)
    assert_allclose(omega, ref.curve.curvature(ref.arc) * v, rtol=0, atol=1e-15)
    assert v[0] == 0 and v[ref.last] == 0


def test_a_shifted_and_rotated_path_gives_the_shifted_and_rotated_reference():
    angle, shift = 0.7, np.array([3.0, -2.0])
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    for T in (0.05, 0.5):
        ref = tracks.from_points(WAYPOINTS, T)
        moved = tracks.from_points(WAYPOINTS @ R.T + shift, T)
        assert moved.poses.shape == ref.poses.shape
        assert_allclose(moved.poses[:, :2], ref.poses[:, :2] @ R.T + shift, rtol=0, atol=1e-12)
        assert_allclose(np.angle(np.exp(1j * (moved.poses[:, 2] - ref.poses[:, 2] - angle))), 0, rtol=0, atol=1e-12)
        assert_allclose(moved.inputs, ref.inputs, rtol=0, atol=1e-12)
        assert_allclose(moved.rates, ref.rates, rtol=0, atol=1e-12)


# --- speed profiles -----------------------------------------------------------------------------

def dense_check(ref, limits: Limits, tol: float = 1e-9) -> None:
    """Every limit at every sample of the reference's continuous trajectory."""
    v, omega, v_dot = ref.rates.T
    assert np.all(v <= limits.v_max + tol) and np.all(v >= 0)
    assert np.all(v_dot <= limits.a_max + tol) and np.all(-v_dot <= limits.decel + tol)
    assert np.all(np.abs(omega) <= limits.omega_max + tol)
    wheels = np.maximum(np.abs(v + HALF_AXLE * omega), np.abs(v - HALF_AXLE * omega)) / WHEEL_RADIUS
    if limits.wheel_max is not None:
        assert np.all(wheels <= limits.wheel_max + tol)
    if limits.j_max is not None:  # a difference quotient of v_dot is a mean of the jerk
        assert np.all(np.abs(np.diff(v_dot)) <= limits.j_max * ref.T + tol)


LIMIT_CASES = [
    Limits(),
    Limits(v_max=0.5, a_max=0.3, d_max=0.1, omega_max=0.6, wheel_max=None, j_max=None),
    Limits(v_max=1.0, a_max=1.0, omega_max=5.0, wheel_max=6.0, j_max=None),  # the wheels bind in the turns
    Limits(v_max=0.5, a_max=0.4, d_max=0.2, omega_max=0.8, j_max=0.5),
]


@pytest.mark.parametrize("limits", LIMIT_CASES)
@pytest.mark.parametrize("T", [0.01, 0.5])
def test_speed_profile_respects_every_limit_sample_by_sample(limits, T):
    curve = spline(WAYPOINTS)
    profile = fastest(curve, curve.length, limits)
    ref = on_curve("spline", T, curve, profile, {})
    dense_check(ref, limits)
    # and each limit is reached somewhere (the profile is not merely slow)
    v, omega, v_dot = on_curve("spline", 0.002, curve, profile, {}).rates.T
    wheels = (v + HALF_AXLE * np.abs(omega)) / WHEEL_RADIUS
    reached = [v.max() / limits.v_max, v_dot.max() / limits.a_max, np.abs(omega).max() / limits.omega_max]
    if limits.wheel_max is not None:
        reached.append(wheels.max() / limits.wheel_max)
    assert max(reached) > 0.999 and min(reached[1:2]) > 0.99


def test_where_the_wheel_limit_binds_the_faster_wheel_runs_exactly_at_it():
    """Lines and arcs of curvatures 2, -4 and 1 /m with loose v_max and omega_max: the wheels bind at
    every cruise. Away from each piece's ends by more than any ramp (the largest speed's braking
    distance plus two grid cells), the faster wheel by the exact kinematics, (|v| + l |omega|) / r,
    is at wheel_max to round-off, sample by sample; and it exceeds wheel_max nowhere."""
    pieces = [(1.0, 0.0), (1.0, 2.0), (0.8, -4.0), (0.6, 1.0), (1.0, 0.0)]
    curve = lines_and_arcs(pieces)
    limits = Limits(v_max=1.0, a_max=1.0, omega_max=5.0, wheel_max=6.0, j_max=None)
    ref = on_curve("arcs", 0.01, curve, fastest(curve, curve.length, limits), {})
    v, omega, _ = ref.rates.T
    faster = (np.abs(v) + HALF_AXLE * np.abs(omega)) / WHEEL_RADIUS
    assert np.all(faster <= limits.wheel_max + 1e-12)
    margin = (limits.wheel_max * WHEEL_RADIUS) ** 2 / (2 * min(limits.a_max, limits.decel)) + 2 * GRID_M
    ends = np.concatenate([[0.0], np.cumsum([length for length, _ in pieces])])
    for a, b in zip(ends[:-1], ends[1:]):
        inside = (ref.arc > a + margin) & (ref.arc < b - margin)
        assert inside.sum() > 50
        assert_allclose(faster[inside], limits.wheel_max, rtol=0, atol=1e-12)


def test_a_jerk_limit_holds_between_samples_and_costs_little_time():
    curve = spline(WAYPOINTS)
    free = Limits(v_max=0.5, a_max=0.4, d_max=0.2, omega_max=0.8, j_max=None)
    limited = Limits(v_max=0.5, a_max=0.4, d_max=0.2, omega_max=0.8, j_max=0.5)
    profile = fastest(curve, curve.length, limited)
    dt = 1e-3
    t = np.arange(0, profile.duration + 1, dt)
    s, v, a = profile.at(t)
    assert np.max(np.abs(np.diff(a))) / dt <= limited.j_max * (1 + 1e-9)
    # s is v's integral: the trapezoid's error is at most dt^2 max|v''| / 12, v'' the jerk
    assert np.max(np.abs(np.diff(s) / dt - 0.5 * (v[1:] + v[:-1]))) <= dt**2 * limited.j_max / 12 + 1e-11
    assert s[0] == 0 and s[-1] == pytest.approx(curve.length, abs=1e-12)
    # v_dot is v's derivative: the trapezoid is exact but where the jerk changes (by <= 2 j_max) in a step
    assert np.max(np.abs(np.diff(v) / dt - 0.5 * (a[1:] + a[:-1]))) <= dt * limited.j_max / 4
    assert v[0] == 0 and v[-1] == 0
    # the averaging window is (a_max + d_max) / j_max = 1.2 s; the profile is slower by about that
    assert profile.duration < fastest(curve, curve.length, free).duration + 2 * 1.2


def brute_force_time(curve, limits: Limits, n: int = 300, m: int = 300) -> float:
    """Minimum time over a grid of n cells in s and m speed levels, by dynamic programming: the speed at
    each node is one of the levels, the acceleration constant over a cell (within a_max, decel), the
    speed within the limits at 40 points of each cell."""
    s = np.linspace(0.0, curve.length, n + 1)
    ds = s[1] - s[0]
    fine = np.linspace(0.0, curve.length, 40 * n + 1)
    vmax_fine = limits.speed_limit(curve.curvature(fine))
    cell = np.minimum(vmax_fine[:-1].reshape(n, 40).min(axis=1), vmax_fine[40::40])
    levels = np.linspace(0.0, limits.v_max, m)
    best = np.where(levels == 0, 0.0, np.inf)
    for i in range(n):
        a = levels[:, None]  # from
        b = levels[None, :]  # to
        ok = (b**2 - a**2 <= 2 * limits.a_max * ds + 1e-15) & (a**2 - b**2 <= 2 * limits.decel * ds + 1e-15)
        ok &= (a <= cell[i]) & (b <= cell[i])
        with np.errstate(divide="ignore"):
            cost = np.where(ok & (a + b > 0), 2 * ds / (a + b), np.inf)
        best = np.min(best[:, None] + cost, axis=0)
    return float(best[0])


def test_speed_profile_is_within_5_percent_of_a_brute_force_optimum():
    curve = spline(WAYPOINTS)
    limits = Limits(v_max=0.5, a_max=0.2, d_max=0.3, omega_max=0.8, j_max=None)
    ours = fastest(curve, curve.length, limits).duration
    brute = brute_force_time(curve, limits)
    assert ours <= 1.05 * brute
    assert ours >= 0.95 * brute  # a brute force on a grid is not much slower either: both near the optimum


def test_speed_profile_on_a_line_is_the_analytic_trapezoid():
    curve = lines_and_arcs([(3.0, 0.0)])
    limits = Limits(v_max=0.4, a_max=0.2, d_max=0.1, j_max=None)
    expected = 3.0 / 0.4 + 0.5 * 0.4 / 0.2 + 0.5 * 0.4 / 0.1  # cruise, plus the ramps' lost time
    assert fastest(curve, 3.0, limits).duration == pytest.approx(expected, rel=1e-9)


def test_duration_stretches_the_profile_and_a_shorter_one_is_refused():
    fast = PATHS.create("s_curve", 0.5)
    slow = PATHS.create("s_curve", 0.5, {"duration": 60})
    assert slow.geometry["path_duration_s"] == pytest.approx(60.0, rel=1e-12)
    assert slow.rates[:, 0].max() < fast.rates[:, 0].max()
    with pytest.raises(ValueError, match="duration must be >="):
        PATHS.create("s_curve", 0.5, {"duration": 5})


def test_laps_run_a_closed_path_several_times_from_rest_to_rest():
    one = PATHS.create("umbmark_ccw", 0.5)
    two = PATHS.create("umbmark_ccw", 0.5, {"laps": "2"})
    assert two.geometry["length_m"] == pytest.approx(2 * one.geometry["length_m"], rel=1e-12)
    assert_allclose(two.poses[-1], [0.0, 0.0, 4 * np.pi], rtol=0, atol=0.2)  # heading offset is within the bound
    with pytest.raises(ValueError, match="laps"):
        PATHS.create("sine", 0.5, {"laps": 2})


def test_waypoint_speeds_cap_the_profile():
    v = np.array([0.3, 0.1, 0.3, 0.3, 0.05, 0.3])
    curve = spline(WAYPOINTS)
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(WAYPOINTS, axis=0).T))])
    caps = (curve.s_of_u(u), v)
    profile = fastest(curve, curve.length, Limits(v_max=0.5, a_max=1.0, omega_max=5.0, j_max=None), caps)
    s = np.linspace(0, curve.length, 2001)
    speed = np.interp(s, profile.s, profile.v)
    assert np.all(speed <= np.interp(s, *caps) + 1e-9)
    assert np.interp(caps[0][1], profile.s, profile.v) == pytest.approx(0.1, abs=1e-3)


# --- errors against the continuous curve --------------------------------------------------------

def test_cross_track_error_is_signed_and_measured_to_the_curve_not_the_samples():
    ref = PATHS.create("circle", 1.0)
    proj = CurveProjection(ref)
    t = np.linspace(0, ref.last * ref.T, 300)
    s = proj.reference_arc(t)
    angle = s / 0.5 - np.pi / 2
    for offset in (0.01, -0.02):  # inside the left circle is to the left
        r = 0.5 - offset
        q = np.column_stack([r * np.cos(angle), 0.5 + r * np.sin(angle)])
        u, cross = proj.project(q, t)
        assert_allclose(cross, offset, rtol=0, atol=1e-12)
        assert_allclose(ref.curve.s_of_u(u), s, rtol=0, atol=1e-9)


def test_run_metrics_on_a_track_are_zero_for_the_exact_design_and_report_the_heading_bound():
    T = 0.5
    ref = PATHS.create("lane_change", T)
    log = run(CommutedController(T), KinematicPlant(T), ref)
    metrics = curve_errors(log)
    assert metrics["max_cross_track_error"] < 1e-12
    assert metrics["max_along_track_error"] < 1e-9
    assert metrics["max_reference_heading_offset"] == pytest.approx(ref.geometry["max_heading_offset_rad"], abs=1e-12)
    assert metrics["max_heading_error_path"] == pytest.approx(metrics["max_reference_heading_offset"], abs=1e-9)
    # between samples the exact arcs leave the curve by less than the sagitta of a chord in a turn
    assert 0 < metrics["max_path_deviation_curve"] < 2e-3


def test_the_builtins_carry_their_curve():
    for name in ("paper", "circle"):  # lines and arcs: the samples are on the curve
        ref = PATHS.create(name, 0.5)
        assert_allclose(ref.curve.position(ref.arc), ref.poses[:, :2], rtol=0, atol=1e-12)
    # the figure-eight's reference is kept as it was: within O(T^2) of its lemniscate
    ref = PATHS.create("figure8", 0.05)
    assert np.max(np.hypot(*(ref.curve.position(ref.arc) - ref.poses[:, :2]).T)) < 1e-3
    t = np.linspace(0, 2 * np.pi, 7)
    assert_allclose(ref.curve.point(t), np.column_stack([np.sin(t), 0.315 * np.sin(2 * t)]), rtol=0, atol=1e-15)


def brute_distance(curve, p: np.ndarray, a: float, b: float) -> float:
    """Minimum distance from p to the curve over u in [a, b]: 20,001 points, then 2,001 about the best."""
    u = np.linspace(a, b, 20001)
    i = np.argmin(np.hypot(*(curve.point(u) - p).T))
    u = np.linspace(u[max(i - 1, 0)], u[min(i + 1, len(u) - 1)], 2001)
    return float(np.min(np.hypot(*(curve.point(u) - p).T)))


def test_distances_to_the_curve_match_a_brute_force_search_over_its_window():
    """Points scattered up to 5 cm about the figure-eight and the UMBmark square, at random times:
    the projection's distance equals the brute-force minimum over the searched stretch of curve."""
    rng = np.random.default_rng(3)
    for ref in (PATHS.create("figure8", 0.5), PATHS.create("umbmark_cw", 0.5)):
        proj = CurveProjection(ref)
        t = rng.uniform(0, ref.last * ref.T, 25)
        base = ref.curve.position(proj.reference_arc(t) + rng.uniform(-0.2, 0.2, 25))
        q = base + rng.uniform(-0.05, 0.05, (25, 2))
        _, signed = proj.project(q, t)
        lo, hi = proj._window(t)
        brute = np.array([brute_distance(ref.curve, p, proj.u[a], proj.u[b]) for p, a, b in zip(q, lo, hi)])
        assert_allclose(np.abs(signed), brute, rtol=0, atol=1e-9)
        assert proj.max_distance(q, t) == pytest.approx(brute.max(), abs=1e-9)


def test_max_distance_is_the_largest_refined_distance_over_many_close_points():
    """5,000 points within 1 mm of the paper path (lines and an arc) and of the figure-eight, as a
    slow, even error leaves a 1 kHz trace: the pruned search (by each segment's sagitta, chunk by
    chunk) returns exactly the largest of the distances refined at every point."""
    rng = np.random.default_rng(7)
    for ref in (PATHS.create("paper", 0.5), PATHS.create("figure8", 0.5)):
        proj = CurveProjection(ref)
        t = np.sort(rng.uniform(0, ref.last * ref.T, 5000))
        q = ref.curve.position(proj.reference_arc(t)) + rng.uniform(-0.001, 0.001, (5000, 2))
        assert proj.max_distance(q, t) == np.max(np.abs(proj.project(q, t)[1]))


def test_max_distance_searches_only_the_points_that_can_hold_it_and_finds_the_same():
    """3,000 points up to 25 cm ahead of or behind the reference along the figure-eight and the
    paper path, and up to 5 cm off it: the points left out of the full search (their bound, from
    three segments near where they project, is below the band) change nothing, bit for bit."""
    rng = np.random.default_rng(9)
    for ref in (PATHS.create("paper", 0.5), PATHS.create("figure8", 0.5)):
        proj = CurveProjection(ref)
        t = np.sort(rng.uniform(0, ref.last * ref.T, 3000))
        q = ref.curve.position(proj.reference_arc(t) + rng.uniform(-0.25, 0.25, 3000))
        q += rng.uniform(-0.05, 0.05, (3000, 2)) * rng.uniform(0, 1, (3000, 1)) ** 4  # a few far, most near
        h2 = (proj.s[1] - proj.s[0]) ** 2
        assert len(proj._candidates(q, t, h2)) < len(q)
        assert proj.max_distance(q, t) == np.max(np.abs(proj.project(q, t)[1]))
