"""Registries of the parts a run is made of: controllers, plants and paths, by name.

One mechanism for the three, used by `RunSpec`, the command line (its choices and `--help`
listings) and the sweeps. An entry is a factory called as `factory(T, **options)`:

    CONTROLLERS  factory(T, **controller_options) -> Controller   (dwmr.controllers.base)
    PLANTS       factory(T, **plant_options)      -> Plant        (dwmr.plants.base)
    PATHS        factory(T, **path_options)       -> Reference    (dwmr.model.references)

Built-in entries are named by "module:attribute" strings and imported on first use, so that a
run imports only the parts it builds (the kinematic plant never imports MuJoCo). Listing them
(`dwmr run --help`) imports none: their options are read from a table generated from their
signatures (dwmr.runs.part_options; `python tools/part_options.py` rewrites it, a test checks it).
Besides a registered name, every registry accepts a factory of your own:

    my_law.py:MyLaw        a Python file (relative to the current folder, or absolute)
    mypkg.laws:MyLaw       an importable module

An option that the factory does not take is a ValueError naming it, never ignored; so is
anything else a factory raises while it builds its part (a user's class raising RuntimeError,
`--controller os:getcwd`, a file calling sys.exit), and a factory that gives something without
the part's interface (`act`, `reset`, `describe` of a controller; `hold`, `reset`, `describe`,
`name`, `trace_columns` of a plant; a Reference for a path). Add a built-in by one `add` line
below; a user's own code can also call `CONTROLLERS.add(...)`.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
import textwrap
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dwmr.model.paths.files import is_path_file
from dwmr.model.references import Reference
from dwmr.runs.part_options import OPTIONS


@dataclass(frozen=True)
class Entry:
    name: str
    target: Callable | str  # the factory, or "module:attribute" to import on first use
    summary: str


class Registry:
    """Named factories of one kind of part ("controller", "plant", "path")."""

    def __init__(self, kind: str, fallback: str | None = None, also: str = "", interface: tuple[str, ...] = ()):
        """fallback: "module:function" giving the factory of a name that is not registered (or None
        when it is not such a name), e.g. a path file; `also` says what those names are, for errors;
        interface: the attributes every part of this kind has (checked on what a factory gives)."""
        self.kind, self.interface = kind, interface
        self._entries: dict[str, Entry] = {}
        self._fallback, self._also = fallback, also

    def add(self, name: str, target: Callable | str, summary: str = "") -> None:
        """Register `target` (a factory, or its "module:attribute") under `name`."""
        if not name.isidentifier():
            raise ValueError(f"a {self.kind} name must be an identifier, got {name!r}")
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = Entry(name, target, summary)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def summary(self, name: str) -> str:
        return self._entries[name].summary

    def factory(self, name: str) -> Callable:
        """The factory registered as `name`, or the one a "file.py:Name" / "module:Name" names."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"--{self.kind} must be a name or FILE.py:NAME / MODULE:NAME, got {name!r}")
        entry = self._entries.get(name)
        if entry is not None:
            if isinstance(entry.target, str):
                return load(entry.target, self.kind)
            return entry.target
        if ":" in name:
            return load(name, self.kind)
        factory = load(self._fallback, self.kind)(name) if self._fallback else None
        if factory is not None:
            return factory
        raise ValueError(f"--{self.kind} must be one of {', '.join(self._entries)} "
                         f"(or {self._also}FILE.py:NAME, MODULE:NAME), got {name!r}")

    def options(self, name: str) -> dict[str, inspect.Parameter] | None:
        """The options the factory takes (its keyword parameters after T), None if it takes any."""
        return accepted_options(self.factory(name))

    def check(self, name: str, options: dict) -> Callable:
        """The factory, once `options` are known to be accepted by it (ValueError naming the first
        unknown one, and listing those it takes)."""
        factory = self.factory(name)
        accepted = accepted_options(factory)
        if accepted is not None:
            unknown = [k for k in options if k not in accepted]
            if unknown:
                takes = ", ".join(accepted) or "none"
                raise ValueError(f"{self.kind} {name} has no option {unknown[0]!r} (its options: {takes})")
        return factory

    def create(self, name: str, T: float, options: dict | None = None) -> Any:
        """factory(T, **options), with unknown options refused by name; what else the factory
        raises, and a part without this kind's interface, is a ValueError naming the part."""
        options = dict(options or {})
        factory = self.check(name, options)
        try:
            part = factory(T, **options)
        except ValueError:
            raise
        except (Exception, SystemExit) as exc:  # a factory's TypeError, a user's RuntimeError or sys.exit
            raise ValueError(f"{self.kind} {name}: building it raised {type(exc).__name__}: {exc}") from exc
        missing = [a for a in self.interface if not hasattr(part, a)]
        if missing:
            raise ValueError(f"{self.kind} {name} gave a {type(part).__name__}, which has no {missing[0]!r}: "
                             f"not a {self.kind} (it has {', '.join(self.interface)})")
        return part

    def listing(self) -> str:
        """One line per entry, "name (options): summary", for --help."""
        lines = []
        for name, entry in self._entries.items():
            if isinstance(entry.target, str) and entry.target in OPTIONS:  # a built-in: not imported
                accepted = OPTIONS[entry.target]
            else:
                try:
                    accepted = self.options(name)
                except ImportError:  # an optional part whose dependency is missing still gets listed
                    accepted = {}
            opts = "any options" if accepted is None else ", ".join(accepted) or "no options"
            lines.append(f"{name} ({opts}): {entry.summary}")
        return "; ".join(lines)


