"""The sampling-period study: what does the exact discrete model buy, at matched or tuned bandwidth?

    python experiments/sampling_period.py --out DIR [--quick] [--workers N] [--force] [--check DESIGN] [--ensemble N]
    python experiments/sampling_period.py --out DIR --report      # tables and figures again, from results.csv
    ... [--figure-format png,pdf,svg]                                # the figures in each format

Protocol. Every design reads the same reference (a continuous trajectory sampled at kT). Each
design is run over T, paths, plants and scenarios in three gain settings (column `gains`):
  matched  every design's error dynamics at the same continuous rates (LAMBDA_MATCHED rad/s),
           discrete poles z = exp(-lambda T) at every T (`Design.at` says what lambda sets);
  paper    the exact design's printed poles and the baselines' former gains (time constants of
           8-10 s), for continuity with the paper and the earlier study;
  tuned    each design's lambda chosen per T from LAMBDA_GRID on the training scenario alone (the
           circle on MuJoCo, from the initial error, with one seed of encoder noise that no
           evaluation run uses), then evaluated on the other paths only: the training scenario
           never appears in the evaluation tables.
Scenarios (column `scenario`): zero initial error; initial error (0.05 m, -0.05 m, 0.1 rad);
2 encoder counts of noise (seeds); a 20 ms actuation delay; the first two on both plants, the
last two on MuJoCo. The baselines' feed-forward (column `feedforward`) is `held` (the sample's
mean inputs, what an informed digital implementation uses) or `instantaneous` (the rates at kT,
naive emulation, in the fault-free scenarios only); the discrete designs (exact, exact_robust,
exact_point, euler) read the reference poses ahead (`preview`), which carry the held inputs.

Round-off ensembles (dwmr.runs.ensemble). Every evaluation run is run as members 0 .. N-1
of its round-off ensemble (--ensemble N, default 5; member m >= 1 starts the robot 1e-9 off), and
a table cell is the median over the cell's runs (its members, and the seeds in the noise scenario)
with their min-max, marked where the spread exceeds 5 % of the median; one design beats another
only where their ranges do not overlap, and the tables say where they are ties. The tuning runs
(the training scenario) are one member each (the run as specified): they only choose each
design's lambda, by the smallest IAE, and never appear in the evaluation tables.

Writes DIR/runs (one run directory each; finished runs are never recomputed, so a killed study
resumes), DIR/tuning.csv (the training runs and each design's chosen lambda), DIR/results.csv
(one row per evaluation run and member: columns `member` and `versions`), and from the CSV
alone DIR/results.md (tables), DIR/targets.md (the targets of exact_robust and exact_point,
checked) and DIR/error_vs_T_PATH.png (and .pdf, .svg with --figure-format).
"""
from __future__ import annotations

import csv
import math
import sys
import textwrap
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dwmr.studies import arguments
from dwmr.runs import ensemble
from dwmr.validation import Parser
from dwmr.runs.ensemble import LEGEND, Spread, cell_text
from dwmr.runs.spec import RunSpec
from dwmr.studies.designs import DESIGNS, LAMBDA_MATCHED, Design
from dwmr.runs.sweep import run_study, write_table
from dwmr.versions import produced_by

LAMBDA_GRID = (0.25, 0.5, 1.0, 2.0, 4.0)  # rad/s
INIT_ERROR = (0.05, -0.05, 0.1)
NOISE_COUNTS = 2.0
DELAY_S = 0.02
TRAINING = dict(path="circle", plant="mujoco", init_error=INIT_ERROR, seed=1000)  # never evaluated


# the controllers that are not the paper's or its robust variants: the paper's alternatives and the
# trackers people use (the MPC too: it uses the exact model, but as a baseline's optimiser)
BASELINES = ("euler", "dfl", "kanayama", "pure_pursuit", "rear_wheel", "lqr", "mpc")


@dataclass(frozen=True)
class Scenario:
    init_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    faults: dict = field(default_factory=dict)
    plants: tuple[str, ...] = ("kinematic", "mujoco")
    seeded: bool = False


