"""Options of a run's parts as plain data: parsed from the command line, read from files, turned
into typed parameter dataclasses.

An option value is a bool, an int, a float, a str, a list of those, or (for a group such as
the MuJoCo plant's `model`) a dict of options. Values are checked where they are used: a
dataclass's own checks, or a controller's constructor.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import numpy as np

from dwmr.validation import parse_integer, parse_number


def parse_value(text: str) -> Any:
    """A command-line value: `true`/`false`, an integer, a finite number (dwmr.validation), `a,b,...`
    (a list), else the string."""
    text = text.strip()
    if "," in text:
        return [parse_value(v) for v in text.split(",")]
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("inf", "+inf", "-inf"):  # a value some options mean (an integral band of inf: always)
        return float(low)
    for kind in (parse_integer, parse_number):  # plain decimal or scientific only: not 0_5, nan, 0x10
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """KEY=VALUE (KEY may be dotted, GROUP.KEY) into (KEY, parsed VALUE); ValueError if malformed."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not (sep and key and all(part.isidentifier() for part in key.split("."))):
        raise ValueError(f"expected KEY=VALUE, got {text!r}")
    return key, parse_value(value)


def assign(options: dict, key: str, value: Any) -> None:
    """options[a][b] = value for key 'a.b' (groups created as needed)."""
    *groups, last = key.split(".")
    d = options
    for g in groups:
        sub = d.setdefault(g, {})
        if not isinstance(sub, dict):
            raise ValueError(f"option {key}: {g} is a value ({sub!r}), not a group")
        d = sub
    d[last] = value


def merge(base: dict, override: dict) -> dict:
    """A copy of `base` with `override`'s values, groups merged key by key."""
    out = dict(base)
    for k, v in override.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def plain(value: Any, where: str) -> Any:
    """`value` as plain JSON-like data (numpy scalars and arrays to Python, tuples to lists);
    ValueError naming `where` for anything else (a set, an object, a non-string key)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic):
        return plain(value.item(), where)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, dict):
        bad = [k for k in value if not isinstance(k, str)]
        if bad:
            raise ValueError(f"{where}: option names must be strings, got {bad[0]!r}")
        return {k: plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return plain(value.tolist(), where)
    if isinstance(value, (list, tuple)):
        return [plain(v, where) for v in value]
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
        elif isinstance(default, (int, float)) and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
            # a bool is not a number here, nor a string: the dataclass' range check would take True for 1
            raise ValueError(f"{where}.{name} must be a number, got {value!r}")
        elif isinstance(default, float):
            value = float(value)  # an int or a numpy scalar
        elif isinstance(default, int) and isinstance(value, numbers.Integral):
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


def finite_number(name: str, value: Any, condition: str = "") -> float:
    """A real number (Python or numpy scalar; not a bool, not an array), finite, as a float;
    else ValueError naming `name` and what `condition` allows."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        if isinstance(value, np.ndarray):
            raise ValueError(f"{name} must be a finite number{condition} (a scalar, not a numpy array), "
                             f"got {value.tolist()!r}")
        raise ValueError(f"{name} must be a finite number{condition}, got {value!r}")
    return float(value)
