"""One registry mechanism for controllers, plants and paths; options parsed from text."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dwmr.runs.options import assign, merge, parse_assignment, parse_value
from dwmr.validation import build
from dwmr.runs.registry import CONTROLLERS, PATHS, PLANTS, Registry, absolute
from dwmr.runs.spec import RunSpec, simulate


def test_the_built_ins_are_registered_and_listed():
    assert CONTROLLERS.names()[:4] == ("exact", "euler", "dfl", "kanayama")
    assert PLANTS.names() == ("mujoco", "kinematic")
    assert PATHS.names()[:3] == ("paper", "circle", "figure8")
    listing = CONTROLLERS.listing()
    assert "exact (eps, poles_e1, poles_e2, poles_et1, printed_gains, mode)" in listing
    assert "kanayama (kx, ky, ktheta, feedforward)" in listing


def test_listing_the_registries_does_not_import_mujoco():
    import subprocess

    code = ("import sys; from dwmr.runs.registry import CONTROLLERS, PATHS; CONTROLLERS.listing(); PATHS.listing(); "
            "from dwmr.runs.spec import RunSpec, simulate; simulate(RunSpec(path='circle', plant='kinematic')); "
            "print('mujoco' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"


def test_the_option_table_is_the_factories_signatures():
    """--help lists the built-ins' options from dwmr/runs/part_options.py without importing them:
    the file is what the factories' signatures make, every built-in in it (a new or changed part
    fails here until `python tools/part_options.py` rewrites the file)."""
    from dwmr.runs import part_options
    from dwmr.runs.registry import option_table, option_table_source

    assert Path(part_options.__file__).read_text() == option_table_source()
    table = option_table()
    assert part_options.OPTIONS == table
    assert table["dwmr.controllers.lqr:LQRSteering"] == tuple(CONTROLLERS.options("lqr"))
    built_ins = [e.target for r in (CONTROLLERS, PLANTS, PATHS) for e in r._entries.values()]
    assert set(table) == set(built_ins)


def test_a_factory_from_a_module_or_a_file(tmp_path):
    assert RunSpec(controller="dwmr.controllers.kanayama:KanayamaController").controller.endswith(":KanayamaController")
    law = tmp_path / "law.py"
    law.write_text("from dwmr.controllers.kanayama import KanayamaController as Law\n")
    spec = RunSpec(path="circle", plant="kinematic", controller=f"{law}:Law", controller_options={"kx": 0.2})
    log = simulate(spec)
    assert log.failure is None and log.config["controller"]["gains"]["kx"] == 0.2


@pytest.mark.parametrize("text, match", [
    ("nosuchfile.py:Law", "no such file"),
    ("dwmr.nosuchmodule:Law", "no module named 'dwmr.nosuchmodule'"),
    ("dwmr.controllers.paper:NoSuchLaw", "dwmr.controllers.paper has no 'NoSuchLaw'"),
    ("dwmr.controllers.paper:PAPER_POLES", "is not callable"),
    (":Law", "expected FILE.py:NAME or MODULE:NAME"),
])
def test_a_bad_factory_name_is_one_clear_error(text, match):
    with pytest.raises(ValueError, match=match):
        CONTROLLERS.factory(text)


def test_a_file_that_fails_to_import_is_one_line(tmp_path):
    bad = tmp_path / "broken.py"
    bad.write_text("def f(:\n")
    with pytest.raises(ValueError, match="importing broken.py raised SyntaxError"):
        CONTROLLERS.factory(f"{bad}:Law")


def test_file_names_are_recorded_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert absolute("law.py:Law") == f"{tmp_path.resolve() / 'law.py'}:Law"
    assert absolute("law.py:Law", tmp_path / "sub") == f"{(tmp_path / 'sub' / 'law.py').resolve()}:Law"
    assert absolute("exact") == "exact" and absolute("pkg.mod:Law") == "pkg.mod:Law"


def test_a_registry_refuses_duplicates_and_unknown_options_but_trusts_kwargs():
    reg = Registry("widget")
    reg.add("a", lambda T, size=1.0: ("a", T, size), "a widget")
    reg.add("b", lambda T, **anything: ("b", T, anything))
    with pytest.raises(ValueError, match="widget 'a' is already registered"):
        reg.add("a", lambda T: None)
    with pytest.raises(ValueError, match="widget a has no option 'colour' \\(its options: size\\)"):
        reg.create("a", 0.1, {"colour": "red"})
    assert reg.create("a", 0.1, {"size": 2.0}) == ("a", 0.1, 2.0)
    assert reg.create("b", 0.1, {"colour": "red"}) == ("b", 0.1, {"colour": "red"})
    assert reg.listing() == "a (size): a widget; b (any options): "
    with pytest.raises(ValueError, match="--widget must be one of a, b"):
        reg.factory("c")


def test_a_controller_registered_from_python_runs_by_name(monkeypatch):
    from dwmr.controllers.kanayama import KanayamaController
    from dwmr.runs.registry import Entry

    monkeypatch.setitem(CONTROLLERS._entries, "mine", Entry("mine", KanayamaController, "test"))
    assert simulate(RunSpec(path="circle", plant="kinematic", controller="mine")).failure is None


@pytest.mark.parametrize("text, value", [
    ("0.5", 0.5), ("3", 3), ("-2e-3", -2e-3), ("true", True), ("False", False), ("euler", "euler"),
    ("0.1,0.2", [0.1, 0.2]), ("1,x", [1, "x"]), ("inf", float("inf")),
])
def test_command_line_values_are_typed(text, value):
    assert parse_value(text) == value and type(parse_value(text)) is type(value)


def test_dotted_assignments_make_groups():
    options: dict = {}
    for text in ("model.wheel_radius=0.07", "model.motor.resistance=5", "faults.seed=3"):
        assign(options, *parse_assignment(text))
    assert options == {"model": {"wheel_radius": 0.07, "motor": {"resistance": 5}}, "faults": {"seed": 3}}
    assert merge({"model": {"wheel_radius": 0.06, "chassis_mass": 4.0}}, options)["model"] == \
        {"wheel_radius": 0.07, "chassis_mass": 4.0, "motor": {"resistance": 5}}
    for bad in ("=3", "model.=3", "noequals", "1x=2"):
        with pytest.raises(ValueError, match="expected KEY=VALUE"):
            parse_assignment(bad)
    with pytest.raises(ValueError, match="model is a value"):
        assign({"model": "euler"}, "model.x", 1)


def test_build_makes_typed_dataclasses():
    from dwmr.plants.prototype.model import ModelParams

    p = build(ModelParams, {"payload_pos": [0.1, 0.0, 0.2], "chassis_mass": 5}, "model")
    assert p.payload_pos == (0.1, 0.0, 0.2) and type(p.chassis_mass) is float
    assert build(ModelParams, None, "model") == ModelParams() and build(ModelParams, p, "model") is p


@pytest.mark.slow
def test_dwmr_run_help_lists_every_registered_part_with_its_options():
    import subprocess

    res = subprocess.run([sys.executable, "-m", "dwmr", "run", "--help"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    text = " ".join(res.stdout.split())
    for registry in (CONTROLLERS, PLANTS, PATHS):
        for name in registry:
            assert f"{name} (" in text, name
    assert "kanayama (kx, ky, ktheta, feedforward)" in text and "mujoco (model, inner_loop, faults)" in text


@pytest.mark.slow
def test_the_exact_designs_flags_are_refused_by_a_baseline_not_ignored(tmp_path):
    import subprocess

    def dwmr(*args):
        return subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", "--plant", "kinematic", "--no-rrd",
                               "--no-figures", *args], capture_output=True, text=True, cwd=tmp_path)

    for flags, name in ((["--eps", "0.1"], "eps"), (["--poles-e1", "0.9,0.8"], "poles_e1"),
                        (["--printed-gains"], "printed_gains"), (["--controller-option", "eps=0.1"], "eps")):
        res = dwmr("--controller", "kanayama", *flags)
        assert res.returncode == 2 and f"controller kanayama has no option '{name}'" in res.stderr, res.stderr
    res = dwmr("--controller", "kanayama", "--controller-option", "kx=0.2", "--out", "k")
    assert res.returncode == 0, res.stderr
    assert "Laws:" not in res.stdout and "switches" not in res.stdout  # no law counts for a baseline
    res = dwmr("--eps", "0.1", "--poles-et1", "0.9", "--out", "e")
    assert res.returncode == 0 and "Laws: w " in res.stdout
    import json

    config = json.loads((tmp_path / "e" / "metrics.json").read_text())["config"]["controller"]
    assert config["eps"] == 0.1 and config["poles"]["et1"] == [0.9] and config["poles"]["e1"] == [0.999, 0.99]