def accepted_options(factory: Callable) -> dict[str, inspect.Parameter] | None:
    """Keyword parameters of factory(T, ...) beyond T; None when it takes **kwargs."""
    try:
        params = list(inspect.signature(factory).parameters.values())
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    keyword = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return {p.name: p for p in params[1:] if p.kind in keyword}


def absolute(target: str, base: Path | None = None) -> str:
    """"file.py:NAME" with the file made absolute (relative to `base`, default the current folder);
    other names unchanged. A run's spec records this form, so that it re-runs from anywhere."""
    where, sep, attr = target.rpartition(":")
    if not (sep and where.endswith(".py")):
        return target
    path = Path(where).expanduser()
    if not path.is_absolute():
        path = (base or Path.cwd()) / path
    return f"{path.resolve()}:{attr}"


def source_file(target: str) -> Path | None:
    """The Python file a "file.py:NAME" target names, or the path file a path is (None for
    registered names and modules)."""
    if is_path_file(target):
        return Path(target).expanduser().resolve()
    where, sep, _ = target.rpartition(":")
    return Path(where).expanduser().resolve() if sep and where.endswith(".py") else None


def label(name: str) -> str:
    """A short name fit for a folder: a registered name, the NAME of FILE.py:NAME / MODULE:NAME, or
    a path file's stem."""
    name = Path(name).stem if is_path_file(name) else name.rpartition(":")[2] or name
    return re.sub(r"[^A-Za-z0-9_.]", "_", name)


def load(target: str, kind: str = "factory") -> Callable:
    """The object "module:attr.attr" or "path/to/file.py:attr" names."""
    where, _, attr = target.rpartition(":")
    if not (where and attr):
        raise ValueError(f"--{kind} {target!r}: expected FILE.py:NAME or MODULE:NAME")
    if where.endswith(".py"):
        module = _load_file(Path(where), kind, target)
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            if exc.name and where.startswith(exc.name):
                raise ValueError(f"--{kind} {target!r}: no module named {exc.name!r}") from None
            raise
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"--{kind} {target!r}: {where} has no {attr!r}") from None
    if not callable(obj):
        raise ValueError(f"--{kind} {target!r}: {attr} is not callable (a class or a function of T)")
    return obj


def _load_file(path: Path, kind: str, target: str):
    """Import a Python file once per process, under a module name made from its absolute path
    (so two files of the same name do not collide, and worker processes import it the same way)."""
    path = path.expanduser().resolve()
    if not path.is_file():
        raise ValueError(f"--{kind} {target!r}: no such file {path}")
    name = f"dwmr_user_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # before executing: dataclasses and pickling look the module up
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # the user's file: one line saying what went wrong where
        del sys.modules[name]
        raise ValueError(f"--{kind} {target!r}: importing {path.name} raised {type(exc).__name__}: {exc}") from exc
    return module


CONTROLLERS = Registry("controller", interface=("act", "reset", "describe"))
CONTROLLERS.add("exact", "dwmr.controllers.paper:exact_design",
                "the paper's commuted exact design, laws w and w~ (eqs. 13-21)")
CONTROLLERS.add("euler", "dwmr.controllers.euler:EulerController",
                "linearizing law designed on the forward-Euler model")
CONTROLLERS.add("dfl", "dwmr.controllers.dfl:DFLController",
                "dynamic feedback linearization (Oriolo et al. 2002), emulated")
CONTROLLERS.add("kanayama", "dwmr.controllers.kanayama:KanayamaController",
                "Kanayama et al. 1990, emulated")
