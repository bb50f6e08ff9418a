"""Rear-wheel position feedback (Samson, "Path following and time-varying feedback stabilization
of a wheeled mobile robot", ICARCV 1992; in the form of Paden et al., IEEE T-IV 1(1), 2016,
Section V.B), for the unicycle, sampled and held.

Law. With e the signed lateral distance from the path (> 0 to its left), e_th = theta - theta_p
the heading error against the tangent at the projection and kappa the path's curvature there,

    omega = v kappa cos(e_th) / (1 - kappa e) - k_th |v| e_th - k_e v (sin(e_th) / e_th) e.

In continuous time e' = v sin(e_th) and e_th' = omega - v kappa cos(e_th) / (1 - kappa e), so
V = e^2 / 2 + e_th^2 / (2 k_e) decreases: V' = -(k_th / k_e) |v| e_th^2 <= 0 (and by
LaSalle e, e_th -> 0 while v stays away from 0). Linearised on a straight path,
e'' + k_th v e' + k_e v^2 e = 0. The law is singular at 1 - kappa e = 0 (the robot at the
path's centre of curvature): a clear failure there. v is the followers' speed law
(`dwmr.controllers._follower`); kappa is held with omega over the sample, so on a path whose
curvature changes fast this follower lags it by up to a sample.

Gains. The peer implementation (PythonRobotics' PathTracking/rear_wheel_feedback) has
KTH = 1.0 1/m and KE = 0.5 1/m^2 on a car of wheelbase 2.9 m. Scaled by lengths with the ratio
of this robot's axle to that wheelbase, s = 0.288 / 2.9: k_th = 1.0 / s = 10.1 1/m and
k_e = 0.5 / s^2 = 50.7 1/m^2 would ask for lateral rates of 3.6 rad/s at 0.5 m/s, more than a
sample of 0.5 s can hold (v T = 0.25 m against the 0.14 m length scale). The defaults instead
keep the peer's damping (zeta = k_th / (2 sqrt(k_e)) = 0.707) and scale its length scale
1 / sqrt(k_e) = 1.41 m by sqrt(s): 0.446 m, between the robot and the paths' radii (0.5-1.5 m):
k_e = 5.03 1/m^2 and k_th = 3.17 1/m, lateral natural rate sqrt(k_e) v = 1.1 rad/s at 0.5 m/s.
"""
from __future__ import annotations

import math

from dwmr.validation import check_positive
from dwmr.controllers._follower import K_S, PathFollower, along_track_gain
from dwmr.controllers.base import ControlFailure
from dwmr.model.geometry import NOMINAL

PEER_WHEELBASE = 2.9  # m
SCALE = 2 * NOMINAL.half_axle / PEER_WHEELBASE
K_E = 0.5 / SCALE  # 1/m^2: the length scale 1/sqrt(KE) times sqrt(SCALE)
K_TH = 1.0 / math.sqrt(SCALE)  # 1/m: zeta = KTH / (2 sqrt(KE)) kept


def matched_options(lam: float, T: float) -> dict:
    """Options at bandwidth lam [rad/s] (the sampling study's `matched` and `tuned` gains): the
    linearised lateral loop e'' + k_th v e' + k_e v^2 e = 0 with roots (lam, 1.2 lam) at the
    Kanayama baseline's nominal speed V_NOM = 0.2 m/s (k_th = 2.2 lam / V_NOM, k_e = 1.2 lam^2 /
    V_NOM^2, the same map as Kanayama's), and the along-track pole at exp(-lam T)."""
    from dwmr.controllers.kanayama import V_NOM

    return {"k_th": 2.2 * lam / V_NOM, "k_e": 1.2 * lam**2 / V_NOM**2, "k_s": along_track_gain(lam, T)}


class RearWheelFeedback(PathFollower):
    """Samson's rear-wheel (axle-centre) feedback on the path's lateral and heading errors."""

    name = "rear_wheel"
    columns = (*PathFollower.columns, "lyapunov")
    units = {**PathFollower.units, "lyapunov": "m^2"}  # V = e^2 / 2 + e_th^2 / (2 k_e), k_e in 1/m^2
    design = "rear-wheel feedback (Samson 1992; Paden et al. 2016), ZOH; speed: reference + k_s along-track error"

    def __init__(self, T: float, k_th: float = K_TH, k_e: float = K_E, k_s: float = K_S,
                 feedforward: str = "held"):
        super().__init__(T, k_s=k_s, feedforward=feedforward)
        self.k_th = check_positive("k_th", k_th, "1/m")
        self.k_e = check_positive("k_e", k_e, "1/m^2")

    def gains(self) -> dict:
        return {"k_th": self.k_th, "k_e": self.k_e}

    def lyapunov(self, e: float, e_th: float) -> float:
        """V = e^2 / 2 + e_th^2 / (2 k_e)."""
        return 0.5 * e * e + 0.5 * e_th * e_th / self.k_e

    def steer(self, k, v, proj, e_th, pose):
        e, kappa = proj.lateral, proj.kappa
        den = 1.0 - kappa * e
        if den <= 1e-9:
            raise ControlFailure(k, f"law {self.name} is singular: 1 - kappa e = {den:.3g} (the robot at the "
                                    f"path's centre of curvature, kappa = {kappa:.4g} 1/m, e = {e:.4g} m)")
        sinc = math.sin(e_th) / e_th if e_th != 0.0 else 1.0
        omega = v * kappa * math.cos(e_th) / den - self.k_th * abs(v) * e_th - self.k_e * v * sinc * e
        return omega, {"lyapunov": self.lyapunov(e, e_th)}
