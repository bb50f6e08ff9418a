"""The study figures (dwmr/studies/sampling_period.py, dwmr/studies/robustness.py) from their tables
alone: written in each requested format, with what makes them readable."""
from __future__ import annotations
import math

import pytest

from dwmr.studies import robustness as robustness_study, sampling_period as sampling_period_study

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


def _sampling_rows():
    """results.csv rows as read_rows gives them: an exact design at round-off on the kinematic
    plant, a first-order baseline, a design the styles do not know, and one failed run."""
    rows = []
    for T in (0.05, 0.1, 0.2, 0.5, 1.0):
        for plant in ("kinematic", "mujoco"):
            for design, err in (("exact", 1e-16 if plant == "kinematic" else 4e-3), ("euler", 0.02 * T),
                                ("my_design", 0.01)):
                failed = design == "my_design" and T == 1.0
                rows.append({"design": design, "gains": "matched", "scenario": "zero_error", "plant": plant,
                             "path": "circle", "T": T, "max_position_error_true": math.nan if failed else err,
                             "failure": "sample 3: singular" if failed else ""})
    return rows


@pytest.mark.parametrize("formats", [("png",), ("png", "pdf", "svg"), ("svg",)])
def test_error_vs_T_is_written_in_each_requested_format(tmp_path, formats):
    study = sampling_period_study
    written = study.plot(_sampling_rows(), lambda base: tmp_path / base, formats)
    assert [p.name for p in written] == [f"error_vs_T_circle.{f}" for f in formats]
    for p in written:
        data = p.read_bytes()
        assert data.startswith(MAGIC[p.suffix[1:]]) and len(data) > 10_000, p.name
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)


def test_error_vs_T_draws_round_off_on_a_floor_and_names_what_lies_there(tmp_path):
    study = sampling_period_study
    (svg,) = study.plot(_sampling_rows(), lambda base: tmp_path / base, ("svg",))
    text = svg.read_text()
    # the exact design's 1e-16 m on the kinematic plant is named on the floor (drawn at 1 um),
    # not drawn 13 decades below the baselines
    assert "on the floor: exact" in text and f"below {study.FLOOR_MM:g} mm: round-off" in text
    for label in ("exact", "euler", "my_design", "first order: error ~ T", "run failed"):
        assert label in text, label


def _summary():
    """summarise's rows: two designs, a failure at one level, the nominal."""
    out = []
    for path in ("paper", "figure8"):
        for c in ("exact", "kanayama"):
            out.append({"fault": "none", "level": 0.0, "path": path, "design": c, "runs": 1,
                        "failure_rate": 0.0, "median": 0.008, "min": 0.008, "p95": 0.008, "max": 0.008})
            for i, level in enumerate((0.001, 0.01, 0.05, 0.1, 0.25, 0.5)):
                failed = c == "exact" and level == 0.5
                out.append({"fault": "delay", "level": level, "path": path, "design": c, "runs": 1,
                            "failure_rate": 1.0 if failed else 0.0, "median": math.nan if failed else 0.01 * (i + 1),
                            "min": math.nan if failed else 0.009 * (i + 1),
                            "p95": math.nan if failed else 0.012 * (i + 1), "max": math.nan if failed else 0.013 * (i + 1)})
    return out


@pytest.mark.parametrize("formats", [("png",), ("png", "pdf", "svg")])
def test_fault_plots_are_written_in_each_requested_format(tmp_path, formats):
    study = robustness_study
    written = study.plot(_summary(), lambda base: tmp_path / base, formats)
    assert [p.name for p in written] == [f"fault_delay.{f}" for f in formats]
    for p in written:
        assert p.read_bytes().startswith(MAGIC[p.suffix[1:]]), p.name


def test_fault_plots_are_readable(tmp_path):
    """A readable size, the levels evenly spaced as labelled categories from the nominal, plain
    numbers on the log axis, and the failure marked."""
    from matplotlib import image

    study = robustness_study
    png, svg = study.plot(_summary(), lambda base: tmp_path / base, ("png", "svg"))
    h, w = image.imread(png).shape[:2]
    assert w >= 1000 and h >= 450, (w, h)
    text = svg.read_text()
    for tick in ("nominal", "0.001", "0.01", "0.05", "0.25", "failed at every seed", "paper path", "figure8 path"):
        assert tick in text, tick


def _study_folder(tmp_path, prog, rows):
    """A folder the study wrote (its marker) holding only results.csv: what --report starts from."""
    from dwmr.runs.sweep import study_folder, write_table

    out = study_folder(tmp_path / "study", prog)
    write_table(rows, out / "results.csv")
    return out


def test_the_sampling_report_rewrites_the_figures_in_each_format_from_results_csv_alone(tmp_path):
    study = sampling_period_study
    metrics = dict.fromkeys(("final_position_error_true", "settling_time_s", "max_position_error_after_transient",
                             "effort", "sat_time_s", "iae"), 0.0)
    rows = [{**r, **metrics, "lambda": 1.0, "seed": "", "switches": ""} for r in _sampling_rows()]
    out = _study_folder(tmp_path, "sampling_period.py", rows)
    assert study.main(["--out", str(out), "--report", "--figure-format", "png,pdf,svg"]) == 0
    for fmt, magic in MAGIC.items():
        assert (out / f"error_vs_T_circle.{fmt}").read_bytes().startswith(magic)
    assert (out / "results.md").exists()


@pytest.mark.slow
def test_the_robustness_report_rewrites_its_tables_and_figures_from_results_csv_alone(tmp_path):
    """--report gives the tables the study wrote from its rows in memory, byte for byte, and the
    figures in each requested format."""
    study = robustness_study
    rows = []
    for c in ("exact", "kanayama"):
        rows.append({"fault": "none", "level": 0.0, "seed": 0, "path": "paper", "design": c, "controller": c,
                     "max_position_error_true": 0.0088, "failure": ""})
        for seed in range(3):
            for level in (0.5, 2.0):
                failed = c == "exact" and level == 2.0 and seed == 1
                rows.append({"fault": "encoder_noise", "level": level, "seed": seed, "path": "paper", "design": c,
                             "controller": c,
                             "max_position_error_true": None if failed else 0.01 * level + 0.001 * seed,
                             "failure": "sample 9: singular" if failed else ""})
    memory = tmp_path / "memory"
    memory.mkdir()
    study.report(rows, lambda base: memory / base)
    out = _study_folder(tmp_path, "robustness.py", rows)
    assert study.main(["--out", str(out), "--report", "--figure-format", "png,pdf,svg"]) == 0
    for name in ("summary.csv", "results.md"):
        assert (out / name).read_bytes() == (memory / name).read_bytes(), name
    for fmt, magic in MAGIC.items():
        assert (out / f"fault_encoder_noise.{fmt}").read_bytes().startswith(magic)
    assert "33 % failed" in (out / "results.md").read_text()


def test_a_study_refuses_a_bad_figure_format_in_one_line(tmp_path, capsys):
    study = robustness_study
    with pytest.raises(SystemExit) as stop:
        study.main(["--out", str(tmp_path / "x"), "--report", "--figure-format", "png,gif"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--figure-format" in err and "'png,gif'" in err
    assert not (tmp_path / "x").exists()
