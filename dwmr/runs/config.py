"""Experiments from files: a TOML file of RunSpec fields, or a finished run's metrics.json.

    path = "circle"                   # every RunSpec field may be given; the rest are defaults
    plant = "mujoco"
    controller = "my_law.py:MyLaw"    # a file relative to this config file's folder
    T = 0.2
    init_error = [0.05, -0.05, 0.1]

    [controller_options]
    gain = 0.4

    [plant_options.model]
    wheel_radius = 0.07
    [plant_options.faults]
    encoder_noise_counts = 1
    seed = 3

A run's `metrics.json` holds its spec (config.spec): given as the config, it re-runs that run,
which reproduces its `signals.csv` bit for bit. On the command line the other options override
the file's values.

A study grid (`dwmr sweep GRID.toml`) is the same file with a `[grid]` table: the runs are every
combination of its lists, each key a RunSpec field or a dotted option (GROUP.KEY), over the
fields the file sets:

    path = "circle"
    [grid]
    plant = ["kinematic", "mujoco"]
    T = [0.2, 0.5]
    "controller_options.gain" = [0.5, 0.8]
"""
from __future__ import annotations

import copy
import itertools
import json
import tomllib
from pathlib import Path

from dwmr.runs.options import assign
from dwmr.runs.registry import absolute


def read_spec_fields(path: Path) -> dict:
    """RunSpec fields from a .toml file, a metrics.json or a run directory (its metrics.json)."""
    path = Path(path)
    if path.is_dir():
        path = path / "metrics.json"
    if not path.is_file():
        raise ValueError(f"--config {path}: no such file")
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"--config {path}: not JSON ({exc})") from None
        spec = (data.get("config") or {}).get("spec") if isinstance(data, dict) else None
        if not isinstance(spec, dict):
            raise ValueError(f"--config {path}: not a dwmr run's metrics.json (it has no config.spec)")
        return dict(spec)
    if path.suffix != ".toml":
        raise ValueError(f"--config {path}: expected a .toml file or a run's metrics.json")
    fields = _toml(path, "--config")
    if "grid" in fields:
        raise ValueError(f"--config {path}: has a [grid] table, a study: run it with `dwmr sweep {path}`")
    return relative_to(fields, path.parent)


def read_grid(path: Path) -> list:
    """The RunSpecs of a study grid file: every combination of the [grid] lists."""
    from dwmr.runs.spec import RunSpec

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grid {path}: no such file")
    fields = _toml(path, "grid")
    axes = fields.pop("grid", None)
    if not isinstance(axes, dict) or not axes:
        raise ValueError(f"grid {path}: needs a [grid] table of lists (the values each run varies)")
    for key, values in axes.items():
        if not (isinstance(values, list) and values):
            raise ValueError(f"grid {path}: [grid] {key} must be a non-empty list, got {values!r}")
    specs = []
    for combination in itertools.product(*axes.values()):
        run = copy.deepcopy(fields)
        for key, value in zip(axes, combination):
            try:
                assign(run, key, value)
            except ValueError as exc:
                raise ValueError(f"grid {path}: [grid] {exc}") from None
        try:
            specs.append(RunSpec.from_config(relative_to(run, path.parent)))
        except ValueError as exc:
            where = ", ".join(f"{k} = {v!r}" for k, v in zip(axes, combination))
            raise ValueError(f"grid {path}, run {where}: {exc}") from None
    return specs


def _toml(path: Path, what: str) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{what} {path}: not TOML ({exc})") from None


def relative_to(fields: dict, folder: Path) -> dict:
    """FILE.py:NAME parts named relative to the config file's folder, made absolute."""
    return {k: absolute(v, folder) if k in ("path", "plant", "controller") and isinstance(v, str) else v
            for k, v in fields.items()}
