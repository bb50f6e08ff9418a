"""The path as the path followers see it: the reference's exact arcs, and a local projection on them.

The path is the curve the reference's samples lie on, joined by the exact model's arcs: sample j's
held input (u1d, u2d) carries pose j to pose j + 1 along a circular arc of curvature u2d / u1d
(a segment when u2d = 0), eq. 6. On lines and arcs that is the continuous path itself; on the
figure-eight it is the curve to O(T^2) (see `dwmr.model.references.figure8`). The curvature is constant
on each arc: a path follower reads the curvature of the arc its projection lies on.

The projection is local: the nearest point is searched only on the arcs within a window of arc
length around the previous projection, never over the whole path. The figure-eight crosses
itself, and a global search would jump to the other branch at the crossing. The window reaches
`back` metres behind and `ahead` metres ahead of the previous projection: one longest arc plus
2 cm behind and two longest arcs plus 5 cm ahead, more than a robot following the path moves in
one sample, and much less than the 3.1 m of arc between the two passes through the
figure-eight's crossing. A robot farther ahead is caught up with over a few samples: each search
starts where the last one ended.

Only forward paths (u1d >= 0) are supported: every dwmr path drives forward.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dwmr.model.references import Reference

STRAIGHT = 1e-9  # rad: below this turn per arc, the arc is treated as a segment
JUNCTION = 1e-9  # fraction of an arc (< 1 nm on dwmr's paths): an arc's end, up to round-off


@dataclass(frozen=True)
class Projection:
    """The nearest point of the path to a position, and the path's frame there.

    s: arc length from the path's start; x, y, theta: the point and the path's tangent angle;
    kappa: the curvature of the arc the point is on (1/m, > 0 to the left); lateral: the signed
    distance of the position from the path (m, > 0 to the left of the tangent); segment: the
    arc's index j (from reference sample j to j + 1).
    """

    s: float
    x: float
    y: float
    theta: float
    kappa: float
    lateral: float
    segment: int


class PathTracker:
    """The path of one reference, with the projection's memory (reset for each run)."""

    def __init__(self, reference: Reference):
        inputs = np.asarray(reference.inputs, dtype=float)
        if np.any(inputs[:, 0] < 0):
            raise ValueError("path followers need a forward path (u1d >= 0 at every sample)")
        self.T = reference.T
        self.poses = np.asarray(reference.poses, dtype=float)
        self._pose_list = self.poses.tolist()
        self._inputs = inputs.tolist()
        lengths = inputs[:, 0] * reference.T
        self.s = np.concatenate([[0.0], np.cumsum(lengths)])  # arc length at each reference sample
        self._s_list = self.s.tolist()
        longest = float(lengths.max()) if len(lengths) else 0.0
        self.back = longest + 0.02
        self.ahead = 2 * longest + 0.05
        self._segment = 0
        # each arc's two ends, which every projection and lookahead measures: computed once
        self._starts = [self._point(j, 0.0) for j in range(len(self._inputs))]
        self._ends = [self._point(j, 1.0) for j in range(len(self._inputs))]

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def reset(self, segment: int = 0) -> None:
        self._segment = segment

    def project(self, x: float, y: float) -> Projection:
        """The nearest point of the path to (x, y) within the window around the last projection."""
        s0 = self._s_list[self._segment]
        lo = max(0, int(np.searchsorted(self.s, s0 - self.back, side="left")) - 1)
        hi = min(len(self._inputs) - 1, int(np.searchsorted(self.s, s0 + self.ahead, side="right")))
        best = None
        for j in range(lo, hi + 1):
            sigma, d2 = self._nearest_on_arc(j, x, y)
            if best is None or d2 < best[2]:
                best = (j, sigma, d2)
        j, sigma, _ = best
        # a junction belongs to the arc it starts; a robot on the path is at a junction at every
        # sample, where round-off decides between the two arcs' ends: within JUNCTION of an arc's
        # end counts as its end (else the follower reads the previous arc's curvature a sample late)
        if sigma >= 1.0 - JUNCTION and j + 1 < len(self._inputs):
            j, sigma = j + 1, 0.0
        self._segment = j
        px, py, pth = self.point(j, sigma)
        u1, u2 = self._inputs[j]
        kappa = u2 / u1 if u1 > 0 else 0.0
        lateral = -(x - px) * math.sin(pth) + (y - py) * math.cos(pth)
        return Projection(s=self._s_list[j] + sigma * u1 * self.T, x=px, y=py, theta=pth, kappa=kappa,
                          lateral=lateral, segment=j)

    def point(self, j: int, sigma: float) -> tuple[float, float, float]:
        """The pose a fraction sigma in [0, 1] along arc j (the exact model held for sigma T)."""
        return self._ends[j] if sigma == 1.0 else self._point(j, sigma)

    def _point(self, j: int, sigma: float) -> tuple[float, float, float]:
        x0, y0, th0 = self._pose_list[j]
        u1, u2 = self._inputs[j]
        tau = sigma * self.T
        half = 0.5 * tau * u2
        chord = 2 * u1 * (math.sin(half) / u2 if abs(half) > STRAIGHT else 0.5 * tau)
        gamma = th0 + half
        return x0 + chord * math.cos(gamma), y0 + chord * math.sin(gamma), th0 + tau * u2

    def at_length(self, s: float, hint: int | None = None) -> tuple[float, float, float, int]:
        """The pose at arc length s (clamped to the path), and its arc's index; searched from `hint` on."""
        s = min(max(s, 0.0), self._s_list[-1])
        j = int(np.searchsorted(self.s, s, side="right")) - 1 if hint is None else hint
        while j + 1 < len(self._s_list) - 1 and self._s_list[j + 1] <= s:
            j += 1
        j = min(j, len(self._inputs) - 1)
        L = self._s_list[j + 1] - self._s_list[j]
        sigma = 1.0 if L <= 0 else min(max((s - self._s_list[j]) / L, 0.0), 1.0)
        return (*self.point(j, sigma), j)

    def _nearest_on_arc(self, j: int, x: float, y: float) -> tuple[float, float]:
        """(sigma, squared distance) of the point of arc j nearest to (x, y), in closed form."""
        x0, y0, th0 = self._pose_list[j]
        u1, u2 = self._inputs[j]
        L = u1 * self.T
        turn = u2 * self.T
        if L <= 0.0:  # at rest: its one point is also the next arc's start, which the junction rule picks
            return 1.0, (x - x0) ** 2 + (y - y0) ** 2
        if abs(turn) <= STRAIGHT:  # a segment: project on the tangent
            t = (x - x0) * math.cos(th0) + (y - y0) * math.sin(th0)
            sigma = min(max(t / L, 0.0), 1.0)
        else:  # a circular arc of signed radius R about c; the point at heading phi is c + R (sin phi, -cos phi)
            R = u1 / u2
            cx, cy = x0 - R * math.sin(th0), y0 + R * math.cos(th0)
            dx, dy = x - cx, y - cy
            if dx == 0.0 and dy == 0.0:
                sigma = 0.0  # at the centre every point is nearest
            else:
                sgn = 1.0 if R > 0 else -1.0
                phi = math.atan2(sgn * dx, -sgn * dy)
                delta = phi - th0  # the branch nearest the arc's middle
                delta -= 2 * math.pi * round((delta - 0.5 * turn) / (2 * math.pi))
                sigma = min(max(delta / turn, 0.0), 1.0)
        best_sigma, best_d2 = sigma, math.inf
        # off the arc's ends the nearest point is an end
        for sg, (px, py, _) in ((sigma, self.point(j, sigma)), (0.0, self._starts[j]), (1.0, self._ends[j])):
            d2 = (x - px) ** 2 + (y - py) ** 2
            if d2 < best_d2:
                best_sigma, best_d2 = sg, d2
        return best_sigma, best_d2
