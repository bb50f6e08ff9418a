"""Path files: waypoints in CSV (`x,y[,v]`), or TOML / JSON (`waypoints = [[x, y(, v)], ...]` plus options).

A file is checked before anything runs; a bad one raises `PathFileError` (a ValueError) whose
one-line message names the file, the row and the reason. Rows are the file's line numbers in a
CSV (the header is row 1), the 1-based waypoint index in TOML and JSON.
"""
from __future__ import annotations

import csv
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dwmr.model.bounds import FLOOR_M
from dwmr.validation import NUMBER, shown

SUFFIXES = (".csv", ".toml", ".json")
COLUMNS = ("x", "y", "v")
CUSP_DEG = 120.0  # a turn sharper than this between consecutive chords is a cusp: the robot would stop
MIN_GAP_M = 1e-6  # consecutive waypoints closer than this are repeated points


class PathFileError(ValueError):
    pass


@dataclass(frozen=True)
class Waypoints:
    """Checked waypoints: xy (n, 2) distinct consecutive points, v (n,) speeds or None, and whether
    the path is closed (its first point then not repeated at the end)."""

    xy: np.ndarray
    v: np.ndarray | None
    closed: bool


def is_path_file(path: str | Path) -> bool:
    return Path(path).suffix.lower() in SUFFIXES


@dataclass(frozen=True)
class RawFile:
    """A path file as read, before its checks: row numbers, values by column, options, and how to name it."""

    rows: list[int]
    values: list[dict]
    options: dict
    where: str


def load(path: str | Path) -> RawFile:
    """Read a path file (its numbers checked); `check` then makes its waypoints."""
    path = Path(path)
    where = f"path file {path}"
    if path.suffix.lower() not in SUFFIXES:
        raise PathFileError(f"{where}: the name must end in {', '.join(SUFFIXES)}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise PathFileError(f"{where}: cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    parse = _csv if path.suffix.lower() == ".csv" else _structured
    return RawFile(*parse(text, where, path.suffix.lower()), where=where)


def _csv(text: str, where: str, suffix: str):
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise PathFileError(f"{where}: empty; expected a header x,y[,v] and one waypoint a row")
    head_row, head = lines[0]
    names = [n.strip().lower() for n in next(csv.reader([head]))]
    for n in names:
        if n not in COLUMNS:
            raise PathFileError(f"{where}, row {head_row}: column {n!r} is not one of x, y, v (a header row x,y[,v] comes first)")
    for n in ("x", "y"):
        if n not in names:
            raise PathFileError(f"{where}, row {head_row}: missing column {n!r} (the header must name x and y)")
    if len(set(names)) != len(names):
        raise PathFileError(f"{where}, row {head_row}: a column is named twice")
    rows, values = [], []
    for row, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([line]))]
        if len(cells) != len(names):
            raise PathFileError(f"{where}, row {row}: {len(cells)} values, expected {len(names)} ({','.join(names)})")
        values.append({n: _number(c, where, row, n) for n, c in zip(names, cells)})
        rows.append(row)
    return rows, values, {}


def _structured(text: str, where: str, suffix: str):
    try:
        data = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PathFileError(f"{where}: not valid TOML ({exc})") from None
    except json.JSONDecodeError as exc:
        raise PathFileError(f"{where}, row {exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise PathFileError(f"{where}: nested too deeply to read (waypoints are a list of [x, y] rows)") from None
    if not isinstance(data, dict) or "waypoints" not in data:
        raise PathFileError(f"{where}: missing 'waypoints', a list of [x, y] or [x, y, v] rows")
    points = data.pop("waypoints")
    if not isinstance(points, list):
        raise PathFileError(f"{where}: 'waypoints' must be a list of [x, y] or [x, y, v] rows")
    width = len(points[0]) if points and isinstance(points[0], list) else 0
    rows, values = [], []
    for i, p in enumerate(points, start=1):
        if not isinstance(p, list) or len(p) not in (2, 3) or len(p) != width:
            raise PathFileError(f"{where}, row {i}: expected [x, y] or [x, y, v] like the first row, got {p!r}")
        values.append({n: _number(c, where, i, n) for n, c in zip(COLUMNS, p)})
        rows.append(i)
    return rows, values, data


def _number(cell, where: str, row: int, name: str) -> float:
    if isinstance(cell, bool):
        raise PathFileError(f"{where}, row {row}: {name} must be a number, got {cell!r}")
    try:
        value = float(cell)
    except (TypeError, ValueError, OverflowError):  # a JSON integer of 400 digits overflows
        raise PathFileError(f"{where}, row {row}: {name} must be a number, got {shown(cell)}") from None
    if not math.isfinite(value):
        raise PathFileError(f"{where}, row {row}: {name} must be finite, got {cell!r}")
    if isinstance(cell, str) and not NUMBER.fullmatch(cell):  # float() also takes 0_5 and ٠.٥
        raise PathFileError(f"{where}, row {row}: {name} must be a number in plain decimal or scientific "
                            f"notation (ASCII digits), got {cell!r}")
    if name == "v" and value <= 0:
        raise PathFileError(f"{where}, row {row}: v must be > 0 m/s (the path starts and ends at rest by itself), got {cell!r}")
    return value


def check(raw: RawFile, closed: bool | None = None) -> Waypoints:
    """Reject what no smooth path can be made from: too few points, repeats and cusps.

    closed: None takes a path whose last waypoint repeats the first as closed."""
    rows, values, where = raw.rows, raw.values, raw.where
    if len(values) < 2:
        raise PathFileError(f"{where}: {len(values)} waypoint(s); a path needs at least 2")
    far = [(row, r) for row, r in zip(rows, values) if max(abs(r["x"]), abs(r["y"])) > FLOOR_M]
    if far:
        raise PathFileError(f"{where}, row {far[0][0]}: ({far[0][1]['x']:g}, {far[0][1]['y']:g}) is more than "
                            f"{FLOOR_M:g} m from the origin (allowed |x|, |y| <= {FLOOR_M:g} m)")
    xy = np.array([[r["x"], r["y"]] for r in values])
    v = np.array([r["v"] for r in values]) if "v" in values[0] else None
    ends_meet = bool(np.hypot(*(xy[-1] - xy[0])) < MIN_GAP_M)
    closed = ends_meet if closed is None else bool(closed)
    if closed and ends_meet:  # the closing point repeats the first: drop it
        xy, rows = xy[:-1], rows[:-1]
        v = None if v is None else v[:-1]
    gaps = np.hypot(*np.diff(xy, axis=0).T)
    for i in np.flatnonzero(gaps < MIN_GAP_M):
        raise PathFileError(f"{where}, row {rows[i + 1]}: repeats the waypoint of row {rows[i]} "
                            f"(consecutive waypoints must be >= {MIN_GAP_M} m apart)")
    if closed and len(xy) < 3:
        raise PathFileError(f"{where}: a closed path needs at least 3 distinct waypoints, got {len(xy)}")
    ring = np.vstack([xy[-1:], xy, xy[:1]]) if closed else xy
    chords = np.diff(ring, axis=0)
    heading = np.arctan2(chords[:, 1], chords[:, 0])
    turn = np.degrees(np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi))
    corner_rows = rows if closed else rows[1:-1]
    for i in np.flatnonzero(turn > CUSP_DEG):
        raise PathFileError(f"{where}, row {corner_rows[i]}: a cusp, the path turns {turn[i]:.0f} deg at this waypoint "
                            f"(allowed <= {CUSP_DEG:.0f} deg: the robot cannot follow it without stopping)")
    return Waypoints(xy=xy, v=v, closed=closed)
