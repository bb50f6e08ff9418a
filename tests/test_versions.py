"""The lock (dwmr/constraints.txt) and `dwmr versions`: every figure names the versions that made it."""
from __future__ import annotations

import subprocess
import sys
from importlib import metadata

import pytest
from packaging.requirements import Requirement

from dwmr import versions


def test_the_lock_pins_every_requirement_within_the_pyprojects_range():
    """Every dependency of dwmr and of each extra is locked, at a version its range allows, so
    that `pip install -c dwmr/constraints.txt ".[...]"` resolves to exactly the lock."""
    lock = versions.locked()
    requirements = [Requirement(r) for r in metadata.requires("dwmr")]
    assert {r.name for r in requirements} >= {"mujoco", "numpy", "rerun-sdk", "pytest"}
    for r in requirements:
        name = versions.canonical(r.name)
        assert name in lock, f"{r.name} is not in dwmr/constraints.txt"
        assert r.specifier.contains(lock[name], prereleases=True), f"{r.name}: lock {lock[name]} outside {r.specifier}"


def test_differences_name_each_package_off_the_lock(monkeypatch):
    lock = versions.locked()
    fake = {"mujoco": "0.0.1", "numpy": lock["numpy"], "scipy": None}
    monkeypatch.setattr(versions, "installed", lambda name: fake.get(name, lock.get(name)))
    assert versions.differences(["mujoco", "numpy", "scipy"]) == [f"mujoco 0.0.1 (lock {lock['mujoco']})"]
    assert versions.differences() == [f"mujoco 0.0.1 (lock {lock['mujoco']})"]  # not installed is no difference
    report = versions.report()
    assert "DIFFERS" in report.splitlines()[[l.split()[0] for l in report.splitlines()].index("mujoco")]
    assert report.splitlines()[-1].startswith("1 installed package(s) differ from the lock: mujoco 0.0.1")


def test_a_bad_lock_line_is_refused_by_name(monkeypatch, tmp_path):
    (tmp_path / "constraints.txt").write_text("numpy>=1\n")
    monkeypatch.setattr(versions.resources, "files", lambda package: tmp_path)
    versions.locked.cache_clear()
    try:
        with pytest.raises(ValueError, match=r"constraints.txt: expected NAME==VERSION, got 'numpy>=1'"):
            versions.locked()
    finally:
        versions.locked.cache_clear()


@pytest.mark.slow
def test_dwmr_versions_lists_python_and_every_locked_package():
    out = subprocess.run([sys.executable, "-m", "dwmr", "versions"], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    assert lines[0].startswith(f"dwmr {metadata.version('dwmr')}, Python ")
    listed = {l.split()[0] for l in lines[2:-1]}
    assert listed == set(versions.locked())
    diff = versions.differences()
    assert lines[-1] == (f"{len(diff)} installed package(s) differ from the lock: {', '.join(diff)}" if diff
                         else "every installed package is the lock's version")
    short = subprocess.run([sys.executable, "-m", "dwmr", "--version"], capture_output=True, text=True, check=True)
    assert short.stdout.startswith(f"dwmr {metadata.version('dwmr')}, ")


def test_a_run_records_its_versions_and_whether_they_are_the_locks():
    from dwmr.runs.spec import RunSpec, simulate
    from dwmr.logs.metrics import compute_metrics

    m = compute_metrics(simulate(RunSpec(plant="kinematic", path_options={"line1": 1.0, "radius": 0.5, "line2": 1.0}, T=0.5)))
    assert m["versions"]["python"] == sys.version.split()[0]
    assert m["versions"]["mujoco"] == metadata.version("mujoco")
    assert m["versions_differ_from_lock"] == versions.differences(versions.RUN_PACKAGES)
