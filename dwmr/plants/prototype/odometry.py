"""Posture reconstruction from encoder increments, as on the prototype.

Each increment (d_right, d_left counts) is turned into wheel-angle increments with the nominal
encoder resolution, then into an arc with the odometry's radii r_R, r_L and separation b = 2 l
(the controller's nominal r, r, 2 l unless calibrated, dwmr.model.calibration):
    ds = (r_R dphi_r + r_L dphi_l) / 2,   dtheta = (r_R dphi_r - r_L dphi_l) / b
written with the mean radius and the half difference, r_R = rm + dr, r_L = rm - dr, as
    ds = rm (dphi_r + dphi_l) / 2 + dr (dphi_r - dphi_l) / 2,
    dtheta = rm (dphi_r - dphi_l) / b + dr (dphi_r + dphi_l) / b,
so that with equal radii (dr = 0) every operation is the uncalibrated one, bit for bit. The pose
is advanced by the exact discrete model (eq. 5) for that arc:
    x += ds * sin(dtheta/2) / (dtheta/2) * cos(theta + dtheta/2)   (likewise sin for y)
    theta += dtheta
An arc is exact for an increment travelled at constant (u1, u2). With equal radii dtheta is
computed from integer counts, so it is 0 exactly when d_right == d_left (a straight increment):
the branch on dtheta == 0 is exact, not a tolerance (docs/paper/errata.md, psi near zero).
"""
from __future__ import annotations

import math


def odometry_scales(radius_right: float, radius_left: float, separation: float,
                    counts_per_wheel_rad: float) -> tuple[float, float, float, float]:
    """(ks, ksd, kth, kthd): m of ds per count of (dr + dl) and of (dr - dl), rad of dtheta per
    count of (dr - dl) and of (dr + dl)."""
    rm, rd, l = 0.5 * (radius_right + radius_left), 0.5 * (radius_right - radius_left), 0.5 * separation
    cpw = counts_per_wheel_rad
    return 0.5 * rm / cpw, 0.5 * rd / cpw, 0.5 * rm / (l * cpw), 0.5 * rd / (l * cpw)


class Odometry:
    def __init__(self, radius_right: float, radius_left: float, separation: float, counts_per_wheel_rad: float):
        self.ks, self.ksd, self.kth, self.kthd = odometry_scales(radius_right, radius_left, separation,
                                                                 counts_per_wheel_rad)
        self.x = self.y = self.theta = 0.0

    def reset(self, x: float, y: float, theta: float) -> None:
        self.x, self.y, self.theta = float(x), float(y), float(theta)

    def update(self, d_right: int, d_left: int) -> None:
        total, diff = d_right + d_left, d_right - d_left
        ds = self.ks * total + self.ksd * diff
        dth = self.kth * diff + self.kthd * total
        if dth == 0:
            self.x += ds * math.cos(self.theta)
            self.y += ds * math.sin(self.theta)
            return
        h = 0.5 * dth
        chord = ds * math.sin(h) / h
        g = self.theta + h
        self.x += chord * math.cos(g)
        self.y += chord * math.sin(g)
        self.theta += dth

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.theta
