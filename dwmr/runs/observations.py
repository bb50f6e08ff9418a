"""Section 5.2's observations of the prototype (Figs. 7-9), measured on a run of the paper's path.

The paper reports, for the real robot: peaks in w1 (Fig. 7) and in the voltages (Fig. 8) at the
two joints of the path, "produced by the coulomb friction of the motors because the robot
velocity is zero at these points"; that the commutation between w and w~ "does not influence the
control signals w1 and w2" (Fig. 7); and e3 "around zero as expected with small peaks at the
trajectory joints" (Fig. 9). `paper_observations` measures each on a RunLog:

- joints: where one segment of the path ends at rest and the next starts (run time: the sample
  at rest first, then the segment durations of the reference's geometry; 20.5 s and 50.5 s).
- peaks: within +-`window` s of a joint, the highest local maximum of a signal (a sample above
  both its neighbours) and its height above the larger neighbour; None if there is none.
- commutation: at each sample where the law changes, the step of w1 and w2 into it, against the
  largest step between other samples within +-`around` samples (the "sample-to-sample change
  away from it").

Pure arithmetic on the logged columns: it imports nothing from MuJoCo.
"""
from __future__ import annotations

import numpy as np

from dwmr.logs.runlog import RunLog

WINDOW = 1.5  # s either side of a joint in which a peak belongs to it
AROUND = 6  # samples either side of a commutation that set its comparison


def joint_times(log: RunLog) -> list[float]:
    """Run times of the path's interior joints (segments meeting at rest), s."""
    reference = log.config["reference"]
    durations = reference.get("geometry", {}).get("segment_durations_s", [])
    T = float(reference["T"])
    return [T + float(t) for t in np.cumsum(durations)[:-1]]


def peak(t: np.ndarray, y: np.ndarray, t_joint: float, window: float = WINDOW) -> dict | None:
    """The highest local maximum of y within +-window of t_joint: its time, value and height
    above the larger of its two neighbours; None if y has no local maximum there."""
    best = None
    for k in range(1, len(y) - 1):
        if abs(t[k] - t_joint) <= window and y[k] > y[k - 1] and y[k] > y[k + 1]:
            if best is None or y[k] > best["value"]:
                best = {"t": float(t[k]), "k": k, "value": float(y[k]),
                        "height": float(y[k] - max(y[k - 1], y[k + 1]))}
    return best


def commutation_steps(log: RunLog, column: str, around: int = AROUND) -> list[dict]:
    """At every commutation k: |y[k] - y[k-1]| and the largest such step at the other samples
    within +-around (commutations excluded)."""
    law, y = log.signals["law"], np.asarray(log.signals[column], dtype=float)
    switches = [k for k in range(1, len(law)) if law[k] != law[k - 1]]
    steps = np.abs(np.diff(y, prepend=y[0]))
    out = []
    for k in switches:
        others = [i for i in range(max(1, k - around), min(len(y), k + around + 1)) if i not in switches]
        out.append({"k": k, "t": float(log.signals["t"][k]), "step": float(steps[k]),
                    "largest_other_step": float(max(steps[i] for i in others))})
    return out


def paper_observations(log: RunLog, window: float = WINDOW) -> dict:
    """The Section 5.2 observations on a run of the paper path (see the module docstring)."""
    s = log.signals
    t = np.asarray(s["t"], dtype=float)
    joints = joint_times(log)
    signals = {"w1": s["w1"], "w2": s["w2"], "e3": s["e3"]}
    if "v_r" in s:
        signals.update(v_r=s["v_r"], v_l=s["v_l"])
    return {
        "joints_s": joints,
        "peaks": {name: [peak(t, np.asarray(y, dtype=float), tj, window) for tj in joints]
                  for name, y in signals.items()},
        "commutation": {name: commutation_steps(log, name) for name in ("w1", "w2")},
        "max_abs_e3": float(np.max(np.abs(s["e3"]))),
    }
