"""The sampling-period study: its claims on the kinematic plant, and the quick study end to end."""
import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from dwmr.spec import RunSpec, simulate

STUDY = Path(__file__).resolve().parents[1] / "experiments" / "sampling_period.py"


def load_study():
    spec = importlib.util.spec_from_file_location("sampling_period", STUDY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", ["paper", "circle", "figure8"])
def test_exact_design_is_at_round_off_for_every_T_and_the_others_grow_with_T(path):
    """The paper's claim on the kinematic plant, zero initial error, the study's whole T grid: the
    exact design at round-off; the Euler design and the emulated continuous-time laws far from
    it, and worse at every longer T."""
    study = load_study()
    others = {c: [] for c in ("euler", "dfl", "kanayama")}
    for T in study.FULL["T"]:
        exact = simulate(RunSpec(path=path, plant="kinematic", T=T)).signals
        assert max(np.abs(exact[e]).max() for e in ("e1", "e2", "e3")) < 1e-9
        for c, errs in others.items():
            s = simulate(RunSpec(path=path, plant="kinematic", controller=c, T=T)).signals
            errs.append(np.hypot(s["e1"], s["e2"]).max())
    for c, errs in others.items():
        assert min(errs) > 1e-4, c  # far from round-off ...
        assert np.all(np.diff(errs) > 0), c  # ... and growing with T


def test_quick_study_writes_its_tables(tmp_path):
    study = load_study()
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "2"]) == 0
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    q = study.QUICK
    assert len(rows) == len(q["T"]) * len(q["path"]) * len(q["plant"]) * len(q["init_error"]) * len(study.VARIANTS)
    for col in ("variant", "controller", "plant", "path", "T", "max_position_error_true", "rms_position_error_true",
                "max_path_deviation", "max_heading_error_true", "iae", "effort", "sat_time_s", "switches", "failure"):
        assert col in rows[0]
    assert {r["variant"] for r in rows} == set(study.VARIANTS)
    assert all(r["failure"] == "" for r in rows)
    assert "| exact |" in (tmp_path / "results.md").read_text()
    assert (tmp_path / "error_vs_T.png").stat().st_size > 10_000
    # re-running recomputes nothing: the run directories are reused as they are
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/metrics.json")}
    assert study.main(["--out", str(tmp_path), "--quick", "--workers", "2"]) == 0
    assert stamps == {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").glob("*/metrics.json")}
