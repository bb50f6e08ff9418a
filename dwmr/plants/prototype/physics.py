"""One simulated robot: the compiled scene, its settling, its named addresses and health checks.

`RobotPhysics` owns the raw `mujoco.MjModel`/`MjData` that the inner-loop kernel steps. It
compiles the scene and lets the robot come to rest to learn its resting height and pitch once per
(robot parameters, scene-editing faults) (both cached), places it at a pose, and names the addresses
the hot loop and the benchmarks use (`wheel_qpos`, `motor_ctrl`). After a hold it checks what
the loop itself does not: MuJoCo's warnings (it resets a diverged state silently), non-finite
states, and a robot leaving the floor.
"""
from __future__ import annotations

import copy
import functools
import math

import mujoco
import numpy as np

from dwmr.plants.base import PlantFailure
from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.model import ModelParams, build_mjcf, load_scene

# Leaving the floor: the axle centre rises this much above its resting height, or the chassis
# tilts this much (at 0.05 rad the castors, 0.30 m ahead of the axle, are 15 mm up). In normal
# driving the axle height varies by micrometres (contact penetration ~0.1 mm).
LIFT_LIMIT = 0.005  # m
TILT_LIMIT = 0.05  # rad
COS_TILT_LIMIT = math.cos(TILT_LIMIT)

SETTLE_TIME = 1.0  # s of settling at construction to find the resting height and pitch

_BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                 mujoco.mjtWarning.mjWARN_BADQVEL)
# their slots in MjData.warning.number, adjacent (3, 4, 5): one slice of the counters a hold
_BAD_SLOTS = slice(min(map(int, _BAD_WARNINGS)), max(map(int, _BAD_WARNINGS)) + 1)
if _BAD_SLOTS.stop - _BAD_SLOTS.start != len(_BAD_WARNINGS):
    raise RuntimeError(f"MuJoCo's warnings {[w.name for w in _BAD_WARNINGS]} are no longer adjacent")
all_of, highest = np.logical_and.reduce, np.maximum.reduce


@functools.lru_cache(maxsize=32)
def compiled(params: ModelParams, scene_faults: Faults) -> mujoco.MjModel:
    """The scene with `params` and the faults that edit it (castors, slip patch), compiled.

    Cached: a sweep builds the same robot for run after run, and dm_control.mjcf plus the compiler
    take about 0.1 s, a tenth of a paper run. Callers that write to the model must copy it. The
    nominal robot in the nominal scene is models/dwmr.xml as written, compiled from the file
    without dm_control (whose import alone takes about 0.1 s more): the tree `build_mjcf` makes
    of it compiles to the same model, array for array (tests/test_model.py).
    """
    if params == ModelParams() and scene_faults == Faults():
        return load_scene()
    root = build_mjcf(params)
    scene_faults.edit_mjcf(root)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


@functools.lru_cache(maxsize=32)
def at_rest(params: ModelParams, scene_faults: Faults) -> tuple[float, np.ndarray]:
    """(height, attitude at zero yaw) of the axle centre once the robot has come to rest at the
    origin (contact penetration ~0.1 mm, castors and wheels not quite equally loaded): SETTLE_TIME
    of physics on the compiled scene, in a MjData of its own. Cached with `compiled`: a sweep's
    runs of one robot would settle it the same way, 1000 steps each. Callers must not write to
    the attitude."""
    m = compiled(params, scene_faults)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    for _ in range(round(SETTLE_TIME / m.opt.timestep)):
        mujoco.mj_step(m, d)
    check_warnings(d, 0.0, SETTLE_TIME, "settling")
    w, x, y, z = d.qpos[3:7]
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    q_unyaw = np.array([math.cos(-yaw / 2), 0.0, 0.0, math.sin(-yaw / 2)])
    q = np.empty(4)
    mujoco.mju_mulQuat(q, q_unyaw, d.qpos[3:7].copy())
    return float(d.qpos[2]), q / np.linalg.norm(q)


def check_warnings(data: mujoco.MjData, t0: float, t1: float, what: str) -> None:
    """PlantFailure naming MuJoCo's bad-state warnings that `data` counted, if any."""
    names = [w.name for w in _BAD_WARNINGS if data.warning[w].number > 0]
    if names:
        raise PlantFailure(f"MuJoCo warning {', '.join(names)} during {what} between "
                           f"t = {t0:.3f} s and t = {t1:.3f} s")


