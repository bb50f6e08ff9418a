"""LQR steering: a discrete-time linear-quadratic regulator on the path's lateral and heading
errors at period T (the PathTracking "LQR steering control" of PythonRobotics, after Snider,
"Automatic Steering Methods for Autonomous Automobile Path Tracking", CMU-RI-TR-09-08, 2009,
Section 4), for the unicycle, sampled and held.

Model. With e the lateral error (> 0 left of the path), e_th the heading error at the
projection, kappa the path's curvature there and the steering split as omega = v kappa + delta,
the unicycle's path errors obey, linearised about the path, e' = v e_th, e_th' = delta. A double
integrator: its exact zero-order-hold discretisation at period T, with v held over the sample, is

    x[k+1] = A x[k] + B delta[k],  x = (e, e_th),  A = [[1, v T], [0, 1]],  B = [[v T^2 / 2], [T]].

(The peer's car model has four states, (e, e', e_th, e_th'), because its input is a steering
angle; the unicycle turns at the commanded rate, and two states are its exact linearisation.)

Law. delta = -K x with K = (R + B' P B)^-1 B' P A, P the stabilising solution of the discrete
algebraic Riccati equation P = A' P A - A' P B (R + B' P B)^-1 B' P A + Q, at the speed v
commanded for this sample (the followers' speed law, `dwmr.controllers._follower`). Below v_min
the lateral error is nearly uncontrollable (at v = 0 exactly, (A, B) is not stabilisable); the
model is then taken at v_min (default 0.05 m/s, a quarter of the paper path's peak speed), where
the gain is finite and the error barely moves.

The gain is exact and in closed form (`lqr_gain`), not the peer's Riccati iteration capped at 150
steps: the speed changes every sample, so a numerical solve per sample would cost a millisecond.
Scaled by z = (e / (v T), e_th) and T delta, the model is one for every v and T, A = [[1, 1],
[0, 1]], B = (1/2, 1), with weights diag(a, q_th), a = q_e (v T)^2, on the state and rho = r / T^2
on the input. A single-input LQR's closed-loop poles p are the stable roots of its return-
difference equation, rho |alpha(z)|^2 + psi(1/z)' Q psi(z) = c |alpha_c(z)|^2 with alpha(z) =
(z - 1)^2 and psi(z) = adj(zI - A) B = ((z + 1) / 2, z - 1); in sigma = 2 - z - 1/z it is the
quadratic rho sigma^2 + (q_th - a / 4) sigma + a = 0. Each root sigma gives mu = 1 - p, the root
of mu^2 - sigma mu + sigma = 0 with |1 - mu| < 1, and the gain that places the two poles
(Ackermann's formula) is K = (mu1 mu2, mu1 + mu2 - mu1 mu2 / 2), in 1 - p, free of the
cancellation of 1 - p near p = 1 at small T. It equals scipy.linalg.solve_discrete_are's (a
Schur method) to round-off (tests/test_trackers.py).

Weights. The peer's are Q = I, R = 1 on a car of wheelbase 2.9 m (in m, rad, rad/s). Errors of
this robot matter on a scale s = 0.288 / 2.9 times smaller; Bryson's rule (weights as inverse
squared acceptable sizes) scales the lateral weight by 1 / s^2: q_e = 101 1/m^2, q_th = 1
1/rad^2, r = 1 s^2/rad^2. Continuous-time equivalent at 0.5 m/s: lateral rate
(q_e v^2 / r)^(1/4) = 2.2 rad/s, damped at 1 / sqrt(2).
"""
from __future__ import annotations

import cmath

import numpy as np

from dwmr.validation import check_positive
from dwmr.controllers._follower import K_S, PathFollower, along_track_gain
from dwmr.model.geometry import NOMINAL

PEER_WHEELBASE = 2.9  # m
Q_E = (PEER_WHEELBASE / (2 * NOMINAL.half_axle)) ** 2  # 1/m^2: 101
Q_TH = 1.0  # 1/rad^2
R_DELTA = 1.0  # s^2/rad^2
V_MIN = 0.05  # m/s