SCENARIOS = {
    "zero_error": Scenario(),
    "initial_error": Scenario(init_error=INIT_ERROR),
    "encoder_noise": Scenario(faults={"encoder_noise_counts": NOISE_COUNTS}, plants=("mujoco",), seeded=True),
    "delay": Scenario(faults={"delay_s": DELAY_S}, plants=("mujoco",)),
}
# seeds of the noise scenario: 8 for the designs whose targets are checked (at matched gains), 2 for
# the others at matched gains, 1 for tuned (the seeds are the same realisations for every design)
CHECKED = ("exact_robust", "exact_point")
FULL = dict(T=(0.05, 0.1, 0.2, 0.5, 1.0), paths=("paper", "circle", "figure8"),
            seeds={"checked": 8, "matched": 2, "tuned": 1},
            grid=LAMBDA_GRID, designs=None, paper_scenarios=("zero_error", "initial_error"))
QUICK = dict(T=(0.5,), paths=("circle", "figure8"), seeds={"checked": 1, "matched": 1, "tuned": 1}, grid=(0.5, 1.0, 2.0),
             designs=("exact", "exact_robust", "exact_point", "kanayama, held", "kanayama, instantaneous"),
             paper_scenarios=("zero_error",))


def designs(axes: dict) -> list[Design]:
    return [d for d in DESIGNS if axes["designs"] is None or d.label in axes["designs"]]


def make_spec(d: Design, T: float, options: dict, path: str, plant: str, init_error, faults: dict) -> RunSpec:
    plant_options = {"faults": faults} if faults else {}
    return RunSpec(path=path, plant=plant, controller=d.controller, T=T, controller_options=options,
                   init_error=init_error, plant_options=plant_options)


def training_grid(axes: dict) -> list[tuple[dict, RunSpec]]:
    """The tuning runs: every tuned design, T and lambda on the training scenario."""
    out = []
    faults = {"encoder_noise_counts": NOISE_COUNTS, "seed": TRAINING["seed"]}
    for d in designs(axes):
        if not d.tuned:
            continue
        for T in axes["T"]:
            for lam in axes["grid"]:
                out.append(({"design": d.label, "T": T, "lambda": lam},
                            make_spec(d, T, d.at(T, lam), TRAINING["path"], TRAINING["plant"], TRAINING["init_error"],
                                      faults)))
    return out


def choose(rows: list[dict]) -> dict[tuple[str, float], float]:
    """Per (design, T) the lambda with the smallest IAE on the training run (ties: the smaller).

    IAE, not the peak: from an initial error the peak of a well-behaved design is the initial
    error itself, whatever lambda, while the IAE weighs how fast and how cleanly it converges."""
    best: dict[tuple[str, float], tuple[float, float]] = {}
    for r in rows:
        err = math.inf if r["failure"] else float(r["iae"])
        key, lam = (r["design"], float(r["T"])), float(r["lambda"])
        if key not in best or (err, lam) < best[key]:
            best[key] = (err, lam)
    return {k: lam for k, (_, lam) in best.items()}


def evaluation_grid(axes: dict, tuned: dict[tuple[str, float], float]) -> list[tuple[dict, RunSpec]]:
    out = []
    for d in designs(axes):
        settings = [("matched", LAMBDA_MATCHED)]
        if d.paper is not None:
            settings.append(("paper", ""))
        if d.tuned:
            settings.append(("tuned", None))  # lambda per T, from the training runs
        for gains, lam_setting in settings:
            paths = [p for p in axes["paths"] if gains != "tuned" or p != TRAINING["path"]]
            scenarios = {s: sc for s, sc in SCENARIOS.items() if d.faulted or not sc.faults}
            if gains == "paper":
                scenarios = {s: sc for s, sc in scenarios.items() if s in axes["paper_scenarios"]}
            for path in paths:
                for T in axes["T"]:
                    lam = tuned[(d.label, T)] if gains == "tuned" else lam_setting
                    options = d.paper if gains == "paper" else d.at(T, lam)
                    for name, sc in scenarios.items():
                        for plant in sc.plants:
                            seeds = "checked" if gains == "matched" and d.label in CHECKED else gains
                            for seed in range(axes["seeds"][seeds]) if sc.seeded else (None,):
                                faults = {**sc.faults, **({"seed": seed} if seed is not None else {})}
                                labels = {"design": d.label, "feedforward": d.feedforward, "gains": gains,
                                          "lambda": lam, "scenario": name, "seed": "" if seed is None else seed}
                                out.append((labels, make_spec(d, T, options, path, plant, sc.init_error, faults)))
    return sorted(out, key=priority)


