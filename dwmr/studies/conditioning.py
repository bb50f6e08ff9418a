"""Why the paper's run is ill-conditioned: its round-off ensemble under variants that each remove one
suspect (friction, the feed-forward, encoder quantisation, the commutation, the physics).

    python experiments/conditioning.py --out DIR [--ensemble N] [--workers N]
    python experiments/conditioning.py --out DIR --report     # results.md again, from results.csv

Every configuration is Section 5.2's run (dwmr run paper: T = 0.5 s, eps = 0.05, the paper's
poles) with one change, run as N members of its round-off ensemble (default 15: initial pose
offsets of about 1e-9, dwmr.runs.ensemble); the default configuration's members 0-4 are the runs
`dwmr run paper` makes (the same specs). A suspect is the cause where removing it removes the
spread. Writes DIR/runs, DIR/results.csv (a row per run) and DIR/results.md (per configuration
the median, min and max of the max true position error, its spread in % of the median, and the
range of the switches between the laws over the members).
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

from dwmr.studies import arguments
from dwmr.validation import Parser
from dwmr.runs.ensemble import cell
from dwmr.runs.spec import RunSpec
from dwmr.runs.sweep import run_study, write_table
from dwmr.versions import produced_by

MEMBERS = 15
# name -> (what it removes, RunSpec fields)
CONFIGURATIONS: dict[str, tuple[str, dict]] = {
    "default": ("nothing: the model as shipped", {}),
    "idealised friction": ("stiction and the feed-forward's error (breakaway = Coulomb, exact compensation)",
                           {"plant_options": {"faults": {"stiction_ratio": 1.0, "compensation_ratio": 1.0}}}),
    "no stiction": ("the breakaway above Coulomb (stiction_ratio = 1)",
                    {"plant_options": {"faults": {"stiction_ratio": 1.0}}}),
    "exact compensation": ("the feed-forward's friction error (compensation_ratio = 1)",
                           {"plant_options": {"faults": {"compensation_ratio": 1.0}}}),
    "encoders x4": ("3/4 of the quantisation: 4000 counts per motor revolution (1000 on the prototype)",
                    {"plant_options": {"inner_loop": {"counts_per_rev": 4000}}}),
    "encoders x16": ("15/16 of the quantisation: 16000 counts per motor revolution",
                     {"plant_options": {"inner_loop": {"counts_per_rev": 16000}}}),
    "encoders x64": ("63/64 of the quantisation: 64000 counts per motor revolution",
                     {"plant_options": {"inner_loop": {"counts_per_rev": 64000}}}),
    "law w~ only": ("law w and the commutation (mode w_tilde: law w~ at every sample)",
                    {"controller_options": {"mode": "w_tilde"}}),
    "kinematic plant": ("the physics: the exact unicycle, no friction, motors or encoders", {"plant": "kinematic"}),
}


def grid() -> list[tuple[dict, RunSpec]]:
    return [({"configuration": name}, RunSpec(**fields)) for name, (_, fields) in CONFIGURATIONS.items()]


def markdown(rows: list[dict]) -> str:
    out = ["# The paper run's conditioning", "",
           "Section 5.2's run with one change per row, each over its round-off ensemble (initial pose offsets of "
           "about 1e-9 m, m, rad). Max true position error [mm]: median, min, max over the members, and the spread "
           "(max - min) in % of the median; the switches between laws w and w~ as min-max over the members. On the "
           "kinematic plant the error is the members' own offset (about 1e-9 m): nothing amplifies it.", "",
           produced_by(r.get("versions") for r in rows), "",
           "| configuration | removes | members | median | min | max | spread | switches |", "|---" * 8 + "|"]
    for name, (removes, _) in CONFIGURATIONS.items():
        runs = [r for r in rows if r["configuration"] == name]
        if not runs:
            continue
        s = cell(runs, "max_position_error_true")
        if s is None:
            out.append(f"| {name} | {removes} | {len(runs)} | failed | | | | |")
            continue
        switches = sorted({int(float(r["switches"])) for r in runs if r["switches"] not in ("", None)})
        out.append(f"| {name} | {removes} | {s.n} | {1000 * s.median:.4g} | {1000 * s.lo:.4g} | {1000 * s.hi:.4g} | "
                   f"{100 * s.relative:.3g} % | {'-'.join(map(str, dict.fromkeys((switches[0], switches[-1])))) if switches else ''} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="conditioning.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/conditioning"))
    arguments.ensemble(p, MEMBERS, help=f"members of each configuration's round-off ensemble (default {MEMBERS})")
    arguments.workers(p)
    arguments.report(p, help="only rewrite results.md from results.csv")
    args = p.parse_args(argv)
    if args.report:
        arguments.report_folder(p, args.out)
        with open(args.out / "results.csv") as fh:
            (args.out / "results.md").write_text(markdown(list(csv.DictReader(fh))))
        return 0
    labelled = grid()

    def tables(rows: list[dict], name) -> None:
        write_table(rows, name("results.csv"))
        name("results.md").write_text(markdown(rows))

    return run_study(p.prog, args.out, [s for _, s in labelled], [labels for labels, _ in labelled], tables,
                     ensemble=args.ensemble, workers=args.workers, progress=sys.stderr.isatty())


if __name__ == "__main__":
    sys.exit(main())
