"""Figures of the standard test tracks: each track's plan (coloured by speed) and its speed profile.

    python experiments/path_tracks.py --out docs/tracks

writes one small PNG a track (the figures of the docs' Paths page), from the tracks' default options at T = 0.05 s.
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dwmr.studies import arguments
from dwmr.validation import Parser  # noqa: E402
from dwmr.model.paths.tracks import TRACKS  # noqa: E402

T = 0.05


def draw(name: str, out: Path) -> Path:
    ref = TRACKS[name](T)
    curve = ref.curve
    s = np.linspace(0, ref.arc.max(), 1500)
    p = curve.position(s)
    v, omega = ref.rates[:, 0], ref.rates[:, 1]
    t = np.arange(len(v)) * T
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.0, 2.6), gridspec_kw={"width_ratios": [1.2, 1]})
    speed = np.interp(s, ref.arc, v)
    sc = ax.scatter(p[:, 0], p[:, 1], c=speed, s=2, cmap="viridis", vmin=0)
    ax.plot(*ref.poses[0, :2], "ko", ms=4)
    ax.annotate("", xy=p[60], xytext=p[0], arrowprops={"arrowstyle": "->", "color": "k"})
    ax.set_aspect("equal")
    ax.set_xlabel("x1 [m]")
    ax.set_ylabel("x2 [m]")
    ax.set_title(f"{name}: {curve.length:.2f} m", fontsize=9)
    fig.colorbar(sc, ax=ax, label="v [m/s]", shrink=0.8)
    bx.plot(t, v, label="v [m/s]")
    bx.plot(t, omega, label="omega [rad/s]")
    bx.set_xlabel("t [s]")
    bx.set_title(f"fastest within the default limits: {ref.geometry['path_duration_s']:.1f} s", fontsize=8)
    bx.legend(fontsize=7, loc="lower center")
    bx.grid(alpha=0.3)
    for a in (ax, bx):
        a.tick_params(labelsize=7)
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path, dpi=72)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="path_tracks.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("docs/tracks"), help="folder of the PNGs (docs/tracks)")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in TRACKS:
        print(draw(name, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
