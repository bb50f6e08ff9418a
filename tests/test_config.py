"""Study grids from TOML (dwmr.runs.config.read_grid): every combination, dotted options, clear errors."""
from __future__ import annotations

import pytest

from dwmr.runs.config import read_grid
from dwmr.runs.spec import RunSpec


def test_a_grid_is_every_combination_over_the_shared_fields(tmp_path):
    (tmp_path / "g.toml").write_text(
        'path = "circle"\nT = 0.2\n[plant_options.faults]\nseed = 1\n'
        '[grid]\ncontroller = ["exact", "kanayama"]\n"plant_options.model.wheel_radius" = [0.064, 0.066]\n'
        '"plant_options.faults.encoder_noise_counts" = [0, 2]\n')
    specs = read_grid(tmp_path / "g.toml")
    assert len(specs) == 8 and len(set(specs)) == 8
    assert specs[0] == RunSpec(path="circle", T=0.2, controller="exact", plant_options={
        "faults": {"seed": 1, "encoder_noise_counts": 0}, "model": {"wheel_radius": 0.064}})
    assert {s.controller for s in specs} == {"exact", "kanayama"}
    assert all(s.plant_options["faults"]["seed"] == 1 for s in specs)  # the shared group kept, key by key


@pytest.mark.parametrize("content, match", [
    ('path = "circle"\n', "needs a \\[grid\\] table"),
    ('[grid]\nT = 0.5\n', "\\[grid\\] T must be a non-empty list"),
    ('[grid]\nT = []\n', "\\[grid\\] T must be a non-empty list"),
    ('[grid]\nT = [0.5, -1.0]\n', "run T = -1.0: --T must be a finite number > 0 s"),
    ('[grid]\ncontroller = ["kanayama"]\n"controller_options.eps" = [0.1]\n',
     "controller kanayama has no option 'eps'"),
    ('plant = "kinematic"\n[grid]\n"plant.x" = [1]\n', "plant is a value"),
])
def test_a_bad_grid_is_one_clear_error(tmp_path, content, match):
    (tmp_path / "g.toml").write_text(content)
    with pytest.raises(ValueError, match=match):
        read_grid(tmp_path / "g.toml")


@pytest.mark.slow
def test_dwmr_sweep_with_a_bad_grid_is_one_line_and_exit_status_2(tmp_path):
    import subprocess
    import sys

    (tmp_path / "g.toml").write_text('[grid]\nT = [0.5, 0.0]\n')
    res = subprocess.run([sys.executable, "-m", "dwmr", "sweep", "g.toml"], capture_output=True, text=True,
                         cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "--T" in res.stderr
    assert not (tmp_path / "runs").exists()
