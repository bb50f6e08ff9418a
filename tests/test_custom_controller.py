"""A user's controller, taken verbatim from the docs (docs/guide/), through `dwmr run`, `--config` and
`dwmr sweep`, on both plants: run directory written, figures and run.rrd without the paper's
panels; a finished run re-run from its metrics.json reproduces signals.csv bit for bit."""
from __future__ import annotations

import csv
import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import rerun as rr

from rrdtools import static

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAPER_ONLY_COLUMNS = {"xi1", "xi2", "w1", "w2", "law", "dist"}
PAPER_ONLY_METRICS = {"law_counts", "switches"}


def blocks(lang: str) -> list[str]:
    return [b for page in PAGES for b in re.findall(rf"^```{lang}\n(.*?)^```", page.read_text(), flags=re.S | re.M)]


def readme_block(lang: str, first_line: str) -> str:
    found = [b for b in blocks(lang) if b.startswith(first_line)]
    assert len(found) == 1, f"the docs have {len(found)} {lang} blocks starting {first_line!r}"
    return found[0]


def dwmr(*args, cwd):
    return subprocess.run([sys.executable, "-m", "dwmr", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder with the README's my_law.py, its config file and its study grid."""
    d = tmp_path_factory.mktemp("user")
    (d / "my_law.py").write_text(readme_block("python", "# my_law.py"))
    (d / "exp.toml").write_text(readme_block("toml", "# exp.toml"))
    (d / "grid.toml").write_text(readme_block("toml", "# grid.toml"))
    return d


def test_the_readme_example_is_about_twenty_lines(work):
    code = [line for line in (work / "my_law.py").read_text().splitlines() if line.strip()]
    assert len(code) <= 30


def check_run_dir(out: Path, own=("ahead", "lateral")) -> dict:
    """A complete run directory with the generic outputs and the controller's own, no paper panels."""
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["failure"] is None
    assert not PAPER_ONLY_METRICS & set(metrics)
    with open(out / "signals.csv") as fh:
        header = next(csv.reader(fh))
    assert set(own) <= set(header) and not PAPER_ONLY_COLUMNS & set(header)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["controller.png", "fig5_path.png", "fig7_inputs.png", "fig8_voltages.png", "fig9_errors.png"]
    rrd = out / "run.rrd"
    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(rrd).stream()}
    assert {f"/signals/{c}" for c in own} <= entities
    assert "/law" not in entities and "/signals/dist" not in entities and "/signals/w1" not in entities
    reader = rr.chunk.RrdReader(rrd)
    names = [v[0] for chunk in reader.stream(store=reader.blueprints()[0]).filter(
        components="ViewBlueprint:display_name")
        for v in chunk.to_record_batch().column("ViewBlueprint:display_name").to_pylist()]
    assert not any(n.startswith(("Fig. 6", "Fig. 7")) or "S-bar" in n for n in names), names
    # the recording's Metrics section is metrics.json's, computed before it was written
    text = static(rrd, "/config", "TextDocument:text")[0][0]
    metrics_md = text.split("## Metrics")[1].split("## Configuration")[0]
    assert f"| max_position_error_true | {metrics['max_position_error_true']:.6g} |" in metrics_md
    assert f"| samples | {metrics['samples']} |" in metrics_md
    return metrics


@pytest.mark.slow
@pytest.mark.parametrize("plant, bound", [("kinematic", 0.025), ("mujoco", 0.028)])
def test_the_readme_controller_runs_through_dwmr_run(work, plant, bound):
    out = work / f"run-{plant}"
    res = dwmr("run", "paper", "--plant", plant, "--controller", "my_law.py:Pursuit", "--out", str(out), cwd=work)
    assert res.returncode == 0, res.stderr
    metrics = check_run_dir(out)
    assert metrics["controller"] == "pursuit" and metrics["config"]["controller"]["gain"] == 0.8
    assert metrics["max_position_error_true"] < bound  # as README.md says
    res = dwmr("run", "circle", "--plant", plant, "--controller", "my_law.py:Pursuit", "--controller-option",
               "gian=0.6", cwd=work)
    assert res.returncode == 2 and "has no option 'gian' (its options: gain)" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_readme_controller_from_an_importable_module(work):
    out = work / "run-module"
    env_path = f"PYTHONPATH={work}"
    res = subprocess.run(["env", env_path, sys.executable, "-m", "dwmr", "run", "circle", "--plant", "kinematic",
                          "--controller", "my_law:Pursuit", "--out", str(out), "--no-rrd", "--no-figures"],
                         capture_output=True, text=True, cwd=work)
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "metrics.json").read_text())["controller"] == "pursuit"


