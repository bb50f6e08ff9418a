"""Options of a run's parts as plain data: parsed from the command line, read from files, turned
into typed parameter dataclasses.

An option value is a bool, an int, a float, a str, a list of those, or (for a group such as
the MuJoCo plant's `model`) a dict of options. Values are checked where they are used: a
dataclass's own checks, or a controller's constructor.
"""
from __future__ import annotations

import argparse
from typing import Any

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


def option(what: str):
    """KEY=VALUE (KEY may be GROUP.KEY), the value parsed as a bool, number, list a,b or string."""
    def parse(text: str):
        try:
            return parse_assignment(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE ({what}), got {text!r}") from None

    return parse
