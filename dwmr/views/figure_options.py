"""The figures' options, --figure-format and --figure-style, as plain data: the command line checks
them before a run without importing matplotlib (dwmr.views.figures draws, and imports it)."""
from __future__ import annotations

import argparse
from typing import NamedTuple

FORMATS = ("png", "pdf", "svg")  # --figure-format: raster for a notebook, vector for a paper


class Style(NamedTuple):
    """How the figures are dressed (--figure-style): `full` names the run in a title above every
    figure (path, plant, controller, T, eps, faults, initial error), for a notebook; `paper` has
    no title (a paper's caption says what the figure shows) and is sized for a journal column,
    its type at 7 pt."""

    name: str
    width: float | None  # inches: each figure scaled to this width (None: as designed, 7-8 in)
    titles: bool
    rc: dict


STYLES = {
    "full": Style("full", None, True, {}),
    "paper": Style("paper", 3.5, False, {"font.size": 7, "axes.labelsize": 7, "axes.titlesize": 7,
                                         "legend.fontsize": 6, "xtick.labelsize": 6, "ytick.labelsize": 6,
                                         "lines.linewidth": 0.9, "axes.linewidth": 0.6}),
}
FULL = STYLES["full"]


def parse_style(text: str) -> Style:
    """--figure-style: `full` or `paper`; a one-line ValueError otherwise."""
    if text not in STYLES:
        raise ValueError(f"--figure-style takes one of {', '.join(STYLES)}, got {text!r}")
    return STYLES[text]


def parse_formats(text: str) -> tuple[str, ...]:
    """`png,pdf,svg` as a tuple of formats in the order given; a one-line ValueError otherwise."""
    parts = [p.strip().lower() for p in str(text).split(",")]
    bad = [p for p in parts if p not in FORMATS]
    if not parts or bad:
        raise ValueError(f"--figure-format takes a comma-separated list of {', '.join(FORMATS)}, got {text!r}")
    return tuple(dict.fromkeys(parts))


def figure_formats(text: str) -> tuple[str, ...]:
    """argparse type of a study's --figure-format: parse_formats, its error argparse's."""
    try:
        return parse_formats(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a comma-separated list of {', '.join(FORMATS)}, got {text!r}") from None
