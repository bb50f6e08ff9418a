"""The summary of a run (`metrics.json`), computed once from its log, before anything is written.

Generic figures for every controller; the paper's (law counts, switches) only when the
controller has the paper's `law` column (dwmr.controllers.base).
"""
from __future__ import annotations

import numpy as np

from dwmr.logs.evaluation import performance
from dwmr.logs.deviation import curve_errors
from dwmr.logs.runlog import RunLog
from dwmr.versions import RUN_PACKAGES, differences, run_versions

ERRORS = ("e1", "e2", "e3")
# the figures of a run that a results table carries (dwmr.runs.sweep.flat_row) and an ensemble spreads
FIGURES = ("max_position_error_true", "rms_position_error_true", "max_heading_error_true", "max_path_deviation",
           "iae", "effort", "sat_time_s", "max_model_step_error", "switches", "settling_time_s",
           "max_position_error_after_transient", "final_position_error_true", "max_odometry_error",
           "max_tracking_error_odometry")


def compute_metrics(log: RunLog) -> dict:
    """The summary of a run, from its log alone."""
    s, n, T = log.signals, log.samples, log.T
    m = {
        "plant": log.part("plant"),
        "path": log.part("reference"),
        "controller": log.part("controller"),
        "T": T,
        "eps": log.part("controller", "eps"),
        "samples": n,
        "duration_s": n * T,
        "poles": log.part("controller", "poles"),
        "gains": log.part("controller", "gains"),
    }
    if "law" in log.controller_columns:  # the paper's commutation (eq. 21)
        laws = np.asarray(s["law"]).astype(str)
        m["law_counts"] = {"w": int(np.sum(laws == "w")), "w_tilde": int(np.sum(laws == "w_tilde"))}
        m["switches"] = int(np.sum(laws[1:] != laws[:-1]))
    m.update({
        "max_abs_error": {e: float(np.max(np.abs(s[e]))) if n else None for e in ERRORS},
        "rms_error": {e: float(np.sqrt(np.mean(s[e] ** 2))) if n else None for e in ERRORS},
        "failure": log.failure,
        "wall_s": log.wall_s,
    })
    m.update(performance(log))
    m.update(curve_errors(log))  # against the continuous path, when the reference carries its curve
    if m["wall_s"]:
        m["realtime_factor"] = m["duration_s"] / m["wall_s"]
    m["versions"] = run_versions()
    m["versions_differ_from_lock"] = differences(RUN_PACKAGES)
    m["config"] = log.config
    return m
