"""Performance figures of a run, computed from its log alone (true motion against the reference).

At the samples the true position is compared with the reference pose. Between samples the
reference is the exact model's arc under the held reference inputs, and the robot's motion is
the plant's trace (MuJoCo, 1 kHz) or, on the kinematic plant, the exact arc under the held
command: the largest distance between the two is what a coarse sampling period hides.
"""
from __future__ import annotations

import numpy as np

from dwmr.model.kinematics import step_exact
from dwmr.model.geometry import of_run
from dwmr.logs.runlog import RunLog

SETTLE_M = 0.01  # settling band of the true position error
TRANSIENT_S = 10.0  # "after the transient": from this time on
SUBSAMPLES = 20  # points per sample on the kinematic robot's own inter-sample arcs
WINDOW_S = 1.0  # the nearest path point is looked for within this time of the robot's own
# a run has lost its path when, after the transient, the robot is this far from the reference:
# most of its own axle (0.288 m) off the path, fifty times the paper run's largest error
LOST_PATH_M = 0.25


def position_error(log: RunLog, pose: str = "true", against: str = "reference") -> np.ndarray:
    """The distance at each sample between the true or odometry (`"odometry"`: the controller's
    x1, x2) position and the reference's (or, `against="true"`, the true position)."""
    s = log.signals
    columns = {"true": ("x1_true", "x2_true"), "odometry": ("x1", "x2"), "reference": ("x1_d", "x2_d")}
    (ax, ay), (bx, by) = columns[pose], columns[against]
    return np.hypot(s[ax] - s[bx], s[ay] - s[by])


def _arcs(poses: np.ndarray, inputs: np.ndarray, T: float, m: int) -> np.ndarray:
    """Positions at j T / m, j = 0 .. m - 1, along each held arc, in time order: (len * m, 2)."""
    out = np.empty((len(poses), m, 2))
    out[:, 0] = poses[:, :2]
    for j in range(1, m):
        out[:, j] = step_exact(poses, inputs, j * T / m)[:, :2]
    return out.reshape(-1, 2)


