"""Kinematics of the two-wheel differential-drive robot: eq. 1, its exact discretisation
(eqs. 5-6), the forward-Euler approximation, and the wheel-speed relations of Section 5.1.

Poses are (x1, x2, theta0) in the last axis, inputs (u1, u2). The heading theta0 is never
wrapped: it is an output of the controller (eq. 9) and must stay continuous.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


def psi(u2: np.ndarray | float, T: float) -> np.ndarray:
    """psi(u2) = sin(T u2 / 2) / u2 of eq. 6, with psi(0) = T / 2 (Remark 2.1).

    Written as (T/2) sinc(T u2 / (2 pi)) so that it is exact and smooth through u2 = 0:
    numpy's sinc uses the series near 0 instead of dividing two tiny numbers.
    """
    if type(u2) is float:  # a controller's one number: np.sinc's sin(pi x) / (pi x) without its array steps
        x = 0.5 * T * u2 / math.pi
        if x == 0.0:
            return 0.5 * T
        y = math.pi * x
        return 0.5 * T * (float(np.sin(y)) / y)
    return 0.5 * T * np.sinc(0.5 * T * np.asarray(u2, dtype=float) / np.pi)


def check_period(T: float) -> float:
    """T as a float; ValueError unless it is a finite number > 0 (a sampling period, s). numpy
    scalars and 0-d arrays are numbers; bools are not."""
    value = T.item() if isinstance(T, np.ndarray) and T.ndim == 0 else T
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"T must be a finite period > 0 s, got {T!r}")
    return float(value)


def _pose_and_input(pose, u) -> tuple[np.ndarray, np.ndarray]:
    """pose (..., 3) and u (..., 2) as float arrays; ValueError for another last axis, shapes that
    do not broadcast, or a value that is not finite (nan would be carried forward silently)."""
    arrays = []
    for name, value, n in (("pose", pose, 3), ("u", u, 2)):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be an array of numbers (..., {n}), got {value!r}") from None
        if a.ndim == 0 or a.shape[-1] != n:
            raise ValueError(f"{name} must have {n} components in its last axis (..., {n}), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {value!r}")
        arrays.append(a)
    try:
        np.broadcast_shapes(arrays[0].shape[:-1], arrays[1].shape[:-1])
    except ValueError:
        raise ValueError(f"pose {arrays[0].shape} and u {arrays[1].shape} do not broadcast together") from None
    return arrays[0], arrays[1]


def mean_heading(theta: np.ndarray | float, u2: np.ndarray | float, T: float) -> np.ndarray | float:
    """The heading halfway through a hold of u2 for T from theta, along which the exact model's
    chord lies (eq. 6); on arrays or on plain floats."""
    return theta + 0.5 * T * u2


def step_exact(pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Pose after holding u for T seconds: the exact discrete model, eq. 6.

    pose (..., 3), u (..., 2), broadcast together; returns (..., 3). ValueError for other shapes
    or non-finite values.
    """
    T = check_period(T)
    pose, u = _pose_and_input(pose, u)
    u1, u2 = u[..., 0], u[..., 1]
    theta = pose[..., 2]
    gamma = mean_heading(theta, u2, T)
    chord = 2.0 * u1 * psi(u2, T)
    return np.stack(
        [pose[..., 0] + chord * np.cos(gamma), pose[..., 1] + chord * np.sin(gamma), theta + T * u2],
        axis=-1,
    )


def step_exact_one(pose: tuple[float, float, float], u1: float, u2: float, T: float) -> tuple[float, float, float]:
    """step_exact on one pose and one input of finite Python floats (T checked by the caller): the
    same operations in the same order, numpy's own cos and sin on the scalars, so the same bits,
    without the array steps that cost a plant's one step a sample more than its arithmetic."""
    x1, x2, theta = pose
    gamma = mean_heading(theta, u2, T)
    chord = 2.0 * u1 * psi(u2, T)
    return x1 + chord * float(np.cos(gamma)), x2 + chord * float(np.sin(gamma)), theta + T * u2


def integrate_exact(start: np.ndarray, inputs: np.ndarray, T: float) -> np.ndarray:
    """Poses 0 .. n of holding inputs (n, 2) in turn from `start` (3,), as n calls of step_exact,
    bit for bit, in a few array operations: every term of eq. 6 is elementwise, and each pose
    component is its previous value plus a term, a cumulative sum, whose additions numpy makes
    in order (np.add.accumulate), as the calls do."""
    T = check_period(T)
    start, inputs = _pose_and_input(start, inputs)
    if start.shape != (3,) or inputs.ndim != 2:
        raise ValueError(f"start must be one pose (3,) and inputs a sequence (n, 2), got {start.shape}, {inputs.shape}")
    u1, u2 = inputs[:, 0], inputs[:, 1]
    poses = np.empty((len(inputs) + 1, 3))
    poses[0] = start
    poses[1:, 2] = T * u2
    theta = np.cumsum(poses[:, 2], out=poses[:, 2])
    gamma = theta[:-1] + 0.5 * T * u2
    chord = 2.0 * u1 * psi(u2, T)
    poses[1:, 0] = chord * np.cos(gamma)
    poses[1:, 1] = chord * np.sin(gamma)
    np.cumsum(poses[:, 0], out=poses[:, 0])
    np.cumsum(poses[:, 1], out=poses[:, 1])
    return poses


def step_euler(pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Pose after T seconds by forward Euler on eq. 1 (the approximate model); checked as step_exact."""
    T = check_period(T)
    pose, u = _pose_and_input(pose, u)
    u1, u2 = u[..., 0], u[..., 1]
    theta = pose[..., 2]
    return np.stack(
        [pose[..., 0] + T * u1 * np.cos(theta), pose[..., 1] + T * u1 * np.sin(theta), theta + T * u2],
        axis=-1,
    )


def wheel_speeds(u: np.ndarray, r: float, l: float) -> np.ndarray:
    """(omega_r, omega_l) [rad/s] from (u1, u2); l is half the axle length.

    Section 5.1 prints the forward map under this label (erratum, see docs/paper/errata.md); the inverse is
    omega_r = (u1 + l u2) / r, omega_l = (u1 - l u2) / r.
    """
    u = np.asarray(u, dtype=float)
    return np.stack(wheel_speed_pair(u[..., 0], u[..., 1], r, l), axis=-1)


def wheel_speed_pair(u1: float, u2: float, r: float, l: float) -> tuple[float, float]:
    """wheel_speeds on two numbers (or two arrays): plain floats where a hold's numpy call would
    cost more than the arithmetic; the same operations, so the same bits."""
    return (u1 + l * u2) / r, (u1 - l * u2) / r


def body_velocities(omega: np.ndarray, r: float, l: float) -> np.ndarray:
    """(u1, u2) from wheel speeds (omega_r, omega_l): u1 = r(wr + wl)/2, u2 = r(wr - wl)/(2l)."""
    omega = np.asarray(omega, dtype=float)
    return np.stack(body_velocity_pair(omega[..., 0], omega[..., 1], r, l), axis=-1)


def body_velocity_pair(wr: float, wl: float, r: float, l: float) -> tuple[float, float]:
    """body_velocities on two numbers (or two arrays), as wheel_speed_pair."""
    return 0.5 * r * (wr + wl), 0.5 * r * (wr - wl) / l
