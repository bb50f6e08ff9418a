"""The robustness study's calibrated variant: the faults odometry cannot see, with and without
a UMBmark calibration of each faulted robot (`dwmr calibrate`'s procedure).

    python experiments/calibrated.py --out DIR [--quick] [--workers N]

For the nominal robot and each realisation of the robustness study's wheel-radius, axle-length,
missed-count and slip-patch faults (the same levels and seeds, dwmr/studies/robustness.py; the
first two levels and SEEDS seeds), the robot is calibrated (DIR/calibrations), then every registered design
drives the paper path at T = 0.5 s with the nominal and with the calibrated odometry. Writes
DIR/calibrations.csv (fitted values against the simulated geometry), DIR/results.csv (a row per
run, column `calibrated`), DIR/summary.csv and DIR/results.md (median and min-max of the true
position error over each cell's runs: its seeds, each run as a round-off ensemble, --ensemble N,
default 5; the calibrations themselves are one per robot).
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from dwmr.studies import arguments
from dwmr.validation import Parser
from dwmr.studies.calibrate import calibrate, simulated_truth
from dwmr.runs.registry import CONTROLLERS
from dwmr.runs.spec import RunSpec
from dwmr.studies import robustness
from dwmr.runs.ensemble import LEGEND, Spread
from dwmr.runs.sweep import Interrupted, run_study, study_folder, write_table
from dwmr.versions import produced_by

T = 0.5
PATH = "paper"
SEEDS = 4
FAULTS = ("wheel_radius", "axle_length", "missed_counts", "slip_patch")
QUICK = dict(faults=("wheel_radius",), levels=1, seeds=1, controllers=("exact", "mpc"), runs=1, rounds=2, side=2.0)
FULL = dict(faults=FAULTS, levels=2, seeds=SEEDS, controllers=("exact", "exact_robust", "kanayama", "lqr", "mpc"),
            runs=2, rounds=2, side=4.0)


def robots(axes: dict) -> list[tuple[dict, dict]]:
    """(labels, faults) of the nominal robot and every realisation, as the robustness study draws them."""
    table = robustness.FAULTS
    out = [({"fault": "none", "level": 0.0, "seed": 0}, {})]
    for name in axes["faults"]:
        unit, levels, realise, random = table[name]
        for level in levels[: axes["levels"]]:
            for seed in range(axes["seeds"] if random else 1):
                rng = np.random.default_rng([seed, levels.index(level), list(table).index(name)])
                out.append(({"fault": name, "level": level, "seed": seed}, {**realise(level, PATH, rng), "seed": seed}))
    return out


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="calibrated.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/calibrated"))
    arguments.quick(p, "a small grid (one radius fault, two designs)")
    arguments.workers(p)
    arguments.ensemble(p)
    arguments.report(p, "only rewrite summary.csv and results.md from results.csv")
    args = p.parse_args(argv)
    if args.report:
        arguments.report_folder(p, args.out)
        rows = robustness.read_rows(args.out / "results.csv")
        for r in rows:
            r["calibrated"] = r["calibrated"] == "True"
        report(rows, list(dict.fromkeys(r["design"] for r in rows)), lambda base: args.out / base)
        return 0
    axes = QUICK if args.quick else FULL
    controllers = axes["controllers"] or CONTROLLERS.names()
    labelled = robots(axes)
    try:
        out = study_folder(args.out, p.prog)
        histories = calibrate([f for _, f in labelled], out / "calibrations", side=axes["side"], runs=axes["runs"],
                              rounds=axes["rounds"], workers=args.workers, progress=sys.stderr.isatty())
    except ValueError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as stop:
        print(f"{p.prog}: {stop} while calibrating, in {args.out / 'calibrations' / 'runs'}; run the same command "
              "again to resume", file=sys.stderr)
        return 128 + stop.signum
    cal_rows, specs, labels = [], [], []
    for (label, faults), history in zip(labelled, histories):
        fitted, truth = history[-1].fitted, simulated_truth(faults)
        cal_rows.append({**label, "faults": json.dumps(faults, sort_keys=True), "rounds": len(history),
                         **{f"{k}_fitted": v for k, v in fitted.as_dict().items()},
                         **{f"{k}_vs_geometric": fitted.as_dict()[k] / truth.as_dict()[k] - 1 for k in fitted.fields()}})
        for c in controllers:
            for calibrated in (False, True):
                specs.append(RunSpec(path=PATH, controller=c, T=T, plant_options={"faults": faults} if faults else {},
                                     calibration=fitted.as_dict() if calibrated else None))
                labels.append({**label, "design": c, "calibrated": calibrated})

    def tables(rows: list[dict], name) -> None:
        write_table(cal_rows, name("calibrations.csv"))
        write_table(rows, name("results.csv"))
        report(rows, controllers, name)

    return run_study(p.prog, out, specs, labels, tables, ensemble=args.ensemble, workers=args.workers,
                     progress=sys.stderr.isatty())


def report(rows: list[dict], controllers, name) -> None:
    """summary.csv and results.md from the runs' rows; name(base) is each file's path."""
    summary = summarise(rows)
    write_table(summary, name("summary.csv"))
    name("results.md").write_text(markdown(summary, controllers, (r.get("versions") for r in rows)))


def summarise(rows: list[dict]) -> list[dict]:
    """The robustness study's summary (quantiles over seeds, failure rate), per calibration."""
    return [{**row, "calibrated": c} for c in (False, True)
            for row in robustness.summarise([r for r in rows if r["calibrated"] == c])]


def markdown(summary: list[dict], controllers, versions) -> str:
    """Median (min-max) over the runs, mm: nominal odometry -> calibrated, one column per design."""
    def cell(fault, level, c):
        s = {x["calibrated"]: x for x in summary if (x["fault"], x["level"], x["design"]) == (fault, level, c)}

        def mm(x):
            if x is None:
                return "-"  # not run (a partial table)
            ok = round(x["runs"] * (1 - x["failure_rate"]))
            return "failed" if ok == 0 else Spread(x["median"], x["min"], x["max"], ok).text(1000)

        return f"{mm(s.get(False))} -> {mm(s.get(True))}"

    lines = ["# Calibrated robustness", "", f"MuJoCo plant, {PATH} path, T = {T} s. Max true position error, mm: "
             "nominal odometry -> calibrated. " + LEGEND, "", produced_by(versions), "",
             "| fault | level | " + " | ".join(controllers) + " |", "|---|---|" + "---|" * len(controllers)]
    for fault, level in dict.fromkeys((s["fault"], s["level"]) for s in summary):
        lines.append(f"| {fault} | {level:g} | " + " | ".join(cell(fault, level, c) for c in controllers) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
