"""Round-off ensembles: one run repeated over tiny perturbations, its figures as median and spread.

A closed loop with dry friction, quantised encoders and a commuted law can be sensitive to its
last digits: another engine version, CPU or compiler moves its round-off, and an ill-conditioned
run then moves by more than its third digit. So a figure that the docs quote is the median over
an ensemble, with its spread (min-max). Member 0 is the run as specified; member m >= 1 starts
the robot with its initial pose offset by ROUNDOFF (1e-9 m in x1 and x2, 1e-9 rad in heading)
times standard normal draws seeded by m: far below anything the robot can sense (an encoder
count is 7e-6 m of wheel travel), so any spread it shows is the run's own conditioning.

A cell whose spread exceeds SENSITIVE (5 %) of its median is marked; two cells differ only where
their ranges do not overlap (`Spread.tie`).
"""
from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

ROUNDOFF = 1e-9  # m (x1, x2) and rad (heading): the scale of a member's initial offset
SEED = 20261219  # with the member number, the seed of its draws (numpy's PCG64: the same on every machine)
DEFAULT_MEMBERS = 5  # `dwmr run`'s ensemble, and the studies'
SENSITIVE = 0.05  # a spread above this fraction of the median is marked
FLOOR = 10 * ROUNDOFF  # ... unless it is no wider than this: then it is the members' offsets themselves
MARK = "*"


def offset(member: int) -> tuple[float, float, float]:
    """Member `member`'s offset of the initial pose (DX, DY, DTHETA); (0, 0, 0) for member 0."""
    if isinstance(member, bool) or not isinstance(member, (int, np.integer)) or member < 0:
        raise ValueError(f"member must be an integer >= 0 (0: the run unperturbed), got {member!r}")
    if member == 0:
        return (0.0, 0.0, 0.0)
    draw = np.random.default_rng((SEED, int(member))).standard_normal(3)
    return tuple(float(ROUNDOFF * v) for v in draw)


def check_members(n) -> int:
    """An ensemble size: an integer >= 1 (1: the run alone); ValueError naming --ensemble."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 1000:
        raise ValueError(f"--ensemble must be a whole number of runs from 1 to 1000 (1: no ensemble), got {n!r}")
    return int(n)


@dataclass(frozen=True)
class Spread:
    """A figure over an ensemble: its median, min and max over `n` finished members."""

    median: float
    lo: float
    hi: float
    n: int

    @property
    def relative(self) -> float:
        """(max - min) / |median|; 0 for a figure that does not move, inf about a zero median."""
        width = self.hi - self.lo
        return 0.0 if width == 0 else math.inf if self.median == 0 else width / abs(self.median)

    @property
    def sensitive(self) -> bool:
        """A spread above SENSITIVE of the median, and wider than the perturbation itself could
        make it (FLOOR): the 1e-9 offsets of an exact design's kinematic runs are not amplification."""
        return self.relative > SENSITIVE and self.hi - self.lo > FLOOR

    def tie(self, other: Spread) -> bool:
        """Whether the two ranges overlap: neither figure is then better than the other."""
        return self.lo <= other.hi and other.lo <= self.hi

    def text(self, scale: float = 1.0, digits: int = 3) -> str:
        """'8.46 (8.11-10.7)' in units of 1/scale, marked '*' when sensitive; the median alone
        when the ensemble has one member or its range does not show at these digits."""
        f = lambda v: f"{v * scale:.{digits}g}"
        if self.n == 1 or f(self.lo) == f(self.hi):  # no spread at these digits
            return f(self.median)
        return f"{f(self.median)} ({f(self.lo)}-{f(self.hi)}){MARK if self.sensitive else ''}"

    def as_dict(self) -> dict:
        return {"median": self.median, "min": self.lo, "max": self.hi, "members": self.n,
                "spread": None if math.isinf(self.relative) else self.relative}


def spread(values: Iterable[float | None]) -> Spread | None:
    """The spread of the finite values (a failed member's None or NaN is left out); None if none."""
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return None
    return Spread(statistics.median(finite), min(finite), max(finite), len(finite))


def figures(runs: Sequence[dict], keys: Iterable[str]) -> dict[str, dict]:
    """{key: Spread.as_dict()} over the runs' metrics (each a metrics dict or a results row)."""
    out = {}
    for key in keys:
        s = spread(r.get(key) for r in runs)
        if s is not None:
            out[key] = s.as_dict()
    return out


def cell(rows: Sequence[dict], metric: str) -> Spread | None:
    """A study table's cell over its runs (an ensemble's members, and seeds where a scenario has
    them): the spread of `metric`, None when any run failed or there is none."""
    if not rows or any(r.get("failure") for r in rows):
        return None
    return spread(float(r[metric]) if r[metric] not in ("", "None", None) else None for r in rows)


def cell_text(s: Spread | None, scale: float = 1.0, digits: int = 3) -> str:
    """A cell as a table shows it: 'failed' (a run failed), or Spread.text."""
    return "failed" if s is None else s.text(scale, digits)


LEGEND = (f"Each cell is the median over a round-off ensemble (and seeds, where a scenario has them) with the "
          f"min-max in brackets; {MARK} marks a spread above {SENSITIVE:.0%} of the median. Two cells differ only "
          f"where their ranges do not overlap.")