def priority(labelled: tuple[dict, RunSpec]) -> tuple:
    """Run order: the matched comparison first, one noise seed of each before the others, then tuned,
    then the paper's gains; so an interrupted study's partial tables hold the core comparison."""
    labels, spec = labelled
    seed = labels["seed"] if labels["seed"] != "" else 0
    return (seed > 0, ("matched", "tuned", "paper").index(labels["gains"]), list(SCENARIOS).index(labels["scenario"]),
            seed)


# ---- the report: everything below reads results.csv only ------------------------------------

def read_rows(path: Path) -> list[dict]:
    """results.csv's rows, the figures as floats (NaN where empty) and `member` an int; a
    results.csv written before ensembles (no `member`, `versions` columns) reads as member 0 with
    its versions unrecorded."""
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["T"] = float(r["T"])
        r["member"] = int(r["member"]) if r.get("member") not in (None, "") else 0
        r["versions"] = r.get("versions") or ""
        for key in ("max_position_error_true", "final_position_error_true", "settling_time_s",
                    "max_position_error_after_transient", "effort", "sat_time_s", "max_model_step_error",
                    *ERRORS_SPLIT):
            r[key] = float(r[key]) if r.get(key) not in (None, "", "None") else math.nan
    return rows


def cell(rows: list[dict], metric: str = "max_position_error_true") -> Spread | None:
    """A table cell: the median and min-max of `metric` over the cell's runs (its ensemble's
    members, and the seeds in the noise scenario); None if a run failed."""
    return ensemble.cell(rows, metric)


def groups(rows: list[dict]) -> dict[tuple, list[dict]]:
    """The rows by cell: (design, gains, scenario, plant, path, T), over members and seeds."""
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r["design"], r["gains"], r["scenario"], r["plant"], r["path"], r["T"]), []).append(r)
    return out


def fmt(v: float, scale: float = 1000.0) -> str:
    """One number (a bound, a run's figure) in mm: 'failed' for NaN."""
    return "failed" if math.isnan(v) else f"{scale * v:.3g}"


def mm(s: Spread | None) -> str:
    """A cell in mm: 'median (min-max)', marked when sensitive; 'failed' (a run failed)."""
    return cell_text(s, 1000)


def header(rows: list[dict]) -> str:
    """What every table of results.md and targets.md shares: the legend and the versions."""
    return f"{LEGEND}\n\n{produced_by(r.get('versions') for r in rows)}\n"


