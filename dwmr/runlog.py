"""What one closed-loop run leaves behind, in memory: the input of every writer and plot.

The loop fills a RunLog; `signals.csv`, `metrics.json`, `run.rrd` and the figures are all
written from it afterwards, so that recording observes the run and never steers it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Event:
    """Something that happened at sample k: kind is 'commutation', 'saturation' or 'failure'."""

    k: int
    t: float
    kind: str
    message: str


@dataclass
class RunLog:
    """A finished (or failed) run.

    signals: one array per column of `signals.csv`, all of length `samples`; `law` holds str.
    trace: true motion between samples (rows of `trace_columns`, first column time), or None.
    config: the run's configuration (path, plant, T, eps, poles, gains, plant description ...).
    metrics: the summary written to `metrics.json` (includes config keys).
    failure: None, or a one-line reason with the sample at which the run stopped.
    """

    config: dict
    signals: dict[str, np.ndarray]
    trace: np.ndarray | None = None
    trace_columns: tuple[str, ...] = ()
    events: list[Event] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    failure: str | None = None

    @property
    def samples(self) -> int:
        return len(self.signals["k"])
