"""Shared pieces of the baseline controllers: the rate mapping, gain checks, reference access.

The baselines are tuned to the paper's bandwidth, as the sampling-period study compares them. The paper's closed-loop poles at
T_paper = 0.5 s map to continuous time by s = ln(z) / T_paper:
  e2 (heading, eqs. 14-15): 0.95, 0.94, 0.1   -> -0.1026, -0.1238, -4.605 rad/s
  e1 (y1, eq. 15):          0.999, 0.99       -> -0.0020, -0.0201 rad/s
The baselines steer the position directly, so their position loops take the dominant pair of
e2, RATES = (0.1026, 0.1238) rad/s (time constants 9.7 s and 8.1 s): e1's pair (time constants
500 s and 50 s) would leave any position error in place for the whole run, and the fast e2 pole
(4.6 rad/s) only speeds up a heading loop that the position loops do not have.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers.base import ControlFailure
from dwmr.model.references import Reference

T_PAPER = 0.5  # s, Section 5.2
PAPER_E2 = (0.95, 0.94, 0.1)
RATES = tuple(-math.log(p) / T_PAPER for p in PAPER_E2[:2])  # rad/s: (0.10259, 0.12375)


FEEDFORWARDS = ("instantaneous", "held")


def check_feedforward(value: str) -> str:
    if value not in FEEDFORWARDS:
        raise ValueError(f"feedforward must be one of {', '.join(FEEDFORWARDS)}, got {value!r}")
    return value


def feedforward_rates(reference: Reference, feedforward: str) -> np.ndarray:
    """(v, omega, v_dot) a continuous-time law reads at each sample k.

    instantaneous: the trajectory's rates at t = kT (naive emulation: first order in T from zero
    error). held: the sample's mean inputs (u1d, u2d)[k], which the zero-order hold can apply
    exactly, and the acceleration (u1d[k+1] - u1d[k]) / T that brings a speed integrator from one
    held speed to the next; at zero error the law then returns the held inputs and tracks exactly.
    """
    if feedforward == "instantaneous":
        return reference.rates
    u = reference.inputs
    accel = np.append(np.diff(u[:, 0]), 0.0) / reference.T
    held = np.column_stack([u, accel])
    return np.vstack([held, np.zeros((len(reference.rates) - len(held), 3))])


def check_reference(reference: Reference, T: float) -> None:
    if not math.isclose(reference.T, T, rel_tol=1e-12):
        raise ValueError(f"reference sampled at T = {reference.T} s, controller at T = {T} s")


def check_k(k: int, last: int) -> None:
    if not 0 <= k <= last:
        raise ValueError(f"sample k must be in [0, {last}] (the reference's preview), got {k}")


def read_pose(k: int, pose: np.ndarray) -> tuple[float, float, float]:
    x1, x2, th = (float(v) for v in pose)
    if not all(map(math.isfinite, (x1, x2, th))):
        raise ControlFailure(k, f"non-finite measured pose ({x1}, {x2}, {th})")
    return x1, x2, th


def check_output(k: int, law: str, **values: float) -> None:
    bad = {n: v for n, v in values.items() if not math.isfinite(v)}
    if bad:
        raise ControlFailure(k, f"law {law} gave non-finite " + ", ".join(f"{n} = {v}" for n, v in bad.items()))


def nearest_branch(angle: float, around: float) -> float:
    """angle + 2 pi n for the integer n that brings it nearest to `around` (headings are never wrapped)."""
    return angle + 2 * math.pi * round((around - angle) / (2 * math.pi))

