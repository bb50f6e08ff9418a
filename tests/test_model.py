"""The prototype's MJCF: loaders, geometry measured from the compiled model, hygiene, variations."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from dwmr.plants.prototype.model import (
    ROBOT_XML,
    SCENE_XML,
    ModelParams,
    build_mjcf,
    compile_model,
    load_scene,
)
from dwmr.plants.prototype.motor import MotorParams
from dwmr.plants.prototype.plant import MujocoPlant

from dm_control import mjcf  # noqa: E402  (after dwmr.plants.prototype.model has set MUJOCO_GL)


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return load_scene()


def _at_home(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    return d


@pytest.mark.parametrize("path", [ROBOT_XML, SCENE_XML])
def test_both_loaders_compile(path):
    a = mujoco.MjModel.from_xml_path(str(path))
    root = mjcf.from_path(str(path))
    b = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    assert (a.nq, a.nv, a.nu, a.nbody) == (b.nq, b.nv, b.nu, b.nbody) == (9, 8, 2, a.nbody)
    np.testing.assert_allclose(a.body_mass, b.body_mass)


def test_geometry_measured_from_compiled_model(scene):
    m = scene
    d = _at_home(m)
    # wheel radius: the ellipsoid collision geoms, semi-axes (r, w/2, r)
    for side in ("left", "right"):
        size = m.geom(f"{side}_wheel_collision").size
        assert m.geom(f"{side}_wheel_collision").type == mujoco.mjtGeom.mjGEOM_ELLIPSOID
        assert size[0] == pytest.approx(0.065, abs=1e-12) and size[2] == size[0]
    # separation from the joint anchors (world frame), and axle height = r at the keyframe
    a_l = d.joint("left_wheel").xanchor
    a_r = d.joint("right_wheel").xanchor
    assert np.linalg.norm(a_l - a_r) == pytest.approx(0.288, abs=1e-12)
    assert a_l[2] == pytest.approx(0.065, abs=1e-12)
    # hinge axes along the axle
    np.testing.assert_allclose(d.joint("left_wheel").xaxis, [0, 1, 0], rtol=0, atol=1e-12)
    # total mass: stated 8.2 kg (shell 4.0, battery 2.3, motors 0.7, electronics 0.5,
    # wheels 0.5, castors 0.2); the target is 8-10 kg
    total = m.body_subtreemass[m.body("chassis").id]
    assert total == pytest.approx(8.2, abs=1e-9)
    assert 8.0 <= total <= 10.0
    castors = [m.body(i).name for i in range(m.nbody) if "castor" in m.body(i).name]
    assert sorted(castors) == ["left_castor", "right_castor"]
    # castors at the front, their bottoms on the floor at the keyframe
    for c in castors:
        assert d.body(c).xpos[0] > 0.2
        g = m.geom(f"{c}_ball")
        assert d.geom(g.name).xpos[2] - g.size[0] == pytest.approx(0.0, abs=1e-12)


def test_actuators_are_12v_dc_motors(scene):
    m = scene
    assert m.nu == 2
    mot = MotorParams()
    for name, joint in (("left_motor", "left_wheel"), ("right_motor", "right_wheel")):
        a = m.actuator(name)
        assert m.joint(a.trnid[0]).name == joint
        assert a.ctrllimited[0] if np.ndim(a.ctrllimited) else a.ctrllimited
        np.testing.assert_array_equal(a.ctrlrange, [-12.0, 12.0])
        assert a.gear[0] == mot.gear
        assert a.gainprm[0] == pytest.approx(mot.gainprm, rel=1e-15)
        assert a.biasprm[2] == pytest.approx(mot.biasprm2, rel=1e-15)
    for s in ("left_encoder", "right_encoder"):
        assert m.sensor(s).type == mujoco.mjtSensor.mjSENS_ACTUATORPOS


def test_encoder_sensor_is_motor_shaft_angle(scene):
    m = scene
    d = _at_home(m)
    d.qpos[m.jnt_qposadr[m.joint("left_wheel").id]] = 0.3
    d.qpos[m.jnt_qposadr[m.joint("right_wheel").id]] = -1.1
    mujoco.mj_forward(m, d)
    assert d.sensor("left_encoder").data[0] == pytest.approx(30 * 0.3, rel=1e-14)
    assert d.sensor("right_encoder").data[0] == pytest.approx(30 * -1.1, rel=1e-14)


def test_everything_that_matters_is_named(scene):
    m = scene
    unnamed = []
    for i in range(1, m.nbody):  # body 0 is the world
        if not m.body(i).name:
            unnamed.append(f"body {i}")
    for i in range(m.njnt):
        if not m.joint(i).name:
            unnamed.append(f"joint {i}")
    for i in range(m.ngeom):
        if (m.geom_contype[i] or m.geom_conaffinity[i]) and not m.geom(i).name:
            unnamed.append(f"contact geom {i}")
    for i in range(m.nu):
        if not m.actuator(i).name:
            unnamed.append(f"actuator {i}")
    for i in range(m.nsensor):
        if not m.sensor(i).name:
            unnamed.append(f"sensor {i}")
    assert not unnamed, f"unnamed elements: {unnamed}"


def test_keyframe_and_options(scene):
    m = scene
    assert m.key("home").qpos[2] == pytest.approx(0.065)
    assert m.opt.timestep == 0.001
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    # castors frictionless: condim 1 and priority over the floor (else the floor's friction wins)
    for c in ("left_castor_ball", "right_castor_ball"):
        assert m.geom(c).condim == 1 and m.geom(c).priority > m.geom("floor").priority


def _arrays_and_options(m: mujoco.MjModel) -> dict:
    """Every array of a compiled model and every field of its options and statistics."""
    out = {f"opt.{f}": getattr(m.opt, f) for f in dir(m.opt) if not f.startswith("_")}
    out.update({f"stat.{f}": getattr(m.stat, f) for f in dir(m.stat) if not f.startswith("_")})
    out.update({f: getattr(m, f) for f in dir(m) if not f.startswith("_") and isinstance(getattr(m, f), np.ndarray)})
    return {k: v for k, v in out.items() if not callable(v)}


def test_default_params_reproduce_the_xml(scene):
    """The built tree of the nominal robot compiles to the XML's own model, every array and option
    bit for bit: so the nominal robot is compiled from the file (dwmr.plants.prototype.physics.compiled)."""
    from dwmr.plants.prototype.faults import Faults
    from dwmr.plants.prototype.physics import compiled

    a, b = _arrays_and_options(scene), _arrays_and_options(compile_model(ModelParams()))
    assert a.keys() == b.keys() and len(a) > 200
    for f in a:
        np.testing.assert_array_equal(a[f], b[f], err_msg=f)
    c = _arrays_and_options(compiled(ModelParams(), Faults()))
    assert all(np.array_equal(a[f], c[f]) for f in a)
    # a robot or a scene off the nominal is built, not read
    assert compiled(ModelParams(payload_mass=1.0), Faults()).nbody == scene.nbody + 1
    assert compiled(ModelParams(), Faults(slip_patch=(1.0, 0.0, 0.2, 0.2, 0.1))).ngeom == scene.ngeom + 1


def test_variations_reach_the_compiled_model():
    p = ModelParams(wheel_radius=0.07, wheel_separation=0.30, payload_mass=1.5,
                    floor_friction=0.6, motor=MotorParams(coulomb=0.1, static=0.15, viscous=0.004))
    m = compile_model(p)
    d = _at_home(m)
    assert m.geom("left_wheel_collision").size[0] == 0.07
    assert np.linalg.norm(d.joint("left_wheel").xanchor - d.joint("right_wheel").xanchor) == pytest.approx(0.30)
    assert d.joint("left_wheel").xanchor[2] == pytest.approx(0.07)
    assert m.body_subtreemass[m.body("chassis").id] == pytest.approx(8.2 + 1.5)
    assert m.geom("floor").friction[0] == 0.6
    assert m.dof_frictionloss[m.joint("left_wheel").dofadr[0]] == 0.1
    assert m.dof_damping[m.joint("right_wheel").dofadr[0]] == 0.004
    # castor bottoms still on the floor with the larger wheels
    g = m.geom("left_castor_ball")
    assert d.geom(g.name).xpos[2] - g.size[0] == pytest.approx(0.0, abs=1e-12)
    # the loaded tree is edited, never the files
    assert "payload" not in ROBOT_XML.read_text()
    assert build_mjcf().find("body", "payload") is None


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"wheel_radius": 0.0}, "wheel_radius"),
        ({"wheel_radius": -0.065}, "wheel_radius"),
        ({"wheel_radius": math.nan}, "wheel_radius"),
        ({"wheel_separation": 0.0}, "wheel_separation"),
        ({"wheel_separation": -0.1}, "wheel_separation"),
        ({"chassis_mass": 0.0}, "chassis_mass"),
        ({"chassis_mass": -4.0}, "chassis_mass"),
        ({"payload_mass": -1.0}, "payload_mass"),
        ({"floor_friction": 0.0}, "floor_friction"),
        ({"timestep": 0.0}, "timestep"),
    ],
)
def test_bad_parameters_are_rejected(kwargs, name):
    with pytest.raises(ValueError, match=name) as e:
        ModelParams(**kwargs)
    assert "\n" not in str(e.value)


def test_bad_motor_parameters_are_rejected():
    with pytest.raises(ValueError, match="resistance"):
        MotorParams(resistance=0.0)
    with pytest.raises(ValueError, match="coulomb"):
        MotorParams(coulomb=-0.1)


@pytest.mark.parametrize("T", [0.0, -0.5, 0.0005, 0.0015, 0.5004, math.inf])
def test_control_period_must_be_a_multiple_of_the_timestep(T):
    with pytest.raises(ValueError, match="T must be"):
        MujocoPlant(T)


def test_smoke_random_voltages_no_warnings(scene):
    """3 s of bounded pseudo-random voltages, changed every 50 ms: no MuJoCo warning, finite state."""
    m = scene
    d = _at_home(m)
    rng = np.random.default_rng(20261213)
    for k in range(3000):
        if k % 50 == 0:
            d.ctrl[:] = rng.uniform(-12.0, 12.0, size=2)
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning), [(i, w.number) for i, w in enumerate(d.warning)]
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    # still on its wheels: axle near r (penetration ~0.1 mm, castor bounces a few mm at most)
    assert abs(d.qpos[2] - 0.065) < 0.005
