"""The package's layers: every import of a dwmr module points to its own layer or a lower one.

Read from the source with `ast`, the imports at a module's top and those inside its functions
(the lazy ones) alike, and the "module:attribute" strings the registries import on first use.
From the bottom up:

    base        dwmr.validation, dwmr.versions          checks of values; the installed versions
    model       dwmr.model                              the maths: kinematics, gains, references, paths, geometry
    controllers dwmr.controllers  |  plants  dwmr.plants   the parts of a run (neither imports the other)
    logs        dwmr.logs                               a run's log and what is measured on it
    views       dwmr.views                              figures, recording, video, drawing
    runs        dwmr.runs                               specs, the loop, run directories, sweeps, registries
    studies     dwmr.studies                            the studies and their shared flags
    commands    dwmr, dwmr.cli, dwmr.gym, dwmr.tools    the faces: the command line, Gymnasium, benchmarks

and dwmr.model imports none of MuJoCo, dm_control, Rerun or matplotlib.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "dwmr"

# (layer, rank, module prefixes): a module may import a layer of lower rank, or its own layer
LAYERS = (
    ("base", 0, ("dwmr.validation", "dwmr.versions")),
    ("model", 1, ("dwmr.model",)),
    ("controllers", 2, ("dwmr.controllers",)),
    ("plants", 2, ("dwmr.plants",)),
    ("logs", 3, ("dwmr.logs",)),
    ("views", 4, ("dwmr.views",)),
    ("runs", 5, ("dwmr.runs",)),
    ("studies", 6, ("dwmr.studies",)),
    ("commands", 7, ("dwmr.__main__", "dwmr.cli", "dwmr.gym", "dwmr.tools", "dwmr")),
)
HEAVY = ("mujoco", "dm_control", "rerun", "matplotlib")
TARGET = re.compile(r"dwmr(\.\w+)+:\w+(\.\w+)*")


def layer(module: str) -> tuple[str, int]:
    for name, rank, prefixes in LAYERS:
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return name, rank
    raise AssertionError(f"{module} is in no layer: add it to LAYERS")


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, package: Path = PACKAGE) -> list[tuple[str, int]]:
    """(module imported, line) of every import statement in the file, top-level or in a function;
    `from A import B` counts as importing A.B when A.B is a module of the package, else A."""
    tree = ast.parse(path.read_text(), str(path))
    here = module_name(path, package)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's own package
                pkg = here.split(".") if path.name == "__init__.py" else here.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, *([base] if base else [])])
            for a in node.names:
                sub = f"{base}.{a.name}"
                is_module = (package.parent / Path(*sub.split("."))).with_suffix(".py").is_file() or \
                    (package.parent / Path(*sub.split(".")) / "__init__.py").is_file()
                out.append((sub if is_module else base, node.lineno))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and TARGET.fullmatch(node.value):
            out.append((node.value.partition(":")[0], node.lineno))  # a registry's "module:attribute"
    return out


def violations(package: Path = PACKAGE) -> list[str]:
    found = []
    for path in sorted(package.rglob("*.py")):
        here = module_name(path, package)
        name, rank = layer(here)
        for target, line in imports(path, package):
            top = target.split(".")[0]
            if name == "model" and top in HEAVY:
                found.append(f"{here}:{line} imports {target} (model/ is pure maths)")
            if top != "dwmr":
                continue
            other, other_rank = layer(target)
            if other != name and other_rank >= rank:
                found.append(f"{here}:{line} ({name}) imports {target} ({other})")
    return found


def test_every_import_points_to_its_own_layer_or_a_lower_one():
    assert violations() == []


def test_the_check_finds_a_wrong_import(tmp_path):
    """A copy of the package with one import pointing up a layer inside a function, one between
    the two kinds of parts, a relative one, a "module:attribute" string pointing up, and one of
    MuJoCo in model/: each is found."""
    import shutil

    copy = tmp_path / "dwmr"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    kinematics = copy / "model" / "kinematics.py"
    kinematics.write_text(kinematics.read_text() + "\n\ndef _late():\n    from dwmr.runs.spec import RunSpec\n")
    gains = copy / "model" / "gains.py"
    gains.write_text(gains.read_text() + "\nimport mujoco\n")
    paper = copy / "controllers" / "paper.py"
    paper.write_text(paper.read_text() + "\nfrom dwmr.plants import base\n")
    metrics = copy / "logs" / "metrics.py"
    metrics.write_text(metrics.read_text() + "\nfrom ..views import figures\n")
    tracks = copy / "model" / "paths" / "tracks.py"
    tracks.write_text(tracks.read_text() + '\nLATER = "dwmr.runs.registry:PATHS"\n')
    found = "\n".join(violations(copy))
    assert "dwmr.model.kinematics" in found and "imports dwmr.runs.spec (runs)" in found
    assert "dwmr.model.gains" in found and "imports mujoco (model/ is pure maths)" in found
    assert "dwmr.controllers.paper" in found and "imports dwmr.plants.base (plants)" in found
    assert "dwmr.logs.metrics" in found and "imports dwmr.views.figures (views)" in found
    assert "dwmr.model.paths.tracks" in found and "imports dwmr.runs.registry (runs)" in found
    assert len(violations(copy)) == 5


@pytest.mark.parametrize("module, expected", [("dwmr.runs.spec", "runs"), ("dwmr.cli", "commands"),
                                              ("dwmr", "commands"), ("dwmr.validation", "base")])
def test_layer_names(module, expected):
    assert layer(module)[0] == expected


def test_the_package_face_is_light_and_names_the_parts():
    """`import dwmr` imports neither MuJoCo nor Rerun nor matplotlib; its names are the modules' own."""
    import subprocess
    import sys

    code = ("import sys, dwmr; heavy = lambda: [m for m in ('mujoco', 'rerun', 'matplotlib') if m in sys.modules]; "
            "assert heavy() == [], heavy(); "
            "from dwmr.controllers.base import Controller; from dwmr.runs.spec import RunSpec; "
            "from dwmr.runs.registry import CONTROLLERS; from dwmr.plants.base import Plant; "
            "assert (dwmr.Controller, dwmr.RunSpec, dwmr.CONTROLLERS, dwmr.Plant) == (Controller, RunSpec, CONTROLLERS, Plant); "
            "assert set(dwmr.__all__) <= set(dir(dwmr)); print(heavy())")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"  # the face's modules do not import them either
