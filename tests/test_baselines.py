"""The baseline controllers of the sampling-period study (dwmr.controllers) in the loop of dwmr.runs.loop.

What is shown:
- the Euler-model law is exact on the model it was designed on, obeys its error recursion there,
  and on the exact plant makes an error that is its one-sample model mismatch passed through that
  recursion (so it grows with T);
- the emulated continuous-time laws (DFL, Kanayama), fed the trajectory's instantaneous values at
  the sample instants, are not exact from a zero error: the error is first order in T; and at
  small T they correct an initial error at the continuous-time rate they were tuned to.
"""
import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from dwmr.controllers.dfl import DFLController
from dwmr.controllers.euler import EulerController
from dwmr.controllers.kanayama import KanayamaController
from dwmr.controllers.dfl import KD, KP
from dwmr.controllers.euler import default_poles
from dwmr.controllers.kanayama import KTHETA, KX, KY
from dwmr.controllers.base import ControlFailure
from dwmr.model.kinematics import step_euler, step_exact
from dwmr.runs.loop import run
from dwmr.plants.base import KinematicPlant
from dwmr.model.references import PREVIEW, Reference
from dwmr.runs.registry import make_reference
from dwmr.runs.registry import CONTROLLERS, PATHS

BASELINE_NAMES = ["euler", "dfl", "kanayama"]


def euler_reference(path, T):
    """The path's reference inputs integrated with the Euler model instead of the exact one."""
    ref = make_reference(path, T)
    return Reference.from_inputs(path, T, ref.inputs[:-PREVIEW], ref.poses[0], ref.geometry, step=step_euler)


def closed_loop(controller, ref, model="exact", init_error=(0.0, 0.0, 0.0)):
    log = run(controller, KinematicPlant(ref.T, model=model), ref, init_error=init_error)
    assert log.failure is None, log.failure
    return log


def position_error(log):
    s = log.signals
    return np.column_stack([s["e1"], s["e2"]])


# ---------------------------------------------------------------------------------------------
# The Euler-model law


@pytest.mark.parametrize("path", list(PATHS))
def test_euler_law_is_exact_on_the_euler_model(path):
    T = 0.05
    log = closed_loop(EulerController(T), euler_reference(path, T), model="euler")
    # the inversion is exact on its own model: only round-off (<= 1400 samples of O(1 m) values)
    assert np.abs(position_error(log)).max() < 1e-9
    assert "law" not in log.signals  # no faked columns of the paper's design


def test_euler_law_error_recursion_holds_on_the_euler_model():
    """e[k+2] + c1 e[k+1] + c0 e[k] = 0 from k = 0, with (z - p1)(z - p2) = z^2 + c1 z + c0."""
    T = 0.02
    ctl = EulerController(T)
    log = closed_loop(ctl, euler_reference("circle", T), model="euler", init_error=(0.05, -0.03, 0.1))
    e = position_error(log)
    r = e[2:] + ctl.c1 * e[1:-1] + ctl.c0 * e[:-2]
    assert np.abs(r).max() < 1e-12
    assert np.linalg.norm(e[-1]) > 0.01  # not vacuous: the error is still there at the end (slow poles)
    # the same recursion, run on its own from the first two errors, gives the whole trajectory
    rec = list(e[:2])
    while len(rec) < len(e):
        rec.append(-ctl.c1 * rec[-1] - ctl.c0 * rec[-2])
    np.testing.assert_allclose(e, rec, rtol=0, atol=1e-10)


