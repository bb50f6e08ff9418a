"""`exact_drive`: exact_point on the exact model of the actuated robot, whose wheels follow the drive.

exact_point (dwmr.controllers.point) solves in closed form for the held (u1, u2) that put the
point P = p + b e(theta0) at its target at k + 1, on eq. 6: it assumes that the wheels take the
setpoint at once. On the prototype they ramp at the voltage limit for some tens of ms after every
step of more than a few hundredths of a m/s, and the angle lost there is never repaid
(dwmr.model.drive), so the robot falls behind and turns less (or more) than the design intends.
This design keeps exactly exact_point's law, P[k+1] = P_d[k+1] + z (P[k] - P_d[k]),
z = exp(-lambda T), on the model with the drive: the pose at k + 1 is
`dwmr.model.drive.hold_pose(pose[k], v[k], u[k], T)`, the wheels starting at their rim speeds v[k]
and ramping to u[k]'s. v[k] is the drive model's own state, carried from sample to sample (the
robot starts at rest: v[0] = 0); the controller measures no wheel speeds.

Solved per sample by Newton's method on the two held inputs, from exact_point's closed-form
solution (the answer when the wheels are already on the setpoint and the drive is ideal), the
Jacobian by forward differences of the model (step H_INPUT): the point's position at k + 1 is
within TOL_M of its target, or the sample is a ControlFailure saying why (no convergence in
MAX_ITERATIONS; a singular Jacobian: a target so far that a wheel would ramp at the voltage limit
for the whole hold whatever its setpoint, as from rest at T = 0.05 s with the point 5 cm off).
The point's position at k + 1 is continuous and piecewise smooth in the inputs (a ramp's lost
travel grows as the square of the step, the lead is smooth), so Newton converges in a few
iterations (the `iterations` column).

With an instantaneous drive (`drive=DriveParams.instantaneous()`, infinite accelerations) the model
is eq. 6 and the closed-form start is the solution: the design is exact_point's, to round-off (no
Newton step is taken when the start meets TOL_M; tested). Its exactness is the model's: on a plant
that is the drive model, the point's error obeys e_P[k+1] = z e_P[k] to TOL_M (tested); on the
MuJoCo robot what remains is the model's misfit (docs: The drive).

Options: b, lam as exact_point's; drive: the drive model's fields (a table; missing ones at their
defaults, the nominal robot's identified drive), or given by `dwmr run --calibration` from a
calibration file's [drive] table.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers._common import check_k, read_pose
from dwmr.controllers.base import Action, ControlFailure
from dwmr.controllers.point import ExactPoint, point_inputs
from dwmr.model.drive import DriveParams, hold_pose
from dwmr.model.geometry import NOMINAL
from dwmr.model.references import Reference

TOL_M = 1e-10  # m: the point's miss at k + 1 that ends the iteration
MAX_ITERATIONS = 30
H_INPUT = 1e-7  # m/s and rad/s: the forward-difference step of the Jacobian


class ExactDrive(ExactPoint):
    """exact_point on the model with the identified drive: e_P[k+1] = exp(-lambda T) e_P[k] on it."""

    name = "exact_drive"
    columns = ("eP1", "eP2", "iterations")
    units = {"eP1": "m", "eP2": "m", "iterations": ""}

    def __init__(self, T: float, b: float = 0.1, lam: float = 1.0, drive: dict | None = None):
        super().__init__(T, b, lam)
        self.drive = DriveParams() if drive is None else DriveParams.from_mapping(drive, "controller option drive")
        self.half_axle = NOMINAL.half_axle  # the controller's nominal l, as the inner loop's setpoints

    def describe(self) -> dict:
        return {**super().describe(), "drive": self.drive.as_dict(), "half_axle_m": self.half_axle}

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        super().reset(reference, pose)
        self._v = (0.0, 0.0)  # the robot starts at rest

    def point_after(self, pose: tuple[float, float, float], u: tuple[float, float]) -> tuple[np.ndarray, tuple]:
        """The point's position at k + 1 under the held u, and the rim speeds then."""
        (x, y, th), v = hold_pose(pose, self._v, u, self.T, self.drive, self.half_axle)
        return np.array([x + self.b * math.cos(th), y + self.b * math.sin(th)]), v

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x1, x2, th = read_pose(k, pose)
        ex, ey, gx, gy = self.target(k, x1, x2, th)
        goal = np.array([x1 + gx, x2 + gy])
        start = (x1, x2, th)
        u = np.array(point_inputs(k, gx, gy, th, self.b, self.T))
        for iterations in range(MAX_ITERATIONS + 1):
            P, v = self.point_after(start, tuple(u))
            miss = P - goal
            if not np.all(np.isfinite(miss)):
                raise ControlFailure(k, f"the drive model gave a non-finite pose for (u1, u2) = "
                                        f"{tuple(float(x) for x in u)}")
            if math.hypot(*miss) <= TOL_M:
                break
            if iterations == MAX_ITERATIONS:
                raise ControlFailure(k, f"Newton on the drive model did not converge in {MAX_ITERATIONS} "
                                        f"iterations (miss {math.hypot(*miss):.3g} m)")
            J = np.column_stack([(self.point_after(start, tuple(u + H_INPUT * e))[0] - P) / H_INPUT
                                 for e in np.eye(2)])
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            if not (math.isfinite(det) and abs(det) > 1e-12 * np.abs(J).max() ** 2):
                raise ControlFailure(k, f"the point's target is beyond the drive's reach in one hold: at (u1, u2) = "
                                        f"{tuple(float(x) for x in u)} a wheel ramps at the voltage limit the whole "
                                        "hold, whatever its setpoint (singular Jacobian)")
            u = u - np.linalg.solve(J, miss)
        self._v = v
        return Action(u1=float(u[0]), u2=float(u[1]), columns={"eP1": ex, "eP2": ey, "iterations": iterations})
