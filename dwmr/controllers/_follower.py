"""What the three path followers (pure pursuit, rear-wheel feedback, LQR steering) share.

A path follower steers onto the path's geometry; it has no notion of time. Here the path comes
with a timed reference, so each follower also gets a speed law, the same for all three:

    v = max(0, v_r[k] + k_s (s_d[k] - s)),

the reference speed at sample k plus a proportional term on the along-track error: s_d[k] is the
reference sample's arc length, s the arc length of the robot's projection on the path (local
search, `dwmr.controllers._path`). The followers drive forward only (their steering laws assume it:
pure pursuit's goal point lies ahead), so a negative speed is taken as a stop; with the default
k_s this never happens on dwmr's paths (the robot would have to run ahead of the reference by
more than the reference's speed over k_s). The along-track error obeys
e_s[k+1] = (1 - k_s T) e_s[k] to first order, so k_s T must stay below 2; the default
k_s = 1 1/s (a 1 s time constant) allows any T < 2 s, and dwmr's paths allow T <= 1 s.

Feed-forward (`feedforward`): `held` (the default, the best-informed variant) reads the sample's
mean speed, the held input u1d[k] that covers the reference's arc from sample k to k + 1 in T;
`instantaneous` reads v_r = the trajectory's speed at t = kT (`Reference.rates`), as a naively
emulated continuous-time law does, and lags the reference by about half a sample. The curvature a
follower reads is the path's, at its projection, in both variants.

The subclass gives the angular velocity from the speed, the projection and the heading error
(`steer`), its gains and `columns`.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers._common import check_k, check_output, check_reference, read_pose
from dwmr.validation import check_positive
from dwmr.controllers._path import PathTracker, Projection
from dwmr.controllers.base import Action
from dwmr.model.kinematics import check_period
from dwmr.model.references import Reference

K_S = 1.0  # 1/s
FEEDFORWARD = ("instantaneous", "held")


def along_track_gain(lam: float, T: float) -> float:
    """k_s that puts the sampled along-track error's pole at z = exp(-lam T): e_s[k+1] =
    (1 - k_s T) e_s[k], so k_s = (1 - exp(-lam T)) / T (below 1 / T at any lam: stable)."""
    return -math.expm1(-lam * T) / T


class PathFollower:
    """Projection, speed law and bookkeeping of a path follower; `steer` is the law's own part."""

    name = "path_follower"
    columns: tuple[str, ...] = ("s", "s_d", "lateral", "heading_error", "kappa")
    units = {"s": "m", "s_d": "m", "lateral": "m", "heading_error": "rad", "kappa": "1/m"}

    def __init__(self, T: float, k_s: float = K_S, feedforward: str = "held"):
        self.T = check_period(T)
        self.k_s = check_positive("k_s", k_s, "1/s")
        if self.k_s * self.T >= 2:
            raise ValueError(f"k_s must be < 2 / T = {2 / self.T:g} 1/s (the along-track loop's stability), got {k_s}")
        if feedforward not in FEEDFORWARD:
            raise ValueError(f"feedforward must be one of {', '.join(FEEDFORWARD)}, got {feedforward!r}")
        self.feedforward = feedforward

    def gains(self) -> dict:
        raise NotImplementedError

    def describe(self) -> dict:
        return {"controller": self.name, "gains": {**self.gains(), "k_s": self.k_s}, "feedforward": self.feedforward,
                "design": self.design}

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        self.path = PathTracker(reference)
        self._last = reference.last
        speeds = reference.rates[:, 0] if self.feedforward == "instantaneous" else reference.inputs[:, 0]
        self._v_r = np.asarray(speeds, dtype=float).tolist()
        self._s_d = self.path.s.tolist()
        self.path.reset()

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x, y, th = read_pose(k, pose)
        proj = self.path.project(x, y)
        e_th = th - proj.theta
        e_th -= 2 * math.pi * round(e_th / (2 * math.pi))  # headings are never wrapped; the error is
        v = max(0.0, self._v_r[k] + self.k_s * (self._s_d[k] - proj.s))
        omega, extra = self.steer(k, v, proj, e_th, (x, y, th))
        check_output(k, self.name, u1=v, u2=omega)
        cols = {"s": proj.s, "s_d": self._s_d[k], "lateral": proj.lateral, "heading_error": e_th,
                "kappa": proj.kappa, **extra}
        return Action(u1=v, u2=omega, columns=cols)

    def steer(self, k: int, v: float, proj: Projection, e_th: float,
              pose: tuple[float, float, float]) -> tuple[float, dict]:
        """(omega, this law's own columns) at sample k."""
        raise NotImplementedError
