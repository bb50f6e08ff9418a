"""Errors against the continuous path itself: cross-track, along-track and heading error.

Each point of the robot's motion is projected onto the reference's curve (not onto its sampled
poses): the nearest point is sought on the part of the curve the reference traverses within
WINDOW_S of the point's time and MARGIN_M beyond it (so that a path passing near itself later,
the figure-eight's crossing, is not mistaken for the nearby branch), on a polyline of the curve first, then by
Newton steps on the curve's parameter until the offset is normal to the tangent (for the motion
between samples, only where the polyline's distance is within its sagitta of the largest).

cross-track: signed distance to the curve, > 0 to the left of its direction of travel;
along-track: arc length of the nearest point less the reference's arc length at that time
(> 0: ahead); heading error: the robot's heading less the tangent's at the nearest point.
"""
from __future__ import annotations

import numpy as np

from dwmr.logs.evaluation import WINDOW_S, motion
from dwmr.model.paths.curve import _wrap
from dwmr.model.references import Reference
from dwmr.logs.runlog import RunLog

POLYLINE_M = 0.05  # spacing of the polyline the search starts from
MARGIN_M = 0.3  # the window also reaches this far along the curve: a robot lagging a slow reference


class CurveProjection:
    """Nearest points on a reference's curve, searched along what the reference covers in a window."""

    def __init__(self, reference: Reference):
        self.curve, self.T = reference.curve, reference.T
        self.arc = reference.arc
        total = float(reference.arc.max())
        n = max(2, int(np.ceil(total / POLYLINE_M)))
        self.s = np.linspace(0.0, total, n + 1)
        self.u = self.curve.u_of_s(self.s)
        self.p = self.curve.point(self.u)
        # per segment, the largest curvature near it: twice the largest at its own and its neighbours'
        # vertices (against a peak between them)
        k = np.abs(self.curve.curvature_u(self.u))
        near = np.maximum.reduce([k[np.clip(np.arange(n) + o, 0, n)] for o in (-1, 0, 1, 2)])
        self.kappa_segment = 2 * near
        self._px, self._py = self.p[:, 0], self.p[:, 1]
        self._dx, self._dy = np.diff(self._px), np.diff(self._py)
        self._inv = 1.0 / (self._dx**2 + self._dy**2)
        self._times = np.arange(len(self.arc)) * self.T

    def _window(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Polyline indices (lo, hi) of the arc the reference covers within WINDOW_S of t, and MARGIN_M."""
        w = max(WINDOW_S, 2 * self.T)
        k = np.arange(len(self.arc)) * self.T
        lo = np.interp(t - w, k, self.arc) - MARGIN_M
        hi = np.interp(t + w, k, self.arc) + MARGIN_M
        step = self.s[1]
        return (np.clip(np.floor(lo / step), 0, len(self.s) - 2).astype(int),
                np.clip(np.ceil(hi / step), 1, len(self.s) - 1).astype(int))

    def nearest_on_polyline(self, q: np.ndarray, t: np.ndarray):
        """(distance, parameter, window lo, window hi) of the nearest point of the polyline to each q."""
        d, _, u, lo, hi = self._nearest(q, t)
        return d, u, lo, hi

    def _nearest(self, q: np.ndarray, t: np.ndarray):
        """(distance, segment, parameter, window lo, window hi) of the nearest polyline point."""
        lo, hi = self._window(t)
        qx, qy = np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1])
        best = np.full(len(q), np.inf)
        seg, frac = lo.copy(), np.zeros(len(q))
        last = hi - 1
        for o in range(int((hi - lo).max())):  # a shorter window repeats its last segment: no change
            i = np.minimum(lo + o, last)
            d2, f = self._to_segment(qx, qy, i)
            closer = d2 < best
            np.copyto(best, d2, where=closer)
            np.copyto(seg, i, where=closer)
            np.copyto(frac, f, where=closer)
        return np.sqrt(best), seg, self.u[seg] + frac * (self.u[seg + 1] - self.u[seg]), lo, hi

    def _to_segment(self, qx: np.ndarray, qy: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(squared distance, fraction along it) from each point (qx, qy) to polyline segment i:
        f = clip((ex dx + ey dy) / |d|^2, 0, 1), d2 = (ex - f dx)^2 + (ey - f dy)^2, in place (a
        1 kHz trace is measured against every segment of its windows)."""
        ex, ey, dxi, dyi = qx - self._px[i], qy - self._py[i], self._dx[i], self._dy[i]
        f = ex * dxi
        f += ey * dyi
        f *= self._inv[i]
        np.clip(f, 0.0, 1.0, out=f)
        d2, e = f * dxi, f * dyi
        np.subtract(ex, d2, out=d2)
        np.subtract(ey, e, out=e)
        d2 *= d2
        e *= e
        d2 += e
        return d2, f

    def _candidates(self, q: np.ndarray, t: np.ndarray, h2: float) -> np.ndarray:
        """The points (indices, ascending) that can set `max_distance`'s band or fall in it.

        A point's polyline distance is at most its distance to the three segments around where it
        projects on the segment the reference is on at its time (segments of its window, measured
        as `_nearest` measures them); the band's lower edge, max(distance - sagitta), is at least
        that of the points of largest such bound, measured in full. A point whose bound plus the
        largest sagitta is below that edge can neither set the edge nor reach it."""
        lo, hi = self._window(t)
        qx, qy = np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1])
        r = np.clip(np.floor(np.interp(t, self._times, self.arc) / self.s[1]), lo, hi - 1).astype(int)
        along = ((qx - self._px[r]) * self._dx[r] + (qy - self._py[r]) * self._dy[r]) * self._inv[r]
        at = r + np.floor(np.clip(along, -len(self.s), len(self.s))).astype(int)
        bound2 = np.full(len(q), np.inf)
        for o in (-1, 0, 1):
            np.minimum(bound2, self._to_segment(qx, qy, np.clip(at + o, lo, hi - 1))[0], out=bound2)
        bound = np.sqrt(bound2)
        top = np.argpartition(-bound, min(63, len(q) - 1))[:64]
        d, seg, *_ = self._nearest(q[top], t[top])
        edge = float(np.max(d - h2 * self.kappa_segment[seg] / 8))
        return np.flatnonzero(bound + h2 * float(self.kappa_segment.max()) / 8 + 1e-9 >= edge)

    def refine(self, q: np.ndarray, u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, signed distance) of the nearest curve point, by Newton on g(u) = (p(u) - q) . p'(u) = 0
        from the polyline's nearest point, within the window."""
        u_lo, u_hi = self.u[lo], self.u[hi]
        p = self.curve.point(u)
        for _ in range(8):  # a step is taken only where it brings the point closer (no distance maxima)
            d1, d2 = self.curve.point(u, 1), self.curve.point(u, 2)
            r = p - q
            g = np.einsum("ij,ij->i", r, d1)
            dg = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", r, d2)
            trial = np.clip(u - np.divide(g, dg, out=np.zeros_like(g), where=dg > 0), u_lo, u_hi)
            p_trial = self.curve.point(trial)
            # (a step below 1 um is Newton's final convergence, where distances differ by round-off)
            better = (np.einsum("ij,ij->i", p_trial - q, p_trial - q) <= np.einsum("ij,ij->i", r, r)) | \
                (np.abs(trial - u) * np.hypot(*d1.T) < 1e-6)
            u, p = np.where(better, trial, u), np.where(better[:, None], p_trial, p)
        # the distance, signed by the side of the tangent (at a window's end the offset is not normal)
        d1 = self.curve.point(u, 1)
        side = d1[:, 0] * (q[:, 1] - p[:, 1]) - d1[:, 1] * (q[:, 0] - p[:, 0])
        return u, np.where(side < 0, -1.0, 1.0) * np.hypot(*(q - p).T)

    def project(self, q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, signed distance) of the nearest curve point to each q (n, 2) at times t (n,)."""
        _, u, lo, hi = self.nearest_on_polyline(q, t)
        return self.refine(q, u, lo, hi)

    def max_distance(self, q: np.ndarray, t: np.ndarray, chunk: int = 512) -> float:
        """max |distance| to the curve over many points. A point's polyline distance differs from its
        curve distance by at most the sagitta h^2 kappa / 8 of its segment, so only the points whose
        polyline distance plus sagitta reaches the largest distance less sagitta can hold the
        maximum. Those are refined on the curve in decreasing order of that bound, a chunk at a
        time, until the rest cannot beat the largest found: a slow, even error leaves thousands of
        1 kHz points in the band, and on straight stretches the sagitta is 0. Only the points that
        can set the band or fall in it (`_candidates`) are searched on the whole polyline."""
        h2 = (self.s[1] - self.s[0]) ** 2
        keep = self._candidates(q, t, h2)
        q, t = q[keep], t[keep]
        d, seg, u, lo, hi = self._nearest(q, t)
        sagitta = h2 * self.kappa_segment[seg] / 8
        bound = d + sagitta + 1e-12
        near = np.flatnonzero(bound >= np.max(d - sagitta))
        near = near[np.argsort(-bound[near], kind="stable")]
        best = -np.inf
        for start in range(0, len(near), chunk):
            idx = near[start:start + chunk]
            if bound[idx[0]] < best:
                break
            best = max(best, float(np.max(np.abs(self.refine(q[idx], u[idx], lo[idx], hi[idx])[1]))))
        return best

    def reference_arc(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, np.arange(len(self.arc)) * self.T, self.arc)


def curve_errors(log: RunLog) -> dict:
    """Metrics of the run against its reference's continuous curve ({} when it has none).

    Metrics: max and rms |cross-track| and max |along-track| [m], max |heading error| [rad] at the
    samples; `max_path_deviation_curve`, the largest distance from the motion between samples
    (the 1 kHz trace, or the kinematic robot's exact arcs) to the curve; and the reference's own
    offsets from the curve: `max_reference_heading_offset` [rad] (its heading against the tangent,
    the price of sampled positions on the curve) and `max_reference_off_curve` [m].
    """
    reference = log.reference
    if reference is None or reference.curve is None or log.samples == 0:
        return {}
    s, T, n = log.signals, reference.T, log.samples
    proj = CurveProjection(reference)
    t = np.arange(n) * T
    q = np.column_stack([s["x1_true"], s["x2_true"]])
    u, cross = proj.project(q, t)
    along = proj.curve.s_of_u(u) - proj.reference_arc(t)
    heading = _wrap(s["theta0_true"] - proj.curve.heading_u(u))
    tr_t, tr_q = motion(log)
    between = proj.max_distance(tr_q, tr_t)
    ref_off = proj.max_distance(reference.poses[:, :2], np.arange(len(reference.poses)) * T)
    ref_heading = _wrap(reference.poses[:, 2] - proj.curve.heading(reference.arc))
    return {
        "max_cross_track_error": float(np.max(np.abs(cross))),
        "rms_cross_track_error": float(np.sqrt(np.mean(cross**2))),
        "max_along_track_error": float(np.max(np.abs(along))),
        "max_heading_error_path": float(np.max(np.abs(heading))),
        "max_path_deviation_curve": max(between, float(np.abs(cross).max())),
        "max_reference_heading_offset": float(np.max(np.abs(ref_heading))),
        "max_reference_off_curve": ref_off,
    }
