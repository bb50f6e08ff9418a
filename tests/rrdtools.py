"""Reading a .rrd back without a viewer, for tests (rr.chunk.RrdReader)."""
from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr


def temporal(path, entity: str, component: str) -> pa.Table:
    """All temporal rows of `component` at `entity`, over every chunk, sorted by sample."""
    stream = rr.chunk.RrdReader(path).stream().filter(content=entity, components=component, is_static=False)
    batches = [chunk.to_record_batch() for chunk in stream]
    assert batches, f"no temporal {component} at {entity}"
    table = pa.Table.from_batches(batches).select(["sample", "sim_time", component])
    return table.sort_by([("sample", "ascending"), ("sim_time", "ascending")])


def static(path, entity: str, component: str) -> list:
    stream = rr.chunk.RrdReader(path).stream().filter(content=entity, components=component, is_static=True)
    values = [v for chunk in stream for v in chunk.to_record_batch().column(component).to_pylist()]
    assert values, f"no static {component} at {entity}"
    return values


def seconds(col: pa.ChunkedArray) -> np.ndarray:
    return col.cast(pa.int64()).to_numpy() / 1e9