def motion(log: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """(t, positions) of the true motion between samples too: the plant's trace (MuJoCo, 1 kHz) or,
    on the kinematic plant, SUBSAMPLES points a sample on the exact arc under the held command."""
    s, T = log.signals, log.T
    if log.trace is not None:
        cols = log.trace_columns
        return log.trace[:, cols.index("t")], log.trace[:, [cols.index("x1"), cols.index("x2")]]
    pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
    xy = _arcs(pose, np.column_stack([s["u1"], s["u2"]]), T, SUBSAMPLES)
    return (np.arange(log.samples)[:, None] * T + np.arange(SUBSAMPLES) / SUBSAMPLES * T).reshape(-1), xy


def arc_distance(p: np.ndarray, pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Distance from each point p[i] (n, 2) to the arc the exact model (eqs. 5-6) traces from pose[i]
    under the held input u[i] for T: a circle of radius u1 / u2 about its centre, or a segment.

    Closed form, so a point on the path is at zero distance wherever it lies on the arc. Below a
    turn of 4e-8 rad the arc is taken as its chord: the sagitta (< 5e-9 L) is then smaller than the
    round-off of a centre 1 / turn lengths away.
    """
    return Arcs(pose, u, T).distance(p, slice(None))


class Arcs:
    """The exact model's arcs from pose[j] under the held u[j] for T, with what `distance` needs of
    each (its end, chord, centre, radius) computed once: a path's arcs are measured against many
    points each, and the same operations on the same numbers give the same values."""

    def __init__(self, pose: np.ndarray, u: np.ndarray, T: float) -> None:
        self.start, self.theta, u1, u2 = pose[:, :2], pose[:, 2], u[:, 0], u[:, 1]
        self.end = step_exact(pose, u, T)[:, :2]
        turn = u2 * T
        self.half_turn = 0.5 * turn
        self.curved = np.abs(turn) > 4e-8
        # straight: the chord, on which the projection is clipped
        self.ab = self.end - self.start
        self.ab2 = np.einsum("ij,ij->i", self.ab, self.ab)
        # curved: the position is c + R (sin phi, -cos phi), phi from theta to theta + turn
        R = np.divide(u1, u2, out=np.zeros_like(u1), where=self.curved)
        self.c = self.start + R[:, None] * np.column_stack([-np.sin(self.theta), np.cos(self.theta)])
        self.sign, self.radius = np.sign(R), np.abs(R)

    def distance(self, p: np.ndarray, j: np.ndarray | slice) -> np.ndarray:
        """Distance from each point p[i] to arc j[i] (`arc_distance`)."""
        start, curved = self.start[j], self.curved[j]
        ap = p - start
        # a path's arcs are mostly all curved (a circle) or all straight (a line): one formula then
        any_curved = bool(curved.any())
        if any_curved and curved.all():
            return self._on_arc(p, j, ap)
        ab, ab2 = self.ab[j], self.ab2[j]
        t = np.clip(np.divide(np.einsum("ij,ij->i", ap, ab), ab2, out=np.zeros_like(ab2), where=ab2 > 0), 0.0, 1.0)
        straight = np.hypot(*(ap - t[:, None] * ab).T)
        return np.where(curved, self._on_arc(p, j, ap), straight) if any_curved else straight

    def _on_arc(self, p: np.ndarray, j: np.ndarray | slice, ap: np.ndarray) -> np.ndarray:
        """Distance from each point p[i] to curved arc j[i]; ap = p - its start."""
        c, half_turn = self.c[j], self.half_turn[j]
        pc = p - c
        q = pc * self.sign[j][:, None]
        off_mid = (np.arctan2(q[:, 0], -q[:, 1]) - self.theta[j] - half_turn + np.pi) % (2 * np.pi) - np.pi
        to_circle = np.abs(np.hypot(*pc.T) - self.radius[j])
        to_ends = np.minimum(np.hypot(*ap.T), np.hypot(*(p - self.end[j]).T))
        return np.where(np.abs(off_mid) <= np.abs(half_turn), to_circle, to_ends)


def path_deviation(log: RunLog) -> float:
    """Largest distance [m] from the true motion (between samples too) to the reference path.

    The path is the reference's exact inter-sample arcs, each point of the motion compared with the
    arcs within WINDOW_S (at least two samples) of its own time, so that a path passing near itself
    later (the figure-eight's crossing) is not mistaken for the nearby one. Computed by
    `windowed_max_min`, in time linear in the samples and trace points.
    """
    s, T = log.signals, log.T
    n = log.samples
    if n == 0:
        return float("nan")
    ref_pose = np.column_stack([s["x1_d"], s["x2_d"], s["theta0_d"]])
    ref_u = np.column_stack([s["u1_d"], s["u2_d"]])
    tr_t, tr_xy = motion(log)
    k0 = np.clip(np.floor(tr_t / T + 1e-9).astype(int), 0, n - 1)  # each point's own sample
    w = max(2, int(np.ceil(WINDOW_S / T)))
    return windowed_max_min(tr_xy, k0, ref_pose, ref_u, T, w)


def windowed_max_min(p: np.ndarray, k0: np.ndarray, pose: np.ndarray, u: np.ndarray, T: float, w: int,
                     chunk: int = 4096) -> float:
    """max over points i of min over arcs j in [k0[i] - w, k0[i] + w] of arc_distance(p[i], arc j).

    Exact (the same value as trying every arc of every window) without trying them all:
    1. each point's distance to the arc of its own sample, and to the one where its along-track
       offset puts it (a motion behind or ahead of its reference), bounds its minimum from above
       (any arc of its window gives a bound: a tighter one, from more arcs, only spares step 2
       a few points, at the price of measuring them for every point);
    2. points are taken in decreasing order of that bound, in chunks; a point whose bound is below
       the best minimum found so far cannot raise the maximum and is never examined further;
    3. an examined point skips whole blocks of ~sqrt(w) arcs whose bounding disc is farther than
       its bound, and measures the arcs of the others.
    On a motion that stays near its own stretch of the path, step 2 ends after one chunk: the
    cost is a few arc distances per point, linear in points and samples.
    """
    n = len(pose)
    arcs = Arcs(pose, u, T)
    lo, hi = np.maximum(k0 - w, 0), np.minimum(k0 + w, n - 1)
    ub = np.full(len(p), np.inf)
    for a in range(0, len(p), 1 << 15):  # in pieces that stay in the cache: linear in practice too
        part = slice(a, a + (1 << 15))
        pp, kp, lp, hp, up = p[part], k0[part], lo[part], hi[part], ub[part]
        lag = _along_track_lag(pp, kp, pose, u, T)
        moved = np.flatnonzero(lag)  # a point without lag has its own sample's arcs already
        up[:] = arcs.distance(pp, kp)
        k = np.clip(kp[moved] + lag[moved], lp[moved], hp[moved])
        up[moved] = np.minimum(up[moved], arcs.distance(pp[moved], k))
    B = max(1, int(np.sqrt(2 * w + 1)))  # arcs per block
    centre, radius = _block_discs(pose, u, T, B)
    best = -np.inf
    order = np.argsort(-ub, kind="stable")
    for start in range(0, len(order), chunk):
        idx = order[start:start + chunk]
        idx = idx[ub[idx] > best]
        if len(idx) == 0:
            break
        best = max(best, float(_exact_min(p[idx], lo[idx], hi[idx], ub[idx], arcs, B, centre, radius).max()))
    return best


def _along_track_lag(p: np.ndarray, k0: np.ndarray, pose: np.ndarray, u: np.ndarray, T: float) -> np.ndarray:
    """Samples by which each point is ahead of (> 0) or behind its own sample's reference pose along
    the path: its offset along the reference heading over the arc length per sample (0 at rest)."""
    ref = pose[k0]
    along = (p[:, 0] - ref[:, 0]) * np.cos(ref[:, 2]) + (p[:, 1] - ref[:, 1]) * np.sin(ref[:, 2])
    step = np.abs(u[k0, 0]) * T
    lag = np.divide(along, step, out=np.zeros_like(along), where=step > 1e-12)
    return np.rint(np.clip(lag, -len(pose), len(pose))).astype(int)


def _block_discs(pose: np.ndarray, u: np.ndarray, T: float, B: int) -> tuple[np.ndarray, np.ndarray]:
    """For each block of B consecutive arcs, a disc holding all of them: centred on the block's
    middle sample, radius the farthest arc start plus that arc's length (|u1| T)."""
    n = len(pose)
    nb = -(-n // B)
    centre = pose[np.minimum(np.arange(nb) * B + B // 2, n - 1), :2]
    j = np.arange(nb * B).reshape(nb, B)
    jc = np.minimum(j, n - 1)
    reach = np.hypot(*(pose[jc, :2] - centre[:, None, :]).transpose(2, 0, 1)) + np.abs(u[jc, 0]) * T
    return centre, reach.max(axis=1) * (1 + 1e-12) + 1e-12  # a hair wider than round-off


def _exact_min(p, lo, hi, ub, arcs: Arcs, B, centre, radius) -> np.ndarray:
    """Each point's minimum over its window [lo, hi], skipping blocks that cannot beat ub."""
    b_lo, b_hi = lo // B, hi // B
    blocks = b_lo[:, None] + np.arange(int((b_hi - b_lo).max()) + 1)[None, :]
    valid = blocks <= b_hi[:, None]
    blocks = np.minimum(blocks, len(centre) - 1)
    gap = np.hypot(*(p[:, None, :] - centre[blocks]).transpose(2, 0, 1)) - radius[blocks]
    pi, bi = np.nonzero(valid & (gap < ub[:, None]))
    best = ub.copy()
    if len(pi):
        j = blocks[pi, bi][:, None] * B + np.arange(B)[None, :]  # the arcs of every kept block
        inside = (j >= lo[pi, None]) & (j <= hi[pi, None])
        rows = np.broadcast_to(pi[:, None], j.shape)[inside]
        j = j[inside]
        np.minimum.at(best, rows, arcs.distance(p[rows], j))
    return best


def performance(log: RunLog, l: float | None = None) -> dict:
    """The study's figures: errors at and between samples, IAE, effort, saturation.

    effort = T sum(u1^2 + (l u2)^2) [m^2/s], the commanded wheel-rim speeds' energy, with l the
    half axle of the robot the run simulated unless given (dwmr.model.geometry.of_run); sat_time_s =
    T sum(sat) (MuJoCo only); iae = T sum(|position error|) [m s]; max_model_step_error
    (`model_step_error`). From an initial error:
    max_odometry_error = the largest distance between the true and the odometry position (what the
    controller believes), max_tracking_error_odometry = the largest distance between the odometry
    position and the reference (the error the controller controls). settling_time_s = the first
    sample time from which the true position error stays within
    SETTLE_M (None if the last sample is outside), max_position_error_after_transient = the
    largest error from TRANSIENT_S on (None for a shorter run), final_position_error_true = the
    error at the last sample.
    """
    s, T = log.signals, log.T
    if log.samples == 0:
        return {}
    if l is None:
        l = of_run(log.config).half_axle
    pos = position_error(log)
    return {
        "max_position_error_true": float(pos.max()),
        "rms_position_error_true": float(np.sqrt(np.mean(pos**2))),
        "max_heading_error_true": float(np.max(np.abs(s["theta0_true"] - s["theta0_d"]))),
        "max_path_deviation": path_deviation(log),
        "iae": float(T * pos.sum()),
        "effort": float(T * np.sum(s["u1"] ** 2 + (l * s["u2"]) ** 2)),
        "sat_time_s": float(T * np.sum(s["sat"])) if "sat" in s else 0.0,
        "max_model_step_error": model_step_error(log),
        **transient(pos, T),
        # the true error splits into odometry's own error and the error the controller sees (and
        # controls); by the triangle inequality the first two bound the third at every sample
        "max_odometry_error": float(position_error(log, "odometry", "true").max()),
        "max_tracking_error_odometry": float(position_error(log, "odometry").max()),
    }


def model_step_error(log: RunLog) -> float | None:
    """Largest distance [m] between the true position at sample k + 1 and where the exact model
    (eq. 6) puts it from the true pose at k under the command held over sample k: how far the
    plant departs from the model the exact designs are built on within one hold, a disturbance
    that no design on that model can cancel before the next sample (round-off on the kinematic
    plant; None for a run of one sample)."""
    s, T = log.signals, log.T
    if log.samples < 2:
        return None
    pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
    predicted = step_exact(pose[:-1], np.column_stack([s["u1"], s["u2"]])[:-1], T)
    return float(np.max(np.hypot(*(pose[1:, :2] - predicted[:, :2]).T)))


def transient(pos: np.ndarray, T: float) -> dict:
    """Settling time to SETTLE_M, the largest error after TRANSIENT_S and the final error, and
    `lost_path`: whether the largest error after TRANSIENT_S (a shorter run: its final error)
    exceeds LOST_PATH_M."""
    outside = np.flatnonzero(pos > SETTLE_M)
    settled = 0 if len(outside) == 0 else outside[-1] + 1
    after = pos[int(np.ceil(TRANSIENT_S / T - 1e-9)):]
    late = float(after.max()) if len(after) else float(pos[-1])  # a run shorter than the transient: its end
    return {
        "settling_time_s": float(settled * T) if settled < len(pos) else None,
        "max_position_error_after_transient": float(after.max()) if len(after) else None,
        "final_position_error_true": float(pos[-1]),
        "lost_path": late > LOST_PATH_M,
    }
