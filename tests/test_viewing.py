"""Seeing a run: the viewer hint at the end of a run, the 3D robot in run.rrd, paper figures."""
from __future__ import annotations

import subprocess
import sys

import pytest

from dwmr.runs.spec import viewer_hint


def test_the_hint_names_the_native_viewer_with_a_display(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    assert viewer_hint(tmp_path / "run.rrd", {"DISPLAY": ":0"}) == f"Open the recording with: rerun {tmp_path / 'run.rrd'}"
    assert "--web-viewer" not in viewer_hint(tmp_path / "run.rrd", {"WAYLAND_DISPLAY": "wayland-0"})


def test_the_hint_names_the_web_viewer_without_a_display(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    hint = viewer_hint(tmp_path / "run.rrd", {"DISPLAY": ""})
    assert f"rerun {tmp_path / 'run.rrd'} --web-viewer --bind 127.0.0.1" in hint


@pytest.mark.slow
def test_a_headless_run_prints_the_web_viewer_command(tmp_path):
    """The end-of-run summary of `dwmr run` on a host without DISPLAY / WAYLAND_DISPLAY."""
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", "--plant", "kinematic", "--no-figures",
                           "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"rerun {out / 'run.rrd'} --web-viewer --bind 127.0.0.1" in done.stdout
    assert "Open the recording with" not in done.stdout


# -- the robot in 3D in run.rrd ------------------------------------------------------------------

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402
from rrdtools import seconds, static, temporal  # noqa: E402

from dwmr.views.recording import ROBOT_RATE_HZ, write_rrd  # noqa: E402


pytestmark = pytest.mark.usefixtures("strict_rerun")  # tests/conftest.py


def _xyz(table, component="Transform3D:translation"):
    return np.array(table.column(component).to_pylist()).reshape(-1, 3)


def _quats(table):
    return np.array(table.column("Transform3D:quaternion").to_pylist()).reshape(-1, 4)


def test_the_3d_robot_is_the_compiled_models_bodies_posed_from_the_trace(tmp_path, synthetic_log):
    from dwmr.plants.prototype.model import ModelParams, compile_model

    synthetic_log.config["plant"]["model"] = ModelParams(wheel_radius=0.07).as_dict()
    synthetic_log.config["plant"]["faults"] = {"slip_patch": [1.0, 0.5, 0.25, 0.2, 0.1]}
    path = tmp_path / "run.rrd"
    write_rrd(path, synthetic_log)
    m = compile_model(ModelParams(wheel_radius=0.07))  # read here straight from MuJoCo

    # the chassis frame: the trace's pose, down-sampled to ROBOT_RATE_HZ, at the axle's height
    tr, cols = synthetic_log.trace, synthetic_log.trace_columns
    every = int(round(1000.0 / ROBOT_RATE_HZ))
    rows = tr[::every]
    robot = temporal(path, "/floor/robot", "Transform3D:translation")
    np.testing.assert_allclose(seconds(robot.column("sim_time")), rows[:, cols.index("t")], rtol=0, atol=1e-9)
    xyz = _xyz(robot)
    np.testing.assert_allclose(xyz[:, 0], rows[:, cols.index("x1")], rtol=0, atol=1e-5)
    np.testing.assert_allclose(xyz[:, 1], rows[:, cols.index("x2")], rtol=0, atol=1e-5)
    np.testing.assert_allclose(xyz[:, 2], 0.07, rtol=0, atol=1e-7)
    q = _quats(temporal(path, "/floor/robot", "Transform3D:quaternion"))
    th = rows[:, cols.index("theta0")]
    np.testing.assert_allclose(q[:, 2], np.sin(th / 2), rtol=0, atol=1e-6)
    np.testing.assert_allclose(q[:, 3], np.cos(th / 2), rtol=0, atol=1e-6)

    # every visual geom of the robot, with the model's size, placement and orientation
    def geom(name):
        return m.geom(name)

    for body, name, archetype in (("chassis", "chassis_visual", "Boxes3D:half_sizes"),
                                  ("chassis", "battery", "Boxes3D:half_sizes"),
                                  ("chassis", "electronics", "Boxes3D:half_sizes")):
        got = static(path, f"/floor/robot/{body}/{name}", archetype)[0]
        np.testing.assert_allclose(np.ravel(got), geom(name).size, rtol=0, atol=1e-7)
        np.testing.assert_allclose(np.ravel(static(path, f"/floor/robot/{body}/{name}", "Transform3D:translation")),
                                   geom(name).pos, rtol=0, atol=1e-7)
    for side in ("left", "right"):
        wheel = f"/floor/robot/{side}_wheel_link"
        g = geom(f"{side}_wheel_visual")
        assert np.ravel(static(path, f"{wheel}/{side}_wheel_visual", "Cylinders3D:radii"))[0] == np.float32(0.07)
        np.testing.assert_allclose(np.ravel(static(path, f"{wheel}/{side}_wheel_visual", "Cylinders3D:lengths")),
                                   [2 * g.size[1]], rtol=0, atol=1e-7)
        wxyz = g.quat  # the cylinder's axis turned onto the axle: MuJoCo's wxyz as Rerun's xyzw
        np.testing.assert_allclose(np.ravel(static(path, f"{wheel}/{side}_wheel_visual", "Transform3D:quaternion")),
                                   [wxyz[1], wxyz[2], wxyz[3], wxyz[0]], rtol=0, atol=1e-6)
        body_pos = _xyz(temporal(path, wheel, "Transform3D:translation"))
        np.testing.assert_allclose(body_pos, np.tile(m.body(f"{side}_wheel_link").pos, (len(rows), 1)),
                                   rtol=0, atol=1e-7)
        spin = _quats(temporal(path, wheel, "Transform3D:quaternion"))
        phi = rows[:, cols.index(f"phi_{side[0]}")]
        np.testing.assert_allclose(spin[:, 1], np.sin(phi / 2), rtol=0, atol=1e-6)
        # castors: spheres of the model's radius where the model puts them
        castor = f"/floor/robot/{side}_castor"
        np.testing.assert_allclose(np.ravel(static(path, castor, "Transform3D:translation")),
                                   m.body(f"{side}_castor").pos, rtol=0, atol=1e-7)
        radius = np.ravel(static(path, f"{castor}/{side}_castor_ball", "Ellipsoids3D:half_sizes"))
        np.testing.assert_allclose(radius, [geom(f"{side}_castor_ball").size[0]] * 3, rtol=0, atol=1e-7)
        assert int(geom(f"{side}_castor_ball").type[0]) == mujoco.mjtGeom.mjGEOM_SPHERE
    # the collision shell (a copy of chassis_visual) is not drawn twice
    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(path).stream()}
    assert "/floor/robot/chassis/chassis_shell" not in entities
    # the floor, the reference and true paths as 3D lines, the slip patch
    assert static(path, "/floor/ground", "Boxes3D:half_sizes")
    for entity in ("/floor/reference", "/floor/true"):
        assert np.array(static(path, entity, "LineStrips3D:strips")[0][0]).shape[1] == 3
    np.testing.assert_allclose(np.ravel(static(path, "/floor/slip_patch", "Boxes3D:centers"))[:2], [1.0, 0.5])

    reader = rr.chunk.RrdReader(path)
    names = [v[0] for chunk in reader.stream(store=reader.blueprints()[0]).filter(components="ViewBlueprint:display_name")
             for v in chunk.to_record_batch().column("ViewBlueprint:display_name").to_pylist()]
    assert any(n.startswith("Robot in 3D") for n in names)


@pytest.mark.slow
def test_a_mujoco_run_records_its_robot_in_3d(tmp_path):
    """Through `execute` on the MuJoCo plant: the recorded chassis frame follows the run's trace."""
    from dwmr.runs.spec import RunSpec, execute

    out = tmp_path / "run"
    execute(RunSpec(path="circle", plant="mujoco", path_options={"duration": 3.0}), out, figures=False)
    robot = _xyz(temporal(out / "run.rrd", "/floor/robot", "Transform3D:translation"))
    assert len(robot) >= 250  # 3 s at ROBOT_RATE_HZ
    assert np.all(np.abs(robot[:, 2] - 0.065) < 1e-3)  # the settled axle height
    assert np.ptp(robot[:, 0]) > 0.05  # it moved
    for side in ("left", "right"):
        spin = _quats(temporal(out / "run.rrd", f"/floor/robot/{side}_wheel_link", "Transform3D:quaternion"))
        assert len(spin) == len(robot) and np.ptp(spin[:, 1]) > 0.1  # the wheels turned


# -- figures fit for a paper ---------------------------------------------------------------------

from matplotlib import image  # noqa: E402

from dwmr.views import figures  # noqa: E402
from dwmr.views.figures import FIGURES, parse_formats, reference_arcs, write_figures  # noqa: E402

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


@pytest.mark.slow
def test_every_figure_is_written_in_each_requested_format(tmp_path, synthetic_log):
    synthetic_log.config["plant"]["faults"] = {"slip_patch": [1.0, 0.5, 0.25, 0.2, 0.1]}
    paths = write_figures(tmp_path, synthetic_log, "png,pdf,svg")
    stems = [name.removesuffix(".png") for name, _, applies in FIGURES if applies(synthetic_log)]
    assert [p.name for p in paths] == [f"{s}.png" for s in stems]
    for stem in stems:
        for fmt, magic in MAGIC.items():
            data = (tmp_path / f"{stem}.{fmt}").read_bytes()
            assert data.startswith(magic) and len(data) > 2000, (stem, fmt)
        svg = (tmp_path / f"{stem}.svg").read_text()
        assert "exact controller" in svg and "slip_patch=(1, 0.5, 0.25, 0.2, 0.1)" in svg  # the subtitle
        assert "initial error (0, 0, 0)" in svg
    only_pdf = tmp_path / "pdf"
    write_figures(only_pdf, synthetic_log, ("pdf",))
    assert sorted(p.suffix for p in only_pdf.iterdir()) == [".pdf"] * len(stems)


@pytest.mark.parametrize("text", ["gif", "png,jpg", "", "png,,pdf"])
def test_a_bad_figure_format_is_a_one_line_error(text):
    with pytest.raises(ValueError, match="^--figure-format takes a comma-separated list of png, pdf, svg"):
        parse_formats(text)


def test_the_cli_refuses_a_bad_figure_format_with_exit_2(tmp_path, capsys):
    from dwmr.cli import main

    assert main(["run", "circle", "--plant", "kinematic", "--figure-format", "png,gif",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dwmr: error: --figure-format") and "'png,gif'" in err
    assert not (tmp_path / "run").exists()
    assert main(["run", "circle", "--plant", "kinematic", "--figure-style", "poster",
                 "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err == "dwmr: error: --figure-style takes one of full, paper, got 'poster'\n"
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_the_cli_writes_the_requested_formats(tmp_path):
    from dwmr.cli import main

    out = tmp_path / "run"
    assert main(["run", "circle", "--plant", "kinematic", "--no-rrd", "--figure-format", "svg,pdf",
                 "--out", str(out)]) == 0
    assert (out / "fig9_errors.svg").exists() and (out / "fig5_path.pdf").exists()
    assert not list(out.glob("*.png"))
    paper = tmp_path / "paper"
    assert main(["run", "circle", "--plant", "kinematic", "--no-rrd", "--figure-style", "paper",
                 "--out", str(paper)]) == 0
    assert image.imread(paper / "fig9_errors.png").shape[1] == round(3.5 * figures.DPI)  # a column wide


def test_the_reference_is_drawn_as_its_exact_arcs(synthetic_log):
    """On the synthetic run's arc of radius 1 m the drawn reference stays on the circle between
    samples (a polygon through the samples would cut inside it by about (0.1 m)^2 / 8 = 1.25 mm)."""
    from dwmr.logs.evaluation import arc_distance

    s = synthetic_log.signals
    x, y = reference_arcs(synthetic_log, m=20)
    assert len(x) == 20 * (synthetic_log.samples - 1) + 1
    pose = np.column_stack([s["x1_d"], s["x2_d"], s["theta0_d"]])
    u = np.column_stack([s["u1_d"], s["u2_d"]])
    k = np.minimum(np.arange(len(x)) // 20, synthetic_log.samples - 2)
    d = arc_distance(np.column_stack([x, y]), pose[k], u[k], synthetic_log.T)
    assert np.max(d) < 1e-9
    # and between the samples of the arc it leaves the chord
    on_arc = (s["u2_d"][k] != 0) & (np.arange(len(x)) % 20 == 10)
    chord_mid = 0.5 * (pose[k, :2] + pose[k + 1, :2])
    assert np.min(np.hypot(x[on_arc] - chord_mid[on_arc, 0], y[on_arc] - chord_mid[on_arc, 1])) > 1e-3
