"""The gearbox's breakaway and Stribeck friction: one wheel on a test stand, then on the robot."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from dwmr.plants.prototype.faults import IDEALISED_FRICTION, Faults
from dwmr.plants.prototype.friction import FRICTION_SOLIMP, StribeckFriction
from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.model import ModelParams, compile_model
from dwmr.plants.prototype.motor import IDENTIFIED_RATIO, MotorParams, identified, steady_speed, stribeck_level
from dwmr.logs.evaluation import position_error
from dwmr.plants.prototype.plant import MujocoPlant

MOTOR = MotorParams()
R = 0.065
# the stand's wheel: the robot's half mass at the rim (8.2 kg / 2 x r^2) plus the rotor at the wheel
I_WHEEL = 4.1 * R * R


def stand(motor: MotorParams = MOTOR, kv: float = 0.0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """One wheel hinge with the model's gearbox joint (damping, frictionloss, armature, friction
    impedance), driven by a torque motor (ctrl 0, N m at the wheel) and, if kv > 0, a velocity
    servo (ctrl 1, rad/s) standing in for a speed-controlled test bench."""
    solimp = " ".join(str(v) for v in FRICTION_SOLIMP)
    servo = f'<velocity name="servo" joint="wheel" kv="{kv}"/>' if kv > 0 else ""
    xml = f"""<mujoco><option timestep="0.001" integrator="implicitfast"/>
      <worldbody><body name="wheel">
        <joint name="wheel" type="hinge" axis="0 1 0" damping="{motor.viscous}"
               frictionloss="{motor.coulomb}" armature="{motor.armature}" solimpfriction="{solimp}"/>
        <inertial pos="0 0 0" mass="1" diaginertia="{I_WHEEL} {I_WHEEL} {I_WHEEL}"/>
      </body></worldbody>
      <actuator><motor name="torque" joint="wheel"/>{servo}</actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def run(m, d, friction: StribeckFriction, seconds: float, ctrl=None) -> np.ndarray:
    """Step with the hook before every step; returns the joint speed after each step."""
    out = np.empty(round(seconds / m.opt.timestep))
    for k in range(out.size):
        if ctrl is not None:
            d.ctrl[:] = ctrl(k * m.opt.timestep)
        friction.apply(d)
        mujoco.mj_step(m, d)
        out[k] = d.qvel[0]
    return out


def test_levels_follow_the_stribeck_formula():
    f = StribeckFriction(*stand()[:1], (0,), MOTOR)
    assert f.level(0.0) == MOTOR.static
    for w in (1e-4, 0.02, 0.05, -0.1, 0.2):
        x = w / MOTOR.stribeck_speed
        formula = MOTOR.coulomb + (MOTOR.static - MOTOR.coulomb) * math.exp(-x * x)
        assert f.level(w) == pytest.approx(formula, rel=1e-15)
        assert stribeck_level(w, MOTOR) == pytest.approx(formula, rel=1e-15)
    # beyond the cutoff the Coulomb level exactly (the exponential is below round-off there)
    assert f.level(6.0001 * MOTOR.stribeck_speed) == MOTOR.coulomb == f.level(-3.0)
    assert abs(stribeck_level(6.0 * MOTOR.stribeck_speed, MOTOR) - MOTOR.coulomb) < 1e-16


