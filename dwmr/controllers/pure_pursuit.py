"""Pure pursuit (Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm",
CMU-RI-TR-92-01, 1992; Amidi 1990), for the unicycle, sampled and held.

Law. The goal point g is the first point of the path, ahead of the robot's projection, at the
look-ahead distance L_d = k v + L_fc from the robot (Coulter's "intersection of the path with a
circle of radius L_d about the vehicle"; at the path's end, the end point). With g = (x_g, y_g)
in the robot's frame (x forward, y left), the circular arc that starts at the robot, tangent to
its heading, and passes through g has curvature

    kappa = 2 y_g / (x_g^2 + y_g^2),

and pure pursuit drives along it: omega = v kappa. v is the followers' speed law
(`dwmr.controllers._follower`). The look-ahead grows with the commanded speed v of this sample.

Linearised on a straight path at speed v (lateral error e, heading error e_th, y_g = -e - L_d e_th
to first order): e' = v e_th, e_th' = -2 v (e + L_d e_th) / L_d^2, i.e.
e'' + (2 v / L_d) e' + (2 v^2 / L_d^2) e = 0: natural rate sqrt(2) v / L_d, damping 1 / sqrt(2).
On a circle of radius R the distance-based goal point gives no steady-state offset (the robot's
circle through g tangent to its heading is the path's own).

Gains. The peer implementation users start from (PythonRobotics' PathTracking/pure_pursuit) has
L_fc = 2.0 m and k = 0.1 s on a car of wheelbase 2.9 m. Lengths scale with the robot: by the
ratio of this robot's axle (2l = 0.288 m) to that wheelbase, L_fc = 2.0 * 0.288 / 2.9 = 0.199 m;
k is a time and stays 0.1 s. (Unscaled, L_fc = 2 m is four times the circle's radius: the goal
point reaches the path's end and the robot cuts across.)
"""
from __future__ import annotations

import math

from dwmr.validation import check_positive
from dwmr.controllers._follower import K_S, PathFollower, along_track_gain
from dwmr.controllers._path import Projection
from dwmr.model.geometry import NOMINAL

PEER_WHEELBASE = 2.9  # m
L_FC = 2.0 * (2 * NOMINAL.half_axle) / PEER_WHEELBASE  # m: 0.199
K_LOOKAHEAD = 0.1  # s
BISECTIONS = 52  # halvings of an arc: to round-off in its fraction


def matched_options(lam: float, T: float) -> dict:
    """Options at bandwidth lam [rad/s] (the sampling study's `matched` and `tuned` gains).

    Lateral: the linearised loop's natural rate sqrt(2) v / L_d is set to that of roots
    (lam, 1.2 lam), sqrt(1.2) lam, at the nominal speed V_NOM = 0.2 m/s of the Kanayama baseline
    (pure pursuit's damping is fixed at 1 / sqrt(2)): L_d(V_NOM) = sqrt(2 / 1.2) V_NOM / lam, with
    k kept and L_fc = L_d(V_NOM) - k V_NOM. Along-track: the pole exp(-lam T)."""
    from dwmr.controllers.kanayama import V_NOM

    lookahead = math.sqrt(2 / 1.2) * V_NOM / lam
    return {"k": K_LOOKAHEAD, "Lfc": lookahead - K_LOOKAHEAD * V_NOM, "k_s": along_track_gain(lam, T)}


class PurePursuit(PathFollower):
    """Pure pursuit with a speed-dependent look-ahead, L_d = k v + L_fc."""

    name = "pure_pursuit"
    columns = (*PathFollower.columns, "lookahead", "goal_x", "goal_y", "curvature_cmd")
    units = {**PathFollower.units, "lookahead": "m", "goal_x": "m", "goal_y": "m", "curvature_cmd": "1/m"}
    design = "pure pursuit (Coulter 1992), ZOH; speed: reference + k_s along-track error"

    def __init__(self, T: float, k: float = K_LOOKAHEAD, Lfc: float = L_FC, k_s: float = K_S,
                 feedforward: str = "held"):
        super().__init__(T, k_s=k_s, feedforward=feedforward)
        self.k = check_positive("k", k, "s")
        self.Lfc = check_positive("Lfc", Lfc, "m")

    def gains(self) -> dict:
        return {"k": self.k, "Lfc": self.Lfc}

    def goal(self, proj: Projection, x: float, y: float, lookahead: float) -> tuple[float, float]:
        """The first path point ahead of the projection at distance `lookahead` from (x, y), or the end."""
        path = self.path

        def dist(j: int, sigma: float) -> float:
            px, py, _ = path.point(j, sigma)
            return math.hypot(px - x, py - y)

        j, lo = proj.segment, self._sigma(proj)
        last = len(path.s) - 2
        while j <= last:
            if dist(j, 1.0) >= lookahead:
                if dist(j, lo) >= lookahead:  # already beyond (the robot is off the path by > L_d)
                    return path.point(j, lo)[:2]
                hi = 1.0
                for _ in range(BISECTIONS):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if dist(j, mid) < lookahead else (lo, mid)
                return path.point(j, hi)[:2]
            j, lo = j + 1, 0.0
        return path.point(last, 1.0)[:2]

    def _sigma(self, proj: Projection) -> float:
        L = self.path.s[proj.segment + 1] - self.path.s[proj.segment]
        return 0.0 if L <= 0 else min(max((proj.s - self.path.s[proj.segment]) / L, 0.0), 1.0)

    def steer(self, k, v, proj, e_th, pose):
        x, y, th = pose
        lookahead = self.k * v + self.Lfc
        gx, gy = self.goal(proj, x, y, lookahead)
        c, s = math.cos(th), math.sin(th)
        xg, yg = c * (gx - x) + s * (gy - y), -s * (gx - x) + c * (gy - y)
        d2 = xg * xg + yg * yg
        kappa = 2 * yg / d2 if d2 > 0 else 0.0
        return v * kappa, {"lookahead": lookahead, "goal_x": gx, "goal_y": gy, "curvature_cmd": kappa}
