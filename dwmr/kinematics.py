"""Kinematics of the two-wheel differential-drive robot: eq. 1, its exact discretisation
(eqs. 5-6), the forward-Euler approximation, and the wheel-speed relations of Section 5.1.

Poses are (x1, x2, theta0) in the last axis, inputs (u1, u2). The heading theta0 is never
wrapped: it is an output of the controller (eq. 9) and must stay continuous.
"""
from __future__ import annotations

import math

import numpy as np


def psi(u2: np.ndarray | float, T: float) -> np.ndarray:
    """psi(u2) = sin(T u2 / 2) / u2 of eq. 6, with psi(0) = T / 2 (Remark 2.1).

    Written as (T/2) sinc(T u2 / (2 pi)) so that it is exact and smooth through u2 = 0:
    numpy's sinc uses the series near 0 instead of dividing two tiny numbers.
    """
    return 0.5 * T * np.sinc(0.5 * T * np.asarray(u2, dtype=float) / np.pi)


def check_period(T: float) -> float:
    """T as a float; ValueError unless it is a finite number > 0 (a sampling period, s)."""
    if isinstance(T, bool) or not isinstance(T, (int, float, np.number)) or not (math.isfinite(T) and T > 0):
        raise ValueError(f"T must be a finite period > 0 s, got {T}")
    return float(T)


def step_exact(pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Pose after holding u for T seconds: the exact discrete model, eq. 6.

    pose (..., 3), u (..., 2), broadcast together; returns (..., 3).
    """
    check_period(T)
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    u1, u2 = u[..., 0], u[..., 1]
    theta = pose[..., 2]
    gamma = theta + 0.5 * T * u2
    chord = 2.0 * u1 * psi(u2, T)
    return np.stack(
        [pose[..., 0] + chord * np.cos(gamma), pose[..., 1] + chord * np.sin(gamma), theta + T * u2],
        axis=-1,
    )


def step_euler(pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Pose after T seconds by forward Euler on eq. 1 (the approximate model)."""
    check_period(T)
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    u1, u2 = u[..., 0], u[..., 1]
    theta = pose[..., 2]
    return np.stack(
        [pose[..., 0] + T * u1 * np.cos(theta), pose[..., 1] + T * u1 * np.sin(theta), theta + T * u2],
        axis=-1,
    )


def wheel_speeds(u: np.ndarray, r: float, l: float) -> np.ndarray:
    """(omega_r, omega_l) [rad/s] from (u1, u2); l is half the axle length.

    Section 5.1 prints the forward map under this label (erratum, see NOTES.md); the inverse is
    omega_r = (u1 + l u2) / r, omega_l = (u1 - l u2) / r.
    """
    u = np.asarray(u, dtype=float)
    u1, u2 = u[..., 0], u[..., 1]
    return np.stack([(u1 + l * u2) / r, (u1 - l * u2) / r], axis=-1)


def body_velocities(omega: np.ndarray, r: float, l: float) -> np.ndarray:
    """(u1, u2) from wheel speeds (omega_r, omega_l): u1 = r(wr + wl)/2, u2 = r(wr - wl)/(2l)."""
    omega = np.asarray(omega, dtype=float)
    wr, wl = omega[..., 0], omega[..., 1]
    return np.stack([0.5 * r * (wr + wl), 0.5 * r * (wr - wl) / l], axis=-1)