@pytest.mark.parametrize("static", [0.09, 0.18])
def test_breakaway_at_the_static_level(static):
    """A torque ramped at 0.01 N m/s from 80 % of tau_s: the wheel holds still below tau_s and
    breaks away above it. The breakaway torque is the applied torque when the speed first exceeds
    1e-3 of the Stribeck speed (creep below tau_s is < 1e-5 of it); the target is 5 %; the
    ramp adds 1e-5 N m per tick."""
    motor = MotorParams(static=static)
    m, d = stand(motor)
    f = StribeckFriction(m, (0,), motor)
    rate, start = 0.01, 0.8 * static
    w = run(m, d, f, 0.5 * static / rate, ctrl=lambda t: start + rate * t)
    k = int(np.argmax(np.abs(w) > 1e-3 * motor.stribeck_speed))
    assert k > 0, "the wheel never broke away"
    tau_break = start + rate * k * m.opt.timestep
    assert tau_break == pytest.approx(static, rel=0.05)
    assert static < tau_break < static * 1.002  # not before the static level, and promptly
    # until then only the soft constraint's creep, (1 - d) / d tau / (I b_ref) with
    # b_ref = 2 / (d timeconst): 8.6e-6 rad/s at 0.18 N m (1.7e-4 of the Stribeck speed)
    dimp, timeconst = FRICTION_SOLIMP[1], 0.02
    creep = (1 - dimp) / dimp * static / ((I_WHEEL + motor.armature) * 2 / (dimp * timeconst))
    assert np.max(np.abs(w[: k - 50])) < 1.05 * creep
    # and then it slides: the friction fell to Coulomb, so it accelerates
    assert w[-1] > 10 * motor.stribeck_speed


def test_a_coulomb_only_joint_breaks_away_at_coulomb():
    """The same ramp without stiction: breakaway at tau_c (what the model was before)."""
    motor = MotorParams(static=MOTOR.coulomb)
    m, d = stand(motor)
    f = StribeckFriction(m, (0,), motor)
    w = run(m, d, f, 4.0, ctrl=lambda t: 0.5 * MOTOR.coulomb + 0.01 * t)
    k = int(np.argmax(np.abs(w) > 1e-3 * motor.stribeck_speed))
    # without the drop to Coulomb it accelerates only with the ramp's excess torque: the speed
    # threshold is reached sqrt(2 I w_th / rate) = 15 ms (1.5e-4 N m, 0.24 %) after breakaway
    assert 0.5 * MOTOR.coulomb + 0.01 * k * 1e-3 == pytest.approx(MOTOR.coulomb, rel=0.005)


def test_held_below_breakaway_it_neither_creeps_nor_chatters():
    """Held at 95 % of tau_s for 10 s: the rim moves < 0.1 mm (the target's bound; a soft friction
    constraint with MuJoCo's default impedance creeps about 2.5 mm here) and the speed never
    changes sign (no chatter)."""
    m, d = stand()
    f = StribeckFriction(m, (0,), MOTOR)
    w = run(m, d, f, 10.0, ctrl=lambda t: 0.95 * MOTOR.static)
    assert abs(d.qpos[0]) * R < 1e-4
    assert np.all(w >= 0.0) and np.max(w) < 1e-3 * MOTOR.stribeck_speed
    # with MuJoCo's default friction impedance it would creep (the reason for FRICTION_SOLIMP)
    m.dof_solimp[0, :3] = (0.9, 0.95, 0.001)
    mujoco.mj_resetData(m, d)
    run(m, d, f, 10.0, ctrl=lambda t: 0.95 * MOTOR.static)
    assert abs(d.qpos[0]) * R > 1e-3


@pytest.mark.parametrize("ratio", [0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 8.0])
def test_torque_against_steady_speed_is_the_stribeck_curve(ratio):
    """On a speed-controlled bench (a stiff velocity servo), the torque that holds the wheel at a
    steady speed w is the friction F(w) + b w: measured over the last 0.5 s of 2 s at each speed,
    against the formula at the measured speed. At steady speed the constraint slides at exactly
    its level and damping is exact, so the agreement is round-off; 1e-6 leaves room for the last
    transient (time constant I / kv = 2 ms, settled for 750 of them)."""
    m, d = stand(kv=10.0)
    f = StribeckFriction(m, (0,), MOTOR)
    target = ratio * MOTOR.stribeck_speed
    w = run(m, d, f, 2.0, ctrl=lambda t: (0.0, target))
    w_ss = np.mean(w[-500:])
    assert np.ptp(w[-500:]) < 1e-9
    torque = float(d.actuator("servo").force[0])
    expected = stribeck_level(w_ss, MOTOR) + MOTOR.viscous * w_ss
    assert torque == pytest.approx(expected, rel=1e-6)
    # the curve, not a constant: the level differs from Coulomb by the Stribeck term
    if ratio <= 1.5:
        assert torque - MOTOR.coulomb - MOTOR.viscous * w_ss > 0.1 * (MOTOR.static - MOTOR.coulomb)


