"""Checks of values, one module for every part: the command line's types and the checks of
options, gains, parameters and fields given as data.

Bad input ends with one line naming the option and what is allowed, and exit status 2: the
parser prints no usage block, and the types below reject what argparse and Python would accept
silently. A number is plain decimal or scientific notation (`0.5`, `-5e-2`, `3`) in ASCII digits,
nothing else: not `0_5` (Python's digit separator), `nan`, `inf`, `0x10`, an empty string or
another script's digits (`٠.٥`, `０.５`, which Python's float() takes). A value that is
a number or a comma list of numbers is a value even when it starts with `-` (`--init-error
-0.05,0,0`), never taken for an option.

A part's options given as data (a config file, the command line, a Python dict) are checked by
`finite_number`, `check_positive` and their kin here, each error a ValueError naming the value;
`plain` and `build` turn such data into plain JSON-like values and typed parameter dataclasses.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import re
from numbers import Integral, Real
from typing import Any

import numpy as np

# ASCII digits only: Python's \d and float() also take other scripts' digits (٠.٥, ０.５)
_UNSIGNED = r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
NUMBER = re.compile(rf"[+-]?{_UNSIGNED}")
INTEGER = re.compile(r"[+-]?[0-9]+")
DIGITS = re.compile(r"[0-9]+")
# a token that is a number or a comma list of them is a value, even when it starts with "-"
_NUMERIC_TOKEN = re.compile(rf"^-{_UNSIGNED}(?:,\s*[+-]?{_UNSIGNED})*$")
# the types of the numbers a run's parts exchange nearly always (a controller's output, a plant's
# input): a real number, told by its type alone where numpy's checks would cost more per sample
PLAIN_NUMBERS = frozenset((float, int, np.float64))


def parse_number(text: str) -> float:
    """A finite float from plain decimal or scientific notation; ValueError otherwise."""
    s = text.strip() if isinstance(text, str) else ""
    if not NUMBER.fullmatch(s):
        raise ValueError(f"not a number: {text!r}")
    value = float(s)
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {text!r}")
    return value


def parse_integer(text: str) -> int:
    """An int from plain decimal digits (an optional sign); ValueError otherwise."""
    s = text.strip() if isinstance(text, str) else ""
    if not INTEGER.fullmatch(s):
        raise ValueError(f"not an integer: {text!r}")
    return int(s)


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NUMERIC_TOKEN  # "-0.05,0,0" is a value, not an option

    def error(self, message: str) -> None:  # one line, not argparse's usage block
        self.exit(2, f"{self.prog}: error: {message}\n")


def numbers(n: int, what: str):
    """n comma-separated finite numbers, e.g. `0.05,-0.05,0.1`."""
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(parse_number(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != n:
            raise argparse.ArgumentTypeError(f"expected {n} comma-separated finite numbers ({what}), got {text!r}")
        return values

    return parse


def subset_of(allowed: tuple, parse=str):
    """A comma-separated subset of `allowed`, each item read by `parse` (`parse_number` for numbers)."""
    def read(text: str) -> tuple:
        try:
            items = tuple(parse(t) for t in text.split(",") if t)
        except ValueError:
            items = ()
        if not items or any(t not in allowed for t in items):
            raise argparse.ArgumentTypeError(f"must be a comma-separated subset of {', '.join(map(str, allowed))}, "
                                             f"got {text!r}")
        return items

    return read


def number(what: str):
    """A finite number; its range is checked where the value is used (RunSpec), which names the option."""
    def parse(text: str) -> float:
        try:
            return parse_number(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a finite number ({what}), got {text!r}") from None

    return parse


def number_in(lo: float, hi: float, what: str):
    """A number from lo to hi (both included): a bound on what a benchmark may be asked to do."""
    def parse(text: str) -> float:
        try:
            value = parse_number(text)
        except ValueError:
            value = math.nan
        if not (lo <= value <= hi):
            raise argparse.ArgumentTypeError(f"expected a number from {lo:g} to {hi:g} ({what}), got {text!r}")
        return value

    return parse


def count(minimum: int, what: str, maximum: int | None = None, divides: int | None = None):
    """An integer in [minimum, maximum]; with `divides`, one of its divisors."""
    def parse(text: str) -> int:
        try:
            value = parse_integer(text)
        except ValueError:
            value = None
        if value is None or value < minimum or (maximum is not None and value > maximum) or (
                divides is not None and divides % value):
            allowed = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"
            if divides is not None:
                allowed += f" that divides {divides}"
            raise argparse.ArgumentTypeError(f"expected an integer {allowed} ({what}), got {text!r}")
        return value

    return parse


# ---------------------------------------------------------------- values given as data

MAX_DEPTH = 32  # levels of nesting of an option's value: a table of tables of lists is 3


def plain(value: Any, where: str, depth: int = 0) -> Any:
    """`value` as plain JSON-like data (numpy scalars and arrays to Python, tuples to lists);
    ValueError naming `where` for anything else (a set, an object, a non-string key, nesting
    deeper than MAX_DEPTH)."""
    if depth > MAX_DEPTH:
        raise ValueError(f"{where} nests more than {MAX_DEPTH} levels deep")
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic):
        return plain(value.item(), where, depth)
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    if isinstance(value, dict):
        bad = [k for k in value if not isinstance(k, str)]
        if bad:
            raise ValueError(f"{where}: option names must be strings, got {bad[0]!r}")
        return {k: plain(v, f"{where}.{k}", depth + 1) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return plain(value.tolist(), where, depth)
    if isinstance(value, (list, tuple)):
        return [plain(v, where, depth + 1) for v in value]
    raise ValueError(f"{where} must be a number, a string, a bool, a list or a table of those, "
                     f"got {type(value).__name__} {value!r}")


def build(cls: type, values: Any, where: str) -> Any:
    """An instance of the dataclass `cls` from a dict of its fields (nested dataclasses from
    nested dicts, lists to tuples where the field's default is a tuple). An unknown field is a
    ValueError naming it and listing the known ones; an instance of `cls` is returned as is."""
    if isinstance(values, cls):
        return values
    if values is None:
        return cls()
    if not isinstance(values, dict):
        raise ValueError(f"{where} must be a table of {cls.__name__} fields, got {type(values).__name__} {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in values if k not in fields]
    if unknown:
        raise ValueError(f"{where} has no field {unknown[0]!r} (its fields: {', '.join(fields)})")
    kwargs = {}
    for name, value in values.items():
        default = _default(fields[name])
        if dataclasses.is_dataclass(default):
            if isinstance(value, dict):
                # the dict overrides fields of the default instance (InnerLoopParams' identified motor
                # is not MotorParams())
                base = {f.name: getattr(default, f.name) for f in dataclasses.fields(default) if f.init}
                unknown = [k for k in value if k not in base]
                if unknown:
                    raise ValueError(f"{where}.{name} has no field {unknown[0]!r} (its fields: {', '.join(base)})")
                value = {**base, **value}
            value = build(type(default), value, f"{where}.{name}")
        elif isinstance(default, tuple) and isinstance(value, list):
            value = tuple(value)
        elif value is None and "None" in str(fields[name].type):
            pass  # an optional field (MotorParams.static: None is "no breakaway term")
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{where}.{name} must be true or false, got {value!r}")
        elif isinstance(default, (int, float)) and (isinstance(value, bool) or not isinstance(value, Real)):
            # a bool is not a number here, nor a string: the dataclass' range check would take True for 1
            raise ValueError(f"{where}.{name} must be a number, got {value!r}")
        elif isinstance(default, float):
            value = float(value)  # an int or a numpy scalar
        elif isinstance(default, int) and isinstance(value, Integral):
            value = int(value)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _finite(value: Real) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer of 400 digits (TOML and JSON read any) is no float
        return False


def finite_number(name: str, value: Any, condition: str = "") -> float:
    """A real number (Python or numpy scalar; not a bool, not an array), finite, as a float;
    else ValueError naming `name` and what `condition` allows."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, Real) or not _finite(value):
        if isinstance(value, np.ndarray):
            raise ValueError(f"{name} must be a finite number{condition} (a scalar, not a numpy array), "
                             f"got {value.tolist()!r}")
        raise ValueError(f"{name} must be a finite number{condition}, got {shown(value)}")
    return float(value)


def shown(value: Any, width: int = 40) -> str:
    """repr(value), cut to `width` characters (an integer of 400 digits says how many it has)."""
    text = repr(value)
    return text if len(text) <= width else f"{text[:width - 3]}... ({len(text)} characters)"


def check_positive(name: str, value: float, unit: str) -> float:
    """A gain that must be a finite number > 0."""
    v = finite_number(name, value, f" > 0 {unit}")
    if not v > 0:
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return v


def positive_value(name: str, value: float, unit: str) -> None:
    """A physical parameter that must be a finite value > 0 (ValueError naming it)."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite value > 0 {unit}, got {value}")


def non_negative_value(name: str, value: float, unit: str) -> None:
    """A physical parameter that must be a finite value >= 0 (ValueError naming it)."""
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite value >= 0 {unit}, got {value}")


def real_number(name: str, v: Any) -> float:
    """A finite real number (numpy scalars too); ValueError naming the field otherwise."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, Real) or not _finite(v):
        raise ValueError(f"{name} must be a finite number, got {shown(v)}")
    return float(v)


def in_range(name: str, v: Any, lo: float, hi: float, unit: str, lo_open: bool = False) -> None:
    """A real number in [lo, hi] ((lo, hi] with lo_open); ValueError naming the field otherwise."""
    x = real_number(name, v)
    ok = (lo < x if lo_open else lo <= x) and x <= hi
    if not ok:
        rng = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
        raise ValueError(f"{name} must be in {rng} {unit}, got {v!r}".rstrip())


def positive_options(path: str, least: float = 0.0, **values: Any) -> None:
    """Options of a path that must be finite numbers > 0, and >= `least` when given (a length);
    ValueError naming the first that is not (a string, a bool, 0, inf)."""
    for n, v in values.items():
        x = v.item() if isinstance(v, np.generic) else v
        if isinstance(x, bool) or not isinstance(x, Real) or not (_finite(x) and x >= least and x > 0):
            at_least = f">= {least:g} m" if least else "> 0"
            raise ValueError(f"path option {n} of {path!r} must be a finite number {at_least}, got {v!r}")
