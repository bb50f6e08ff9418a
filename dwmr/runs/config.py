"""Where a RunSpec comes from: the command line, a TOML file of RunSpec fields, a finished run's
metrics.json, a study grid. Every route ends in `RunSpec.from_config(fields)`, the one constructor
that checks the fields (Python code calls `RunSpec(...)`, which checks the same).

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

import argparse

from dwmr.runs.options import assign, merge
from dwmr.runs.registry import CONTROLLERS, PLANTS, absolute
from dwmr.validation import shown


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
        except RecursionError:
            raise ValueError(f"--config {path}: nested too deeply to be a run's metrics.json") from None
        config = data.get("config") if isinstance(data, dict) else None
        spec = config.get("spec") if isinstance(config, dict) else None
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
    """The RunSpecs of a study grid file: every combination of the [grid] lists, each one's parts
    built once (spec.check_parts) so that a bad value in any cell is refused before the first run."""
    from dwmr.runs.spec import RunSpec, check_parts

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
    specs, built = [], set()
    for combination in itertools.product(*axes.values()):
        run = copy.deepcopy(fields)
        for key, value in zip(axes, combination):
            try:
                assign(run, key, value)
            except ValueError as exc:
                raise ValueError(f"grid {path}: [grid] {exc}") from None
        try:
            specs.append(RunSpec.from_config(relative_to(run, path.parent)))
            check_parts(specs[-1], built)
        except ValueError as exc:
            where = ", ".join(f"{k} = {shown(v)}" for k, v in zip(axes, combination))
            raise ValueError(f"grid {path}, run {where}: {exc}") from None
    return specs


def _toml(path: Path, what: str) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{what} {path}: not TOML ({exc})") from None
    except RecursionError:
        raise ValueError(f"{what} {path}: nested too deeply to be a dwmr config") from None


def relative_to(fields: dict, folder: Path) -> dict:
    """FILE.py:NAME parts named relative to the config file's folder, made absolute."""
    return {k: absolute(v, folder) if k in ("path", "plant", "controller") and isinstance(v, str) else v
            for k, v in fields.items()}


def spec_from_arguments(args: argparse.Namespace) -> RunSpec:
    """`dwmr run`'s RunSpec: the --config file's fields (if any), overridden by those given on the
    command line (an option key given twice is an error, never silently the last)."""
    from dwmr.runs.spec import RunSpec

    fields: dict = {}
    if args.config is not None:
        fields = read_spec_fields(args.config)
    for name in ("path", "plant", "controller", "T", "init_error", "eps", "printed_gains"):
        value = getattr(args, name)
        if value is not None:
            fields[name] = value
    for name, assignments in (("controller_options", args.controller_option), ("path_options", args.path_option),
                              ("plant_options", args.plant_option + [(f"faults.{k}", v) for k, v in args.fault])):
        given: dict = {}
        for key, value in assignments:
            if _lookup(given, key) is not _MISSING:  # never silently the last of two values
                flag = "--fault" if key.startswith("faults.") and name == "plant_options" else \
                    "--" + name.replace("_options", "-option")
                raise ValueError(f"{flag} {key.removeprefix('faults.') if flag == '--fault' else key} "
                                 f"is given twice ({_lookup(given, key)!r} and {value!r}); give it once")
            assign(given, key, value)
        if given:
            fields[name] = merge(fields.get(name) or {}, given)
    if args.calibration is not None:
        from dwmr.model.calibration import read_calibration, read_drive

        fields["calibration"] = read_calibration(args.calibration).as_dict()
        drive = read_drive(args.calibration)
        # the identified drive goes to a controller that models it (takes a `drive` option);
        # one given as a controller option is the user's choice and stays
        from dwmr.runs.spec import default_controller

        controller = fields.get("controller") or default_controller(
            fields.get("path", "paper"), fields.get("eps"), fields.get("poles"), fields.get("printed_gains", False))
        options = fields.get("controller_options") or {}
        if drive is not None and "drive" in (CONTROLLERS.options(controller) or {}) and "drive" not in options:
            fields["controller_options"] = {**options, "drive": drive.as_dict()}
    plant = fields.get("plant", "mujoco")
    if args.fault and "faults" not in (PLANTS.options(plant) or {"faults": None}):
        raise ValueError(f"--fault: faults are options of the MuJoCo plant, not of --plant {plant}")
    pole_flags = {k: getattr(args, f"poles_{k}") for k in ("e1", "e2", "et1")}
    if any(v is not None for v in pole_flags.values()):
        from dwmr.model.gains import PAPER_POLES

        base = fields.get("poles") or {k: list(getattr(PAPER_POLES, k)) for k in pole_flags}
        fields["poles"] = {k: list(v) if v is not None else base[k] for k, v in pole_flags.items()}
    return RunSpec.from_config(fields)


_MISSING = object()


def _lookup(options: dict, key: str):
    """options[a][b] for key 'a.b', or _MISSING."""
    d = options
    for part in key.split("."):
        if not isinstance(d, dict) or part not in d:
            return _MISSING
        d = d[part]
    return d
