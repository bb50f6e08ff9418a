"""The robustness study: which faults of a real prototype each design survives, on MuJoCo.

    python experiments/robustness.py --out DIR [--quick] [--workers N] [--backend ray [--address A]]
    python experiments/robustness.py --out DIR --report      # tables and figures again, from results.csv
    ... [--figure-format png,pdf,svg]                         # the figures in each format

For each fault at several levels and, where the fault has a random side, several seeds, it runs
the paper's experiment setup (T = 0.5 s) on the paper path and the figure-eight with every design
of the sampling study at its matched bandwidth (dwmr/studies/designs.py: lambda = 1 rad/s,
the emulated laws with held feed-forward) and the paper's design as printed (its poles and
eps = 0.05: the experiment of Section 5.2), column `design`. A seed draws the fault's
realisation: the encoder noise and missed counts, which wheel is larger and by how much within
the level, the axle's sign, where the slip patch lies on the path, where the payload sits; every
design meets the same realisations. Faults without a random side (floor friction, delay,
battery sag, castor friction, stiction, compensation, gearbox spread) run once per level.
Each run is repeated as a round-off ensemble (--ensemble N, default 5: initial pose offsets of
about 1e-9, dwmr.runs.ensemble), so a cell's runs are its seeds times its ensemble.
Writes DIR/runs (one run directory each), DIR/results.csv, DIR/summary.csv, DIR/results.md
(median, min, 95th percentile and maximum true position error, failure rate) and DIR/fault_<name>.png.
"""
from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dwmr.studies import arguments
from dwmr.validation import Parser, count, subset_of
from dwmr.runs.registry import make_reference
from dwmr.runs.spec import RunSpec
from dwmr.studies.designs import DESIGNS, LAMBDA_MATCHED
from dwmr.runs.ensemble import LEGEND, Spread
from dwmr.runs.sweep import BACKENDS, read_table, run_study, write_table
from dwmr.versions import produced_by

T = 0.5
PATCH_HALF = 0.25  # m: a 0.5 m x 0.5 m low-friction patch


