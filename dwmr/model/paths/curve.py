"""Planar curves read by arc length: position, tangent heading and curvature at any s.

A `Curve` is a smooth parametric curve p(u) (continuous heading; curvature continuous inside each
piece between `breaks`) given with its first two derivatives. Its arc length s(u) is integrated by
Gauss-Legendre quadrature on a fine subdivision of the pieces (exact to round-off for the
polynomial speeds of lines and arcs, ~1e-13 m for splines) and inverted by safeguarded Newton
steps, so every query by s lands on the curve itself, not on a resampled copy. A closed curve is
periodic: s and u run on over further laps and the heading keeps turning (one full turn a lap).

Curves come from waypoints (`spline`: a cubic spline, periodic when closed, parameterised by
chord length and then read by true arc length), from lines and circular arcs (`lines_and_arcs`),
or from any parametric formula (`Curve` itself).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)
SUBDIVIDE = 8  # quadrature cells per piece: the heading table's spacing as well


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


class Curve:
    """p(u) for u in [breaks[0], breaks[-1]], with `point(u, nu)` its nu-th derivative (nu = 0, 1, 2),
    vectorised over u: (n,) -> (n, 2). `closed`: p and its derivatives are periodic in u."""

    def __init__(self, point: Callable[[np.ndarray, int], np.ndarray], breaks, closed: bool = False):
        self._point = point
        breaks = np.asarray(breaks, dtype=float)
        self.closed = bool(closed)
        self.u0, self.period_u = breaks[0], breaks[-1] - breaks[0]
        self.cells = np.concatenate([np.linspace(a, b, SUBDIVIDE + 1)[:-1] for a, b in zip(breaks[:-1], breaks[1:])]
                                    + [breaks[-1:]])
        h = np.diff(self.cells)
        nodes = self.cells[:-1, None] + 0.5 * h[:, None] * (_GL_X + 1)
        speed = self._speed(nodes.ravel()).reshape(nodes.shape)
        if not np.all(speed > 0):
            raise ValueError("the curve's tangent vanishes (a cusp): its heading is undefined there")
        self.cell_s = np.concatenate([[0.0], np.cumsum(0.5 * h * (speed @ _GL_W))])
        self.length = float(self.cell_s[-1])
        d1 = self._point(self.cells, 1)
        self.cell_heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        self.turn = float(self.cell_heading[-1] - self.cell_heading[0])  # per lap, when closed

    # --- the parameter u, unrolled over laps when closed -------------------------------------
    def _lap(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lap number, u within [u0, u0 + period]) of an unrolled parameter."""
        if not self.closed:
            return np.zeros_like(u), np.clip(u, self.u0, self.u0 + self.period_u)
        lap = np.floor((u - self.u0) / self.period_u)
        lap = np.where(u - self.u0 - lap * self.period_u >= self.period_u, lap + 1, lap)
        return lap, u - lap * self.period_u

    def point(self, u: np.ndarray, nu: int = 0) -> np.ndarray:
        return self._point(self._lap(np.asarray(u, dtype=float))[1], nu)

    def _speed(self, u: np.ndarray) -> np.ndarray:
        return np.hypot(*self._point(u, 1).T)

    def s_of_u(self, u: np.ndarray) -> np.ndarray:
        """Arc length from the start to the (unrolled) parameter u."""
        lap, v = self._lap(np.atleast_1d(np.asarray(u, dtype=float)))
        j = np.clip(np.searchsorted(self.cells, v, side="right") - 1, 0, len(self.cells) - 2)
        a = self.cells[j]
        nodes = a[:, None] + 0.5 * (v - a)[:, None] * (_GL_X + 1)
        part = 0.5 * (v - a) * (self._speed(nodes.ravel()).reshape(nodes.shape) @ _GL_W)
        return lap * self.length + self.cell_s[j] + part

    def u_of_s(self, s: np.ndarray) -> np.ndarray:
        """The (unrolled) parameter at arc length s: Newton on s(u) = s inside s's quadrature cell."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self.closed:
            lap = np.floor(s / self.length)
            r = s - lap * self.length
        else:
            lap, r = np.zeros_like(s), np.clip(s, 0.0, self.length)
        j = np.clip(np.searchsorted(self.cell_s, r, side="right") - 1, 0, len(self.cells) - 2)
        lo, hi = self.cells[j], self.cells[j + 1]
        u = lo + (hi - lo) * (r - self.cell_s[j]) / (self.cell_s[j + 1] - self.cell_s[j])
        for _ in range(8):
            step = (self.s_of_u(u) - r) / self._speed(u)
            u = np.clip(u - step, lo, hi)
            if np.all(np.abs(step) <= 1e-15 * (1 + np.abs(u))):
                break
        return u + lap * self.period_u

    def chord(self, ua: np.ndarray, ub: np.ndarray) -> np.ndarray:
        """p(ub) - p(ua) for unrolled parameters ua <= ub, as the integral of p' cell by cell:
        no cancellation between two nearby positions, so its direction is exact to round-off even
        for a chord of 1e-4 m far from the origin (where p(ub) - p(ua) would lose ~1e-12 rad)."""
        a_all, b_all, owner = [], [], []
        base = self.cells[:-1]
        for i, (a, b) in enumerate(zip(np.atleast_1d(ua), np.atleast_1d(ub))):
            if self.closed:
                laps = np.arange(np.floor((a - self.u0) / self.period_u), np.floor((b - self.u0) / self.period_u) + 1)
                edges = (base[None, :] + laps[:, None] * self.period_u).ravel()
            else:
                edges = base
            cuts = [a, *edges[(edges > a) & (edges < b)], b]
            a_all += cuts[:-1]
            b_all += cuts[1:]
            owner += [i] * (len(cuts) - 1)
        a, b = np.array(a_all), np.array(b_all)
        nodes = a[:, None] + 0.5 * (b - a)[:, None] * (_GL_X + 1)
        d1 = self.point(nodes.ravel(), 1).reshape(*nodes.shape, 2)
        parts = 0.5 * (b - a)[:, None] * np.einsum("ijk,j->ik", d1, _GL_W)
        out = np.zeros((len(np.atleast_1d(ua)), 2))
        np.add.at(out, np.array(owner), parts)
        return out

    # --- geometry at arc length s ------------------------------------------------------------
    def heading_u(self, u: np.ndarray) -> np.ndarray:
        """Continuous (unwrapped) tangent heading at the unrolled parameter u."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        lap, v = self._lap(u)
        d1 = self._point(v, 1)
        base = np.interp(v, self.cells, self.cell_heading)
        return base + _wrap(np.arctan2(d1[:, 1], d1[:, 0]) - base) + lap * self.turn

    def curvature_u(self, u: np.ndarray) -> np.ndarray:
        v = self._lap(np.atleast_1d(np.asarray(u, dtype=float)))[1]
        d1, d2 = self._point(v, 1), self._point(v, 2)
        return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3

    def position(self, s: np.ndarray) -> np.ndarray:
        return self.point(self.u_of_s(s))

    def heading(self, s: np.ndarray) -> np.ndarray:
        return self.heading_u(self.u_of_s(s))

    def curvature(self, s: np.ndarray) -> np.ndarray:
        return self.curvature_u(self.u_of_s(s))


