"""exact_robust and exact_point on the kinematic plant: exactness, invariance, their recursions."""
import itertools
import math

import numpy as np
import pytest

from dwmr.model.extended import outputs
from dwmr.controllers.point import ExactPoint
from dwmr.controllers.robust import COMBINES, ORIGINS, POLE_MAPS, ExactRobust, robust_poles
from dwmr.runs.loop import run
from dwmr.plants.base import KinematicPlant
from dwmr.model.references import Reference
from dwmr.runs.registry import make_reference
from dwmr.runs.registry import PATHS

STUDY_T = (0.05, 0.1, 0.2, 0.5, 1.0)
VARIANTS = [dict(origin=o, pole_map=p, combine=c) for o, p, c in itertools.product(ORIGINS, POLE_MAPS, COMBINES)]


def closed_loop(controller, ref, init_error=(0.0, 0.0, 0.0)):
    log = run(controller, KinematicPlant(ref.T), ref, init_error=init_error)
    assert log.failure is None, log.failure
    return log


def moved(ref: Reference, shift=(0.0, 0.0), turn=0.0) -> Reference:
    """The same reference turned by `turn` about the world origin, then shifted."""
    c, s = math.cos(turn), math.sin(turn)
    p = ref.poses
    poses = np.column_stack([c * p[:, 0] - s * p[:, 1] + shift[0], s * p[:, 0] + c * p[:, 1] + shift[1], p[:, 2] + turn])
    return Reference(ref.name, ref.T, ref.inputs, poses, ref.rates, ref.geometry)


def position_error(log):
    s = log.signals
    return np.hypot(s["e1"], s["e2"])


@pytest.mark.slow
@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("T", STUDY_T)
def test_zero_error_stays_at_round_off_for_every_option(path, T):
    """From zero error the command is the reference input whatever the origin, poles and
    combination (module docstring, exactness (i)): round-off only. 1e-9 m as for `exact`."""
    ref = make_reference(path, T)
    for options in VARIANTS:
        s = closed_loop(ExactRobust(T, **options), ref).signals
        assert max(np.abs(s[e]).max() for e in ("e1", "e2", "e3")) < 1e-9, options
        np.testing.assert_allclose(s["u1"], ref.inputs[: len(s["u1"]), 0], rtol=0, atol=1e-9)
    s = closed_loop(ExactPoint(T), ref).signals
    assert max(np.abs(s[e]).max() for e in ("e1", "e2", "e3")) < 1e-9


