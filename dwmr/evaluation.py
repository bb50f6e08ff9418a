"""Performance figures of a run, computed from its log alone (true motion against the reference).

At the samples the true position is compared with the reference pose. Between samples the
reference is the exact model's arc under the held reference inputs, and the robot's motion is
the plant's trace (MuJoCo, 1 kHz) or, on the kinematic plant, the exact arc under the held
command: the largest distance between the two is what a coarse sampling period hides.
"""
from __future__ import annotations

import numpy as np

from dwmr.kinematics import step_exact
from dwmr.runlog import RunLog

SUBSAMPLES = 20  # points per sample on the reference's inter-sample arcs
WINDOW_S = 1.0  # the nearest path point is looked for within this time of the robot's own


def position_error(log: RunLog) -> np.ndarray:
    s = log.signals
    return np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"])


def _arcs(poses: np.ndarray, inputs: np.ndarray, T: float, m: int) -> np.ndarray:
    """Positions at j T / m, j = 0 .. m - 1, along each held arc, in time order: (len * m, 2)."""
    out = np.empty((len(poses), m, 2))
    out[:, 0] = poses[:, :2]
    for j in range(1, m):
        out[:, j] = step_exact(poses, inputs, j * T / m)[:, :2]
    return out.reshape(-1, 2)


def path_deviation(log: RunLog) -> float:
    """Largest distance [m] from the true motion (between samples too) to the reference path."""
    s, T = log.signals, log.config["T"]
    n = log.samples
    if n == 0:
        return float("nan")
    ref_pose = np.column_stack([s["x1_d"], s["x2_d"], s["theta0_d"]])
    ref_u = np.column_stack([s["u1_d"], s["u2_d"]])
    ref_xy = _arcs(ref_pose, ref_u, T, SUBSAMPLES)
    ref_t = (np.arange(n)[:, None] * T + np.arange(SUBSAMPLES) / SUBSAMPLES * T).reshape(-1)
    if log.trace is not None:
        cols = log.trace_columns
        tr_t = log.trace[:, cols.index("t")]
        tr_xy = log.trace[:, [cols.index("x1"), cols.index("x2")]]
    else:
        true_pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
        tr_xy = _arcs(true_pose, np.column_stack([s["u1"], s["u2"]]), T, SUBSAMPLES)
        tr_t = ref_t
    dt = T / SUBSAMPLES
    w = max(1, int(np.ceil(max(WINDOW_S, 2 * T) / dt)))
    idx = np.clip(np.rint(tr_t / dt).astype(int), 0, len(ref_t) - 1)
    best = np.full(len(tr_t), np.inf)
    for o in range(-w, w + 1):
        j = idx + o
        ok = (j >= 0) & (j < len(ref_t))
        d = np.hypot(*(tr_xy[ok] - ref_xy[j[ok]]).T)
        best[ok] = np.minimum(best[ok], d)
    return float(best.max())


def performance(log: RunLog, l: float = 0.144) -> dict:
    """The study's figures: errors at and between samples, IAE, effort, saturation, commutations.

    effort = T sum(u1^2 + (l u2)^2) [m^2/s], the commanded wheel-rim speeds' energy; sat_time_s =
    T sum(sat) (MuJoCo only); iae = T sum(|position error|) [m s].
    """
    s, T = log.signals, log.config["T"]
    if log.samples == 0:
        return {}
    pos = position_error(log)
    law = s["law"]
    return {
        "max_position_error_true": float(pos.max()),
        "rms_position_error_true": float(np.sqrt(np.mean(pos**2))),
        "max_heading_error_true": float(np.max(np.abs(s["theta0_true"] - s["theta0_d"]))),
        "max_path_deviation": path_deviation(log),
        "iae": float(T * pos.sum()),
        "effort": float(T * np.sum(s["u1"] ** 2 + (l * s["u2"]) ** 2)),
        "sat_time_s": float(T * np.sum(s["sat"])) if "sat" in s else 0.0,
        "switches": int(np.sum(law[1:] != law[:-1])),
    }