def spline(points: np.ndarray, closed: bool = False) -> Curve:
    """A C2 cubic spline through the waypoints, in the chord-length parameter (scipy's CubicSpline,
    periodic when closed, 'not-a-knot' ends otherwise), read by true arc length.

    Chord length is invariant under shifts and rotations, so a moved copy of the waypoints gives the
    moved curve. `points` are distinct consecutive waypoints; a closed path lists its first point once.
    """
    from scipy.interpolate import CubicSpline

    pts = np.asarray(points, dtype=float)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if len(pts) == 2:  # a line: the spline would be its own chord anyway
        cs = CubicSpline(u, pts, bc_type="natural")
    else:
        cs = CubicSpline(u, pts, bc_type="periodic" if closed else "not-a-knot")
    return Curve(lambda v, nu: cs(v, nu), u, closed)


def lines_and_arcs(pieces, start=(0.0, 0.0, 0.0), closed: bool = False) -> Curve:
    """Tangent-continuous straight lines (curvature 0) and circular arcs (curvature 1/R, > 0 to the
    left), given as (length, curvature) pairs from the pose `start`; u is the arc length itself.
    Positions use the exact chord 2 sin(kappa s / 2) / kappa, so the arcs are circles to round-off."""
    lengths = np.array([p[0] for p in pieces], dtype=float)
    kappa = np.array([p[1] for p in pieces], dtype=float)
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    x0 = np.empty((len(pieces) + 1, 3))
    x0[0] = start
    for i, (L, k) in enumerate(zip(lengths, kappa)):
        x0[i + 1] = _advance(x0[i], L, k)

    def point(u: np.ndarray, nu: int) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        i = np.clip(np.searchsorted(ends, u, side="right") - 1, 0, len(pieces) - 1)
        sigma, k = u - ends[i], kappa[i]
        if nu == 0:
            return _advance(x0[i], sigma, k)[:, :2]
        theta = x0[i, 2] + k * sigma
        tangent = np.column_stack([np.cos(theta), np.sin(theta)])
        return tangent if nu == 1 else k[:, None] * np.column_stack([-tangent[:, 1], tangent[:, 0]])

    return Curve(point, ends, closed)


