"""The robot's geometry has one source (the MJCF): drawn, evaluated and simulated alike."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dwmr.model import geometry as geo
from dwmr.logs.evaluation import performance
from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.model import ModelParams, load_scene
from dwmr.plants.prototype.plant import MujocoPlant
from dwmr.views.recording import write_rrd
from rrdtools import static, temporal


def _home(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return d


def _simulated(m: mujoco.MjModel) -> dict:
    """The geometry as MuJoCo compiled it, in the axle-centre frame (independent of the XML parse)."""
    d = _home(m)
    axle = d.site("axle_centre").xpos
    return {
        "radii": (m.geom("right_wheel_collision").size[0], m.geom("left_wheel_collision").size[0]),
        # across the axle (unequal radii put the hinges at different heights)
        "separation": float(d.joint("left_wheel").xanchor[1] - d.joint("right_wheel").xanchor[1]),
        "shell_centre": d.geom("chassis_shell").xpos - axle,
        "shell_size": 2 * m.geom("chassis_shell").size,
        "axle_height": float(axle[2]),
    }


def test_nominal_is_what_mujoco_compiles():
    sim = _simulated(load_scene())
    n = geo.NOMINAL
    assert (n.wheel_radius_right, n.wheel_radius_left) == pytest.approx(sim["radii"], abs=1e-15)
    assert n.wheel_separation == pytest.approx(sim["separation"], abs=1e-12)
    np.testing.assert_allclose(n.chassis_size, sim["shell_size"], rtol=0, atol=1e-15)
    # the shell's centre is 0.12 m ahead of the axle, and the drawing puts it there
    np.testing.assert_allclose([n.chassis_centre[0], 0.0, n.chassis_centre[1]], sim["shell_centre"], rtol=0, atol=1e-12)
    assert n.chassis_centre[0] == pytest.approx(0.12, abs=1e-15)
    chassis = n.outline()[0]
    assert chassis[:, 0].min() == pytest.approx(0.12 - 0.21) and chassis[:, 0].max() == pytest.approx(0.12 + 0.21)
    # the paper's figures (Section 5.1), and the defaults that read them
    assert (n.wheel_radius, n.half_axle) == (0.065, 0.144)
    assert ModelParams().wheel_radius == n.wheel_radius and ModelParams().wheel_separation == n.wheel_separation
    assert (InnerLoopParams().wheel_radius, InnerLoopParams().half_axle) == (n.wheel_radius, n.half_axle)


@pytest.mark.parametrize("params, faults", [
    (ModelParams(wheel_radius=0.08, wheel_separation=0.40), Faults()),
    (ModelParams(), Faults(radius_right_scale=1.05, radius_left_scale=0.96, axle_scale=1.08)),
])
def test_a_changed_robot_is_drawn_and_evaluated_as_simulated(params, faults):
    """The figures and the recording read the run's simulated robot (its describe()), and it is
    the one MuJoCo steps: radii, separation and the chassis placement agree with the compiled
    model; the effort metric uses its half axle."""
    plant = MujocoPlant(0.5, params=params, faults=faults)
    robot = geo.of_run({"plant": plant.describe()})  # a run config's plant part
    sim = _simulated(plant.model)
    assert (robot.wheel_radius_right, robot.wheel_radius_left) == pytest.approx(sim["radii"], abs=1e-15)
    assert robot.wheel_separation == pytest.approx(sim["separation"], abs=1e-12)
    assert robot.wheel_radius == pytest.approx(sim["axle_height"], abs=1e-12)
    # the outline's wheels: right at -l, left at +l, each as long as its diameter
    _, right, left, *_ = robot.outline()
    mid = lambda poly, i: 0.5 * (poly[:, i].min() + poly[:, i].max())  # noqa: E731
    assert mid(right, 1) == pytest.approx(-sim["separation"] / 2) and mid(left, 1) == pytest.approx(sim["separation"] / 2)
    assert np.ptp(right[:, 0]) == pytest.approx(2 * sim["radii"][0]) and np.ptp(left[:, 0]) == pytest.approx(2 * sim["radii"][1])


def test_recording_draws_the_run_robot_where_mujoco_has_it(tmp_path, synthetic_log):
    params = ModelParams(wheel_radius=0.08, wheel_separation=0.40)
    plant = MujocoPlant(0.5, params=params)
    synthetic_log.config["plant"] = plant.describe()
    path = tmp_path / "run.rrd"
    write_rrd(path, synthetic_log)
    sim = _simulated(plant.model)
    # the 3D robot is the compiled model's bodies under the chassis frame (the axle centre)
    centre = np.ravel(static(path, "/floor/robot/chassis/chassis_visual", "Transform3D:translation")[0])
    np.testing.assert_allclose(centre, sim["shell_centre"], rtol=0, atol=1e-6)
    z = np.array(temporal(path, "/floor/robot", "Transform3D:translation").column("Transform3D:translation")
                 .to_pylist()).reshape(-1, 3)[:, 2]
    np.testing.assert_allclose(z, plant.describe()["rest_height"], rtol=0, atol=1e-6)
    assert abs(z[0] - sim["axle_height"]) < 1e-3  # settled on the floor: within the contact's give
    for side, y in (("left", 0.20), ("right", -0.20)):
        radii = np.ravel(static(path, f"/floor/robot/{side}_wheel_link/{side}_wheel_visual", "Cylinders3D:radii"))
        np.testing.assert_allclose(radii, [0.08], rtol=1e-6)
        wheel = np.array(temporal(path, f"/floor/robot/{side}_wheel_link", "Transform3D:translation")
                         .column("Transform3D:translation").to_pylist()).reshape(-1, 3)
        np.testing.assert_allclose(wheel[:, 1], y, rtol=0, atol=1e-6)


def test_effort_is_evaluated_with_the_simulated_axle():
    """A wider robot (and a controller that knows it): effort = T sum(u1^2 + (l u2)^2) with its l."""
    from dwmr.controllers.paper import CommutedController
    from dwmr.runs.loop import run
    from dwmr.runs.registry import make_reference

    plant = MujocoPlant(0.5, params=ModelParams(wheel_separation=0.40), loop=InnerLoopParams(half_axle=0.20))
    log = run(CommutedController(0.5), plant, make_reference("circle", 0.5))
    s, T = log.signals, log.T
    assert np.max(np.abs(s["u2"])) > 0.5  # the circle turns: l matters
    assert performance(log)["effort"] == pytest.approx(T * np.sum(s["u1"] ** 2 + (0.20 * s["u2"]) ** 2), rel=1e-12)


def test_the_chassis_is_visible_in_renders():
    """The shell is collision-only (group 3, hidden by default); its visual twin is the same box
    in group 2, massless, and MuJoCo's default visualisation draws it."""
    m = load_scene()
    shell, vis = m.geom("chassis_shell"), m.geom("chassis_visual")
    np.testing.assert_array_equal(vis.size, shell.size)
    np.testing.assert_array_equal(vis.pos, shell.pos)
    assert (int(shell.group[0]), int(vis.group[0])) == (3, 2)
    assert vis.contype[0] == vis.conaffinity[0] == 0
    d = _home(m)
    option, scene = mujoco.MjvOption(), mujoco.MjvScene(m, maxgeom=1000)
    mujoco.mjv_updateScene(m, d, option, None, mujoco.MjvCamera(), mujoco.mjtCatBit.mjCAT_ALL, scene)
    drawn = {int(g.objid) for g in scene.geoms[:scene.ngeom] if g.objtype == mujoco.mjtObj.mjOBJ_GEOM}
    assert vis.id in drawn and shell.id not in drawn
