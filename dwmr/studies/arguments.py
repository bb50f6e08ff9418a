"""The command-line flags the studies share, each defined once (its name, type, default and help
text); a study whose default or wording differs passes its own. `dwmr run` and `dwmr sweep` take
their --ensemble from here too.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from dwmr.runs.ensemble import DEFAULT_MEMBERS
from dwmr.validation import count


def out(parser: argparse.ArgumentParser, default: Path | None, help: str = "study folder") -> None:
    parser.add_argument("--out", type=Path, default=default, help=help)


def quick(parser: argparse.ArgumentParser, help: str) -> None:
    """--quick: the study's small grid (`help` says which)."""
    parser.add_argument("--quick", action="store_true", help=help)


def workers(parser: argparse.ArgumentParser, maximum: int | None = 256, what: str = "processes",
            help: str = "worker processes (default: all cores)") -> None:
    parser.add_argument("--workers", type=count(1, what, maximum=maximum), default=None, help=help)


def force(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help="recompute every run, finished or not")


def report(parser: argparse.ArgumentParser, help: str = "only rewrite the tables and figures from results.csv") -> None:
    parser.add_argument("--report", action="store_true", help=help)


def report_folder(parser: argparse.ArgumentParser, out: Path) -> Path:
    """--report's folder: one this study wrote that holds a results.csv (the tables are rewritten
    only there); anything else ends the command with the parser's one-line error, exit 2."""
    from dwmr.runs.sweep import report_folder as checked

    try:
        return checked(out, parser.prog)
    except ValueError as exc:
        parser.error(str(exc))


def ensemble(parser: argparse.ArgumentParser, default: int = DEFAULT_MEMBERS, help: str | None = None) -> None:
    """--ensemble N: every run as N members of its round-off ensemble (dwmr.runs.ensemble)."""
    if help is None:
        help = (f"run every cell as N members of its round-off ensemble (initial pose offsets of about "
                f"1e-9) and give its median and spread (default {default}; 1: one run a cell)")
    parser.add_argument("--ensemble", type=count(1, "runs", maximum=1000), default=default, metavar="N", help=help)


def figure_format(parser: argparse.ArgumentParser) -> None:
    """--figure-format png,pdf,svg: the formats of a study's figures (a tuple of them)."""
    from dwmr.views.figure_options import figure_formats

    parser.add_argument("--figure-format", type=figure_formats, default=("png",), metavar="FORMATS",
                        help="the figures' formats, comma-separated from png, pdf, svg (default: png)")