@pytest.mark.slow
def test_steady_speed_under_a_constant_torque():
    """A constant torque above tau_s from rest: the wheel settles where tau = F(w) + b w (the
    first such speed; the Stribeck term is negligible there, 6 Stribeck speeds and more)."""
    m, d = stand()
    f = StribeckFriction(m, (0,), MOTOR)
    for tau in (0.1, 0.2):
        mujoco.mj_resetData(m, d)
        inertia = I_WHEEL + MOTOR.armature
        w = run(m, d, f, 12.0 * inertia / MOTOR.viscous, ctrl=lambda t: tau)  # 12 time constants
        assert w[-1] == pytest.approx((tau - MOTOR.coulomb) / MOTOR.viscous, rel=1e-5)


def test_steady_speed_solves_the_stribeck_balance():
    """motor.steady_speed on the Stribeck branch: drive = c w + F(w) at the returned speed, and no
    lower speed balances (it is the first reached from rest)."""
    mot = MotorParams(stribeck_speed=1.0)  # a wide Stribeck region, so the balance point is in it
    c = mot.emf_damping + mot.viscous
    for v in (0.95, 1.2, 2.0):
        w = steady_speed(v, mot)
        d = mot.torque_gain * v
        assert c * w + stribeck_level(w, mot) == pytest.approx(d, abs=1e-12)
        grid = np.linspace(0.0, w, 2000, endpoint=False)
        assert np.all(c * grid + np.array([stribeck_level(x, mot) for x in grid]) < d)
    assert steady_speed(0.89, mot) == 0.0  # 0.089 N m < tau_s: stays at rest
    assert steady_speed(-2.0, mot) == -steady_speed(2.0, mot)


@pytest.mark.parametrize("scales", [(1.0, 1.0), (1.3, 0.8)])
def test_the_plant_writes_the_same_levels_as_the_reference_hook(scales):
    """MujocoPlant inlines StribeckFriction: held one tick at a time (T = 1 ms) through a start
    from rest and a stop, the level it wrote for each wheel equals the reference's level at the
    speed before that tick, with both gearboxes alike and with each its own (right x 1.3, left
    x 0.8 of the nominal friction)."""
    params = ModelParams(friction_scale_right=scales[0], friction_scale_left=scales[1])
    plant = MujocoPlant(0.001, params=params)
    m, d = plant.model, plant.data
    ref = StribeckFriction(m, plant.physics.wheel_dof, params.wheel_motors)
    plant.reset(np.zeros(3))
    seen = [set(), set()]
    for k in range(1500):
        u1 = 0.01 if k < 800 else 0.0
        before = (float(d.qvel[plant.physics.wheel_dof[0]]), float(d.qvel[plant.physics.wheel_dof[1]]))
        plant.hold(u1, 0.02)
        for i, (dof, w) in enumerate(zip(plant.physics.wheel_dof, before)):
            assert m.dof_frictionloss[dof] == ref.level(w, i)
            seen[i].add(round(ref.level(w, i), 3))
    for i, s in enumerate(scales):  # the levels between each wheel's tau_c and tau_s were visited
        assert len(seen[i]) > 5
        assert min(seen[i]) == round(s * MOTOR.coulomb, 3) and max(seen[i]) <= round(s * MOTOR.static, 3)


