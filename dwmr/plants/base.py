"""The plant interface: what the zero-order-hold loop drives, kinematic or physical.

A plant is held at body velocities (u1, u2) for one sampling period T at a time and reports
the pose the controller may see (odometry on a real robot) and the true pose (for evaluation
only). Everything a plant does inside a sample stays inside it; the loop sees one `Hold`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from dwmr.model.kinematics import check_period, step_euler, step_exact, step_exact_one
from dwmr.validation import PLAIN_NUMBERS

MODELS = {"exact": step_exact, "euler": step_euler}


class PlantFailure(RuntimeError):
    """The plant cannot go on (non-finite state, MuJoCo warning, robot off the floor); the
    message says when."""


@dataclass(frozen=True)
class Hold:
    """What one sample of holding (u1, u2) produced.

    measured, true: poses (x1, x2, theta0) at the end of the hold; theta0 is continuous.
    extras: per-sample summaries of what happened inside (e.g. mean voltages), keyed by the
        column names of `signals.csv`.
    trace: true motion inside the sample, shape (n, len(trace_columns)), first column the time
        in seconds from the start of the run; None where the plant has nothing finer than T.
    """

    measured: np.ndarray
    true: np.ndarray
    extras: dict[str, float] = field(default_factory=dict)
    trace: np.ndarray | None = None


class Plant(Protocol):
    """A robot driven by held body velocities at period T."""

    name: str
    T: float
    trace_columns: tuple[str, ...]

    def reset(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Place the robot at rest at `pose`; return (measured, true) poses."""

    def hold(self, u1: float, u2: float) -> Hold:
        """Apply (u1 [m/s], u2 [rad/s]) for T seconds."""

    def describe(self) -> dict:
        """Configuration worth recording in metrics.json."""


class KinematicPlant:
    """The ideal robot, measured without error: the exact discrete model (eq. 5), or the
    forward-Euler model (`model="euler"`, only to check Euler-based designs on their own model)."""

    name = "kinematic"
    trace_columns: tuple[str, ...] = ()

    def __init__(self, T: float, model: str = "exact"):
        T = check_period(T)
        if model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        self.T, self.model = T, model
        self._step = MODELS[model]
        self._pose = np.zeros(3)

    def reset(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._pose = np.array(pose, dtype=float)
        return self._pose.copy(), self._pose.copy()

    def hold(self, u1: float, u2: float) -> Hold:
        pose = self._pose.tolist()
        if self.model == "exact" and type(u1) in PLAIN_NUMBERS and type(u2) in PLAIN_NUMBERS and \
                all(map(math.isfinite, (u1, u2, *pose))):
            self._pose = np.array(step_exact_one(pose, float(u1), float(u2), self.T))
        else:  # the array form, which also refuses what is not a finite pose or input
            self._pose = self._step(self._pose, np.array([u1, u2]), self.T)
        extras = {"u1_meas": float(u1), "u2_meas": float(u2)}
        return Hold(measured=self._pose.copy(), true=self._pose.copy(), extras=extras)

    def describe(self) -> dict:
        return {"plant": self.name, "model": self.model}


class SensorDropout:
    """A plant whose measured pose is lost (non-finite) from sample `at` on: an injected fault
    that the controller must meet as a clear failure, not a NaN carried forward."""

    def __init__(self, plant: Plant, at: int):
        if not (isinstance(at, int) and at >= 1):
            raise ValueError(f"sensor_dropout must be a sample index >= 1, got {at!r}")
        self._plant, self._at, self._k = plant, at, 0
        self.name, self.T, self.trace_columns = plant.name, plant.T, plant.trace_columns

    def reset(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._k = 0
        return self._plant.reset(pose)

    def hold(self, u1: float, u2: float) -> Hold:
        hold = self._plant.hold(u1, u2)
        self._k += 1
        if self._k < self._at:
            return hold
        return Hold(measured=np.full(3, np.nan), true=hold.true, extras=hold.extras, trace=hold.trace)

    def describe(self) -> dict:
        return {**self._plant.describe(), "sensor_dropout": self._at}
