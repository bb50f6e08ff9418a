"""Posture reconstruction from encoder increments, as on the prototype.

Each increment (d_right, d_left counts) is turned into wheel-angle increments with the nominal
encoder resolution, then into an arc with the controller's r and l:
    ds = r (dphi_r + dphi_l) / 2,   dtheta = r (dphi_r - dphi_l) / (2 l)
and the pose is advanced by the exact discrete model (eq. 5) for that arc:
    x += ds * sin(dtheta/2) / (dtheta/2) * cos(theta + dtheta/2)   (likewise sin for y)
    theta += dtheta
An arc is exact for an increment travelled at constant (u1, u2). dtheta is computed from integer
counts, so dtheta == 0 exactly when d_right == d_left (a straight increment): that is the only
branch, and it is exact, not a tolerance (NOTES.md, psi near zero).
"""
from __future__ import annotations

import math


class Odometry:
    def __init__(self, wheel_radius: float, half_axle: float, counts_per_wheel_rad: float):
        self.ks = 0.5 * wheel_radius / counts_per_wheel_rad  # m of ds per count of (dr + dl)
        self.kth = 0.5 * wheel_radius / (half_axle * counts_per_wheel_rad)  # rad per count of (dr - dl)
        self.x = self.y = self.theta = 0.0

    def reset(self, x: float, y: float, theta: float) -> None:
        self.x, self.y, self.theta = float(x), float(y), float(theta)

    def update(self, d_right: int, d_left: int) -> None:
        ds = self.ks * (d_right + d_left)
        diff = d_right - d_left
        if diff == 0:
            self.x += ds * math.cos(self.theta)
            self.y += ds * math.sin(self.theta)
            return
        dth = self.kth * diff
        h = 0.5 * dth
        chord = ds * math.sin(h) / h
        g = self.theta + h
        self.x += chord * math.cos(g)
        self.y += chord * math.sin(g)
        self.theta += dth

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.theta
