"""Dynamic feedback linearization of the unicycle (Oriolo, De Luca, Vendittelli, IEEE TCST 10(6),
2002), emulated digitally.

Continuous-time design. With the flat output (x1, x2) and an integrator on the forward speed,
u1 = xi, xi_dot = a, eq. 1 gives

    (x1'', x2'') = [[cos th, -xi sin th], [sin th, xi cos th]] (a, omega)

whose matrix has determinant xi: invertible for xi != 0. With the PD plus feed-forward

    v = yd'' + kp (yd - y) + kd (yd' - y'),   y' = xi (cos th, sin th),

the law a = v1 cos th + v2 sin th, omega = (v2 cos th - v1 sin th) / xi makes each position error
obey e'' + kd e' + kp e = 0. Gains: roots at the paper's dominant e2 rates mapped to continuous
time (s = ln z / T_paper, z = 0.95, 0.94, T_paper = 0.5 s): -0.1026 and -0.1238 rad/s, so
kp = 0.1026 * 0.1238 = 0.0127 1/s^2 and kd = 0.1026 + 0.1238 = 0.2263 1/s.

Digital emulation. Every T the law is evaluated from the measured pose; (u1, u2) = (xi, omega) is
held by the zero-order hold, and the integrator advances by forward Euler, xi += T a. The
reference enters as a continuous-time law reads it, at the sample instant (Reference.rates): at
t = kT the desired position is poses[k], the desired velocity vd (cos thd, sin thd), and the
desired acceleration vd_dot (cos thd, sin thd) + vd wd (-sin thd, cos thd), with (vd, wd, vd_dot)
the trajectory's at kT (feedforward="instantaneous", the default). At zero error the law returns
these instantaneous values, not the held inputs that would carry the robot along the exact
model's arc to the next sample: the sampling shows as an error that grows with T. With
feedforward="held", (vd, wd) are the sample's mean inputs (u1d, u2d)[k] and vd_dot is
(u1d[k+1] - u1d[k]) / T, which brings the integrator to the next held speed in one sample: at
zero error the law returns the held inputs and tracks exactly at every T.

Singularity at xi = 0 (Oriolo et al. discuss it: the unicycle cannot be steered by this law when
it does not roll; the paper's robot starts every segment at rest). Here xi starts at 0 with the
robot at rest, and while |xi| < xi_min (default 1e-3 m/s) the law switches to a different one for
the angular velocity, omega = wd (the reference's, no feedback), while a is still the DFL
value (it needs no division): the PD drives the speed off zero, then the full law takes over.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers._common import RATES, T_PAPER, check_feedforward, check_k, check_output, \
    check_reference, feedforward_rates, read_pose
from dwmr.validation import check_positive
from dwmr.controllers.base import Action
from dwmr.model.kinematics import check_period
from dwmr.model.references import Reference

KP = RATES[0] * RATES[1]  # 1/s^2
KD = RATES[0] + RATES[1]  # 1/s


class DFLController:
    """Oriolo-De Luca-Vendittelli DFL (PD + feed-forward on the position, integrator on u1), sampled."""

    name = "dfl"
    columns = ("accel",)  # m/s^2: the input a of the integrator on the forward speed
    units = {"accel": "m/s^2"}

    def __init__(self, T: float, kp: float = KP, kd: float = KD, xi_min: float = 1e-3,
                 feedforward: str = "instantaneous"):
        self.T = check_period(T)
        self.feedforward = check_feedforward(feedforward)
        self.kp = check_positive("kp", kp, "1/s^2")
        self.kd = check_positive("kd", kd, "1/s")
        self.xi_min = check_positive("xi_min", xi_min, "m/s")

    def describe(self) -> dict:
        disc = self.kd**2 - 4 * self.kp
        roots = sorted([(-self.kd - math.sqrt(disc)) / 2, (-self.kd + math.sqrt(disc)) / 2]) if disc >= 0 else None
        return {
            "controller": self.name,
            "gains": {"kp": self.kp, "kd": self.kd},
            "feedforward": self.feedforward,
            "continuous_roots_rad_s": roots,
            "xi_min_m_s": self.xi_min,
            "design": "continuous-time DFL (Oriolo et al. 2002), ZOH emulation, Euler integrator",
            "tuned_to": f"paper e2 poles (0.95, 0.94) at T = {T_PAPER} s",
        }

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        self._ref = reference.poses.tolist()
        self._rates = feedforward_rates(reference, self.feedforward).tolist()
        self._last = reference.last
        self._xi = 0.0  # at rest before k = 0

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x1, x2, th = read_pose(k, pose)
        T, xi, kp, kd = self.T, self._xi, self.kp, self.kd
        xd, yd, thd = self._ref[k]
        vd, wd, ad = self._rates[k]
        cd, sd = math.cos(thd), math.sin(thd)
        c, s = math.cos(th), math.sin(th)
        v1 = ad * cd - vd * wd * sd + kp * (xd - x1) + kd * (vd * cd - xi * c)
        v2 = ad * sd + vd * wd * cd + kp * (yd - x2) + kd * (vd * sd - xi * s)
        a = v1 * c + v2 * s
        omega = (v2 * c - v1 * s) / xi if abs(xi) >= self.xi_min else wd
        check_output(k, self.name, w1=a, w2=omega)
        self._xi = xi + T * a
        return Action(u1=xi, u2=omega, columns={"accel": a})