CONTROLLERS.add("exact_robust", "dwmr.controllers.robust:ExactRobust",
                "laws w and w~ about a moving origin, poles from continuous rates, blended")
CONTROLLERS.add("exact_point", "dwmr.controllers.point:ExactPoint",
                "exact-discrete tracking of a point ahead of the axle, solved per sample")
CONTROLLERS.add("exact_drive", "dwmr.controllers.drive_point:ExactDrive",
                "exact_point on the model with the identified drive (wheels ramp at the voltage limit)")
CONTROLLERS.add("pure_pursuit", "dwmr.controllers.pure_pursuit:PurePursuit",
                "pure pursuit (Coulter 1992), look-ahead k v + Lfc, path follower")
CONTROLLERS.add("rear_wheel", "dwmr.controllers.rear_wheel:RearWheelFeedback",
                "rear-wheel feedback (Samson 1992), path follower")
CONTROLLERS.add("lqr", "dwmr.controllers.lqr:LQRSteering",
                "discrete LQR steering on the path error at period T, path follower")
CONTROLLERS.add("mpc", "dwmr.controllers.mpc:LinearMPC",
                "linear time-varying MPC on the exact discrete model, wheel-speed limits")

PLANTS = Registry("plant", interface=("hold", "reset", "describe", "name", "trace_columns"))
PLANTS.add("mujoco", "dwmr.plants.prototype.plant:MujocoPlant.from_options",
           "the Section 5.1 prototype in MuJoCo; option groups model, inner_loop, faults")
PLANTS.add("kinematic", "dwmr.plants.base:KinematicPlant", "the exact discrete model (eq. 5), measured perfectly")

PATHS = Registry("path", fallback="dwmr.model.paths.tracks:file_factory", also="a path file .csv/.toml/.json, ",
                 interface=("poses", "inputs", "last"))
PATHS.add("paper", "dwmr.model.references:paper_path", "Section 5.2: line, quarter circle, line (70 s)")
PATHS.add("circle", "dwmr.model.references:circle", "one full circle from rest to rest")
PATHS.add("figure8", "dwmr.model.references:figure8", "a lemniscate of Gerono")
# the standard test tracks (dwmr.model.paths.tracks): curves at the fastest speed within the limits
PATHS.add("sine", "dwmr.model.paths.tracks:sine", "sinusoidal course y = A sin(2 pi x / wavelength), 2 periods")
PATHS.add("umbmark_ccw", "dwmr.model.paths.tracks:umbmark_ccw",
          "UMBmark square (4 m side, smooth corners), counter-clockwise, closed")
PATHS.add("umbmark_cw", "dwmr.model.paths.tracks:umbmark_cw", "UMBmark square (4 m side, smooth corners), clockwise, closed")
PATHS.add("lane_change", "dwmr.model.paths.tracks:lane_change",
          "a 1 m shift to the left over 4 m between 2 m straights, curvature-continuous")
PATHS.add("line", "dwmr.model.paths.tracks:line", "a straight line from rest to rest (odometry calibration's scale run)")
PATHS.add("s_curve", "dwmr.model.paths.tracks:s_curve", "smooth 90 deg turns left then right between 1 m straights")


def option_table() -> dict[str, tuple[str, ...] | None]:
    """The options of every part registered by a "module:attribute" string (in a fresh process,
    the built-ins): that string -> its option names, None when it takes any, read from the
    factories' signatures. This imports every part."""
    table = {}
    for registry in (CONTROLLERS, PLANTS, PATHS):
        for entry in registry._entries.values():
            if isinstance(entry.target, str):
                accepted = accepted_options(load(entry.target))
                table[entry.target] = None if accepted is None else tuple(accepted)
    return table


def option_table_source() -> str:
    """dwmr/runs/part_options.py as option_table() makes it."""
    rows = "".join(f"    {target!r}:\n" + textwrap.fill(f"{options!r},", 116, initial_indent=" " * 8,
                                                        subsequent_indent=" " * 9) + "\n"
                   for target, options in option_table().items())
    return ('"""The options of the built-in parts, by factory, for `dwmr run --help` to list without\n'
            "importing the parts (MuJoCo, SciPy). Generated from the factories' signatures by\n"
            "`python tools/part_options.py` (dwmr.runs.registry.option_table); tests/test_registry.py checks\n"
            'it against them: do not edit."""\n'
            f"OPTIONS = {{\n{rows}}}\n")


def make_reference(name: str, T: float, **options) -> Reference:
    """The reference registered as `name` (PATHS) at period T, with its options."""
    return PATHS.create(name, T, options)
