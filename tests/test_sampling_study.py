"""The sampling-period study: its claims on the kinematic plant, and the quick study end to end."""
import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dwmr.runs.spec import RunSpec, simulate
from dwmr.studies import sampling_period as sampling_period_study

STUDY = Path(__file__).resolve().parents[1] / "experiments" / "sampling_period.py"


def shown(values, scale=1000.0):
    """A cell as the tables should show it, computed here from the runs' values: the median alone
    when the runs agree to three digits, else 'median (min-max)', '*' when max - min exceeds 5 % of
    |median| and ten times the members' 1e-9 offsets."""
    values = sorted(values)
    n = len(values)
    median = values[n // 2] if n % 2 else (values[n // 2 - 1] + values[n // 2]) / 2
    f = lambda v: f"{scale * v:.3g}"
    if f(values[0]) == f(values[-1]):
        return f(median)
    width = values[-1] - values[0]
    mark = "*" if width > 0.05 * abs(median) and width > 1e-8 else ""
    return f"{f(median)} ({f(values[0])}-{f(values[-1])}){mark}"


def kinematic_error(study, design, path, T):
    d = next(d for d in study.DESIGNS if d.label == design)
    spec = RunSpec(path=path, plant="kinematic", controller=d.controller, T=T,
                   controller_options=d.at(T, study.LAMBDA_MATCHED))
    s = simulate(spec).signals
    return np.hypot(s["e1"], s["e2"]).max()


@pytest.mark.parametrize("path", ["paper", "circle", "figure8"])
def test_round_off_from_zero_error_is_a_property_of_the_feedforward(path):
    """Kinematic plant, zero error, matched gains, the study's whole T grid: every design that
    reads the held inputs (the exact designs through their preview, the emulated laws with held
    feed-forward) is at round-off; the emulated laws with instantaneous feed-forward and the
    Euler design are far from it at every T, and Euler and Kanayama are first order in T while
    lambda T <= 0.2 (error doubles with T, to 25 %; DFL's error is set by its division by the
    speed near rest instead)."""
    study = sampling_period_study
    Ts = study.FULL["T"]
    for design in ("exact", "exact_robust", "exact_point", "dfl, held", "kanayama, held"):
        for T in Ts:
            assert kinematic_error(study, design, path, T) < 1e-9, (design, T)
    for design in ("euler", "dfl, instantaneous", "kanayama, instantaneous"):
        errs = np.array([kinematic_error(study, design, path, T) for T in Ts])
        assert errs.min() > 5e-4, design
        small = np.array([T for T in Ts if study.LAMBDA_MATCHED * T <= 0.2])
        if design != "dfl, instantaneous":
            order = np.diff(np.log(errs[: len(small)])) / np.diff(np.log(small))
            assert np.all(np.abs(order - 1) < 0.25), (design, order)


def test_tuning_picks_the_smallest_iae_and_never_a_failed_run():
    study = sampling_period_study
    rows = [{"design": "a", "T": 0.5, "lambda": 1.0, "iae": 0.3, "failure": ""},
            {"design": "a", "T": 0.5, "lambda": 2.0, "iae": 0.1, "failure": "sample 3: singular"},
            {"design": "a", "T": 0.5, "lambda": 0.5, "iae": 0.2, "failure": ""},
            {"design": "a", "T": 0.1, "lambda": 4.0, "iae": 0.2, "failure": ""},
            {"design": "a", "T": 0.1, "lambda": 0.25, "iae": 0.2, "failure": ""}]
    assert study.choose(rows) == {("a", 0.5): 0.5, ("a", 0.1): 0.25}


def test_the_baseline_ratio_skips_cells_without_a_baseline_and_counts_a_failed_design_as_a_miss():
    study = sampling_period_study

    def row(design, error, failure="", path="circle"):
        return {"design": design, "gains": "matched", "scenario": "zero_error", "plant": "mujoco", "path": path,
                "T": 0.5, "failure": failure, "max_position_error_true": error}

    within = [row("kanayama, held", 0.004), row("exact_robust", 0.0045)]  # 1.125x
    no_baseline = [row("exact_robust", 0.005, path="paper")]
    _, table = study.best_designs(within + no_baseline)
    assert {r["path"]: r["exact_robust"] for r in table} == {"circle": pytest.approx(1.125, rel=1e-12), "paper": None}
    last = dict(t[:2] for t in study.targets(within + no_baseline, "exact_robust"))
    assert last["within 1.2x of the best baseline at every (path, T, scenario)"]
    failed = [row("mpc", 0.004), row("exact_robust", float("nan"), failure="sample 9: diverged")]
    _, table = study.best_designs(failed)
    assert table[0]["exact_robust"] == float("inf")
    last = dict(t[:2] for t in study.targets(failed, "exact_robust"))
    assert not last["within 1.2x of the best baseline at every (path, T, scenario)"]


def ensemble_rows(errors: dict[str, list[float]], scenario="zero_error", path="circle"):
    """Hand-made rows: per design its members' max true position errors (members 0, 1, ...)."""
    return [{"design": design, "gains": "matched", "scenario": scenario, "plant": "mujoco", "path": path, "T": 0.5,
             "member": m, "failure": "", "max_position_error_true": e}
            for design, members in errors.items() for m, e in enumerate(members)]


def test_best_designs_ranks_by_the_median_and_marks_overlapping_ranges_as_ties():
    """The best is the smallest median, not the smallest run; best and 2nd, and a design and the
    best baseline, are a tie where their min-max ranges overlap; the ratio is median / median."""
    study = sampling_period_study
    # kanayama's median 0.006 is the best though exact_robust has the smallest run; the ranges overlap
    rows = ensemble_rows({"kanayama, held": [0.005, 0.006, 0.007], "exact_robust": [0.001, 0.009, 0.010]})
    md, (row,) = study.best_designs(rows)
    assert row["best"][1:] == ("kanayama, held", "matched") and row["second"][1] == "exact_robust"
    assert row["best_tie"] is True and row["exact_robust_tie"] is True
    assert row["exact_robust"] == pytest.approx(0.009 / 0.006, rel=1e-12)
    assert row["exact_point"] is not None and math.isinf(row["exact_point"]) and row["exact_point_tie"] is None
    assert ("| circle | 0.5 | zero_error | kanayama, held (matched) 6 (5-7)* | exact_robust (matched) 9 (1-10)* | "
            "tie | kanayama, held (matched) 6 (5-7)* | 1.50, tie | inf |") in md
    # ranges apart (0.0040-0.0041 against 0.0045-0.0046): neither pair is a tie
    rows = ensemble_rows({"kanayama, held": [0.0040, 0.0041], "exact_robust": [0.0046, 0.0045]})
    md, (row,) = study.best_designs(rows)
    assert row["best"][1] == "kanayama, held" and row["best_tie"] is False and row["exact_robust_tie"] is False
    assert row["exact_robust"] == pytest.approx(((0.0045 + 0.0046) / 2) / ((0.0040 + 0.0041) / 2), rel=1e-12)
    assert "| apart | " in md and "| 1.12, apart | inf |" in md
    # ranges that only touch overlap (lo of one = hi of the other): a tie
    _, (row,) = study.best_designs(ensemble_rows({"mpc": [0.003, 0.004], "exact_robust": [0.004, 0.005]}))
    assert row["best_tie"] is True and row["exact_robust_tie"] is True
    # one design alone: no 2nd, nothing to tie
    _, (row,) = study.best_designs(ensemble_rows({"exact_robust": [0.004, 0.005]}))
    assert row["second"] is None and row["best_tie"] is None and row["exact_robust"] is None


def test_best_designs_ranks_by_the_metric_it_is_given():
    """Ranked by the tracking error in the odometry frame, a design that wins only by odometry's
    own error (the true error) loses: the two tables can disagree, and each says by what it ranks."""
    rows = ensemble_rows({"kanayama, held": [0.004, 0.004], "exact_point": [0.005, 0.005]})
    for r in rows:  # exact_point sees the smaller error; its odometry errs more
        r["max_tracking_error_odometry"] = 0.001 if r["design"] == "exact_point" else 0.002
    by_true, (row,) = sampling_period_study.best_designs(rows)
    assert row["best"][1] == "kanayama, held" and "max true position error [mm]" in by_true
    by_odometry, (row,) = sampling_period_study.best_designs(rows, "max_tracking_error_odometry")
    assert row["best"][1] == "exact_point" and "max tracking error in the odometry frame" in by_odometry
    assert row["exact_point"] == pytest.approx(0.5, rel=1e-12)  # against the best baseline, kanayama


def test_a_target_holds_on_the_median_and_names_a_range_that_crosses_the_bound():
    study = sampling_period_study
    # zero error, circle, T = 0.5 s: bound 1 cm; median 9.5 mm within, the max 11 mm beyond
    rows = ensemble_rows({"exact_robust": [0.009, 0.0095, 0.011]})
    (name, ok, numbers), *_ = study.targets(rows, "exact_robust")
    assert name.startswith("zero error") and ok
    assert numbers == "1 cells; all within; the range crosses the bound at circle T = 0.5: 9.5 (9-11)* mm against 10 mm"
    rows = ensemble_rows({"exact_robust": [0.009, 0.0105, 0.011]})  # median 10.5 mm: missed
    (name, ok, numbers), *_ = study.targets(rows, "exact_robust")
    assert not ok and numbers == "1 cells; circle T = 0.5: 10.5 (9-11)* mm > 10 mm"


def test_read_rows_reads_a_results_csv_from_before_ensembles(tmp_path):
    """A results.csv without `member` and `versions` (written before round-off ensembles): its runs
    are members 0, their versions unrecorded, and the report is written from it."""
    study = sampling_period_study
    old = tmp_path / "results.csv"
    cols = ["design", "gains", "scenario", "plant", "path", "T", "seed", "max_position_error_true",
            "final_position_error_true", "settling_time_s", "max_position_error_after_transient", "effort",
            "sat_time_s", "max_model_step_error", "failure"]
    with open(old, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerow(["exact_robust", "matched", "initial_error", "mujoco", "circle", "0.5", "", "0.07", "0.002", "",
                    "0.003", "0.1", "0", "0.0001", ""])
    (row,) = study.read_rows(old)
    assert row["member"] == 0 and row["versions"] == "" and math.isnan(row["settling_time_s"])
    study.report(old, lambda base: tmp_path / base)
    md = (tmp_path / "results.md").read_text()
    assert "Versions: not recorded" in md and "| exact_robust | circle | 70 / never / 3 / 0.1 / 0 |" in md


@pytest.mark.slow
def test_quick_study_writes_its_tables_and_never_evaluates_on_the_training_scenario(tmp_path):
    """On an ensemble of two (members 0 and 1; the tuning runs one member each): every cell of the
    tables the median and range of the CSV's runs of that cell."""
    study = sampling_period_study
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "1", "--ensemble", "2"]) == 0
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    for col in ("design", "feedforward", "gains", "lambda", "scenario", "seed", "controller", "plant", "path", "T",
                "max_position_error_true", "settling_time_s", "max_position_error_after_transient",
                "final_position_error_true", "effort", "sat_time_s", "max_model_step_error", "switches", "failure",
                "member", "versions", "max_odometry_error", "max_tracking_error_odometry"):
        assert col in rows[0], col
    # every evaluation run twice, as members 0 and 1, with the same labels
    runs = lambda m: sorted((r["design"], r["gains"], r["scenario"], r["plant"], r["path"], r["T"], r["seed"])
                            for r in rows if r["member"] == m)
    assert {r["member"] for r in rows} == {"0", "1"} and runs("0") == runs("1") and len(rows) == 2 * len(runs("0"))
    q = study.QUICK
    assert {r["design"] for r in rows} == set(q["designs"])
    assert {r["gains"] for r in rows} == {"matched", "paper", "tuned"}
    assert {r["scenario"] for r in rows} == set(study.SCENARIOS)
    assert {r["feedforward"] for r in rows} == {"preview", "held", "instantaneous"}
    # the training scenario (circle, initial error, seed 1000) is in tuning.csv only
    tuned = [r for r in rows if r["gains"] == "tuned"]
    assert tuned and all(r["path"] != study.TRAINING["path"] for r in tuned)
    assert all(r["seed"] != str(study.TRAINING["seed"]) for r in rows)
    assert all(float(r["lambda"]) in q["grid"] for r in tuned)
    with open(tmp_path / "tuning.csv") as fh:
        training = list(csv.DictReader(fh))
    assert {r["path"] for r in training} == {"circle"} and len(training) == len(q["grid"]) * len(q["designs"])
    assert {r["member"] for r in training} == {"0"}  # tuning: the runs as specified, one member each
    # commutation counts only for the designs that commute
    assert all(r["switches"] == "" for r in rows if r["design"] != "exact")
    assert all(r["failure"] == "" for r in rows if r["design"] != "exact")
    md = (tmp_path / "results.md").read_text()
    assert "Best design per (path, T, scenario)" in md and "| exact_point | matched |" in md
    assert "| best vs 2nd |" in md
    from dwmr.runs.ensemble import LEGEND
    from dwmr.versions import produced_by

    assert md.count(LEGEND) == 1 and produced_by(r["versions"] for r in rows) in md
    assert md.count("Produced with python ") == 1
    # the runs of a cell (one T: one column): both members, and the seeds in the noise scenario
    cells: dict = {}
    for r in rows:
        cells.setdefault((r["design"], r["gains"], r["scenario"], r["plant"], r["path"]), []).append(r)
    assert all(len(rs) == 2 for rs in cells.values())  # the quick grid has one seed
    # the max true position error tables: the median and range of the cell's runs
    sections = {s.split("**")[0]: s for s in md.split("\n**")}
    for (d, gn, scenario, plant, path), rs in cells.items():
        text = "failed" if any(r["failure"] for r in rs) else shown([float(r["max_position_error_true"]) for r in rs])
        assert f"| {d} | {gn} | {text} |" in sections[f"{path}, {plant}, {scenario}"], (d, gn, scenario, plant, path)
    # the plant's departure from eq. 6 within one hold, and the transients: the same over the runs
    departures = md.split("departure from the exact model within one hold")[1].split("\n\n**")[0]
    transients = md.split("**initial error (0.05 m, -0.05 m, 0.1 rad), mujoco, matched gains**")[1].split("\n\n**")[0]
    for path in q["paths"]:
        rs = cells[("exact_point", "matched", "zero_error", "mujoco", path)]
        assert f"| exact_point | {path} | {shown([float(r['max_model_step_error']) for r in rs])} |" in departures
        rs = cells[("exact_point", "matched", "initial_error", "mujoco", path)]
        settle = [float(r["settling_time_s"]) if r["settling_time_s"] else math.nan for r in rs]
        never = sum(map(math.isnan, settle))
        figures = [shown([float(r["max_position_error_true"]) for r in rs]),
                   "never" if never == 2 else "never in 1 of 2" if never else shown(settle, 1),
                   shown([float(r["max_position_error_after_transient"]) for r in rs]),
                   shown([float(r["effort"]) for r in rs], 1), shown([float(r["sat_time_s"]) for r in rs], 1)]
        assert f"| exact_point | {path} | {' / '.join(figures)} |" in transients
    # the errors split: the true error beside the error the controller sees and odometry's own
    split = md.split("**errors split, mujoco, matched gains, zero error**")[1].split("\n\n**")[0]
    for path in q["paths"]:
        rs = cells[("exact_point", "matched", "zero_error", "mujoco", path)]
        figures = [shown([float(r[m]) for r in rs]) for m in
                   ("max_position_error_true", "max_tracking_error_odometry", "max_odometry_error")]
        assert f"| exact_point | {path} | {' / '.join(figures)} |" in split
    assert "Best design per (path, T, scenario)**, MuJoCo, max tracking error in the odometry frame" in md
    assert "| within 1.2x of the best baseline" in (tmp_path / "targets.md").read_text()
    for path in q["paths"]:
        assert (tmp_path / f"error_vs_T_{path}.png").stat().st_size > 10_000
    # re-running recomputes nothing, and --report rebuilds the same tables from results.csv alone
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/metrics.json")}
    (tmp_path / "results.md").unlink()
    assert study.main(["--out", str(tmp_path), "--report"]) == 0
    assert (tmp_path / "results.md").read_text() == md
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "1", "--ensemble", "2"]) == 0
    assert stamps == {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/metrics.json")}


@pytest.mark.slow
def test_report_never_rewrites_a_folder_the_study_did_not_write(tmp_path):
    """--report rewrites tables only in a study folder (its marker): a user's folder that happens
    to hold a results.csv is refused with one line, exit 2, nothing changed."""
    import subprocess

    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "results.csv").write_text("a,b\n1,2\n")
    (mine / "results.md").write_text("my notes\n")
    res = subprocess.run([sys.executable, str(STUDY), "--report", "--out", str(mine)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "not a dwmr study folder" in res.stderr
    assert (mine / "results.md").read_text() == "my notes\n" and sorted(p.name for p in mine.iterdir()) == [
        "results.csv", "results.md"]


def test_the_full_grid_gives_every_design_the_same_cases():
    """The protocol of the README, on the full grid (built, not run): at matched gains every design
    runs every (path, T) of every scenario it runs, each scenario on its plants; the naive
    (instantaneous) variants only the fault-free ones; the noise seeds are the same realisations
    for every design (0-7 for the two checked designs, 0-1 for the others, 0 tuned); tuned runs
    never use the training path or seed; the trackers have no paper-gains column."""
    study = sampling_period_study
    axes = study.FULL
    tuned = {(d.label, T): 1.0 for d in study.DESIGNS for T in axes["T"]}
    grid = study.evaluation_grid(axes, tuned)
    cases: dict = {}
    for labels, spec in grid:
        key = (labels["design"], labels["gains"], labels["scenario"])
        cases.setdefault(key, set()).add((spec.path, spec.plant, spec.T, labels["seed"]))
    for d in study.DESIGNS:
        scenarios = [s for s, sc in study.SCENARIOS.items() if d.faulted or not sc.faults]
        assert d.faulted == (d.feedforward != "instantaneous"), d.label
        for s, sc in study.SCENARIOS.items():
            got = cases.get((d.label, "matched", s), set())
            if s not in scenarios:
                assert not got, (d.label, s)
                continue
            n = axes["seeds"]["checked" if d.label in study.CHECKED else "matched"] if sc.seeded else None
            seeds = range(n) if n else ("",)
            assert got == {(p, pl, T, seed) for p in axes["paths"] for pl in sc.plants for T in axes["T"]
                           for seed in seeds}, (d.label, s)
            if d.tuned:
                got = cases[(d.label, "tuned", s)]
                assert {p for p, *_ in got} == set(axes["paths"]) - {study.TRAINING["path"]}
                assert {seed for *_, seed in got} == ({0} if sc.seeded else {""})
        if d.controller in ("pure_pursuit", "rear_wheel", "lqr", "mpc"):
            assert not any(k[0] == d.label and k[1] == "paper" for k in cases), d.label


def test_the_headline_is_the_figure_eights_matched_zero_error_cells_per_t():
    """headline.md (the README's table): a row per headline design present, a column per T, each
    cell the median (min-max) of its members on the figure-eight, MuJoCo, matched, zero error;
    other paths, gains and designs stay out."""
    study = sampling_period_study
    rows = ensemble_rows({"exact_point": [0.005, 0.006, 0.007], "mpc": [0.004, 0.0041]}, path="figure8")
    rows += [{**r, "T": 1.0, "max_position_error_true": 2 * r["max_position_error_true"]} for r in rows]
    rows += ensemble_rows({"exact_point": [0.5]}, path="circle")  # another path
    rows += [{**r, "gains": "tuned"} for r in ensemble_rows({"mpc": [0.9]}, path="figure8")]  # other gains
    rows += ensemble_rows({"not_a_headline_design": [0.001]}, path="figure8")
    md = study.headline(rows)
    assert "| design | T = 0.5 s | T = 1 s |" in md
    assert "| exact_point | 6 (5-7)* | 12 (10-14)* |" in md and "| mpc | 4.05 (4-4.1) | 8.1 (8-8.2) |" in md
    assert "not_a_headline_design" not in md and "500" not in md and "900" not in md
    assert md.index("| exact_point |") < md.index("| mpc |")  # HEADLINE's order