@pytest.mark.parametrize("path", list(PATHS))
def test_euler_law_on_the_exact_plant_is_its_model_mismatch_through_the_recursion(path):
    """Derivation. The law predicts y[k+1] = y + T zeta (cos th, sin th); the exact plant (eq. 5)
    lands d_k = [2 psi(u2) (cos(th + T u2/2), sin(..)) - T (cos th, sin th)] u1 further
    (|d| ~ T^2 |u1 u2| / 2). Then y[k+2] = target + d_k + d_{k+1} and the estimate of e[k+1] is off
    by d_k, so
        e[k+2] + c1 e[k+1] + c0 e[k] = f_k = (1 + c1) d_k + d_{k+1}.
    To first order d may be taken along the reference. Bound: the impulse response of
    1 / ((z - p1)(z - p2)) is positive, its l1 norm G = 1 / ((1 - p1)(1 - p2)), and
    f_k = (2 + c1) d_k + (d_{k+1} - d_k), so |e| <= G ((2 - p1 - p2) max|d| + max|d_{k+1} - d_k|).
    The bound holds with a wide margin where d rotates (the circle, the figure-eight), so the test
    also runs the recursion with f and asks the measured error to match it."""
    T = 0.02
    ctl = EulerController(T)
    ref = make_reference(path, T)
    e = position_error(closed_loop(ctl, ref))
    n = len(e)
    d = (step_exact(ref.poses[:-1], ref.inputs, T) - step_euler(ref.poses[:-1], ref.inputs, T))[:, :2]
    p1, p2 = ctl.poles
    G = 1.0 / ((1 - p1) * (1 - p2))
    bound = G * ((2 - p1 - p2) * np.linalg.norm(d, axis=1).max() + np.linalg.norm(np.diff(d, axis=0), axis=1).max())
    emax = np.linalg.norm(e, axis=1).max()
    if not np.any(d):  # a straight path (the `line` track): Euler's model is exact there, so is the law
        assert emax < 1e-12
        return
    assert 1e-4 < emax <= bound
    f = (1 + ctl.c1) * d[:-1] + d[1:]
    pred = np.zeros((n, 2))
    for k in range(n - 2):
        pred[k + 2] = -ctl.c1 * pred[k + 1] - ctl.c0 * pred[k] + f[k]
    # second-order terms (the actual inputs are not the reference's) stay below 5 % at T = 0.02 s
    assert np.linalg.norm(e - pred, axis=1).max() < 0.05 * np.linalg.norm(pred, axis=1).max()


def test_euler_law_error_on_the_exact_plant_grows_with_T():
    errs = []
    for T in (0.05, 0.1, 0.2):
        log = closed_loop(EulerController(T), make_reference("circle", T))
        errs.append(np.linalg.norm(position_error(log), axis=1).max())
    assert errs[0] > 1e-3  # far from round-off
    # about proportional to T: d ~ T^2 through a recursion of steady gain ~ 1 / T
    assert 1.8 < errs[1] / errs[0] < 2.2 and 1.8 < errs[2] / errs[1] < 2.2


def test_euler_law_default_poles_are_the_paper_e2_pair_at_any_T():
    np.testing.assert_allclose(default_poles(0.5), (0.95, 0.94), rtol=1e-12)
    p = default_poles(0.01)
    np.testing.assert_allclose(np.log(p) / 0.01, np.log((0.95, 0.94)) / 0.5, rtol=1e-12)


def test_euler_law_at_rest_aligns_with_the_reference_and_stays_put():
    """Zero displacement needed (|q| <= q_rest): no spin on round-off, heading to theta0d[k+1]."""
    T = 0.1
    ref = make_reference("circle", T)
    k = ref.last  # the reference is at rest from here on (its preview samples)
    ctl = EulerController(T)
    pose = ref.poses[k] + np.array([0.0, 0.0, 0.2])
    ctl.reset(ref, pose)  # the robot at rest there, with a heading error
    a = ctl.act(k, pose)
    assert a.u1 == 0.0 and abs(a.columns["u1_next"]) < 1e-12
    assert math.isclose(a.u2, (ref.poses[k + 1, 2] - pose[2]) / T, rel_tol=0, abs_tol=1e-12)


def test_euler_law_drives_backwards_when_the_reference_does():
    T = 0.1
    fwd = make_reference("circle", T)
    inputs = fwd.inputs[:-PREVIEW] * np.array([-1.0, 1.0])  # same turn rate, reversed speed
    ref = Reference.from_inputs("reverse", T, inputs, fwd.poses[0], {}, step=step_euler)
    log = closed_loop(EulerController(T), ref, model="euler")
    assert np.abs(position_error(log)).max() < 1e-9
    assert log.signals["u1"].min() < -0.1 and log.signals["u1"].max() <= 1e-12


# ---------------------------------------------------------------------------------------------
# The emulated continuous-time laws


