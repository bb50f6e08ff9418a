"""The trackers people use (pure pursuit, rear-wheel feedback, LQR steering, linear MPC) over the
sampling period: where each one wins, and why.

    python experiments/trackers.py --out DIR [--quick] [--workers N]

The sampling study's axes: paths paper, circle and figure-eight, T in {0.05, 0.1, 0.2, 0.5, 1} s,
zero initial error and the initial error (0.05 m, -0.05 m, 0.1 rad). Each tracker in its
registered defaults (gains scaled to this robot, as its module says; the path followers read the
sample's mean speed, `held`) and, for the followers, the same with the reference speed at kT
(`instantaneous`, naive emulation), on the kinematic plant; and at matched bandwidth (each module's
`matched_options(1 rad/s, T)`: the lateral loop's roots -1 and -1.2 rad/s at 0.2 m/s, the
along-track pole exp(-T); the followers with held speed), on both plants. Nothing is tuned.

Writes DIR/runs, DIR/results.csv (a row per run, with the end-of-run position error) and
DIR/results.md (tracker x T tables per plant, scenario and path).
"""
from __future__ import annotations

import itertools
import sys
from pathlib import Path

from dwmr.studies import arguments
from dwmr.validation import Parser, parse_number, subset_of
from dwmr.controllers import TRACKERS
from dwmr.runs.spec import RunSpec
from dwmr.runs.ensemble import LEGEND, cell, cell_text
from dwmr.runs.sweep import read_table, run_study, write_table
from dwmr.versions import produced_by

LAMBDA = 1.0  # rad/s, the sampling study's matched bandwidth
INIT_ERROR = (0.05, -0.05, 0.1)
FOLLOWERS = ("pure_pursuit", "rear_wheel", "lqr")
FULL = dict(T=(0.05, 0.1, 0.2, 0.5, 1.0), paths=("paper", "circle", "figure8"), trackers=TRACKERS)
QUICK = dict(T=(0.5,), paths=("circle",), trackers=("pure_pursuit", "mpc"))
SCENARIOS = {"zero_error": (0.0, 0.0, 0.0), "initial_error": INIT_ERROR}


def matched(name: str, T: float) -> dict:
    import importlib

    options = importlib.import_module(f"dwmr.controllers.{name}").matched_options(LAMBDA, T)
    return {**options, "feedforward": "held"} if name in FOLLOWERS else options


def variants(name: str) -> list[tuple[str, tuple[str, ...], object]]:
    """(label, plants, options(T)) of one tracker."""
    out = [("default", ("kinematic",), lambda T: {})]
    if name in FOLLOWERS:
        out.append(("default, instantaneous", ("kinematic",), lambda T: {"feedforward": "instantaneous"}))
    out.append(("matched", ("kinematic", "mujoco"), lambda T: matched(name, T)))
    return out


def grid(axes: dict) -> list[tuple[dict, RunSpec]]:
    out = []
    for name, path, T in itertools.product(axes["trackers"], axes["paths"], axes["T"]):
        for label, plants, options in variants(name):
            for plant, (scenario, err) in itertools.product(plants, SCENARIOS.items()):
                if plant not in axes.get("plants", (plant,)) or (plant, scenario) in axes.get("skip", ()):
                    continue
                out.append(({"tracker": name, "variant": label, "scenario": scenario},
                            RunSpec(path=path, plant=plant, controller=name, T=T, init_error=err,
                                    controller_options=options(T))))
    return out


def markdown(rows: list[dict]) -> str:
    Ts = sorted({float(r["T"]) for r in rows})
    out = ["# Trackers over the sampling period", "",
           "Max true position error [mm] at the samples (zero error), or the error at the end of the run "
           "[mm] (initial error (0.05 m, -0.05 m, 0.1 rad)); `failed` where a run failed. " + LEGEND, "",
           produced_by(r.get("versions") for r in rows), ""]
    for plant, scenario, path in dict.fromkeys((r["plant"], r["scenario"], r["path"]) for r in rows):
        metric = "max_position_error_true" if scenario == "zero_error" else "final_position_error_true"
        sel = [r for r in rows if (r["plant"], r["scenario"], r["path"]) == (plant, scenario, path)]
        out += [f"**{path}, {plant}, {scenario}** ({'max' if scenario == 'zero_error' else 'end'} error, mm)", "",
                "| tracker | variant | " + " | ".join(f"T = {T:g} s" for T in Ts) + " |", "|---" * (len(Ts) + 2) + "|"]
        for name, label in dict.fromkeys((r["tracker"], r["variant"]) for r in sel):
            cells = []
            for T in Ts:
                runs = [r for r in sel if (r["tracker"], r["variant"], float(r["T"])) == (name, label, T)]
                cells.append(cell_text(cell(runs, metric), 1000) if runs else "")
            out.append(f"| {name} | {label} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="trackers.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/trackers"))
    arguments.quick(p, "a small grid (circle, T = 0.5 s, two trackers)")
    arguments.workers(p, maximum=None)
    arguments.force(p)
    p.add_argument("--T", type=subset_of(FULL["T"], parse_number), default=None, metavar="T,T",
                   help="a subset of the grid: only these periods (of 0.05, 0.1, 0.2, 0.5, 1)")
    p.add_argument("--mujoco-zero-error-only", action="store_true",
                   help="a subset of the grid: on MuJoCo, the zero-error runs only")
    arguments.ensemble(p)
    arguments.report(p, "only rewrite results.md from results.csv")
    args = p.parse_args(argv)
    if args.report:
        arguments.report_folder(p, args.out)
        rows = read_table(args.out / "results.csv", ("max_position_error_true", "final_position_error_true"))
        (args.out / "results.md").write_text(markdown(rows))
        return 0
    axes = dict(QUICK if args.quick else FULL)
    if args.T:
        axes["T"] = args.T
    if args.mujoco_zero_error_only:
        axes["skip"] = (("mujoco", "initial_error"),)
    labelled = grid(axes)

    def tables(rows: list[dict], name) -> None:
        write_table(rows, name("results.csv"))
        name("results.md").write_text(markdown(rows))

    return run_study(p.prog, args.out, [s for _, s in labelled], [labels for labels, _ in labelled], tables,
                     ensemble=args.ensemble, workers=args.workers, progress=sys.stderr.isatty(), force=args.force)


if __name__ == "__main__":
    sys.exit(main())