@pytest.mark.parametrize("path", list(PATHS))
def test_moving_origin_is_translation_and_rotation_invariant_and_the_world_origin_is_not(path):
    """The same run on the path moved by (20, 20) m (and turned by 0.7 rad) gives the same errors to
    1e-9 m about the moving origin; about the world origin the lever arm changes them."""
    T, init = 0.1, (0.03, -0.02, 0.05)
    ref = make_reference(path, T)
    far = moved(ref, shift=(20.0, 20.0))
    turned = moved(ref, shift=(20.0, 20.0), turn=0.7)
    c, s = math.cos(0.7), math.sin(0.7)
    init_turned = (c * init[0] - s * init[1], s * init[0] + c * init[1], init[2])
    for make in (lambda: ExactRobust(T), lambda: ExactPoint(T)):
        a = closed_loop(make(), ref, init).signals
        b = closed_loop(make(), far, init).signals
        for e in ("e1", "e2", "e3"):
            np.testing.assert_allclose(b[e], a[e], rtol=0, atol=1e-9)
        r = closed_loop(make(), turned, init_turned).signals
        np.testing.assert_allclose(np.hypot(r["e1"], r["e2"]), np.hypot(a["e1"], a["e2"]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(r["e3"], a["e3"], rtol=0, atol=1e-9)
    a = closed_loop(ExactRobust(T, origin="world"), ref, init)
    b = closed_loop(ExactRobust(T, origin="world"), far, init)
    assert np.abs(position_error(b) - position_error(a)).max() > 1e-3


def output_errors_about(log, ref, origin):
    """(e1, e~1, e2) of eqs. 9 and 16 at every logged sample, about a fixed `origin`."""
    s = log.signals
    x = np.column_stack([s["x1"] - origin[0], s["x2"] - origin[1], s["xi1"], s["theta0"], s["xi2"]])
    y1, yt1, y2 = outputs(x)
    n = len(y1)
    xd = np.column_stack([ref.poses[:n, 0] - origin[0], ref.poses[:n, 1] - origin[1], ref.xi1[:n], ref.poses[:n, 2],
                          np.zeros(n)])
    y1d, yt1d, y2d = outputs(xd)
    return y1 - y1d, yt1 - yt1d, y2 - y2d


@pytest.mark.parametrize("origin", ORIGINS)
def test_designed_recursions_hold_about_the_sample_origin_from_any_error(origin):
    """Whichever law acts at k fixes its output error about o_k one or two samples on (eqs. 15,
    20), from an error with a heading part; e2 obeys its recursion about any origin."""
    T = 0.5
    ref = make_reference("paper", T)
    c = ExactRobust(T, origin=origin, combine="switch")
    log = closed_loop(c, ref, init_error=(0.05, -0.03, 0.04))
    g, law = c.gains, log.signals["law"]
    n = log.samples
    _, _, e2 = output_errors_about(log, ref, (0.0, 0.0))
    assert np.abs(e2[3:] + g.m2 * e2[2:-1] + g.m1 * e2[1:-2] + g.m0 * e2[:-3]).max() < 1e-12
    assert abs(e2[0]) > 0.01  # not vacuous
    for k in range(n - 2):
        o = ref.poses[k, :2] if origin == "moving" else (0.0, 0.0)
        e1, et1, _ = output_errors_about(log, ref, o)
        if law[k] == "w":
            assert abs(e1[k + 2] + g.k1 * e1[k + 1] + g.k0 * e1[k]) < 1e-12, k
        else:
            assert abs(et1[k + 1] + g.kt0 * et1[k]) < 1e-12, k
    assert {"w", "w_tilde"} <= set(law)


def test_without_heading_error_the_world_recursions_hold_and_match_the_closed_form():
    """Zero initial heading error: e2 = 0 at every sample, so e1 about o_k is e1 about the world
    origin (docstring, exactness (ii)); on the first line law w~ acts alone and e~1[k] is
    exp(-0.5 T)^k e~1[0] in closed form, while e1 (the lateral error) is not corrected there."""
    T = 0.5
    ref = make_reference("paper", T)
    c = ExactRobust(T, combine="switch")
    log = closed_loop(c, ref, init_error=(0.05, -0.03, 0.0))
    g, law = c.gains, log.signals["law"]
    e1, et1, e2 = output_errors_about(log, ref, (0.0, 0.0))
    assert np.abs(e2).max() < 1e-12
    for k in range(log.samples - 2):
        r = e1[k + 2] + g.k1 * e1[k + 1] + g.k0 * e1[k] if law[k] == "w" else et1[k + 1] + g.kt0 * et1[k]
        assert abs(r) < 1e-12, k
    line = 40  # 20 s of the first line at T = 0.5 s
    assert set(law[:line]) == {"w_tilde"}
    k = np.arange(line)
    np.testing.assert_allclose(et1[:line], et1[0] * math.exp(-0.5 * T) ** k, rtol=0, atol=1e-12)
    np.testing.assert_allclose(e1[:line], e1[0], rtol=0, atol=1e-12)
    assert abs(et1[0]) > 0.01 and abs(e1[0]) > 0.01


@pytest.mark.parametrize("path, T, regime", [("paper", 0.1, "on"), ("circle", 0.5, "far")])
def test_blend_is_law_w_far_from_s_bar_and_law_w_tilde_on_it(path, T, regime):
    """w1 = lam w1_w + (1 - lam) w1_w~, lam = s^2 / (s^2 + rho^2): the blend, law w (switch with a
    vanishing threshold) and law w~ (a threshold no |s| reaches) evaluated on the same states.
    The paper path's lines are on S-bar (s = 0); the circle at T = 0.5 s has |s| > 10 rho."""
    rho = 0.0125
    ref = make_reference(path, T)
    blend, w, wt = ExactRobust(T), ExactRobust(T, combine="switch", delta=1e-300), ExactRobust(T, combine="switch",
                                                                                                 delta=2.0)
    plant = KinematicPlant(T)
    measured, _ = plant.reset(ref.poses[0] + np.array([0.02, -0.01, 0.0]))
    for c in (blend, w, wt):
        c.reset(ref, measured)
    far = on = 0
    for k in range(ref.last + 1):
        a, b, t = (c.act(k, measured) for c in (blend, w, wt))
        assert a.columns["w2"] == b.columns["w2"] == t.columns["w2"]  # w2 does not depend on the combination
        s = math.sin(0.5 * T * (a.columns["xi2"] + a.columns["w2"]))
        if s == 0.0:  # on S-bar: law w~ (to round-off: rho^2 cancels)
            assert a.columns["lam"] == 0.0 and a.u1 == pytest.approx(t.u1, rel=1e-14, abs=1e-300)
            on += 1
        else:
            lam = s * s / (s * s + rho**2)
            assert a.columns["lam"] == pytest.approx(lam, rel=1e-12)
            assert abs(a.u1 - (lam * b.u1 + (1 - lam) * t.u1)) < 1e-9 * max(1.0, abs(b.u1))
            if abs(s) > 10 * rho:  # far from S-bar: law w to within (rho / s)^2
                assert abs(a.u1 - b.u1) <= 1.01 * (rho / s) ** 2 * abs(b.u1 - t.u1) + 1e-12
                far += 1
        measured = plant.hold(a.u1, a.u2).measured
    assert (on if regime == "on" else far) >= 10  # the regime is visited


def heading_loop_radius(T: float, delay: float, e2_poles) -> float:
    """Spectral radius of the heading loop (eqs. 14-15) when the applied u2 is late by `delay` <= T
    inside each sample: state (theta0, xi1, xi2, previous xi2), reference at zero."""
    m2, m1, m0 = np.poly(e2_poles)[1:]
    A = np.array([
        [1.0, 0.0, T - delay, delay],
        [1.0, 0.0, 0.0, 0.0],
        [(-(1 + m2) - m1) / T, -m0 / T, -(1 + m2), 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ])
    return float(np.abs(np.linalg.eigvals(A)).max())


def test_linear_analysis_extension_modes_fixed_in_z_tolerate_a_lag_of_one_sample():
    """The table of the module docstring: with the extension mode fixed in z the heading loop is
    stable for every delay up to T at every T; mapped to a rate it is not at T = 0.05 and 0.1 s."""
    expected = {"rates": (0.956, 0.898, 0.812, 0.765, 0.793), "all_rates": (1.135, 1.019, 0.870, 0.765, 0.794)}
    for pole_map, radii in expected.items():
        for T, r in zip(STUDY_T, radii):
            e2 = robust_poles(T, pole_map).e2
            # no delay: the designed poles (and a 0 for the unused previous u2), so the model is eq. 15's
            assert heading_loop_radius(T, 0.0, e2) == pytest.approx(max(e2), abs=1e-9)
            assert heading_loop_radius(T, T, e2) == pytest.approx(r, abs=1e-3), (pole_map, T)
            if pole_map == "rates":
                assert max(heading_loop_radius(T, d, e2) for d in np.linspace(0, T, 41)) < 1
    assert heading_loop_radius(0.05, 0.37 * 0.05, robust_poles(0.05, "all_rates").e2) > 1


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("T", [0.05, 0.5, 1.0])
def test_point_error_decays_at_its_pole_and_the_transient_never_exceeds_the_initial_error(path, T):
    """exact_point: e_P[k+1] = exp(-lambda T) e_P[k] exactly from an initial error; the position
    error does not exceed the initial one by more than 0.1 % (kinematic plant, the study's initial
    error; measured at most 1.00002 times, figure-eight at T = 0.5 s): the robot turns towards
    the path (heading errors up to 0.6 rad) instead of being carried sideways."""
    init = (0.05, -0.05, 0.1)
    ref = make_reference(path, T)
    c = ExactPoint(T)
    log = closed_loop(c, ref, init)
    s = log.signals
    eP = np.column_stack([s["eP1"], s["eP2"]])
    np.testing.assert_allclose(eP[1:], c.z * eP[:-1], rtol=0, atol=1e-12)
    assert np.hypot(*eP[0]) > 0.05
    pos = position_error(log)
    assert pos.max() <= 1.001 * math.hypot(init[0], init[1])
    assert pos[-1] < 1e-3


@pytest.mark.parametrize("make, match", [
    (lambda: ExactRobust(0.1, origin="centre"), "origin must be one of moving, world"),
    (lambda: ExactRobust(0.1, pole_map="fast"), "pole_map must be one of rates, all_rates, paper"),
    (lambda: ExactRobust(0.1, combine="mix"), "combine must be one of blend, switch"),
    (lambda: ExactRobust(0.1, rho=0.0), "rho must be a finite number > 0"),
    (lambda: ExactRobust(0.1, lambda_e1=-1.0), "lambda_e1 must be a finite number > 0 rad/s"),
    (lambda: ExactRobust(0.1, z_e2=1.5), "z_e2 and z_e1 must be poles in"),
    (lambda: ExactRobust(1.0, lambda_e2=(1.0, 1.0)), "poles must be distinct"),
    (lambda: ExactPoint(0.1, b=0.0), "b must be a finite number > 0 m"),
    (lambda: ExactPoint(0.1, lam=float("nan")), "lam must be a finite number > 0 rad/s"),
])
def test_bad_options_are_rejected_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()


class KickedPlant(KinematicPlant):
    """The exact model, with the pose moved by `kick` at the end of sample `at` (a disturbance)."""

    def __init__(self, T, at, kick):
        super().__init__(T)
        self.at, self.kick, self.k = at, np.asarray(kick, dtype=float), 0

    def reset(self, pose):
        self.k = 0
        return super().reset(pose)

    def hold(self, u1, u2):
        hold = super().hold(u1, u2)
        self.k += 1
        if self.k != self.at:
            return hold
        self._pose = self._pose + self.kick
        return type(hold)(measured=self._pose.copy(), true=self._pose.copy(), extras=hold.extras)


@pytest.mark.parametrize("path, T", [("circle", 1.0), ("figure8", 0.5), ("figure8", 0.2), ("circle", 0.1)])
def test_a_heading_disturbance_costs_exact_robust_4_to_20_times_the_position_error_of_exact_point(path, T):
    """Why exact_robust misses targets that exact_point meets on MuJoCo (where the inner loop turns
    each sample's heading by up to 7-9 mrad more or less than the exact model): its heading is
    slaved to theta0_d through e2, so a heading error drives it sideways until e2 has decayed,
    while exact_point turns the heading to steer the point. A 1 mrad kick mid-path costs
    exact_robust 0.25-1.2 mm of position error and exact_point 0.05-0.09 mm (4 times less at
    T = 0.1 s on the circle, 20 at T = 0.2 s on the figure-eight); a 1 mm lateral kick
    costs both exactly 1 mm (the kick itself)."""
    ref = make_reference(path, T)
    at = int(0.4 * ref.last)
    peak = {}
    for make in (ExactRobust, ExactPoint):
        for what, kick in (("heading", (0.0, 0.0, 1e-3)), ("lateral", (0.0, 1e-3, 0.0))):
            log = run(make(T), KickedPlant(T, at, kick), ref)
            assert log.failure is None
            peak[make.name, what] = position_error(log).max()
    assert peak["exact_robust", "heading"] > 3.5 * peak["exact_point", "heading"]
    assert 0.2e-3 < peak["exact_robust", "heading"] < 1.5e-3 and peak["exact_point", "heading"] < 0.1e-3
    for name in ("exact_robust", "exact_point"):
        assert peak[name, "lateral"] == pytest.approx(1e-3, rel=1e-3)


@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
def test_dwmr_run_takes_the_options_from_the_command_line(tmp_path, plant):
    import json

    from dwmr.cli import main

    out = tmp_path / "run"
    assert main(["run", "circle", "--plant", plant, "--controller", "exact_robust", "--controller-option",
                 "combine=switch", "--controller-option", "lambda_e2=2,2.4", "--out", str(out), "--no-rrd",
                 "--no-figures"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    c = m["config"]["controller"]
    assert (c["controller"], c["combine"], c["origin"]) == ("exact_robust", "switch", "moving")
    assert c["poles"]["e2"] == pytest.approx([math.exp(-1.0), math.exp(-1.2), 0.1], rel=1e-12)
    assert m["switches"] > 0 and m["max_position_error_true"] < (1e-9 if plant == "kinematic" else 0.02)
    out = tmp_path / "point"
    assert main(["run", "circle", "--plant", plant, "--controller", "exact_point", "--controller-option", "b=0.05",
                 "--out", str(out), "--no-rrd", "--no-figures"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["config"]["controller"]["b_m"] == 0.05 and "switches" not in m
