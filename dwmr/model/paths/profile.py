"""Speed profiles along a curve: the fastest motion from rest to rest within a user's limits.

The limits are a maximum speed, acceleration and deceleration, turn rate (omega = kappa v) and
wheel speed (|omega_r|, |omega_l| = v (1 + l |kappa|) / r: both wheels scale together, so the
curve's curvature is kept, as ros2's diff_drive_controller users ask for), plus optional speeds
at the waypoints and an optional jerk limit. The profile is the classic forward-backward pass on v^2 over a fine grid in s:
v^2 is linear in s between nodes, i.e. the acceleration is constant between nodes, so the
acceleration limits hold everywhere, and each node's speed limit is the smallest over the cells
beside it, so the curvature limits hold between nodes too. The result is time-optimal for that
grid (the passes are minimum-accumulations, exact), within O(grid spacing) of the continuous optimum.
A jerk limit averages that motion over a time window (`SpeedProfile.smoothing`) under a speed
limit tightened by the distance the window spans: near-optimal, and every limit still holds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from dwmr.model.paths.curve import Curve
from dwmr.model.geometry import NOMINAL
from dwmr.model.bounds import check_length

GRID_M = 0.002  # profile grid spacing (at most), m
FINE = 4  # curvature samples per grid cell


@dataclass(frozen=True)
class Limits:
    """Limits of a speed profile (every value finite and > 0; None: no such limit)."""

    v_max: float = 0.3  # m/s
    a_max: float = 0.2  # m/s^2
    d_max: float | None = None  # deceleration, m/s^2 (None: a_max)
    omega_max: float = 1.0  # rad/s
    wheel_max: float | None = 12.0  # rad/s at each wheel (no-load 22.8 rad/s at 12 V: headroom for the PID)
    j_max: float | None = 1.0  # jerk, m/s^3 (None: none): a continuous acceleration, as a motor needs

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in ("d_max", "wheel_max", "j_max"):
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"path option {f.name} must be a finite number > 0, got {value!r}")

    @property
    def decel(self) -> float:
        return self.a_max if self.d_max is None else self.d_max

    def speed_limit(self, kappa: np.ndarray) -> np.ndarray:
        """Largest speed allowed at curvature kappa by v_max, omega_max and wheel_max."""
        k = np.abs(kappa)
        v = np.minimum(self.v_max, np.divide(self.omega_max, k, out=np.full_like(k, np.inf), where=k > 0))
        if self.wheel_max is not None:
            v = np.minimum(v, self.wheel_max * NOMINAL.wheel_radius / (1 + NOMINAL.half_axle * k))
        return v


@dataclass(frozen=True)
class SpeedProfile:
    """v(s) at nodes s with constant acceleration between them, reached at node times t; with
    `smoothing` tau > 0, that motion s(t) averaged over the last tau seconds (the jerk limit):
    s~(t) = (1/tau) int_{t-tau}^t s, so v~ = (s(t) - s(t-tau)) / tau and a~ = (v(t) - v(t-tau)) / tau,
    a jerk of at most (a_max + d_max) / tau."""

    s: np.ndarray
    v: np.ndarray
    smoothing: float = 0.0
    t: np.ndarray = field(init=False)
    accel: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        ds = np.diff(self.s)
        dt = 2 * ds / (self.v[:-1] + self.v[1:])
        object.__setattr__(self, "t", np.concatenate([[0.0], np.cumsum(dt)]))
        object.__setattr__(self, "accel", (self.v[1:] ** 2 - self.v[:-1] ** 2) / (2 * ds))

    @property
    def duration(self) -> float:
        return float(self.t[-1]) + self.smoothing

    def _cell(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(interval j, time since its start node) of times t within [0, end]."""
        j = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.accel) - 1)
        return j, np.clip(t - self.t[j], 0.0, self.t[j + 1] - self.t[j])

    def _base(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, v_dot) of the unsmoothed motion, at rest before 0 and after its end."""
        j, tau = self._cell(t)
        a = self.accel[j]
        s = np.minimum(self.s[j] + self.v[j] * tau + 0.5 * a * tau**2, self.s[j + 1])
        v = np.clip(self.v[j] + a * tau, 0.0, None)
        before, rest = t < 0, (t < 0) | (t >= self.t[-1])
        return np.where(before, 0.0, np.where(t >= self.t[-1], self.s[-1], s)), np.where(rest, 0.0, v), np.where(rest, 0.0, a)

    def _window_mean(self, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        """(1 / (t1 - t0)) int_{t0}^{t1} s dt, as s(t0) plus the mean of s - s(t0), each interval's part
        taken from its own node: no difference of large running integrals, whose round-off would
        grow with the path's length and duration (and break its invariance under moves)."""
        end = self.t[-1]
        a, b = np.clip(t0, 0.0, end), np.clip(t1, 0.0, end)
        (i, ta), (j, tb) = self._cell(a), self._cell(b)
        s0, v0, _ = self._base(a)
        acc = self.accel[i]
        head = np.where(j > i, self.t[i + 1], b) - a  # from t0 to the end of its interval (or to t1)
        rel = v0 * head**2 / 2 + acc * head**3 / 6
        counts = np.maximum(j - i - 1, 0)  # whole intervals strictly inside
        owner = np.repeat(np.arange(len(a)), counts)
        m = np.repeat(i + 1 - (np.cumsum(counts) - counts), counts) + np.arange(counts.sum())
        dt = self.t[m + 1] - self.t[m]
        whole = (self.s[m] - s0[owner]) * dt + self.v[m] * dt**2 / 2 + self.accel[m] * dt**3 / 6
        rel += np.bincount(owner, whole, minlength=len(a))
        rel += np.where(j > i, (self.s[j] - s0) * tb + self.v[j] * tb**2 / 2 + self.accel[j] * tb**3 / 6, 0.0)
        rel += (self.s[-1] - s0) * np.clip(t1 - np.maximum(t0, end), 0.0, None)  # at rest after the end
        return s0 + rel / (t1 - t0)

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, v_dot) at times t; at rest at the end after the last node."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s, v, a = self._base(t)
        if self.smoothing == 0:
            return s, v, a
        tau = self.smoothing
        s0, v0, _ = self._base(t - tau)
        return np.minimum(self._window_mean(t - tau, t), self.s[-1]), (s - s0) / tau, (v - v0) / tau

    def stretched(self, duration: float) -> "SpeedProfile":
        """The same path in `duration` >= this profile's duration: speeds / c, accelerations / c^2."""
        if not (math.isfinite(duration) and duration >= self.duration * (1 - 1e-12)):
            raise ValueError(f"path option duration must be >= {self.duration:.6g} s, the fastest within the "
                             f"limits, got {duration}")
        c = duration / self.duration
        return SpeedProfile(self.s, self.v / c, self.smoothing * c)


