"""Command-line parsing shared by `dwmr` and the study scripts.

Bad input ends with one line naming the option and what is allowed, and exit status 2: the
parser prints no usage block, and the types below reject what argparse and Python would accept
silently. A number is plain decimal or scientific notation (`0.5`, `-5e-2`, `3`), nothing else:
not `0_5` (Python's digit separator), `nan`, `inf`, `0x10` or an empty string. A value that is
a number or a comma list of numbers is a value even when it starts with `-` (`--init-error
-0.05,0,0`), never taken for an option.
"""
from __future__ import annotations

import argparse
import math
import re

_UNSIGNED = r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
NUMBER = re.compile(rf"[+-]?{_UNSIGNED}")
INTEGER = re.compile(r"[+-]?\d+")
# a token that is a number or a comma list of them is a value, even when it starts with "-"
_NUMERIC_TOKEN = re.compile(rf"^-{_UNSIGNED}(?:,\s*[+-]?{_UNSIGNED})*$")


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