@pytest.mark.parametrize("path", [p if p == "circle" else pytest.param(p, marks=pytest.mark.slow) for p in PATHS])
@pytest.mark.parametrize("name", ["dfl", "kanayama"])
def test_continuous_laws_from_zero_error_are_first_order_in_T(name, path):
    """Derivation. At zero error both laws return the trajectory's instantaneous velocities at kT
    (Kanayama: v = vr, omega = wr; DFL: its integrator xi advances by T vd_dot), while the exact
    model needs the held inputs, the mean velocities over the sample: they differ by
    vd_dot T / 2 + O(T^2). Each sample then leaves a residue O(T^2), and over the O(1 / T) samples of a
    run the error is first order in T, as for a forward-Euler step: doubling T doubles it (to 5 %
    at T = 0.01, 0.02 s, where the second-order terms are below 1 % of the first), and it is far from
    round-off. The exact design on the same references stays at round-off (test_tracking)."""
    errs = [np.abs(position_error(closed_loop(CONTROLLERS.create(name, T), make_reference(path, T)))).max()
            for T in (0.01, 0.02)]
    assert errs[0] > 1e-4
    assert errs[1] / errs[0] == pytest.approx(2.0, rel=0.05)


def with_and_without_error(controller, path, T, init_error):
    """The signals of a run with an initial error and of the same run from zero error: their
    difference is the response to the initial error alone, to first order in both."""
    ref = make_reference(path, T)
    with_e0 = closed_loop(controller(T), ref, init_error=init_error).signals
    nominal = closed_loop(controller(T), ref).signals
    return with_e0, nominal


@pytest.mark.parametrize("path,until", [pytest.param("paper", 19.0, marks=pytest.mark.slow), ("circle", None),
                                        ("figure8", None)])
def test_dfl_corrects_an_initial_error_at_its_designed_rate(path, until):
    """In continuous time each position error obeys e'' + kd e' + kp e = 0 with e(0) = e0 and
    e'(0) = 0 (robot and reference at rest): e(t) = e0 (l2 e^{l1 t} - l1 e^{l2 t}) / (l2 - l1).
    At T = 0.01 s the emulation, less its zero-error run, must follow it to a few per cent of |e0|. On the paper path only the
    first line is compared: at its end the reference stops, xi passes near 0 with an error, and the
    law is singular there (see dwmr/controllers/dfl.py); the circle and figure-eight never stop."""
    T, e0 = 0.01, np.array([0.03, -0.04])
    s, nominal = with_and_without_error(DFLController, path, T, (*e0, 0.1))
    t = s["t"]
    keep = slice(None) if until is None else t <= until
    l1, l2 = np.roots([1.0, KD, KP])
    pred = np.outer((l2 * np.exp(l1 * t) - l1 * np.exp(l2 * t)) / (l2 - l1), e0)
    got = np.column_stack([s["e1"] - nominal["e1"], s["e2"] - nominal["e2"]])
    dev = np.linalg.norm(got - pred, axis=1)[keep]
    assert dev.max() < 0.05 * np.linalg.norm(e0)
    assert np.linalg.norm(pred[keep][-1]) < 0.6 * np.linalg.norm(e0)  # the error did decay


@pytest.mark.parametrize("init", [(0.05, 0.0, 0.0), pytest.param((0.0, 0.05, 0.0), marks=pytest.mark.slow),
                                  pytest.param((0.0, 0.0, 0.1), marks=pytest.mark.slow)])
def test_kanayama_corrects_an_initial_error_at_its_designed_rate(init):
    """On a straight reference (the paper path's first line, heading 0, wr = 0) the linearized
    continuous-time error dynamics are e_x' = -kx e_x and (e_y, e_th)' = vr(t) [[0, 1], [-ky, -ktheta]]
    (e_y, e_th), with vr(t) the trajectory's speed: integrated exactly sample by sample, they must
    match the emulated law, less its zero-error run, at T = 0.01 s to 1 % of the initial error (plus
    the second-order coupling omega e_y of a heading error into e_x)."""
    T = 0.01
    ref = make_reference("paper", T)
    s, nominal = with_and_without_error(KanayamaController, "paper", T, init)
    n = int(round(20.0 / T)) + 2  # the sample at rest, then the first line
    th = s["theta0"][:n]
    dx, dy = -(s["e1"] - nominal["e1"])[:n], -(s["e2"] - nominal["e2"])[:n]
    got = np.column_stack([np.cos(th) * dx + np.sin(th) * dy, -np.sin(th) * dx + np.cos(th) * dy,
                           -(s["e3"] - nominal["e3"])[:n]])
    pred = np.empty((n, 3))
    pred[0] = -np.asarray(init)
    for k in range(n - 1):
        vr = ref.rates[k, 0]
        pred[k + 1, 0] = pred[k, 0] * math.exp(-KX * T)
        pred[k + 1, 1:] = expm(vr * T * np.array([[0.0, 1.0], [-KY, -KTHETA]])) @ pred[k, 1:]
    scale = max(abs(init[0]), abs(init[1]), 0.2 * abs(init[2]))
    tol = 0.01 * scale + (0.03 * abs(init[2]))  # e_x picks up a second-order term from a heading error
    assert np.abs(got - pred).max() < tol
    assert np.abs(pred[-1]).max() < 0.8 * np.abs(pred[0]).max()  # the error did decay


