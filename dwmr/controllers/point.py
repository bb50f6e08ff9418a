"""An exact-discrete design on an off-axis point (`exact_point`): relative degree 1, solved per sample.

Output: the point P = p + b e(theta0) at a distance b ahead of the axle's centre p, with
e(a) = (cos a, sin a). Under the zero-order hold the exact model (eqs. 5-6) moves the robot by
2 psi(u2) u1 e(theta0 + phi) with phi = T u2 / 2, and turns it by 2 phi, so

    P[k+1] = p + 2 psi(u2) u1 e(theta0 + phi) + b e(theta0 + 2 phi):

both inputs act within one sample (relative degree 1 in each, no dynamic extension). The law
asks for P[k+1] = P_d[k+1] + z (P[k] - P_d[k]), z = exp(-lambda T), with P_d = p_d + b e(theta0_d)
from the reference poses. Write the needed move d = P_target - p in the robot's frame,
(dx, dy) = R(-theta0) d. Its component normal to e(theta0 + phi) must be that of the b-term,
-dx sin phi + dy cos phi = b sin phi, so

    phi = atan2(dy, b + dx),   u2 = 2 phi / T,
    u1 = (dx cos phi + dy sin phi - b cos phi) / (2 psi(u2))           (the component along it),

in closed form: no iteration and no singular manifold in reach (psi(u2) = 0 needs phi = pi, a
target straight behind the robot beyond b; that is a ControlFailure).

Exactness. On the exact model the point's error obeys e_P[k+1] = z e_P[k] exactly, from any
error and at every T. From zero error the command is the reference input: with
theta0 = theta0_d[k] and the reference's (u1d, u2d), (dx, dy) = A (cos phi_d, sin phi_d) +
b (cos 2 phi_d, sin 2 phi_d), A = 2 psi(u2d) u1d, and dy / (b + dx) = tan phi_d since
b (1 + cos 2 phi_d, sin 2 phi_d) = 2 b cos phi_d (cos phi_d, sin phi_d); atan2 returns phi_d
whenever A + 2 b cos phi_d > 0 (forward motion, |T u2d| < pi). So the error stays at round-off
(tested on every path and T). The design reads only positions relative to the robot and
headings: it is invariant under translations and rotations of the path and robot together.

What is not governed: the heading is the zero dynamics. The position error is
|p - p_d| <= |e_P| + b |theta0 - theta0_d|; when the reference moves forwards the heading error
decays (the point drags the axle behind it, about at rate u1d / b), at rest it stays. With
b = 0.1 m and lambda = 1 rad/s the transient from (0.05 m, -0.05 m, 0.1 rad) stays within 0.1 % of
the initial position error on the kinematic plant on every path and T of the sampling study
(tested; the robot turns towards the path, heading errors up to 0.6 rad).
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers._common import check_k, check_reference, read_pose
from dwmr.validation import check_positive
from dwmr.controllers.base import Action, ControlFailure
from dwmr.model.kinematics import check_period, psi
from dwmr.model.references import Reference


class ExactPoint:
    """Exact-discrete tracking of the point b ahead of the axle, error e_P[k+1] = exp(-lambda T) e_P[k]."""

    name = "exact_point"
    columns = ("eP1", "eP2")  # the point's error P - P_d at sample k, m
    units = {"eP1": "m", "eP2": "m"}

    def __init__(self, T: float, b: float = 0.1, lam: float = 1.0):
        self.T = check_period(T)
        self.b = check_positive("b", b, "m")
        self.lam = check_positive("lam", lam, "rad/s")
        self.z = math.exp(-self.lam * self.T)

    def describe(self) -> dict:
        return {"controller": self.name, "b_m": self.b, "lambda_rad_s": self.lam, "pole": self.z}

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        b = self.b
        th = reference.poses[:, 2]
        self._P = (reference.poses[:, :2] + b * np.column_stack([np.cos(th), np.sin(th)])).tolist()
        self._last = reference.last

    def target(self, k: int, x1: float, x2: float, th: float) -> tuple[float, float, float, float]:
        """The point's error (ex, ey) at k and the move P_target - p it needs (world frame)."""
        b, z = self.b, self.z
        (pdx, pdy), (nx, ny) = self._P[k], self._P[k + 1]
        ex, ey = x1 + b * math.cos(th) - pdx, x2 + b * math.sin(th) - pdy
        return ex, ey, nx + z * ex - x1, ny + z * ey - x2

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x1, x2, th = read_pose(k, pose)
        ex, ey, gx, gy = self.target(k, x1, x2, th)
        u1, u2 = point_inputs(k, gx, gy, th, self.b, self.T)
        return Action(u1=u1, u2=u2, columns={"eP1": ex, "eP2": ey})


def point_inputs(k: int, gx: float, gy: float, th: float, b: float, T: float) -> tuple[float, float]:
    """The held (u1, u2) that move the point b ahead of the axle by (gx, gy) (world frame) under
    eq. 6, from heading th: the closed form of the module docstring."""
    c, s = math.cos(th), math.sin(th)
    dx, dy = c * gx + s * gy, -s * gx + c * gy
    phi = math.atan2(dy, b + dx)
    u2 = 2.0 * phi / T
    two_psi = 2.0 * float(psi(u2, T))
    if two_psi <= 0.0:
        raise ControlFailure(k, f"the point's target lies straight behind the robot (phi = {phi:.6g} rad): psi(u2) = 0")
    u1 = (dx * math.cos(phi) + dy * math.sin(phi) - b * math.cos(phi)) / two_psi
    return u1, u2
