"""A non-editable install carries everything dwmr needs: every package and the MJCF as package data."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed():
    """pyproject lists the packages (dwmr.models maps to models/): a new package must be added."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "dwmr").rglob("__init__.py")}
    listed = set(cfg["packages"])
    assert on_disk <= listed, f"packages missing from pyproject.toml: {sorted(on_disk - listed)}"
    assert cfg["package-dir"] == {"dwmr.models": "models"}
    assert listed - on_disk == {"dwmr.models"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel pip builds from a copy of the source files (the build writes into its tree)."""
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src)
    for name in ("dwmr", "models"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(out),
                            str(src)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    (path,) = out.glob("dwmr-*.whl")
    return path


@pytest.mark.slow
def test_wheel_ships_the_model_folder(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("dwmr.xml", "scene.xml", "README.md"):
        assert f"dwmr/models/{f}" in names
    assert "dwmr/plants/prototype/kernel.py" in names
    assert "dwmr/constraints.txt" in names  # the lock `dwmr versions` compares against


@pytest.mark.slow
def test_installed_copy_runs_from_any_folder(wheel, tmp_path):
    """The wheel's files alone (unpacked outside the checkout, run from another folder) load the
    scene and simulate: nothing reaches back into the source tree."""
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = ("import dwmr, numpy as np; from dwmr.plants.prototype.plant import MujocoPlant; "
            "from dwmr.plants.prototype.model import SCENE_XML; p = MujocoPlant(0.5); p.reset(np.zeros(3)); "
            "h = p.hold(0.2, 0.0); from dwmr.versions import locked; assert locked()['mujoco']; "
            "print(dwmr.__file__, SCENE_XML, h.true[0])")
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    module, scene, x = run.stdout.split()
    assert module.startswith(str(site)) and scene.startswith(str(site))
    assert 0.05 < float(x) < 0.1  # 0.2 m/s for 0.5 s from rest