@pytest.mark.slow
def test_the_readme_config_file_and_a_rerun_from_metrics_reproduce_signals_bit_for_bit(work, tmp_path):
    """On MuJoCo (the README's config: a changed wheel, seeded encoder noise) and on the kinematic
    plant (the same file with the plant overridden and its plant options dropped by a second file).
    The re-run starts from another folder: the spec names the controller file absolutely."""
    (work / "kinematic.toml").write_text('path = "figure8"\nplant = "kinematic"\ncontroller = "my_law.py:Pursuit"\n'
                                         'T = 0.25\n[controller_options]\ngain = 0.7\n')
    for config, plant in (("exp.toml", "mujoco"), ("kinematic.toml", "kinematic")):
        first, again = work / f"config-{plant}", tmp_path / f"again-{plant}"
        res = dwmr("run", "--config", config, "--out", str(first), cwd=work)
        assert res.returncode == 0, res.stderr
        metrics = check_run_dir(first)
        spec = metrics["config"]["spec"]
        law = work.resolve() / "my_law.py"
        assert spec["plant"] == plant and spec["controller"] == f"{law}:Pursuit"
        assert metrics["config"]["sources"] == {str(law): hashlib.sha256(law.read_bytes()).hexdigest()}
        if plant == "mujoco":
            assert spec["controller_options"] == {"gain": 0.6} and spec["T"] == 0.2
            assert metrics["config"]["plant"]["model"]["wheel_radius"] == 0.066
            assert metrics["config"]["plant"]["faults"]["encoder_noise_counts"] == 1
        res = dwmr("run", "--config", str(first / "metrics.json"), "--out", str(again), "--no-rrd", "--no-figures",
                   cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        assert (again / "signals.csv").read_bytes() == (first / "signals.csv").read_bytes()


@pytest.mark.slow
def test_command_line_options_override_the_config_file(work, tmp_path):
    out = tmp_path / "override"
    res = dwmr("run", "--config", "exp.toml", "--controller-option", "gain=0.5", "--fault", "seed=9", "--T", "0.5",
               "--out", str(out), "--no-rrd", "--no-figures", cwd=work)
    assert res.returncode == 0, res.stderr
    spec = json.loads((out / "metrics.json").read_text())["config"]["spec"]
    assert spec["T"] == 0.5 and spec["controller_options"] == {"gain": 0.5}
    assert spec["plant_options"]["faults"] == {"encoder_noise_counts": 1, "seed": 9}  # merged key by key
    assert spec["plant_options"]["model"] == {"wheel_radius": 0.066} and spec["init_error"] == [0.05, -0.05, 0.1]


@pytest.mark.slow
@pytest.mark.parametrize("content, match", [
    ('pth = "circle"\n', "RunSpec has no field 'pth'"),
    ('T = "fast"\n', "--T must be a finite number"),
    ('path = "circle\n', "not TOML"),
    ('[grid]\nT = [0.1]\n', "has a \\[grid\\] table"),
    ('path = "circle"\nplant = "kinematic"\n[plant_options.faults]\nseed = 1\n', "plant kinematic has no option 'faults'"),
])
def test_a_bad_config_file_is_one_line(tmp_path, content, match):
    (tmp_path / "bad.toml").write_text(content)
    res = dwmr("run", "--config", "bad.toml", "--no-rrd", "--no-figures", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert re.search(match, res.stderr), res.stderr


@pytest.mark.slow
def test_the_readme_grid_runs_through_dwmr_sweep_on_both_plants(work):
    out = work / "study"
    res = dwmr("sweep", "grid.toml", "--out", str(out), "--workers", "2", cwd=work)
    assert res.returncode == 0, res.stderr
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted((r["plant"], json.loads(r["controller_options"])["gain"]) for r in rows) == [
        ("kinematic", 0.5), ("kinematic", 0.8), ("mujoco", 0.5), ("mujoco", 0.8)]
    for r in rows:
        assert r["failure"] == "" and r["switches"] == ""  # no commutation: not the paper's design
        check_run_dir(out / "runs" / r["run"])
    res = dwmr("sweep", "grid.toml", "--out", str(out), "--workers", "2", cwd=work)  # nothing left to run
    assert res.returncode == 0 and "4 runs (0 failed)" in res.stdout
    # an ensemble of two: member 0 of each point is the run already made, member 1 is new
    res = dwmr("sweep", "grid.toml", "--out", str(out), "--workers", "2", "--ensemble", "2", cwd=work)
    assert res.returncode == 0 and "8 runs (0 failed)" in res.stdout
    assert "8 runs: 4 finished and reused, 4 to run" in res.stderr
    with open(out / "results.csv") as fh:
        members = sorted((r["plant"], json.loads(r["controller_options"])["gain"], r["member"]) for r in csv.DictReader(fh))
    assert members == sorted((p, g, m) for p, g in [("kinematic", 0.5), ("kinematic", 0.8), ("mujoco", 0.5),
                                                    ("mujoco", 0.8)] for m in "01")


@pytest.mark.slow
def test_the_readme_python_api_block_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(readme_block("python", "from dwmr.runs.spec import RunSpec, execute, simulate"), namespace)
    assert namespace["log"].failure is None and namespace["metrics"]["controller"] == "kanayama"
    check_run_dir(tmp_path / "runs" / "kanayama", own=("e_x", "e_y", "e_theta"))


@pytest.mark.slow
def test_the_readme_robot_changes_reach_the_plant(tmp_path):
    """The README's two `--plant-option` commands: the simulated robot and the controller board get
    the values given, and the board knows the model's robot unless told otherwise."""
    import shlex

    lines = readme_block("sh", "dwmr run circle --plant-option").replace("\\\n", " ").splitlines()
    plants = []
    for i, line in enumerate(lines):
        command = shlex.split(line, comments=True)
        assert command[:2] == ["dwmr", "run"]
        out = tmp_path / f"robot{i}"
        res = dwmr(*command[1:], "--out", str(out), "--no-rrd", "--no-figures", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        plants.append(json.loads((out / "metrics.json").read_text())["config"]["plant"])
    big, mismatch = plants
    assert big["model"]["wheel_radius"] == 0.08 and big["model"]["wheel_separation"] == 0.40
    assert big["model"]["motor"]["gear"] == 20 and big["inner_loop"]["kp"] == 24
    assert big["faults"]["encoder_noise_counts"] == 1
    assert big["inner_loop"]["wheel_radius"] == 0.08 and big["inner_loop"]["half_axle"] == 0.20
    assert mismatch["model"]["wheel_radius"] == 0.07 and mismatch["inner_loop"]["wheel_radius"] == 0.065
