"""Command-line parsing shared by `dwmr` and the study scripts.

Bad input ends with one line naming the option and what is allowed, and exit status 2: the
parser prints no usage block, and the types below reject what argparse would accept silently
(nan, inf, zero workers).
"""
from __future__ import annotations

import argparse
import math


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not argparse's usage block
        self.exit(2, f"{self.prog}: error: {message}\n")


def numbers(n: int, what: str):
    """n comma-separated finite floats, e.g. `0.05,-0.05,0.1`."""
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if len(values) != n or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"expected {n} comma-separated finite numbers ({what}), got {text!r}")
        return values

    return parse


def number(what: str):
    """A float; its range is checked where the value is used (RunSpec), which names the option."""
    def parse(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number ({what}), got {text!r}") from None

    return parse


def positive_number(what: str):
    """A finite float > 0."""
    def parse(text: str) -> float:
        value = number(what)(text)
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"expected a finite number > 0 ({what}), got {text!r}")
        return value

    return parse


def count(minimum: int, what: str):
    """An integer >= minimum."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum} ({what}), got {text!r}")
        return value

    return parse


def assignment(what: str):
    """NAME=VALUE with VALUE a number, an integer for NAME `seed`, or comma-separated numbers."""
    def parse(text: str) -> tuple[str, object]:
        name, sep, value = text.partition("=")
        name = name.strip()
        try:
            if not (sep and name):
                raise ValueError
            if name == "seed":
                return name, int(value)
            parts = [float(v) for v in value.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected NAME=VALUE ({what}), got {text!r}") from None
        return name, parts[0] if len(parts) == 1 else tuple(parts)

    return parse