def test_each_gearbox_has_its_own_friction():
    """friction_scale_right / _left scale one gearbox's Coulomb, breakaway and viscous levels:
    the compiled joints carry them, and on the robot at rest the same voltage ramp on both
    motors breaks the weaker gearbox's wheel away at its own breakaway torque (5 %, the target's
    bound) while the stronger one, with 2 times its breakaway level, still holds. (After that the
    moving chassis drags the held wheel through its contact, so its own breakaway is measured
    on the stand, test_breakaway_at_the_static_level.)"""
    params = ModelParams(friction_scale_right=1.4, friction_scale_left=0.7)
    right, left = params.wheel_motors
    assert (right.coulomb, right.static, right.viscous) == pytest.approx(
        (1.4 * MOTOR.coulomb, 1.4 * MOTOR.static, 1.4 * MOTOR.viscous), rel=1e-15)
    assert (left.coulomb, left.static, left.viscous) == pytest.approx(
        (0.7 * MOTOR.coulomb, 0.7 * MOTOR.static, 0.7 * MOTOR.viscous), rel=1e-15)
    assert right.stribeck_speed == left.stribeck_speed == MOTOR.stribeck_speed
    assert ModelParams().wheel_motors == (MOTOR, MOTOR)
    plant = MujocoPlant(0.5, params=params)
    m, d = plant.model, plant.data
    dofs = plant.physics.wheel_dof
    np.testing.assert_allclose(m.dof_damping[list(dofs)], [right.viscous, left.viscous], rtol=1e-15)
    compiled = compile_model(params)  # the levels as compiled, before the plant rewrites them
    np.testing.assert_allclose(compiled.dof_frictionloss[list(dofs)], [right.coulomb, left.coulomb], rtol=1e-15)
    plant.reset(np.zeros(3))
    friction = plant.friction
    k_v = MOTOR.torque_gain  # stall torque per volt at the wheel (no back-EMF at rest)
    rate = 0.5  # V/s on both motors: 0.0043 N m/s at the wheel
    for k in range(round(1.5 * left.static / (k_v * rate) / m.opt.timestep)):
        v = rate * k * m.opt.timestep
        plant.physics.set_voltages(v, v)
        friction.apply(d)
        mujoco.mj_step(m, d)
        if abs(d.qvel[dofs[1]]) > 1e-3 * MOTOR.stribeck_speed:
            break
    else:
        pytest.fail("the left wheel never broke away")
    assert k_v * v == pytest.approx(left.static, rel=0.05)
    assert abs(d.qvel[dofs[0]]) < 1e-3 * MOTOR.stribeck_speed


@pytest.mark.parametrize("value", [-0.1, 5.5, math.nan, True, "1.2"])
def test_bad_friction_scales_are_rejected_by_name(value):
    for name in ("friction_scale_right", "friction_scale_left"):
        with pytest.raises(ValueError, match=name) as e:
            ModelParams(**{name: value})
        assert "\n" not in str(e.value) and "[0, 5]" in str(e.value)
    # numpy numbers are numbers (a sweep's grid hands them over)
    assert ModelParams(friction_scale_right=np.float64(1.2)).wheel_motors[0].coulomb == pytest.approx(1.2 * MOTOR.coulomb)


def test_the_plant_at_rest_does_not_drift():
    """The robot driven 2 s, then told to stand still for 10 s: its axle centre moves < 0.1 mm
    (the target's bound) while the inner loop holds whatever torque its integrators have (below
    tau_s). No chatter: the wheels never slip (a slip passes the Stribeck speed; the stuck
    joint's creep is ~2e-5 rad/s) and the voltages change only in the speed window after an
    encoder count changes (creep moves a count every ~10 s), never in a limit cycle."""
    plant = MujocoPlant(0.5)
    plant.reset(np.zeros(3))
    for _ in range(4):
        plant.hold(0.1, 0.2)
    plant.hold(0.0, 0.0)
    plant.hold(0.0, 0.0)  # 1 s to come to rest
    start = plant.hold(0.0, 0.0).true
    holds = [plant.hold(0.0, 0.0) for _ in range(20)]
    drift = np.hypot(*(holds[-1].true[:2] - start[:2]))
    assert drift < 1e-4
    assert abs(holds[-1].true[2] - start[2]) < 1e-4 / 0.144
    tr = np.concatenate([h.trace for h in holds])
    speed = np.abs(np.diff(tr[:, 4:6], axis=0)) / plant.dt
    assert speed.max() < 1e-3 * MOTOR.stribeck_speed
    counts = np.floor(tr[:, 4:6] * plant.constants.counts_per_rad)
    for wheel in (0, 1):
        moved = np.flatnonzero(np.diff(counts[:, wheel]))
        changed = np.flatnonzero(np.diff(tr[:, 6 + wheel]))
        assert len(moved) <= 2
        # the count read after tick i sets the voltage of tick i + 1; the speed estimate then
        # differs from 0 for one window and the integral keeps the step
        window = plant.loop.speed_window
        assert all(np.any((c > moved) & (c <= moved + window + 1)) for c in changed)


