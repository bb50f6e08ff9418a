"""The controller interface of the zero-order-hold loop, and the signal schema of a run.

A controller is built as `Factory(T, **options)` (a class or a function; registered by name in
`dwmr.runs.registry.CONTROLLERS`, or named `FILE.py:NAME` / `MODULE:NAME`). An option it does not
take must be an error, never ignored: give the factory explicit keyword parameters (the
registry then refuses unknown ones by name) or raise ValueError yourself. Every option needs a
default, so that `Factory(T)` is a working controller (the conformance test builds each
registered one that way).

At sample k the loop calls `act(k, pose)` with the measured pose; the controller returns the
body velocities (u1 [m/s], u2 [rad/s]) to hold over [kT, (k+1)T) and its own signals. Any
internal state (the paper's dynamic extension, an integrator) lives inside the controller and
is set by `reset`.

The schema of `signals.csv` (one row per sample k) is:
- generic columns, written by the loop for every controller: `k`, `t`; the measured pose
  `x1, x2, theta0`; the reference `x1_d, x2_d, theta0_d`, `u1_d, u2_d`; the held `u1, u2`;
  the errors `e1, e2, e3` (measured minus reference); the true pose `x1_true, x2_true,
  theta0_true`; then the plant's extras over the sample (`u1_meas, u2_meas`; on MuJoCo `v_r,
  v_l, omega_r, omega_l, sat`);
- the controller's columns: exactly the names in its `columns` attribute, which every
  `Action.columns` carries (same names, every sample), placed after the measured pose. Values
  are finite numbers, or strings (a mode's name, e.g. the paper's `law`). An optional `units`
  attribute maps each of them to its unit (`{"ahead": "m"}`; "" for a pure number): the figures'
  axes and metrics.json's `config.controller.units` carry it; a column without one is labelled
  "no unit declared".

Metrics, figures and the recording use the generic columns and whatever a controller
declares; the paper's outputs appear only when its columns do: `law` (`w` / `w_tilde`) gives
the law counts, switches, commutation events and Fig. 6, `dist` the distance to S-bar, `w1, w2`
Fig. 7 (else the held u1, u2). A non-finite measured pose must raise `ControlFailure`, as must
any state where the law cannot act.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dwmr.model.references import Reference


class ControlFailure(RuntimeError):
    """The law cannot act at this sample (singular or non-finite state); the message says why."""

    def __init__(self, k: int, reason: str):
        super().__init__(f"sample {k}: {reason}")
        self.k = k


@dataclass(frozen=True)
class Action:
    """(u1, u2) to hold for one sample, and the controller's declared columns at this sample."""

    u1: float
    u2: float
    columns: dict


class Controller(Protocol):
    name: str
    T: float
    columns: tuple[str, ...]  # the controller's own signals.csv columns, in order

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        """Start a run on `reference` from `pose` (the robot at rest before k = 0)."""

    def act(self, k: int, pose: np.ndarray) -> Action:
        """The action at sample k from the measured pose."""

    def describe(self) -> dict:
        """Configuration worth recording in metrics.json (JSON-serialisable): its options."""