def tables(rows: list[dict]) -> str:
    """Per scenario, plant and path: design x gains against T (max true position error, mm)."""
    g = groups(rows)
    Ts = sorted({r["T"] for r in rows})
    labels = list(dict.fromkeys((r["design"], r["gains"]) for r in rows))
    out = []
    for scenario in SCENARIOS:
        for plant in ("kinematic", "mujoco"):
            for path in dict.fromkeys(r["path"] for r in rows):
                present = [(d, gn) for d, gn in labels if any((d, gn, scenario, plant, path, T) in g for T in Ts)]
                if not present:
                    continue
                what = " (over members and seeds)" if SCENARIOS[scenario].seeded else ""
                out.append(f"\n**{path}, {plant}, {scenario}**: max true position error [mm]{what}\n")
                out.append("| design | gains | " + " | ".join(f"T = {T:g} s" for T in Ts) + " |")
                out.append("|---|---" + "|---" * len(Ts) + "|")
                for d, gn in present:
                    cells = [mm(cell(g[(d, gn, scenario, plant, path, T)])) if (d, gn, scenario, plant, path, T)
                             in g else "" for T in Ts]
                    out.append(f"| {d} | {gn} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def design_path_table(rows: list[dict], scenario: str, title: str, show: Callable[[list[dict]], str]) -> str:
    """A table on MuJoCo at matched gains in `scenario`: a row per (design, path), a column per T,
    each cell `show(the cell's runs)` ("failed" where a run failed)."""
    g = groups(rows)
    Ts = sorted({r["T"] for r in rows})
    out = [f"\n{title}\n", "| design | path | " + " | ".join(f"T = {T:g} s" for T in Ts) + " |",
           "|---|---" + "|---" * len(Ts) + "|"]
    for d in dict.fromkeys(r["design"] for r in rows):
        for path in dict.fromkeys(r["path"] for r in rows):
            cells = []
            for T in Ts:
                rs = g.get((d, "matched", scenario, "mujoco", path, T))
                cells.append("" if not rs else "failed" if any(r["failure"] for r in rs) else show(rs))
            if any(cells):
                out.append(f"| {d} | {path} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def transients(rows: list[dict]) -> str:
    """The initial-error scenario on MuJoCo at matched gains: peak, settling, end error, effort, saturation."""
    def show(rs: list[dict]) -> str:
        return " / ".join((mm(cell(rs, "max_position_error_true")), settling(rs),
                           mm(cell(rs, "max_position_error_after_transient")),
                           cell_text(cell(rs, "effort")), cell_text(cell(rs, "sat_time_s"))))

    return design_path_table(rows, "initial_error", "**initial error (0.05 m, -0.05 m, 0.1 rad), mujoco, matched "
                             "gains**: peak [mm] / settling time to 1 cm [s] / error after the transient (t >= 10 s) "
                             "[mm] / effort [m^2/s] / saturation [s]; each over the cell's runs; the settling time "
                             "`never` where a run never settles (`never in k of n` where only some do not)", show)


def settling(rs: list[dict]) -> str:
    """The settling time over a cell's runs: 'never' if no run settles, 'never in k of n' if some
    do not (a median over the others would hide them), else its median (min-max) in s."""
    never = sum(1 for r in rs if math.isnan(r["settling_time_s"]))
    if never:
        return "never" if never == len(rs) else f"never in {never} of {len(rs)}"
    return cell_text(cell(rs, "settling_time_s"))


def departures(rows: list[dict]) -> str:
    """How far the MuJoCo robot departs from eq. 6 within one hold (max_model_step_error), from zero error."""
    return design_path_table(rows, "zero_error", "**the plant's departure from the exact model within one hold, "
                             "mujoco, matched gains, zero error**: max_model_step_error [mm]",
                             lambda rs: mm(cell(rs, "max_model_step_error")))


# true error = odometry's own error + the error the controller sees (dwmr.logs.evaluation.performance)
ERRORS_SPLIT = ("max_tracking_error_odometry", "max_odometry_error")
METRIC_NAMES = {"max_position_error_true": "max true position error",
                "max_tracking_error_odometry": "max tracking error in the odometry frame (odometry pose "
                                               "against the reference: what the controller controls)"}


def errors_split(rows: list[dict]) -> str:
    """From zero error, MuJoCo, matched gains: each design's true error next to its two parts, the
    error the controller sees (odometry against the reference) and odometry's own (true against
    odometry). A part the designs share is the floor that no design can move."""
    def show(rs: list[dict]) -> str:
        return " / ".join(mm(cell(rs, metric)) for metric in ("max_position_error_true", *ERRORS_SPLIT))

    return design_path_table(rows, "zero_error", "**errors split, mujoco, matched gains, zero error**: max true "
                             "position error / max tracking error in the odometry frame (what the controller "
                             "controls) / max odometry error (true against odometry position) [mm]", show)


def best_designs(rows: list[dict], metric: str = "max_position_error_true") -> tuple[str, list[dict]]:
    """Per (path, T, scenario) on MuJoCo: the best design and gains by median of `metric`, the runner-up, and
    where the two robust exact designs stand against the best baseline. Ratio: the median of the
    design's better of matched and tuned over the best baseline's median (any baseline, matched or
    tuned: the paper's gains are not a fair tuning). A tie: the two cells' ranges overlap
    (Spread.tie), so neither is better; each row says whether best and 2nd, and each design and the
    best baseline, are ties (`best_tie`, `exact_robust_tie`, ...; None where there is no pair)."""
    g = groups(rows)
    keys = sorted({(k[4], k[5], k[2]) for k in g if k[3] == "mujoco"})
    out = [f"\n**Best design per (path, T, scenario)**, MuJoCo, {METRIC_NAMES[metric]} [mm], ranked by the median; "
           "ratio = the median of the design's best of matched and tuned / the best baseline's median; `tie` where "
           "the two ranges overlap (neither is better), `apart` where the difference exceeds both spreads\n",
           "| path | T [s] | scenario | best | 2nd | best vs 2nd | best baseline | exact_robust ratio | "
           "exact_point ratio |",
           "|---|---|---|---|---|---|---|---|---|"]
    table = []
    tie = (lambda flag: "" if flag is None else "tie" if flag else "apart")
    for path, T, scenario in keys:
        scored = sorted(((s, d, gn) for (d, gn, sc, pl, p, t), rs in g.items()
                         if (p, t, sc, pl) == (path, T, scenario, "mujoco") and (s := cell(rs, metric)) is not None),
                        key=lambda x: (x[0].median, x[1], x[2]))
        if not scored:
            continue
        fair = [s for s in scored if s[2] != "paper"]
        base = [s for s in fair if s[1].split(",")[0] in BASELINES]
        second = scored[1] if len(scored) > 1 else None
        row = {"path": path, "T": T, "scenario": scenario, "best": scored[0], "second": second,
               "baseline": base[0] if base else None,
               "best_tie": None if second is None else scored[0][0].tie(second[0])}
        ratios = []
        for name in ("exact_robust", "exact_point"):
            mine = [s for s in fair if s[1] == name]
            # no baseline here: nothing to compare (None); the design failed or is absent: inf
            row[name] = None if not base else mine[0][0].median / base[0][0].median if mine else math.inf
            row[f"{name}_tie"] = mine[0][0].tie(base[0][0]) if mine and base else None
            row[f"{name}_cell"] = mine[0][0] if mine else None
            ratios.append("" if row[name] is None else f"{row[name]:.2f}" + (f", {tie(row[f'{name}_tie'])}"
                                                                            if row[f"{name}_tie"] is not None else ""))
        table.append(row)
        show = (lambda s: "" if s is None else f"{s[1]} ({s[2]}) {mm(s[0])}")
        out.append(f"| {path} | {T:g} | {scenario} | {show(row['best'])} | {show(row['second'])} | "
                   f"{tie(row['best_tie'])} | {show(row['baseline'])} | " + " | ".join(ratios) + " |")
    return "\n".join(out) + "\n", table


def targets(rows: list[dict], design: str) -> list[tuple[str, bool, str]]:
    """The robust designs' targets for `design` at matched gains on MuJoCo: (target, holds, the numbers).
    A target holds on the cells' medians; the numbers also name the cells whose range (min-max
    over members and seeds) crosses the bound, where another round-off would decide it."""
    g = groups(rows)
    Ts = sorted({r["T"] for r in rows})
    paths = list(dict.fromkeys(r["path"] for r in rows))
    init = math.hypot(INIT_ERROR[0], INIT_ERROR[1])

    def limit(path: str, T: float) -> float:
        return 0.02 if path == "figure8" and T > 0.2 else 0.01

    def numbers(seen: int, misses: list[str], crossing: list[str]) -> str:
        text = f"{seen} cells; " + ("; ".join(misses) if misses else "all within")
        return text + (f"; the range crosses the bound at {'; '.join(crossing)}" if crossing else "")

    def check(name: str, scenario: str, bound: Callable[[str, float], float], metric="max_position_error_true"):
        misses, crossing, seen = [], [], 0
        for path in paths:
            for T in Ts:
                rs = g.get((design, "matched", scenario, "mujoco", path, T))
                if not rs:
                    continue
                seen += 1
                v, b = cell(rs, metric), bound(path, T)
                if v is None or not v.median <= b:
                    misses.append(f"{path} T = {T:g}: {mm(v)} mm > {fmt(b)} mm")
                elif v.hi > b:
                    crossing.append(f"{path} T = {T:g}: {mm(v)} mm against {fmt(b)} mm")
        return (name, seen > 0 and not misses, numbers(seen, misses, crossing))

    out = [
        check("zero error: <= 1 cm (figure-eight <= 2 cm for T > 0.2 s)", "zero_error", limit),
        check("2 encoder counts, median over seeds and members: within 1.5x of those limits", "encoder_noise",
              lambda p, T: 1.5 * limit(p, T)),
        check(f"initial error: peak <= 2x the initial {1000 * init:.3g} mm", "initial_error", lambda p, T: 2 * init),
        check("initial error: end error <= 1 cm", "initial_error", lambda p, T: 0.01, "final_position_error_true"),
    ]
    _, table = best_designs(rows)
    compared = [r for r in table if r[design] is not None]
    worse = [f"{r['path']} T = {r['T']:g} {r['scenario']}: {r[design]:.2f}x" for r in compared
             if not r[design] <= 1.2]
    # within on the median, but the design's max over its runs is beyond 1.2x the baseline's median
    crossing = [f"{r['path']} T = {r['T']:g} {r['scenario']}: max {mine.hi / base:.2f}x" for r in compared
                if r[design] <= 1.2 and (mine := r[f"{design}_cell"]).hi > 1.2 * (base := r["baseline"][0].median)]
    out.append(("within 1.2x of the best baseline at every (path, T, scenario)", bool(compared) and not worse,
                numbers(len(compared), worse, crossing)))
    return out


def targets_md(rows: list[dict]) -> str:
    lines = ["# Targets of the robust designs (MuJoCo, matched gains, max true position error)", "", header(rows),
             "A target holds where the cells' medians are within it; the numbers name the cells whose range "
             "crosses the bound.", ""]
    for design in ("exact_robust", "exact_point"):
        lines += [f"## {design}", "", "| target | holds | numbers |", "|---|---|---|"]
        for name, ok, numbers in targets(rows, design):
            lines.append(f"| {name} | {'yes' if ok else 'NO'} | {numbers} |")
        lines.append("")
    return "\n".join(lines)


FLOOR_MM = 1e-3  # errors below 1 um are drawn on this floor: round-off for the exact designs (1e-16 m ...)
DODGE = 1.025  # neighbouring designs' points this factor apart in T (log axis), their bars side by side
TITLES = {"zero_error": "zero initial error",
          "initial_error": "initial error ({:g} m, {:g} m, {:g} rad)".format(*INIT_ERROR),
          "encoder_noise": f"encoder noise ({NOISE_COUNTS:g} counts, over seeds)",
          "delay": f"{1000 * DELAY_S:g} ms actuation delay"}


def plot(rows: list[dict], name: Callable[[str], Path], formats: tuple[str, ...] = ("png",)) -> list[Path]:
    """Per path, error_vs_T_PATH: the max true position error (mm, log) against T (log), one panel
    per scenario and plant, every design at matched gains: the median over each cell's runs (its
    ensemble's members, and seeds), its min-max as a vertical bar (each design's points a little
    apart in T so their bars can be told apart); errors below FLOOR_MM (round-off) on a shaded
    floor, a failed cell (any run failed) as a cross at the panel's top, and a first-order line
    (error proportional to T) through each panel's median at its middle T. Returns the files written."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import NullLocator

    from dwmr.views.figures import design_styles, readable_log_axis

    g = groups(rows)
    Ts = np.array(sorted({r["T"] for r in rows}))
    panels = [(sc, pl) for sc in SCENARIOS for pl in SCENARIOS[sc].plants
              if any(r["scenario"] == sc and r["plant"] == pl and r["gains"] == "matched" for r in rows)]
    names = list(dict.fromkeys(r["design"] for r in rows if r["gains"] == "matched"))
    style = design_styles(names)
    written = []
    for path in dict.fromkeys(r["path"] for r in rows):
        ncol = math.ceil(len(panels) / 2) if len(panels) > 1 else 1
        fig = Figure(figsize=(3.9 * ncol + 2.6, 3.3 * math.ceil(len(panels) / ncol) + 0.8), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(math.ceil(len(panels) / ncol), ncol, squeeze=False, sharex=True).ravel()
        drawn = set()  # which of the slope, floor and failure marks a panel drew: their legend entries
        for ax, (scenario, plant) in zip(axes, panels):
            values, extent, floored = [], [], []  # the medians (the slope's), everything drawn (the limits)
            for i, d in enumerate(names):
                pts = sorted(((T, cell(rs)) for (dd, gn, sc, pl, p, T), rs in g.items()
                              if (dd, gn, sc, pl, p) == (d, "matched", scenario, plant, path)), key=lambda x: x[0])
                if not pts:
                    continue
                color, ls, marker = style[d]
                dodge = DODGE ** (i - (len(names) - 1) / 2)
                ok = [(T, s) for T, s in pts if s is not None]
                T_ok = [T * dodge for T, _ in ok]
                med, lo, hi = ([max(1000 * getattr(s, k), FLOOR_MM) for _, s in ok] for k in ("median", "lo", "hi"))
                values += [v for v in med if v > FLOOR_MM]
                extent += [v for v in med + lo + hi if v > FLOOR_MM]
                if med and all(v <= FLOOR_MM for v in med):
                    floored.append(d)
                elif any(v <= FLOOR_MM for v in med):
                    floored.append(f"{d} (some T)")
                ax.errorbar(T_ok, med, yerr=[np.subtract(med, lo), np.subtract(hi, med)], color=color, ls=ls,
                            marker=marker, ms=4, lw=1.1, elinewidth=0.9, capsize=2.5, label=d)
                if any(h > m for h, m in zip(hi, med)) or any(m > l for m, l in zip(med, lo)):
                    drawn.add("range")
                failed = [T * dodge for T, s in pts if s is None]
                if failed:
                    ax.plot(failed, [0.93] * len(failed), "x", color=color, ms=7, mew=1.6,
                            transform=ax.get_xaxis_transform(), clip_on=False)
                    drawn.add("failed")
            if len(Ts) > 1 and values:  # first order, through the panel's median at its middle T
                T_mid = Ts[len(Ts) // 2]
                ax.plot(Ts, np.median(values) * Ts / T_mid, color="0.3", lw=1.0, ls=(0, (1, 1.5)))
                drawn.add("slope")
            ax.set_xscale("log")
            ax.set_yscale("log")
            top = max(extent, default=10 * FLOOR_MM)
            bottom = FLOOR_MM / 3 if floored or not extent else min(extent) / 3
            ax.set_ylim(bottom, top * 6)
            if floored:  # which curves lie on the floor, where they cannot be told apart
                ax.axhspan(FLOOR_MM / 3, FLOOR_MM * 1.15, color="0.88", lw=0, zorder=0)
                drawn.add("floor")
                ax.text(0.02, 0.035, textwrap.fill("on the floor: " + "; ".join(floored), 60), transform=ax.transAxes,
                        fontsize=6.5, va="bottom", ha="left", color="0.2", in_layout=False,
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
            margin = 1.15 * DODGE ** ((len(names) - 1) / 2)  # the dodged points, and room around them
            ax.set_xlim(Ts[0] / margin, Ts[-1] * margin)
            ax.set_xticks(Ts, [f"{T:g}" for T in Ts])
            ax.xaxis.set_minor_locator(NullLocator())
            readable_log_axis(ax.yaxis)
            ax.set_title(f"{TITLES.get(scenario, scenario)}, {plant}", fontsize=9)
            ax.grid(True, lw=0.3)
        for ax in axes[len(panels):]:
            ax.set_axis_off()
        for ax in axes[::ncol]:
            ax.set_ylabel("max true position error [mm]")
        for ax in axes[-ncol:]:
            ax.set_xlabel("sampling period T [s]")
        handles = [Line2D([], [], color=style[d][0], ls=style[d][1], marker=style[d][2], ms=4, label=d) for d in names]
        marks = {"range": Line2D([], [], color="0.3", ls="", marker="|", ms=9, mew=0.9,
                                 label="bar: min-max over the runs"),
                 "slope": Line2D([], [], color="0.3", ls=(0, (1, 1.5)), label="first order: error ~ T"),
                 "floor": Patch(color="0.88", label=f"below {FLOOR_MM:g} mm: round-off"),
                 "failed": Line2D([], [], color="0.3", ls="", marker="x", mew=1.6, ms=7, label="a run failed")}
        handles += [h for key, h in marks.items() if key in drawn]
        fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False, title="design", title_fontsize=8)
        width = int(12 * fig.get_figwidth())  # characters of the title a line, at its 10 pt
        fig.suptitle("\n".join(textwrap.fill(line, width) for line in (
            f"{path} path: max true position error against T, matched gains (every design's error dynamics "
            f"at {LAMBDA_MATCHED:g} rad/s)",
            "the median over each cell's round-off ensemble (and seeds), bars its min-max")), fontsize=10)
        for fmt in formats:
            written.append(name(f"error_vs_T_{path}.{fmt}"))
            fig.savefig(written[-1], dpi=110)
    return written


HEADLINE = ("exact", "exact_robust", "exact_point", "euler", "dfl, held", "kanayama, held", "mpc")


def headline(rows: list[dict], path: str = "figure8") -> str:
    """The README's one table: the paper's question on the prototype. Max true position error on
    `path` against T, MuJoCo, matched gains, zero initial error, for the exact designs and the
    main baselines; each cell the median (min-max) over its round-off ensemble."""
    g = groups(rows)
    Ts = sorted({r["T"] for r in rows if r["path"] == path})
    present = [d for d in HEADLINE if any((d, "matched", "zero_error", "mujoco", path, T) in g for T in Ts)]
    shown = {"figure8": "figure-eight", "paper": "paper path"}.get(path, path)
    out = [f"Max true position error [mm] on the {shown}, MuJoCo prototype, every design at the same bandwidth "
           "(1 rad/s), zero initial error: the median (min-max) over a 5-member round-off ensemble, `*` where "
           "the spread exceeds 5 %. " + produced_by(r.get("versions") for r in rows), "",
           "| design | " + " | ".join(f"T = {T:g} s" for T in Ts) + " |", "|---" + "|---" * len(Ts) + "|"]
    for d in present:
        out.append(f"| {d} | " + " | ".join(mm(cell(g[k])) if (k := (d, "matched", "zero_error", "mujoco", path, T))
                                             in g else "" for T in Ts) + " |")
    return "\n".join(out) + "\n"


def report(csv_path: Path, name: Callable[[str], Path], formats: tuple[str, ...] = ("png",)) -> None:
    """results.md, targets.md, headline.md and the figures (in each of `formats`), from
    results.csv alone; name(base) is each file's path."""
    rows = read_rows(csv_path)
    best, _ = best_designs(rows)
    split = ""
    if any(not math.isnan(r["max_tracking_error_odometry"]) for r in rows):  # a table written before the split has none
        split = best_designs(rows, "max_tracking_error_odometry")[0] + errors_split(rows)
    name("results.md").write_text("# Sampling-period study\n\n" + header(rows) + best + split + transients(rows)
                                  + departures(rows) + tables(rows))
    name("headline.md").write_text(headline(rows))
    name("targets.md").write_text(targets_md(rows))
    plot(rows, name, formats)


def write_tables(rows: list[dict], name: Callable[[str], Path], formats: tuple[str, ...] = ("png",)) -> None:
    """results.csv (switches only for the designs that commute), then the report from it."""
    commutes = {d.label: d.commutes for d in DESIGNS}
    rows = [{**r, "switches": r["switches"] if commutes[r["design"]] else ""} for r in rows]
    write_table(rows, name("results.csv"))
    report(name("results.csv"), name, formats)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="sampling_period.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/sampling_period"))
    arguments.quick(p, "a small grid (five designs, T = 0.5 s, circle and figure-eight, one seed)")
    arguments.workers(p)
    arguments.force(p)
    arguments.report(p)
    arguments.figure_format(p)
    p.add_argument("--check", choices=CHECKED, default=None,
                   help="exit with status 1 unless this design meets every target of targets.md")
    arguments.ensemble(p)  # the evaluation runs'; the tuning runs are one member each
    args = p.parse_args(argv)
    axes = QUICK if args.quick else FULL
    if args.report:
        arguments.report_folder(p, args.out)
        report(args.out / "results.csv", lambda base: args.out / base, args.figure_format)
    else:
        sweep_options = dict(workers=args.workers, progress=sys.stderr.isatty(), force=args.force)
        training = training_grid(axes)
        # the tuning runs: one member each (they choose lambda by IAE; never in the evaluation tables)
        status = run_study(p.prog, args.out, [s for _, s in training], [labels for labels, _ in training],
                           lambda rows, name: write_table(rows, name("tuning.csv")), ensemble=1, **sweep_options)
        if status:
            return status
        with open(args.out / "tuning.csv") as fh:
            chosen = choose(list(csv.DictReader(fh)))
        evaluation = evaluation_grid(axes, chosen)
        status = run_study(p.prog, args.out, [s for _, s in evaluation], [labels for labels, _ in evaluation],
                           lambda rows, name: write_tables(rows, name, args.figure_format), ensemble=args.ensemble,
                           **sweep_options)
        if status:
            return status
    if args.check:
        misses = [name for name, ok, _ in targets(read_rows(args.out / "results.csv"), args.check) if not ok]
        for name in misses:
            print(f"{p.prog}: {args.check} misses: {name}", file=sys.stderr)
        return 1 if misses else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