# ---------------------------------------------------------------------------------------------
# Interface, registry, bad gains, failures


@pytest.mark.parametrize("name", BASELINE_NAMES)
def test_registry_factories_describe_themselves(name):
    ctl = CONTROLLERS.create(name, 0.1)
    assert ctl.name == name and ctl.T == 0.1
    d = ctl.describe()
    assert d["controller"] == name and d["gains"]
    json.dumps(d)
    ref = make_reference("circle", 0.1)
    ctl.reset(ref, ref.poses[0])
    a = ctl.act(0, ref.poses[0])
    assert tuple(a.columns) == ctl.columns and not {"xi1", "xi2", "w1", "w2", "law"} & set(a.columns)


@pytest.mark.parametrize("make,match", [
    (lambda: EulerController(0.1, poles=(1.0, 0.5)), "poles .* in \\(0, 1\\)"),
    (lambda: EulerController(0.1, poles=(0.9, -0.2)), "poles"),
    (lambda: EulerController(0.1, poles=(0.9, float("nan"))), "poles"),
    (lambda: EulerController(0.1, poles=(0.9,)), "poles"),
    (lambda: DFLController(0.1, kp=-1.0), "kp must be a finite number > 0"),
    (lambda: DFLController(0.1, kd=float("inf")), "kd must be"),
    (lambda: DFLController(0.1, xi_min=0.0), "xi_min"),
    (lambda: KanayamaController(0.1, kx=0.0), "kx must be"),
    (lambda: KanayamaController(0.1, ky=-0.3), "ky must be"),
    (lambda: KanayamaController(0.1, ktheta=float("nan")), "ktheta must be"),
    (lambda: KanayamaController(-0.1), "T must be"),
])
def test_bad_gains_are_rejected_with_the_allowed_range(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("name", BASELINE_NAMES)
def test_non_finite_pose_is_a_control_failure_naming_the_sample(name):
    ctl = CONTROLLERS.create(name, 0.1)
    ref = make_reference("paper", 0.1)
    ctl.reset(ref, ref.poses[0])
    ctl.act(0, ref.poses[0])
    with pytest.raises(ControlFailure, match="sample 1: non-finite"):
        ctl.act(1, np.array([0.0, np.inf, 0.0]))


def test_dfl_non_finite_law_output_is_a_control_failure():
    ctl = DFLController(0.1)
    ref = make_reference("circle", 0.1)
    ctl.reset(ref, ref.poses[0])
    ctl._xi = float("inf")  # as if the integrator had run away
    with pytest.raises(ControlFailure, match="sample 2: law dfl gave non-finite"):
        ctl.act(2, ref.poses[2])


def test_reference_at_another_period_is_rejected():
    with pytest.raises(ValueError, match="reference sampled at T"):
        EulerController(0.1).reset(make_reference("circle", 0.05), np.zeros(3))


@pytest.mark.parametrize("name", ["dfl", "kanayama"])
@pytest.mark.parametrize("path", list(PATHS))
def test_held_feedforward_tracks_at_round_off_for_every_T(name, path):
    """With the sample's mean inputs as feed-forward the emulated laws are exact from zero error on
    the exact model: the first-order error of the default is the feed-forward's, not the feedback's."""
    make = {"dfl": DFLController, "kanayama": KanayamaController}[name]
    for T in (0.05, 0.1, 0.2, 0.5, 1.0):
        ref = make_reference(path, T)
        s = run(make(T, feedforward="held"), KinematicPlant(T), ref).signals
        assert np.hypot(s["e1"], s["e2"]).max() < 1e-9, T
        assert np.abs(s["e3"]).max() < 1e-9, T


def test_unknown_feedforward_is_rejected():
    with pytest.raises(ValueError, match="feedforward must be one of instantaneous, held"):
        KanayamaController(0.5, feedforward="ideal")
