"""Kanayama, Kimura, Miyazaki, Noguchi (ICRA 1990), "A stable tracking control method for an
autonomous mobile robot", emulated digitally.

Continuous-time law. With the error in the robot frame,

    (e_x, e_y) = R(-th) (xd - x1, yd - x2),   e_th = thd - th,

    v = vr cos e_th + kx e_x,    omega = wr + vr (ky e_y + ktheta sin e_th),

V = (e_x^2 + e_y^2) / 2 + (1 - cos e_th) / ky is a Lyapunov function (Kanayama et al.) for
vr > 0, kx, ky, ktheta > 0. Linearized on a straight reference at constant speed vr,
e_x' = -kx e_x and e_y'' + vr ktheta e_y' + vr^2 ky e_y = 0.

Gains: the paper's dominant e2 rates in continuous time (s = ln z / T_paper, z = 0.95, 0.94,
T_paper = 0.5 s): lambda = 0.1026, 0.1238 rad/s. kx = 0.1026 1/s (the slower one, for the
longitudinal error), and the lateral polynomial has both roots at a nominal speed
v_nom = 0.2 m/s (the paper path's peak line speed): ktheta = (l1 + l2) / v_nom = 1.131 1/m,
ky = l1 l2 / v_nom^2 = 0.3175 1/m^2. The lateral rates scale with vr: at 0.45-0.5 m/s (the
circle and figure-eight peaks) they are 2.3-2.5 times faster, at the ends of every segment slower.

Digital emulation. Every T the law is evaluated from the measured pose and held by the zero-order
hold, with the pose poses[k] and, as feed-forward (vr, wr), either (feedforward="instantaneous",
the default) the continuous trajectory's velocities at t = kT, or (feedforward="held") the
sample's mean inputs (u1d, u2d)[k]. At zero error the law returns its feed-forward: the
instantaneous velocities are not the held inputs that carry the robot along the exact model's
arc to the next sample, so the sampling shows as an error that grows with T; the held ones are,
and the emulated law then tracks exactly at every T (tests/test_baselines.py). No singularity: the law is
defined everywhere (at vr = 0 only the longitudinal correction acts).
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

V_NOM = 0.2  # m/s
KX = RATES[0]  # 1/s
KTHETA = (RATES[0] + RATES[1]) / V_NOM  # 1/m
KY = RATES[0] * RATES[1] / V_NOM**2  # 1/m^2


class KanayamaController:
    """Kanayama et al. 1990 tracking law, sampled and held."""

    name = "kanayama"
    columns = ("e_x", "e_y", "e_theta")  # the reference minus the pose, in the robot frame (m, m, rad)
    units = {"e_x": "m", "e_y": "m", "e_theta": "rad"}

    def __init__(self, T: float, kx: float = KX, ky: float = KY, ktheta: float = KTHETA,
                 feedforward: str = "instantaneous"):
        self.T = check_period(T)
        self.feedforward = check_feedforward(feedforward)
        self.kx = check_positive("kx", kx, "1/s")
        self.ky = check_positive("ky", ky, "1/m^2")
        self.ktheta = check_positive("ktheta", ktheta, "1/m")

    def describe(self) -> dict:
        return {
            "controller": self.name,
            "gains": {"kx": self.kx, "ky": self.ky, "ktheta": self.ktheta},
            "feedforward": self.feedforward,
            "v_nom_m_s": V_NOM,
            "design": "continuous-time Kanayama et al. 1990, ZOH emulation",
            "tuned_to": f"paper e2 poles (0.95, 0.94) at T = {T_PAPER} s, lateral at v_nom",
        }

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        self._ref = reference.poses.tolist()
        self._rates = feedforward_rates(reference, self.feedforward)[:, :2].tolist()
        self._last = reference.last

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x1, x2, th = read_pose(k, pose)
        xd, yd, thd = self._ref[k]
        vr, wr = self._rates[k]
        c, s = math.cos(th), math.sin(th)
        dx, dy = xd - x1, yd - x2
        ex, ey, eth = c * dx + s * dy, -s * dx + c * dy, thd - th
        v = vr * math.cos(eth) + self.kx * ex
        omega = wr + vr * (self.ky * ey + self.ktheta * math.sin(eth))
        check_output(k, self.name, w1=v, w2=omega)
        return Action(u1=v, u2=omega, columns={"e_x": ex, "e_y": ey, "e_theta": eth})