def test_identified_compensation_is_a_calibrated_fraction():
    lp = InnerLoopParams()
    assert lp.motor == identified(MOTOR, IDENTIFIED_RATIO)
    assert lp.motor.coulomb == pytest.approx(0.8 * MOTOR.coulomb, rel=1e-15)
    assert lp.motor.viscous == pytest.approx(0.8 * MOTOR.viscous, rel=1e-15)
    assert not lp.motor.sticks
    for f in ("gear", "kt", "ke", "resistance", "v_max"):  # only the friction is miscalibrated
        assert getattr(lp.motor, f) == getattr(MOTOR, f)


def test_friction_faults_reach_the_plant():
    plant = MujocoPlant(0.5, faults=Faults(stiction_ratio=2.5, compensation_ratio=1.2))
    assert plant.params.motor.static == pytest.approx(2.5 * MOTOR.coulomb)
    assert plant.loop.motor.coulomb == pytest.approx(1.2 * MOTOR.coulomb)
    assert plant.loop.motor.viscous == pytest.approx(1.2 * MOTOR.viscous)
    ideal = MujocoPlant(0.5, faults=Faults(**IDEALISED_FRICTION))
    assert not ideal.params.motor.sticks
    assert ideal.loop.motor.coulomb == MOTOR.coulomb and ideal.loop.motor.viscous == MOTOR.viscous
    # a Coulomb-only joint is compiled as the model was before stiction (MuJoCo's impedance)
    m = compile_model(ModelParams(motor=MotorParams(static=MOTOR.coulomb)))
    np.testing.assert_array_equal(m.dof_solimp[-2:, :3], [[0.9, 0.95, 0.001]] * 2)
    m = compile_model(ModelParams())
    np.testing.assert_array_equal(m.dof_solimp[-2:, :3], [FRICTION_SOLIMP] * 2)


def test_the_gearbox_spread_fault_reaches_the_plant():
    """Faults(gearbox_spread=s): right gearbox x (1 + s), left x (1 - s), on top of the model's
    own scales; the feed-forward keeps its one identified value; the same plant as the model
    option, hold for hold."""
    plant = MujocoPlant(0.5, faults=Faults(gearbox_spread=0.3))
    assert (plant.params.friction_scale_right, plant.params.friction_scale_left) == pytest.approx((1.3, 0.7), rel=1e-15)
    assert plant.loop.motor == identified(MOTOR)
    on_top = MujocoPlant(0.5, params=ModelParams(friction_scale_right=2.0), faults=Faults(gearbox_spread=0.5))
    assert (on_top.params.friction_scale_right, on_top.params.friction_scale_left) == (3.0, 0.5)
    same = MujocoPlant(0.5, params=ModelParams(friction_scale_right=1.3, friction_scale_left=0.7))
    for p in (plant, same):
        p.reset(np.zeros(3))
    for u in [(0.05, 0.0), (0.0, 0.0), (0.02, 0.3)]:
        np.testing.assert_array_equal(plant.hold(*u).trace, same.hold(*u).trace)


