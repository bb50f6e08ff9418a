"""The sampling-period study: its claims on the kinematic plant, and the quick study end to end."""
import csv
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from dwmr.spec import RunSpec, simulate

STUDY = Path(__file__).resolve().parents[1] / "experiments" / "sampling_period.py"


def load_study():
    spec = importlib.util.spec_from_file_location("sampling_period", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def kinematic_error(study, design, path, T):
    d = next(d for d in study.DESIGNS if d.label == design)
    spec = RunSpec(path=path, plant="kinematic", controller=d.controller, T=T,
                   controller_options=d.at(T, study.LAMBDA_MATCHED))
    s = simulate(spec).signals
    return np.hypot(s["e1"], s["e2"]).max()


@pytest.mark.slow
@pytest.mark.parametrize("path", ["paper", "circle", "figure8"])
def test_round_off_from_zero_error_is_a_property_of_the_feedforward(path):
    """Kinematic plant, zero error, matched gains, the study's whole T grid: every design that
    reads the held inputs (the exact designs through their preview, the emulated laws with held
    feed-forward) is at round-off; the emulated laws with instantaneous feed-forward and the
    Euler design are far from it at every T, and Euler and Kanayama are first order in T while
    lambda T <= 0.2 (error doubles with T, to 25 %; DFL's error is set by its division by the
    speed near rest instead)."""
    study = load_study()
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
    study = load_study()
    rows = [{"design": "a", "T": 0.5, "lambda": 1.0, "iae": 0.3, "failure": ""},
            {"design": "a", "T": 0.5, "lambda": 2.0, "iae": 0.1, "failure": "sample 3: singular"},
            {"design": "a", "T": 0.5, "lambda": 0.5, "iae": 0.2, "failure": ""},
            {"design": "a", "T": 0.1, "lambda": 4.0, "iae": 0.2, "failure": ""},
            {"design": "a", "T": 0.1, "lambda": 0.25, "iae": 0.2, "failure": ""}]
    assert study.choose(rows) == {("a", 0.5): 0.5, ("a", 0.1): 0.25}


def test_the_baseline_ratio_skips_cells_without_a_baseline_and_counts_a_failed_design_as_a_miss():
    study = load_study()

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


@pytest.mark.slow
def test_quick_study_writes_its_tables_and_never_evaluates_on_the_training_scenario(tmp_path):
    study = load_study()
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "2"]) == 0
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    for col in ("design", "feedforward", "gains", "lambda", "scenario", "seed", "controller", "plant", "path", "T",
                "max_position_error_true", "settling_time_s", "max_position_error_after_transient",
                "final_position_error_true", "effort", "sat_time_s", "max_model_step_error", "switches", "failure"):
        assert col in rows[0], col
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
    # commutation counts only for the designs that commute
    assert all(r["switches"] == "" for r in rows if r["design"] != "exact")
    assert all(r["failure"] == "" for r in rows if r["design"] != "exact")
    md = (tmp_path / "results.md").read_text()
    assert "Best design per (path, T, scenario)" in md and "| exact_point | matched |" in md
    # the plant's departure from eq. 6 within one hold, the CSV's value in its table (one T: one column)
    departures = md.split("departure from the exact model within one hold")[1].split("\n\n**")[0]
    for r in rows:
        if (r["design"], r["gains"], r["scenario"], r["plant"]) == ("exact_point", "matched", "zero_error", "mujoco"):
            assert f"| exact_point | {r['path']} | {study.fmt(float(r['max_model_step_error']))} |" in departures
    assert "| within 1.2x of the best baseline" in (tmp_path / "targets.md").read_text()
    for path in q["paths"]:
        assert (tmp_path / f"error_vs_T_{path}.png").stat().st_size > 10_000
    # re-running recomputes nothing, and --report rebuilds the same tables from results.csv alone
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/metrics.json")}
    (tmp_path / "results.md").unlink()
    assert study.main(["--out", str(tmp_path), "--report"]) == 0
    assert (tmp_path / "results.md").read_text() == md
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "2"]) == 0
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
    study = load_study()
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