def _advance(pose: np.ndarray, sigma, kappa) -> np.ndarray:
    """Pose after `sigma` metres on a line (kappa = 0) or an arc of curvature kappa."""
    pose, sigma, kappa = np.asarray(pose, dtype=float), np.asarray(sigma, dtype=float), np.asarray(kappa, dtype=float)
    half = 0.5 * kappa * sigma
    chord = sigma * np.sinc(half / np.pi)
    gamma = pose[..., 2] + half
    return np.stack([pose[..., 0] + chord * np.cos(gamma), pose[..., 1] + chord * np.sin(gamma),
                     pose[..., 2] + 2 * half], axis=-1)


def smooth_turns(pieces, start=(0.0, 0.0, 0.0), closed: bool = False) -> Curve:
    """Lines and smooth turns, given as (length, turn angle) pairs from the pose `start`; u is the arc
    length. A turn of angle A over length L has curvature (A / L)(1 - cos(2 pi sigma / L)): zero at
    both ends, peak 2 A / L mid-turn, so heading and curvature are continuous everywhere (no step of
    curvature where a line meets a turn, unlike a circular arc). Positions are the heading's
    integral by Gauss-Legendre quadrature on each piece's cells (exact to round-off here)."""
    lengths = np.array([p[0] for p in pieces], dtype=float)
    turn = np.array([p[1] for p in pieces], dtype=float)
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    theta0 = start[2] + np.concatenate([[0.0], np.cumsum(turn)])

    def heading(u: np.ndarray, nu: int) -> np.ndarray:
        i = np.clip(np.searchsorted(ends, u, side="right") - 1, 0, len(pieces) - 1)
        xi = np.clip((u - ends[i]) / lengths[i], 0.0, 1.0)
        if nu == 0:
            return theta0[i] + turn[i] * (xi - np.sin(2 * np.pi * xi) / (2 * np.pi))
        return turn[i] / lengths[i] * (1 - np.cos(2 * np.pi * xi))

    cells = np.concatenate([np.linspace(a, b, SUBDIVIDE + 1)[:-1] for a, b in zip(ends[:-1], ends[1:])] + [ends[-1:]])

    def integral(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        nodes = a[:, None] + 0.5 * (b - a)[:, None] * (_GL_X + 1)
        th = heading(nodes.ravel(), 0).reshape(nodes.shape)
        return 0.5 * (b - a)[:, None] * np.column_stack([np.cos(th) @ _GL_W, np.sin(th) @ _GL_W])

    cell_p = np.asarray(start[:2], dtype=float) + np.vstack([[0.0, 0.0], np.cumsum(integral(cells[:-1], cells[1:]), axis=0)])

    def point(u: np.ndarray, nu: int) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if nu == 0:
            j = np.clip(np.searchsorted(cells, u, side="right") - 1, 0, len(cells) - 2)
            return cell_p[j] + integral(cells[j], u)
        th = heading(u, 0)
        tangent = np.column_stack([np.cos(th), np.sin(th)])
        return tangent if nu == 1 else heading(u, 1)[:, None] * np.column_stack([-tangent[:, 1], tangent[:, 0]])

    return Curve(point, ends, closed)