@pytest.mark.parametrize("kwargs, name", [
    ({"gearbox_spread": -0.1}, "gearbox_spread"),
    ({"gearbox_spread": 0.95}, "gearbox_spread"),
    ({"stiction_ratio": 0.9}, "stiction_ratio"),
    ({"stiction_ratio": 6.0}, "stiction_ratio"),
    ({"stiction_ratio": math.nan}, "stiction_ratio"),
    ({"compensation_ratio": -0.1}, "compensation_ratio"),
    ({"compensation_ratio": 2.5}, "compensation_ratio"),
])
def test_bad_friction_faults_are_rejected_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name) as e:
        Faults(**kwargs)
    assert "\n" not in str(e.value)


def test_bad_friction_parameters_are_rejected_by_name():
    with pytest.raises(ValueError, match="static"):
        MotorParams(static=0.05)  # below Coulomb
    with pytest.raises(ValueError, match="static"):
        MotorParams(static=math.inf)
    assert MotorParams(coulomb=0.2, static=None).breakaway == 0.2  # None: no breakaway term
    with pytest.raises(ValueError, match="stribeck_speed"):
        MotorParams(stribeck_speed=0.0)


def paper_run(plant: MujocoPlant):
    """Section 5.2's run (the RunSpec defaults) on this plant."""
    from dwmr.model.gains import PAPER_POLES
    from dwmr.controllers.paper import CommutedController
    from dwmr.runs.loop import run
    from dwmr.runs.registry import make_reference

    return run(CommutedController(0.5, poles=PAPER_POLES, eps=0.05), plant, make_reference("paper", 0.5))


@pytest.mark.slow
def test_idealised_friction_reproduces_the_model_before_stiction_bit_for_bit():
    """Faults IDEALISED_FRICTION (stiction_ratio = compensation_ratio = 1) is the model as it was
    before stiction was added, built the other way round: gearboxes without a breakaway term
    (MotorParams static=None: Coulomb-only joints, MuJoCo's default friction impedance, no
    Stribeck hook) and a feed-forward of the true levels. The paper run on both gives the same
    signals and the same 1 kHz trace, to the bit, compared within this test (no frozen value: an
    engine version or CPU may move the floats, but not make two routes to one model differ)."""
    faulted = MujocoPlant(0.5, faults=Faults(**IDEALISED_FRICTION))
    direct = MujocoPlant.from_options(0.5, model={"motor": {"static": None}},
                                      inner_loop={"motor": {"coulomb": MOTOR.coulomb, "viscous": MOTOR.viscous,
                                                            "static": None}})
    assert not faulted.params.motor.sticks and not direct.params.motor.sticks
    assert faulted.loop == direct.loop
    a, b = paper_run(faulted), paper_run(direct)
    assert sorted(a.signals) == sorted(b.signals)
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
    np.testing.assert_array_equal(a.trace, b.trace)
    # and it is a run of the paper's targets (README: within 1 cm), not two equal failures
    assert a.failure is None and float(np.max(position_error(a))) < 0.01


def test_the_identified_friction_is_an_option_group():
    """--plant-option inner_loop.motor.coulomb=... overrides the identified values field by field
    (the rest stay the calibration's, not MotorParams' true defaults); exact compensation this
    way runs the same plant as the compensation_ratio = 1 fault."""
    p = MujocoPlant.from_options(0.5, inner_loop={"motor": {"coulomb": 0.06, "viscous": 0.002}})
    q = MujocoPlant(0.5, faults=Faults(compensation_ratio=1.0))
    assert p.loop == q.loop and p.loop.motor.breakaway == 0.06
    assert MujocoPlant.from_options(0.5, inner_loop={"kp": 10.0}).loop.motor == identified(MOTOR)
    p.reset(np.zeros(3))
    q.reset(np.zeros(3))
    np.testing.assert_array_equal(p.hold(0.1, 0.2).trace, q.hold(0.1, 0.2).trace)
