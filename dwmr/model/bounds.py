"""The bounds every path and run is checked against, before anything is allocated: what a run
holds in memory, and where a double still resolves the robot's motion.

A run holds every sample in memory (its log row, about 5 kB on the kinematic plant; with the
MuJoCo plant's 1 ms trace, about 35 kB at T = 2 ms), so a path is at most MAX_SAMPLES samples
long at the run's T. A speed profile is a 2 mm grid along the path (dwmr.model.paths.profile), so
a path is at most MAX_LENGTH_M long, all its laps. Its points, and the robot's start, lie within
FLOOR_M of the origin. Each check is a ValueError naming what it bounds.
"""
from __future__ import annotations

MAX_SAMPLES = 100_000  # samples of a path: the 70 s paper path at T = 1 ms, about 0.5 GB on the kinematic plant
MAX_LENGTH_M = 2000.0  # a path's length (all its laps): 1e6 cells of the profile's grid, about 0.3 GB
FLOOR_M = 1e4  # m from the origin: far beyond a path's length, and where a double still resolves 1e-12 m


def sample_count(duration: float, T: float, what: str) -> float:
    """duration / T, the samples of `what` at period T (not rounded), once it is known to be at most
    MAX_SAMPLES; a ValueError naming the duration and --T otherwise."""
    count = duration / T
    if not count <= MAX_SAMPLES:  # also inf and nan
        raise ValueError(f"{what} lasts {duration:.6g} s, {count:.3g} samples at --T = {T} s: allowed at most "
                         f"{MAX_SAMPLES} samples (a run holds them all in memory); shorten its duration or "
                         f"lengthen --T")
    return count


def check_length(length: float, what: str) -> None:
    """A ValueError naming `what`'s length unless it is at most MAX_LENGTH_M (also inf and nan)."""
    if not length <= MAX_LENGTH_M:
        raise ValueError(f"{what} is {length:.6g} m long (all its laps): allowed at most {MAX_LENGTH_M:g} m "
                         f"(a speed profile is computed on a 2 mm grid along it, in memory)")
