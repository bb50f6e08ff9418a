"""The MuJoCo plant behind the Plant interface: driving, odometry, rest, variations, failures."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dwmr.plants.base import Hold, PlantFailure
from dwmr.plants.prototype.model import ModelParams
from dwmr.plants.prototype.motor import MotorParams
from dwmr.plants.prototype.physics import LIFT_LIMIT, unwrapped_yaw
from dwmr.plants.prototype.plant import MujocoPlant

EXTRAS = {"v_r", "v_l", "omega_r", "omega_l", "u1_meas", "u2_meas", "sat"}


def _run(plant: MujocoPlant, u1: float, u2: float, seconds: float) -> list[Hold]:
    return [plant.hold(u1, u2) for _ in range(round(seconds / plant.T))]


def test_interface():
    plant = MujocoPlant(0.5)
    assert plant.name == "mujoco" and plant.T == 0.5
    assert plant.trace_columns == ("t", "x1", "x2", "theta0", "phi_r", "phi_l", "v_r", "v_l")
    pose = np.array([0.4, -0.3, 2.0])
    measured, true = plant.reset(pose)
    np.testing.assert_array_equal(measured, pose)
    np.testing.assert_array_equal(true, pose)
    h1 = plant.hold(0.2, 0.3)
    h2 = plant.hold(0.2, 0.3)
    assert set(h1.extras) == EXTRAS
    assert all(type(v) is float for v in h1.extras.values())
    assert h1.trace.shape == (500, 8)
    # trace at the physics rate, t from the start of the run, continuous across holds
    np.testing.assert_allclose(np.diff(np.concatenate([h1.trace[:, 0], h2.trace[:, 0]])), 0.001, rtol=0, atol=1e-12)
    assert h1.trace[0, 0] == pytest.approx(0.001) and h2.trace[-1, 0] == pytest.approx(1.0)
    np.testing.assert_array_equal(h2.trace[-1, 1:4], h2.true)
    json.dumps(plant.describe())
    assert plant.describe()["plant"] == "mujoco"


def test_named_accessors_address_the_wheels_and_motors():
    """What `dwmr bench` and `dwmr throughput` use instead of the plant's private state: the
    addresses name the right and left hinges and motors, and the kernel's encoder scale counts
    the simulated motor shaft."""
    plant = MujocoPlant(0.5)
    phys, d = plant.physics, plant.data
    plant.hold(0.2, 0.5)  # a left turn: the right wheel turns further
    (qr, ql), (cr, cl) = phys.wheel_qpos, phys.motor_ctrl
    assert d.qpos[qr] == d.joint("right_wheel").qpos[0] and d.qpos[ql] == d.joint("left_wheel").qpos[0]
    assert d.qpos[qr] > d.qpos[ql] > 0
    phys.set_voltages(1.5, -2.5)
    assert (d.ctrl[cr], d.ctrl[cl]) == (d.actuator("right_motor").ctrl[0], d.actuator("left_motor").ctrl[0]) == (1.5, -2.5)
    assert plant.constants.counts_per_rad == 30 * 1000 / (2 * math.pi)
    gear20 = MujocoPlant(0.5, params=ModelParams(motor=MotorParams(gear=20.0)))
    assert gear20.constants.counts_per_rad == pytest.approx(20 * 1000 / (2 * math.pi), rel=1e-15)
    assert gear20.constants.ks == plant.constants.ks  # odometry keeps the controller's nominal gear


def test_decimated_trace_ends_at_the_sample():
    full, dec = MujocoPlant(0.5), MujocoPlant(0.5, trace_every=10)
    for p in (full, dec):
        p.reset(np.zeros(3))
    a, b = full.hold(0.2, 0.4), dec.hold(0.2, 0.4)
    assert b.trace.shape == (50, 8)
    np.testing.assert_array_equal(b.trace, a.trace[9::10])  # same physics, every 10th row
    np.testing.assert_array_equal(a.true, b.true)
    with pytest.raises(ValueError, match="trace_every"):
        MujocoPlant(0.5, trace_every=3)


def test_reset_places_the_axle_centre_at_the_pose():
    plant = MujocoPlant(0.1)
    pose = np.array([-1.0, 2.5, -2.8])
    plant.reset(pose)
    h = plant.hold(0.0, 0.0)
    np.testing.assert_allclose(h.true, pose, rtol=0, atol=1e-6)  # held still: see the rest test
    # the free joint's origin is the axle centre: midway between the wheel joint anchors
    d = plant.data
    mid = 0.5 * (d.joint("left_wheel").xanchor + d.joint("right_wheel").xanchor)
    np.testing.assert_allclose(mid[:2], h.true[:2], rtol=0, atol=1e-9)


def test_straight_metre_keeps_its_heading():
    """1 m at 0.1 m/s: heading drift below 1 mrad. Started at a heading of 0.7 rad so that
    nothing is aligned with the world axes."""
    plant = MujocoPlant(0.5)
    start = np.array([0.0, 0.0, 0.7])
    plant.reset(start)
    holds = _run(plant, 0.1, 0.0, 10.0)
    drift = abs(holds[-1].true[2] - 0.7)
    assert drift < 1e-3
    dist = np.linalg.norm(holds[-1].true[:2])
    # distance: 1 m minus the start-up lag (~0.5 mm) and the rolling-radius loss of contact
    # penetration (r_eff = r - ~0.04 mm, 0.07 %): well within 0.5 %
    assert dist == pytest.approx(1.0, rel=5e-3)
    odo_err = max(np.linalg.norm(h.measured[:2] - h.true[:2]) for h in holds)
    assert odo_err < 0.005


def test_arc_yaw_rate_and_odometry():
    """0.2 m/s on a 0.5 rad/s arc for 10 s: body yaw rate within 1 % of the command (after the
    first sample's start-up), odometry within 5 mm of the truth over the run."""
    plant = MujocoPlant(0.5)
    plant.reset(np.array([0.3, -0.2, 1.0]))
    holds = _run(plant, 0.2, 0.5, 10.0)
    tr = np.vstack([h.trace for h in holds])
    sel = tr[:, 0] > 1.0
    rate = np.polyfit(tr[sel, 0], tr[sel, 3], 1)[0]
    assert rate == pytest.approx(0.5, rel=0.01)
    # radius of the true path: u1 / u2 = 0.4 m
    speed = np.polyfit(tr[sel, 0], np.cumsum(np.r_[0, np.hypot(np.diff(tr[sel, 1]), np.diff(tr[sel, 2]))]), 1)[0]
    assert speed / rate == pytest.approx(0.4, rel=0.01)
    errs = [np.linalg.norm(h.measured[:2] - h.true[:2]) for h in holds]
    assert max(errs) < 0.005
    assert abs(holds[-1].measured[2] - holds[-1].true[2]) < 0.01
    # what the encoders say the robot did, per sample
    assert holds[-1].extras["u1_meas"] == pytest.approx(0.2, rel=1e-3)
    assert holds[-1].extras["u2_meas"] == pytest.approx(0.5, rel=1e-3)


def test_slip_is_only_contact_penetration():
    """Body speed against r * wheel speed (true values from the trace): the remaining ~0.07 %
    is the rolling radius lost to contact penetration (r - delta/2, delta ~0.09 mm), not sliding.
    Below 0.2 % on a straight line and on an arc."""
    for u2 in (0.0, 0.8):
        plant = MujocoPlant(0.5)
        plant.reset(np.zeros(3))
        holds = _run(plant, 0.3, u2, 3.0)
        tr = np.vstack([h.trace for h in holds[2:]])
        t = tr[:, 0]
        v_body = np.polyfit(t, np.cumsum(np.r_[0, np.hypot(np.diff(tr[:, 1]), np.diff(tr[:, 2]))]), 1)[0]
        w_mean = 0.5 * (np.polyfit(t, tr[:, 4], 1)[0] + np.polyfit(t, tr[:, 5], 1)[0])
        slip = 1.0 - v_body / (0.065 * w_mean)
        assert 0.0 <= slip < 2e-3


def test_at_rest_it_stays():
    """Zero command for 10 s: drift below 0.1 mm, odometry exactly still (no count changes)."""
    plant = MujocoPlant(0.5)
    pose = np.array([1.0, 2.0, 0.3])
    plant.reset(pose)
    holds = _run(plant, 0.0, 0.0, 10.0)
    tr = np.vstack([h.trace for h in holds])
    drift = np.max(np.hypot(tr[:, 1] - pose[0], tr[:, 2] - pose[1]))
    assert drift < 1e-4
    np.testing.assert_array_equal(holds[-1].measured, pose)
    assert all(h.extras["sat"] == 0.0 for h in holds)


def test_the_rest_is_learnt_once_per_robot_and_anew_for_a_changed_one():
    """The settled height and attitude are cached per (robot, scene faults): a second robot of the
    same parameters gets those of a settle of its own, bit for bit (the same engine, the same
    steps); a robot with 10 % larger wheels rests 10 % of the radius higher (its contact
    penetration, ~0.1 mm, barely changes)."""
    from dwmr.plants.prototype.faults import Faults
    from dwmr.plants.prototype.physics import RobotPhysics, at_rest

    nominal = ModelParams()
    first, second = RobotPhysics(nominal), RobotPhysics(nominal)
    z, quat = at_rest.__wrapped__(nominal, Faults())  # settled afresh, past the cache
    assert first.rest_z == second.rest_z == z
    np.testing.assert_array_equal(second.rest_quat, quat)
    assert second.rest_quat is not first.rest_quat  # each its own copy
    larger = RobotPhysics(ModelParams(wheel_radius=1.1 * nominal.wheel_radius))
    assert larger.rest_z - first.rest_z == pytest.approx(0.1 * nominal.wheel_radius, abs=2e-4)


def test_model_mismatch_shows_in_odometry():
    """A simulated wheel 2 % larger than the controller's r: the robot travels 2 % further than
    its odometry says (encoders count the same wheel turns)."""
    plant = MujocoPlant(0.5, params=ModelParams(wheel_radius=0.065 * 1.02))
    plant.reset(np.zeros(3))
    h = _run(plant, 0.2, 0.0, 3.0)[-1]
    ratio = h.true[0] / h.measured[0]
    assert ratio == pytest.approx(1.02, abs=2e-3)


def test_payload_is_carried():
    plant = MujocoPlant(0.5, params=ModelParams(payload_mass=2.0))
    assert plant.model.body_subtreemass[plant.model.body("chassis").id] == pytest.approx(10.2)
    plant.reset(np.zeros(3))
    h = _run(plant, 0.2, 0.5, 3.0)[-1]
    assert h.extras["u2_meas"] == pytest.approx(0.5, rel=2e-3)
    assert plant.describe()["model"]["payload_mass"] == 2.0


def test_non_finite_state_raises_plant_failure():
    plant = MujocoPlant(0.5)
    plant.reset(np.zeros(3))
    plant.hold(0.1, 0.0)
    plant.data.qvel[0] = math.nan
    with pytest.raises(PlantFailure, match=r"t = 0\.5"):
        plant.hold(0.1, 0.0)


def test_leaving_the_floor_raises_plant_failure():
    plant = MujocoPlant(0.5)
    plant.reset(np.zeros(3))
    plant.hold(0.1, 0.0)
    plant.data.qvel[2] = 1.0  # thrown upwards at 1 m/s: 5 cm up after ~60 ms
    with pytest.raises(PlantFailure, match=r"left the floor at t = 0\.5\d\d s"):
        plant.hold(0.1, 0.0)


@pytest.mark.parametrize("axis", [(1.0, 0.0), (0.6, 0.8)])
def test_a_tilted_chassis_raises_plant_failure_at_its_first_row(axis):
    """The health check's tilt limit (TILT_LIMIT, 0.05 rad, about any horizontal axis) on
    synthetic rows at rest height: 0.049 rad passes, 0.051 rad at row 3 fails naming its time and
    tilt; a yaw of any size is not a tilt."""
    from dwmr.plants.prototype.physics import TILT_LIMIT

    physics = MujocoPlant(0.5).physics

    def rows(tilts, yaw=0.0):
        q = np.zeros((len(tilts), 7))
        q[:, 2] = physics.rest_z
        for k, a in enumerate(tilts):  # a tilt a about (ax, ay, 0), then the yaw about z
            ax, ay = axis
            tilt = np.array([math.cos(a / 2), ax * math.sin(a / 2), ay * math.sin(a / 2), 0.0])
            z = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            w1, x1, y1, z1 = z
            w2, x2, y2, z2 = tilt
            q[k, 3:7] = [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]
        return q

    t = 0.001 * np.arange(1, 6)
    v = np.zeros((5, 2))
    physics.check(rows([0.0, 0.02, 0.049, 0.049, 0.0], yaw=2.5), v, t, 0.0, 0.005)
    assert 0.049 < TILT_LIMIT < 0.051
    with pytest.raises(PlantFailure, match=r"left the floor at t = 0\.004 s .*tilt 0\.051 rad") as e:
        physics.check(rows([0.0, 0.02, 0.049, 0.051, 0.3], yaw=-1.0), v, t, 0.0, 0.005)
    assert "\n" not in str(e.value)


def test_bad_commands_and_poses_are_rejected():
    plant = MujocoPlant(0.5)
    with pytest.raises(ValueError, match="pose"):
        plant.reset(np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="u1, u2"):
        plant.hold(math.inf, 0.0)


def test_heading_is_continuous_over_turns():
    """Turning on the spot at 1 rad/s for 13 s (two turns): theta0 runs to ~13 rad, no jumps."""
    plant = MujocoPlant(0.5)
    plant.reset(np.array([0.0, 0.0, 3.0]))
    holds = _run(plant, 0.0, 1.0, 13.0)
    th = np.concatenate([h.trace[:, 3] for h in holds])
    assert np.max(np.abs(np.diff(th))) < 0.01  # 1 ms at 1 rad/s is 1 mrad
    assert holds[-1].true[2] == pytest.approx(3.0 + 13.0, abs=0.05)
    assert holds[-1].measured[2] == pytest.approx(holds[-1].true[2], abs=0.05)


def test_unwrapped_yaw_is_the_plain_definition():
    """The in-place unwrapping is the plain formula's values exactly: np.diff from the heading
    before, wrapped into [-pi, pi), summed, snapped to yaw + 2 pi k; on a yaw through +-pi and a
    heading many turns away."""
    yaw = np.concatenate([np.linspace(2.9, 3.4, 300), np.linspace(3.4, 2.0, 200)])
    yaw = np.angle(np.exp(1j * yaw))  # wrapped, as arctan2 gives it
    q = np.zeros((len(yaw), 7))
    q[:, 3], q[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
    atan = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    for before in (2.9, 2.9 + 8 * np.pi, -3.0 - 6 * np.pi):
        steps = (np.diff(atan, prepend=before) + np.pi) % (2.0 * np.pi) - np.pi
        theta = before + np.cumsum(steps)
        plain = atan + 2.0 * np.pi * np.round((theta - atan) / (2.0 * np.pi))
        np.testing.assert_array_equal(unwrapped_yaw(q, before), plain)
        assert np.max(np.abs(np.diff(plain))) < 0.01


def test_lift_is_caught_on_any_row():
    """The check's test on the highest row flags a hold exactly when a row is over the limit."""
    physics = MujocoPlant(0.5).physics
    t = 0.001 * np.arange(1, 6)
    q = np.zeros((5, 7))
    q[:, 2] = physics.rest_z
    q[:, 3] = 1.0
    q[2, 2] += 0.99 * LIFT_LIMIT
    physics.check(q, np.zeros((5, 2)), t, 0.0, 0.005)
    q[3, 2] += 1.1 * LIFT_LIMIT
    with pytest.raises(PlantFailure, match=r"left the floor at t = 0\.004 s \(axle 5\.5 mm"):
        physics.check(q, np.zeros((5, 2)), t, 0.0, 0.005)