def _patch_on_path(path: str, rng: np.random.Generator, friction: float) -> dict:
    """A slip patch centred on a random point of the reference path."""
    poses = make_reference(path, T).poses
    x, y = poses[rng.integers(len(poses) // 10, len(poses) - len(poses) // 10), :2]
    return {"slip_patch": [float(x), float(y), PATCH_HALF, PATCH_HALF, friction]}


# name -> (unit, levels, realisation(level, path, rng) -> Faults fields, random?)
FAULTS: dict[str, tuple[str, list, Callable, bool]] = {
    "encoder_noise": ("counts (std)", [0.5, 2.0, 5.0],
                      lambda v, p, rng: {"encoder_noise_counts": v}, True),
    "missed_counts": ("probability", [0.001, 0.01, 0.05],
                      lambda v, p, rng: {"missed_count_prob": v}, True),
    "wheel_radius": ("max |scale - 1|", [0.01, 0.02, 0.04],
                     lambda v, p, rng: dict(zip(("radius_right_scale", "radius_left_scale"),
                                                (1 + rng.uniform(-v, v, 2)).tolist())), True),
    "axle_length": ("|scale - 1|", [0.01, 0.02, 0.04],
                    lambda v, p, rng: {"axle_scale": 1 + float(rng.choice([-v, v]))}, True),
    "slip_patch": ("patch friction", [0.3, 0.1, 0.05],
                   lambda v, p, rng: _patch_on_path(p, rng, v), True),
    "payload": ("kg", [2.0, 5.0, 10.0],
                lambda v, p, rng: {"payload_mass": v,
                                   "payload_pos": [float(rng.uniform(-0.12, 0.12)),
                                                   float(rng.uniform(-0.08, 0.08)), 0.17]}, True),
    "floor_friction": ("coefficient", [0.5, 0.2, 0.1],
                       lambda v, p, rng: {"floor_friction": v}, False),
    "delay": ("s", [0.001, 0.01, 0.05, 0.1, 0.25, 0.5],
              lambda v, p, rng: {"delay_s": v}, False),
    "battery_sag": ("end voltage, V (from 12 V over 70 s)", [11.0, 10.5, 9.0],
                    lambda v, p, rng: {"battery_end_v": v, "battery_sag_s": 70.0}, False),
    "castor_friction": ("coefficient", [0.05, 0.1, 0.3],
                        lambda v, p, rng: {"castor_friction": v}, False),
    # the gearboxes' breakaway / Coulomb ratio (default 1.5; 1 = no stiction)
    "stiction": ("breakaway / Coulomb", [1.0, 2.0, 3.0],
                 lambda v, p, rng: {"stiction_ratio": v}, False),
    # the feed-forward's friction as a fraction of the true (default 0.8; 1 = exact)
    "compensation": ("identified / true friction", [1.0, 0.5, 0.0, 1.5],
                     lambda v, p, rng: {"compensation_ratio": v}, False),
    # two gearboxes unlike: right x (1 + s), left x (1 - s) (0 = alike)
    "gearbox_spread": ("s: right x (1 + s), left x (1 - s)", [0.1, 0.3, 0.5],
                       lambda v, p, rng: {"gearbox_spread": v}, False),
}
PAPER = "exact (paper)"  # the paper's design as printed; every other design at matched bandwidth
MATCHED = ("exact_robust", "exact_point", "euler", "dfl, held", "kanayama, held", "pure_pursuit", "rear_wheel",
           "lqr", "mpc")
FULL = dict(paths=("paper", "figure8"), designs=(PAPER, *MATCHED), seeds=2, faults=tuple(FAULTS), levels=None)
QUICK = dict(paths=("paper",), designs=(PAPER, "kanayama, held", "mpc"), seeds=2, faults=("encoder_noise", "delay"),
             levels=2)


def design_options(label: str) -> tuple[str, dict]:
    """(controller, options at T) of a design: the paper's as printed, the others matched."""
    if label == PAPER:
        return "exact", {}
    d = next(d for d in DESIGNS if d.label == label)
    return d.controller, d.at(T, LAMBDA_MATCHED)


def grid(axes: dict) -> list[tuple[dict, RunSpec]]:
    """(labels, spec) for every run: the nominal once per path and design, then the faults."""
    out = []
    for path in axes["paths"]:
        for label in axes["designs"]:
            controller, options = design_options(label)
            run = dict(path=path, controller=controller, T=T, controller_options=options)
            out.append(({"design": label, "fault": "none", "level": 0.0, "seed": 0}, RunSpec(**run)))
            for name in axes["faults"]:
                unit, levels, realise, random = FAULTS[name]
                for level in levels[: axes["levels"]]:
                    for seed in range(axes["seeds"] if random else 1):
                        rng = np.random.default_rng([seed, levels.index(level), list(FAULTS).index(name)])
                        opts = {**realise(level, path, rng), "seed": seed}
                        out.append(({"design": label, "fault": name, "level": level, "seed": seed},
                                    RunSpec(**run, plant_options={"faults": opts})))
    return out


def summarise(rows: list[dict]) -> list[dict]:
    """Per fault, level, path and design: error quantiles over its runs (the seeds, each a
    round-off ensemble), and the failure rate."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["fault"], r["level"], r["path"], r["design"]), []).append(r)
    out = []
    for (fault, level, path, c), rs in groups.items():
        ok = np.array([r["max_position_error_true"] for r in rs if not r["failure"]], dtype=float)
        out.append({"fault": fault, "level": level, "path": path, "design": c, "runs": len(rs),
                    "failure_rate": 1 - len(ok) / len(rs),
                    "median": float(np.median(ok)) if len(ok) else float("nan"),
                    "min": float(ok.min()) if len(ok) else float("nan"),
                    "p95": float(np.percentile(ok, 95)) if len(ok) else float("nan"),
                    "max": float(ok.max()) if len(ok) else float("nan")})
    return out


def markdown(summary: list[dict], versions) -> str:
    lines = ["# Robustness study", "",
             f"MuJoCo plant, T = {T} s; {PAPER}: the paper's poles and eps = 0.05, every other design at "
             "matched bandwidth (1 rad/s). Max true position error at the samples, in mm, over the runs of a cell "
             "(its seeds, each a round-off ensemble). " + LEGEND, "", produced_by(versions), ""]
    for fault in dict.fromkeys(s["fault"] for s in summary):
        unit = FAULTS[fault][0] if fault in FAULTS else ""
        lines += [f"## {fault}" + (f" ({unit})" if unit else ""), "",
                  "| path | design | level | runs | median | min | p95 | max | failed |", "|---" * 9 + "|"]
        for s in (s for s in summary if s["fault"] == fault):
            lines.append(f"| {s['path']} | {s['design']} | {s['level']:g} | {s['runs']} | "
                         f"{1000 * s['median']:.3g} | {1000 * s['min']:.3g} | {1000 * s['p95']:.3g} | "
                         f"{1000 * s['max']:.3g} | "
                         f"{100 * s['failure_rate']:.0f} % |")
        lines.append("")
    return "\n".join(lines)


def wide_table(summary: list[dict], path: str) -> str:
    """Markdown, one row per fault and level, one column per design: the median of the max
    true position error over the cell's runs in mm, the min-max in brackets where they differ
    (marked above 5 % of the median), and the failure rate where runs failed (the docs' table)."""
    rows = [s for s in summary if s["path"] == path]
    controllers = list(dict.fromkeys(s["design"] for s in rows))
    cell = {(s["fault"], s["level"], s["design"]): s for s in rows}
    lines = ["| fault | level | " + " | ".join(controllers) + " |", "|---" * (len(controllers) + 2) + "|"]
    for fault, level in dict.fromkeys((s["fault"], s["level"]) for s in rows):
        unit = FAULTS[fault][0] if fault in FAULTS else ""
        cells = []
        for c in controllers:
            s = cell.get((fault, level, c))
            if s is None:
                cells.append("")
                continue
            ok = round(s["runs"] * (1 - s["failure_rate"]))
            text = "failed" if ok == 0 else Spread(s["median"], s["min"], s["max"], ok).text(1000)
            if 0 < s["failure_rate"] < 1:
                text += f", {100 * s['failure_rate']:.0f} % failed"
            cells.append(text)
        label = fault.replace("_", " ")
        lines.append(f"| {label} | {level:g}{' ' + unit if unit and fault != 'none' else ''} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def read_rows(path: Path) -> list[dict]:
    """results.csv's rows, with the fault level and the error as numbers (NaN where a run failed)."""
    return read_table(path, ("level", "max_position_error_true"))


def report(rows: list[dict], name, formats: tuple[str, ...] = ("png",)) -> None:
    """summary.csv, results.md and the figures (in each of `formats`) from the rows of results.csv."""
    summary = summarise(rows)
    write_table(summary, name("summary.csv"))
    wide = "".join(f"\n## {p} path: median (min-max) over the runs, mm\n\n{wide_table(summary, p)}"
                   for p in dict.fromkeys(s["path"] for s in summary))
    name("results.md").write_text(markdown(summary, (r.get("versions") for r in rows)) + wide)
    plot(summary, name, formats)


def plot(summary: list[dict], name, formats: tuple[str, ...] = ("png",)) -> list[Path]:
    """fault_NAME per fault: one panel per path, the fault's levels (in FAULTS order, the nominal
    first) evenly spaced on x, each design's median of the max true position error over seeds
    (mm, log) with a whisker from the smallest to the largest, side by side; a run that failed at every seed
    is a cross at the panel's top, a partial failure rate is written beside its point."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from dwmr.views.figures import design_styles, readable_log_axis

    paths = list(dict.fromkeys(s["path"] for s in summary))
    controllers = list(dict.fromkeys(s["design"] for s in summary))
    style = design_styles(controllers)
    cell = {(s["fault"], s["level"], s["path"], s["design"]): s for s in summary}
    written = []
    for fault in (f for f in dict.fromkeys(s["fault"] for s in summary) if f != "none"):
        present = {s["level"] for s in summary if s["fault"] == fault}
        levels = [lv for lv in FAULTS[fault][1] if lv in present] if fault in FAULTS else sorted(present)
        columns = [("none", 0.0)] + [(fault, lv) for lv in levels]
        fig = Figure(figsize=(5.6 * len(paths) + 2.0, 4.4), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, len(paths), squeeze=False)[0]
        width = min(0.7 / max(len(controllers), 1), 0.1)  # each design's place about its level
        for ax, path in zip(axes, paths):
            for j, c in enumerate(controllers):
                color, ls, marker = style[c]
                dx = (j - (len(controllers) - 1) / 2) * width
                pts = [(i + dx, cell.get((f, lv, path, c))) for i, (f, lv) in enumerate(columns)]
                ok = [(x, s) for x, s in pts if s is not None and s["failure_rate"] < 1]
                if ok:
                    x = np.array([x for x, _ in ok])
                    med = np.array([1000 * s["median"] for _, s in ok])
                    top = np.array([1000 * s["max"] for _, s in ok])
                    low = np.array([1000 * s["min"] for _, s in ok])
                    ax.errorbar(x, med, yerr=[med - low, top - med], color=color, ls=ls, lw=1.0,
                                marker=marker, ms=5, capsize=2, elinewidth=0.8)
                for x, s in ok:
                    if s["failure_rate"] > 0:
                        ax.annotate(f"{100 * s['failure_rate']:.0f}% failed", (x, 1000 * s["median"]),
                                    xytext=(3, 3), textcoords="offset points", fontsize=6.5, color=color)
                failed = [x for x, s in pts if s is not None and s["failure_rate"] == 1]
                if failed:
                    ax.plot(failed, [0.95] * len(failed), "x", color=color, ms=7, mew=1.6,
                            transform=ax.get_xaxis_transform(), clip_on=False)
            ax.set_yscale("log")
            values = [1000 * v for c in controllers for f, lv in columns
                      if (s := cell.get((f, lv, path, c))) is not None and s["failure_rate"] < 1
                      for v in (s["min"], s["median"], s["max"]) if np.isfinite(v) and v > 0]
            if values:  # the data in the lower 85 %: the crosses of failed runs stay clear above
                lo, hi = min(values) / 1.3, max(values) * 1.3
                ax.set_ylim(lo, lo * (hi / lo) ** (1 / 0.85))
            ax.set_xticks(range(len(columns)), ["nominal"] + [f"{lv:g}" for lv in levels])
            ax.set_xlim(-0.5, len(columns) - 0.5)
            ax.set_xlabel(f"{fault.replace('_', ' ')}: {FAULTS[fault][0] if fault in FAULTS else 'level'}")
            ax.set_title(f"{path} path", fontsize=10)
            readable_log_axis(ax.yaxis)
            ax.grid(True, axis="y", lw=0.4)
        axes[0].set_ylabel("max true position error [mm]")
        handles = [Line2D([], [], color=style[c][0], ls=style[c][1], marker=style[c][2], ms=5, label=c)
                   for c in controllers]
        handles += [Line2D([], [], color="0.3", marker="o", ms=4, ls="", label="median over the runs"),
                    Line2D([], [], color="0.3", marker="_", ms=10, ls="",
                           label="whisker: min-max over the runs\n(seeds x round-off ensemble)")]
        if any(s["failure_rate"] == 1 for s in summary if s["fault"] == fault):
            handles.append(Line2D([], [], color="0.3", marker="x", ms=7, mew=1.6, ls="", label="failed at every seed"))
        fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
        fig.suptitle(f"Robustness to {fault.replace('_', ' ')}: MuJoCo, T = {T:g} s", fontsize=11)
        for fmt in formats:
            written.append(name(f"fault_{fault}.{fmt}"))
            fig.savefig(written[-1], dpi=110)
    return written


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="robustness.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/robustness"))
    arguments.quick(p, "a small grid (paper path, two faults, two seeds)")
    arguments.workers(p)
    p.add_argument("--paths", type=subset_of(FULL["paths"]), default=None, metavar="P,P",
                   help="a subset of the grid: only these paths (of paper, figure8)")
    p.add_argument("--seeds", type=count(1, "seeds"), default=None,
                   help="a subset of the grid: at most this many seeds per random fault (the first ones)")
    p.add_argument("--faults", type=subset_of(tuple(FAULTS)), default=None, metavar="F,F",
                   help="a subset of the grid: only these faults (and the nominal runs)")
    p.add_argument("--backend", choices=BACKENDS, default="process", help="process (default) or ray")
    p.add_argument("--address", default=None, help="with --backend ray: an existing cluster's address")
    arguments.force(p)
    arguments.ensemble(p)
    arguments.report(p)
    arguments.figure_format(p)
    args = p.parse_args(argv)
    axes = dict(QUICK if args.quick else FULL)
    if args.paths:
        axes["paths"] = args.paths
    if args.faults:
        axes["faults"] = args.faults
    if args.seeds:  # the same runs as the full grid's first seeds: a later full run reuses them
        axes["seeds"] = min(axes["seeds"], args.seeds)
    labelled = grid(axes)

    def tables(rows: list[dict], name) -> None:
        write_table(rows, name("results.csv"))
        report(rows, name, args.figure_format)

    if args.report:
        arguments.report_folder(p, args.out)
        report(read_rows(args.out / "results.csv"), lambda base: args.out / base, args.figure_format)
        return 0
    return run_study(p.prog, args.out, [s for _, s in labelled], [labels for labels, _ in labelled], tables,
                     ensemble=args.ensemble, workers=args.workers, backend=args.backend, address=args.address,
                     progress=sys.stderr.isatty(), force=args.force)

if __name__ == "__main__":
    sys.exit(main())
