"""What one closed-loop run leaves behind, in memory: the input of every writer and plot.

The loop grows a `GrowingLog` sample by sample (an observer, such as the live Rerun stream, may
read it after each sample) and ends with its RunLog; the metrics are computed from that once
(dwmr.logs.metrics), and then `signals.csv`, `metrics.json`, `run.rrd` and the figures are written
from the two, so that recording observes the run and never steers it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dwmr.model.references import Reference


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

    signals: one array per column of `signals.csv`, all of length `samples` (dwmr.controllers.base
        gives the schema); string columns (the paper's `law`) hold str.
    T: the sampling period, s.
    controller_columns: the columns the controller declared (the rest are generic or the plant's).
    config: the run's configuration, namespaced: `controller`, `plant`, `reference`,
        `init_error`, and `spec` when the run came from a RunSpec.
    trace: true motion between samples (rows of `trace_columns`, first column time), or None.
    failure: None, or a one-line reason with the sample at which the run stopped.
    wall_s: wall-clock time of the loop, s.
    reference: the reference the run followed (its continuous curve gives the path errors).
    """

    config: dict
    signals: dict[str, np.ndarray]
    T: float
    controller_columns: tuple[str, ...] = ()
    trace: np.ndarray | None = None
    trace_columns: tuple[str, ...] = ()
    events: list[Event] = field(default_factory=list)
    failure: str | None = None
    wall_s: float | None = None
    reference: Reference | None = None

    @property
    def samples(self) -> int:
        return len(self.signals["k"])

    def part(self, namespace: str, key: str = "") -> object:
        """config[namespace][key] (the part's name when `key` is empty: its 'controller', 'plant'
        or 'path' entry), None when absent."""
        d = self.config.get(namespace) or {}
        return d.get(key or {"reference": "path"}.get(namespace, namespace))

    def numeric_columns(self) -> tuple[str, ...]:
        """The controller's declared columns that hold numbers (not the paper's `law`, say)."""
        return tuple(c for c in self.controller_columns if np.asarray(self.signals[c]).dtype.kind in "fiub")


@dataclass
class GrowingLog:
    """A run in progress, as the loop grows it: one row (a dict of the sample's signals), one
    trace (or None) per sample, and the events so far. `log(start)` is the RunLog of samples
    start, start + 1, ... logged so far: the loop's result is `log()` at the end; an observer of
    the loop reads batches of it (dwmr.views.recording). `columns`: the signals' names before any row.
    """

    config: dict
    T: float
    columns: tuple[str, ...]
    controller_columns: tuple[str, ...] = ()
    trace_columns: tuple[str, ...] = ()
    reference: Reference | None = None
    rows: list[dict] = field(default_factory=list)
    traces: list[np.ndarray | None] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    failure: str | None = None
    wall_s: float | None = None

    @property
    def samples(self) -> int:
        return len(self.rows)

    def log(self, start: int = 0) -> RunLog:
        rows = self.rows[start:]
        names = list(self.rows[0]) if self.rows else list(self.columns)
        traces = [tr for tr in self.traces[start:] if tr is not None]
        return RunLog(
            config=self.config,
            signals={col: np.array([r[col] for r in rows]) for col in names},
            T=self.T,
            controller_columns=self.controller_columns,
            trace=np.concatenate(traces) if traces else None,
            trace_columns=self.trace_columns,
            events=[e for e in self.events if e.k >= start],
            failure=self.failure,
            wall_s=self.wall_s,
            reference=self.reference,
        )
