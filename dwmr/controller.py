"""The controller interface of the zero-order-hold loop.

At sample k a controller reads the measured pose, returns the body velocities (u1, u2) to hold
over [kT, (k+1)T), and names what it computed (columns of `signals.csv`). Any internal state
(the paper's dynamic extension, an integrator) lives inside the controller.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dwmr.references import Reference


class ControlFailure(RuntimeError):
    """The law cannot act at this sample (singular or non-finite state); the message says why."""

    def __init__(self, k: int, reason: str):
        super().__init__(f"sample {k}: {reason}")
        self.k = k


@dataclass(frozen=True)
class Action:
    u1: float
    u2: float
    columns: dict


class Controller(Protocol):
    name: str
    T: float

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        """Start a run on `reference` from `pose` (the robot at rest before k = 0)."""

    def act(self, k: int, pose: np.ndarray) -> Action:
        """The action at sample k from the measured pose."""

    def describe(self) -> dict:
        """Configuration worth recording in metrics.json."""