class RobotPhysics:
    """The robot's MjModel (this robot's own copy) and MjData, settled at rest.

    wheel_qpos: qpos addresses of the (right, left) wheel hinges.
    wheel_dof: their DOF addresses (qvel, dof_frictionloss).
    motor_ctrl: ctrl addresses of the (right, left) motors (control = voltage).
    motor_gains: the compiled (right, left) voltage gains (`actuator_gainprm[:, 0]`).
    rest_z, rest_quat: the axle centre's resting height and the chassis' resting attitude at zero yaw.
    """

    def __init__(self, params: ModelParams, scene_faults: Faults = Faults()):
        # a copy: battery sag writes the actuator gains, the friction hook the wheels' frictionloss
        self.model = m = copy.copy(compiled(params, scene_faults))
        self.data = mujoco.MjData(m)
        if int(m.jnt_qposadr[m.joint("root").id]) != 0:
            raise RuntimeError("the free joint 'root' must come first in qpos")
        self.wheel_qpos = (int(m.jnt_qposadr[m.joint("right_wheel").id]),
                           int(m.jnt_qposadr[m.joint("left_wheel").id]))
        self.wheel_dof = (int(m.jnt_dofadr[m.joint("right_wheel").id]),
                          int(m.jnt_dofadr[m.joint("left_wheel").id]))
        self.motor_ctrl = (int(m.actuator_ctrladr[m.actuator("right_motor").id]),
                           int(m.actuator_ctrladr[m.actuator("left_motor").id]))
        self._motors = (m.actuator("right_motor").id, m.actuator("left_motor").id)
        self.motor_gains = tuple(float(m.actuator_gainprm[a, 0]) for a in self._motors)
        # the three counters' slots, a view of MjData's own array (a hold reads them once)
        self._bad_counts = self.data.warning.number[_BAD_SLOTS]
        self._warn0 = 0
        self.rest_z, rest_quat = at_rest(params, scene_faults)
        self.rest_quat = rest_quat.copy()

    def place(self, x1: float, x2: float, theta0: float) -> None:
        """Reset the simulation with the axle centre at rest at (x1, x2, theta0), wheel angles 0."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qyaw = np.array([math.cos(theta0 / 2), 0.0, 0.0, math.sin(theta0 / 2)])
        q = np.empty(4)
        mujoco.mju_mulQuat(q, qyaw, self.rest_quat)
        d.qpos[0:3] = (x1, x2, self.rest_z)
        d.qpos[3:7] = q
        d.qpos[self.wheel_qpos[0]] = 0.0
        d.qpos[self.wheel_qpos[1]] = 0.0
        mujoco.mj_forward(m, d)
        self._warn0 = self._warning_count()

    def set_voltages(self, v_right: float, v_left: float) -> None:
        """The two motor commands, V."""
        self.data.ctrl[self.motor_ctrl[0]] = v_right
        self.data.ctrl[self.motor_ctrl[1]] = v_left

    def scale_motor_gains(self, scale: float) -> None:
        """Scale both motors' voltage gain from the compiled value (battery sag: applied voltage =
        command * scale)."""
        for a, g in zip(self._motors, self.motor_gains):
            self.model.actuator_gainprm[a, 0] = g * scale

    # -- health checks ---------------------------------------------------------------------
    def _warning_count(self) -> int:
        # one read of the counters' array (a view), not a Python object per warning
        return sum(self._bad_counts.tolist())

    def _check_warnings(self, t0: float, t1: float, what: str) -> None:
        check_warnings(self.data, t0, t1, what)

    def check(self, q: np.ndarray, v: np.ndarray, t: np.ndarray, t0: float, t1: float) -> None:
        """PlantFailure if MuJoCo warned during [t0, t1], or the rows q (qpos) / v (voltages) at
        times t hold a non-finite value or a robot off the floor (naming the first such time)."""
        if self._warning_count() > self._warn0:
            # MuJoCo resets a diverged state silently; only its warning counters tell
            self._warn0 = self._warning_count()
            self._check_warnings(t0, t1, "hold")
        # ufuncs' own reductions, not the array methods' Python wrappers: a hold's rows are few
        if not (all_of(np.isfinite(q), axis=None) and all_of(np.isfinite(v), axis=None)):
            k = int(np.argmin(np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)))
            raise PlantFailure(f"non-finite simulator state at t = {t[k]:.3f} s")
        # the highest row and the most tilted one first (rounding is monotone, so a row is over a
        # limit only if one of these is): a handful of array operations a hold when nothing is wrong
        x, y = q[:, 4], q[:, 5]
        if (highest(q[:, 2]) - self.rest_z > LIFT_LIMIT
                or 1.0 - 2.0 * float(highest(x * x + y * y)) < COS_TILT_LIMIT):
            self._left_floor(q, t)

    def _left_floor(self, q: np.ndarray, t: np.ndarray) -> None:
        """PlantFailure naming the first row of q (times t) off the floor."""
        x, y = q[:, 4], q[:, 5]
        lift = q[:, 2] - self.rest_z
        # the tilt of the chassis' z axis: cos(tilt) = 1 - 2 (x^2 + y^2) of its quaternion
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)
        k = int(np.argmax((lift > LIFT_LIMIT) | (cos_tilt < COS_TILT_LIMIT)))
        tilt = math.acos(min(1.0, max(-1.0, float(cos_tilt[k]))))
        raise PlantFailure(
            f"robot left the floor at t = {t[k]:.3f} s (axle {1000 * lift[k]:.1f} mm above rest, "
            f"tilt {tilt:.3f} rad; limits {1000 * LIFT_LIMIT:.0f} mm, {TILT_LIMIT} rad)"
        )


def unwrapped_yaw(q: np.ndarray, theta_before: float) -> np.ndarray:
    """The chassis heading of qpos rows q, continuous from `theta_before` (the heading before the
    first row): yaw unwrapped by steps, then snapped to yaw + 2 pi k (the turn count from the
    unwrapping, the value without its round-off)."""
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    # the steps from theta_before, as np.diff(yaw, prepend=theta_before) without its copies, wrapped
    steps = yaw.copy()
    steps[0] -= theta_before
    steps[1:] -= yaw[:-1]
    steps += np.pi
    np.remainder(steps, 2.0 * np.pi, out=steps)
    steps -= np.pi
    theta = np.add.accumulate(steps, out=steps)  # np.cumsum without its Python wrapper
    theta += theta_before
    theta -= yaw
    theta /= 2.0 * np.pi
    return yaw + 2.0 * np.pi * np.rint(theta, out=theta)