def fastest(curve: Curve, length: float, limits: Limits, caps: tuple[np.ndarray, np.ndarray] | None = None,
            grid: float = GRID_M) -> SpeedProfile:
    """The time-optimal profile from rest to rest over s in [0, length] (several laps of a closed
    curve when length exceeds curve.length) on a grid of spacing <= `grid`.

    caps: (s, v) speeds at waypoints over one lap, interpolated linearly in s between them.
    """
    check_length(length, "the path")  # before the grid is allocated
    n = max(8, math.ceil(length / grid))
    s = np.linspace(0.0, length, n + 1)
    fine = np.linspace(0.0, length, FINE * n + 1)
    kappa = curve.curvature(fine)
    # Bound |kappa| between fine points by its value plus its second difference there: this covers
    # the bulge of a smooth maximum between two points (<= kappa'' h^2 / 8) with room to spare.
    bulge = np.zeros_like(kappa)
    bulge[1:-1] = np.abs(kappa[:-2] - 2 * kappa[1:-1] + kappa[2:])
    bulge[0], bulge[-1] = bulge[1], bulge[-2]
    lim = limits.speed_limit(np.abs(kappa) + bulge)
    if caps is not None:
        lim = np.minimum(lim, _caps(fine, caps, curve))
    cell = lim.reshape(-1)[: FINE * n].reshape(n, FINE).min(axis=1)
    cell = np.minimum(cell, lim[FINE::FINE])
    smoothing = 0.0
    if limits.j_max is not None:
        # averaging s(t) over tau moves each point by at most v_max tau along the path: the speed
        # limit is tightened to the smallest within that distance, so the average obeys the true one
        smoothing = (limits.a_max + limits.decel) / limits.j_max
        # a window wider than the path is the whole path (v_max = 1e300: no huge padding)
        reach = limits.v_max * smoothing / (length / n)
        w = math.ceil(reach) if reach < n else n
        padded = np.concatenate([np.full(w, cell[0]), cell, np.full(w, cell[-1])])
        cell = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1).min(axis=1)
    if caps is not None:  # a waypoint's speed below both of its neighbours' is a kink inside a cell
        cap_s, cap_v = caps
        laps = np.arange(math.ceil(length / curve.length) + 1)[:, None] * curve.length if curve.closed else np.zeros((1, 1))
        at = (cap_s[None, :] + laps).ravel()
        keep = at <= length
        idx = np.clip((at[keep] / length * n).astype(int), 0, n - 1)
        np.minimum.at(cell, idx, np.tile(cap_v, len(laps))[keep])
    node = np.minimum(np.concatenate([cell[:1], cell]), np.concatenate([cell, cell[-1:]]))
    node[0] = node[-1] = 0.0
    v2 = np.minimum.accumulate(node**2 - 2 * limits.a_max * s) + 2 * limits.a_max * s
    back = (length - s)[::-1]
    v2 = np.minimum(v2, (np.minimum.accumulate(node[::-1] ** 2 - 2 * limits.decel * back) + 2 * limits.decel * back)[::-1])
    v = np.sqrt(np.clip(v2, 0.0, None))
    # v^2 below the round-off of 2 a s (v_max = 1e-100 m/s) is 0: a cell the robot would never leave
    stall = np.flatnonzero(~(v[:-1] + v[1:] > 0))
    if len(stall):
        slowest = f", the waypoints' v down to {np.min(caps[1]):g} m/s" if caps is not None else ""
        raise ValueError(f"the path's speed profile stops at s = {s[stall[0]]:.4g} m: its speeds (v_max = "
                         f"{limits.v_max:g} m/s{slowest}) are too small against a_max = {limits.a_max:g} m/s^2 "
                         f"over {length:.4g} m to resolve in double precision; raise them")
    return SpeedProfile(s, v, smoothing)


def _caps(s: np.ndarray, caps: tuple[np.ndarray, np.ndarray], curve: Curve) -> np.ndarray:
    cap_s, cap_v = caps
    if curve.closed:
        return np.interp(s % curve.length, np.append(cap_s, curve.length), np.append(cap_v, cap_v[0]))
    return np.interp(s, cap_s, cap_v)