def matched_options(lam: float, T: float) -> dict:
    """Options at bandwidth lam [rad/s] (the sampling study's `matched` and `tuned` gains).

    The continuous-time LQR of e'' = v delta (states e, e_th) has the stable roots of
    r s^4 - q_th s^2 + q_e v^2 = 0; for roots -lam and -1.2 lam at the Kanayama baseline's
    nominal speed V_NOM = 0.2 m/s: r = 1, q_th = (1 + 1.44) lam^2, q_e = 1.44 lam^4 / V_NOM^2.
    The discrete LQR at period T with these weights per sample tends to it as T -> 0. Along-track:
    the pole exp(-lam T)."""
    from dwmr.controllers.kanayama import V_NOM

    return {"q_e": 1.44 * lam**4 / V_NOM**2, "q_th": 2.44 * lam**2, "r": 1.0, "k_s": along_track_gain(lam, T)}


def error_model(v: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the lateral/heading error at speed v held over T: the exact ZOH discretisation."""
    return np.array([[1.0, v * T], [0.0, 1.0]]), np.array([[0.5 * v * T * T], [T]])


def lqr_gain(v: float, T: float, q_e: float, q_th: float, r: float) -> tuple[float, float]:
    """(k_e, k_th) of the discrete LQR at speed v > 0, Q = diag(q_e, q_th), R = r: delta = -(k_e e +
    k_th e_th), in closed form (the module's docstring)."""
    a, rho = q_e * (v * T) ** 2, r / T**2
    b = q_th - a / 4
    root = cmath.sqrt(b * b - 4 * rho * a)
    big = -(b + (root if b >= 0 else -root)) / 2  # the root of larger size, without cancellation
    mu = []
    for sigma in (big / rho, a / big):  # the product of the roots is a / rho
        d = cmath.sqrt(sigma * sigma - 4 * sigma)
        larger = (sigma + d) / 2 if abs(sigma + d) >= abs(sigma - d) else (sigma - d) / 2
        smaller = sigma / larger  # the roots' product is sigma
        mu.append(larger if abs(1 - larger) < abs(1 - smaller) else smaller)  # the stable pole
    product = (mu[0] * mu[1]).real
    return product / (v * T * T), ((mu[0] + mu[1]).real - product / 2) / T


class LQRSteering(PathFollower):
    """Discrete LQR on (lateral, heading) path error, re-solved for the sample's speed."""

    name = "lqr"
    columns = (*PathFollower.columns, "k_e", "k_th")
    units = {**PathFollower.units, "k_e": "1/(m s)", "k_th": "1/s"}  # omega = v kappa - k_e e - k_th e_th
    design = "discrete LQR on the linearised path error at period T (exact DARE), ZOH; " \
             "speed: reference + k_s along-track error"

    def __init__(self, T: float, q_e: float = Q_E, q_th: float = Q_TH, r: float = R_DELTA, v_min: float = V_MIN,
                 k_s: float = K_S, feedforward: str = "held"):
        super().__init__(T, k_s=k_s, feedforward=feedforward)
        self.q_e = check_positive("q_e", q_e, "1/m^2")
        self.q_th = check_positive("q_th", q_th, "1/rad^2")
        self.r = check_positive("r", r, "s^2/rad^2")
        self.v_min = check_positive("v_min", v_min, "m/s")

    def gain(self, v: float) -> tuple[float, float]:
        """(k_e, k_th) at speed v (v >= v_min)."""
        return lqr_gain(v, self.T, self.q_e, self.q_th, self.r)

    def gains(self) -> dict:
        return {"q_e": self.q_e, "q_th": self.q_th, "r": self.r, "v_min": self.v_min}

    def steer(self, k, v, proj, e_th, pose):
        k_e, k_th = self.gain(max(v, self.v_min))
        delta = -(k_e * proj.lateral + k_th * e_th)
        return v * proj.kappa + delta, {"k_e": k_e, "k_th": k_th}

