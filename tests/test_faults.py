"""Faults of the MuJoCo plant: each changes what it claims, by the amount arithmetic predicts.

Nominal figures used below (models/README.md, dwmr.plants.prototype.motor): r = 0.065 m, l = 0.144 m,
8.2 kg, static load 26.4 N per wheel and 13.8 N per castor, torque gain N Kt / R = 0.1 N m/V,
back-EMF damping 0.048 + gearbox viscous 0.002 N m s/rad, Coulomb 0.06 N m, encoder
N * 1000 / 2 pi = 4774.6 counts per wheel radian, speed window W = 5 ticks of 1 ms, kp = 32 V s/rad.
"""
from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from dwmr.plants.prototype.faults import NOMINAL_BATTERY_V, SLIP_PATCH_BUMP, Faults
from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.model import ModelParams
from dwmr.plants.prototype.motor import MotorParams, steady_speed
from dwmr.plants.prototype.plant import MujocoPlant

R, L = 0.065, 0.144
CPW = 30 * 1000 / (2 * math.pi)  # counts per wheel radian


def _run(faults: Faults, u1: float, u2: float, seconds: float, T: float = 0.5, **kw):
    plant = MujocoPlant(T, faults=faults, **kw)
    plant.reset(np.zeros(3))
    holds = [plant.hold(u1, u2) for _ in range(round(seconds / T))]
    return plant, holds, np.vstack([h.trace for h in holds])


def _rate(tr: np.ndarray, col: int = 3, after: float = 1.0) -> float:
    sel = tr[:, 0] > after
    return float(np.polyfit(tr[sel, 0], tr[sel, col], 1)[0])


# -- the nominal plant: what every fault is measured against ----------------------------------
# Driven straight at constant speed the robot needs no force (level floor, frictionless castors,
# no rolling resistance), so each motor holds only its own losses: from models/README.md,
#   V = N Ke omega + R / (N Kt) (tau_c sign(omega) + b omega) = 0.48 omega + 0.6 sign(omega) + 0.02 omega.
# Averaged over 2 s the only other term is the wheel's momentum change between the window's ends,
# J d_omega / (g 2 s): J ~ 0.021 kg m^2 (armature + half the robot's mass at r), the tick-to-tick
# speed ripple of the voltage dither d_omega < 0.01 rad/s, g = 0.1 N m/V: below 1 mV.
STEADY_V = 2e-3  # V


def _steady_wheels(u1: float, loop: InnerLoopParams = InnerLoopParams()):
    """Straight at u1 for 4 s; per wheel (setpoint, true mean speed, mean voltage) over the last 2 s."""
    _, holds, tr = _run(Faults(), u1, 0.0, 4.0, loop=loop)
    start, last = tr[-2001], tr[-2000:]  # the 1 kHz rows of the last 2 s, and the one before them
    sp = loop.setpoints(u1, 0.0)
    return [(sp[i], (last[-1, 4 + i] - start[4 + i]) / 2.0, last[:, 6 + i].mean()) for i in (0, 1)]


@pytest.mark.parametrize("u1", [0.2, -0.15])
def test_steady_speed_voltage_is_the_motor_models(u1):
    """The mean voltage at steady speed is the DC motor's (back-EMF + Coulomb + viscous, the
    README's constants), and the PID holds the setpoint: a 1 % error in any motor or gearbox
    constant moves the voltage by ~20 mV, ten times the tolerance."""
    for setpoint, omega, volts in _steady_wheels(u1):
        assert abs(omega - setpoint) < 1e-4 * abs(setpoint)
        expected = 30 * 0.016 * omega + 4.8 / (30 * 0.016) * (0.06 * np.sign(omega) + 0.002 * omega)
        assert abs(volts - expected) < STEADY_V, (volts, expected)


@pytest.mark.parametrize("u1", [0.2, -0.15])
def test_the_feed_forward_alone_holds_the_steady_speed(u1):
    """With the integrator off the PID's P term is all that corrects the feed-forward, so the
    steady speed error is the feed-forward's error over kp + (back-EMF + viscous) / g:
    (V_needed - FF) / 32.5 rad/s. The friction compensation block uses the identified friction
    (0.8 of the true Coulomb and viscous levels), so the wheel runs slow by exactly that shortfall,
    (tau_c - tau_c' + (b - b') omega) / g / 32.5 = 4.1e-3 rad/s at 0.2 m/s, to the dither's
    STEADY_V / 32.5 = 6e-5 rad/s; a wrong Coulomb sign (1.2 V) would leave it 0.037 rad/s slow."""
    loop, true = InnerLoopParams(ki=0.0), MotorParams()
    ident = loop.motor
    for setpoint, omega, volts in _steady_wheels(u1, loop):
        shortfall = ((true.coulomb - ident.coulomb) * np.sign(setpoint)
                     + (true.viscous - ident.viscous) * setpoint) / true.torque_gain
        gain = loop.kp + (true.emf_damping + true.viscous) / true.torque_gain
        assert abs(omega - (setpoint - shortfall / gain)) < STEADY_V / 32.5, (omega, setpoint)


# -- the option itself ----------------------------------------------------------------------
def test_zero_level_faults_reproduce_the_nominal_run_exactly():
    """Faults() and a zero-level fault that takes the faulty encoder path (a miss probability of
    1e-12: the first miss is ~1e12 counts away, no noise) give the nominal numbers bit for bit."""
    plants = [MujocoPlant(0.5), MujocoPlant(0.5, faults=Faults()),
              MujocoPlant(0.5, faults=Faults(missed_count_prob=1e-12, seed=9)),
              MujocoPlant(0.5, faults={"seed": 3, "delay_s": 0.0})]
    for p in plants:
        p.reset(np.array([0.2, -0.1, 0.4]))
    for u in [(0.2, 0.0), (0.3, 0.8), (0.1, -0.5)]:
        hs = [p.hold(*u) for p in plants]
        for h in hs[1:]:
            np.testing.assert_array_equal(h.trace, hs[0].trace)
            np.testing.assert_array_equal(h.measured, hs[0].measured)
            assert h.extras == hs[0].extras


def test_same_seed_identical_different_seeds_differ():
    f = dict(encoder_noise_counts=0.5, missed_count_prob=0.01)
    runs = [_run(Faults(seed=s, **f), 0.2, 0.4, 1.0)[1] for s in (1, 1, 2)]
    a, b, c = (np.vstack([h.measured for h in r]) for r in runs)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-5
    # and a reset restarts the streams: the second run of one plant repeats the first
    plant = MujocoPlant(0.5, faults=Faults(seed=1, **f))
    for _ in range(2):
        plant.reset(np.zeros(3))
        again = np.vstack([plant.hold(0.2, 0.4).measured for _ in range(2)])
    np.testing.assert_array_equal(again, a)


def test_dict_round_trip_and_describe():
    f = Faults(encoder_noise_counts=1.5, radius_left_scale=0.98, slip_patch=(1.0, 0.5, 0.3, 0.2, 0.1),
               delay_s=0.02, battery_end_v=10.5, seed=4)
    d = json.loads(json.dumps(f.as_dict()))
    assert Faults.from_dict(d) == f
    assert Faults.from_dict({}) == Faults()
    plant = MujocoPlant(0.1, faults=f)
    desc = json.loads(json.dumps(plant.describe()))
    assert desc["faults"] == f.as_dict()
    assert desc["slip_patch"]["x_min"] == pytest.approx(0.7) and desc["slip_patch"]["y_max"] == pytest.approx(0.7)
    assert desc["slip_patch"]["friction"] == 0.1 and desc["slip_patch"]["bump_m"] == SLIP_PATCH_BUMP
    assert desc["model"]["wheel_radius_left"] == pytest.approx(0.98 * R)
    assert MujocoPlant(0.1).describe()["slip_patch"] is None


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"encoder_noise_counts": -1.0}, "encoder_noise_counts"),
        ({"missed_count_prob": 0.6}, "missed_count_prob"),
        ({"radius_right_scale": 1.2}, "radius_right_scale"),
        ({"radius_left_scale": math.nan}, "radius_left_scale"),
        ({"axle_scale": 0.5}, "axle_scale"),
        ({"floor_friction": 0.0}, "floor_friction"),
        ({"slip_patch": (0.0, 0.0, 1.0, 1.0)}, "slip_patch"),
        ({"slip_patch": (0.0, 0.0, -1.0, 1.0, 0.1)}, "slip_patch half_size_x"),
        ({"slip_patch": (0.0, 0.0, 1.0, 1.0, 0.0)}, "slip_patch friction"),
        ({"castor_friction": -0.1}, "castor_friction"),
        ({"payload_mass": 25.0}, "payload_mass"),
        ({"payload_pos": (0.0, 0.0)}, "payload_pos"),
        ({"delay_s": -0.001}, "delay_s"),
        ({"battery_start_v": 20.0}, "battery_start_v"),
        ({"battery_end_v": 2.0}, "battery_end_v"),
        ({"battery_sag_s": 0.0}, "battery_sag_s"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_values_are_rejected_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name) as e:
        Faults(**kwargs)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("kwargs", [{"payload_mass": 25.0}, {"payload_mass": -1.0}, {"payload_pos": (0.0, 0.6, 0.1)},
                                    {"floor_friction": 0.0}, {"floor_friction": 2.5}])
def test_a_fault_on_a_model_knob_is_checked_as_the_model_checks_it(kwargs):
    """One home for a physical knob: a fault that changes the model's payload or floor friction
    is refused where ModelParams refuses the same value, with the same line."""
    with pytest.raises(ValueError) as model:
        ModelParams(**kwargs)
    with pytest.raises(ValueError) as fault:
        Faults(**kwargs)
    assert str(fault.value) == str(model.value)


def test_a_payload_fault_keeps_the_models_payload_position_unless_it_gives_one():
    params = ModelParams(payload_pos=(-0.05, 0.0, 0.2))
    assert Faults(payload_mass=2.0).model_params(params).payload_pos == (-0.05, 0.0, 0.2)
    assert Faults(payload_mass=2.0, payload_pos=(0.1, 0.0, 0.17)).model_params(params).payload_pos == (0.1, 0.0, 0.17)
    assert Faults().model_params(params) is params


def test_unknown_keys_and_plant_level_checks():
    with pytest.raises(ValueError, match="unknown Faults field.*encoder_nosie"):
        Faults.from_dict({"encoder_nosie": 1.0})
    with pytest.raises(ValueError, match="delay_s"):
        MujocoPlant(0.5, faults=Faults(delay_s=0.0005))  # not a multiple of 1 ms
    with pytest.raises(ValueError, match="delay_s"):
        MujocoPlant(0.1, faults=Faults(delay_s=0.2))  # longer than T
    with pytest.raises(ValueError, match="payload_mass"):
        MujocoPlant(0.1, params=ModelParams(payload_mass=1.0), faults=Faults(payload_mass=1.0))


# -- model mismatch ---------------------------------------------------------------------------
def test_right_wheel_radius_mismatch_turns_a_straight_line():
    """Right wheel 2 % larger, driven straight at u1 = 0.2 m/s: the PID holds both wheels at
    u1 / r (equal counts), so v_r = 1.02 u1, v_l = u1 and the true yaw rate is
    0.02 u1 / (2 l) = 0.02 * 0.2 / 0.288 = 0.013889 rad/s, while odometry sees no turn at all
    (equal counts). Measured: 0.013888 rad/s."""
    _, holds, tr = _run(Faults(radius_right_scale=1.02), 0.2, 0.0, 5.0)
    rate = _rate(tr)
    assert rate == pytest.approx(0.02 * 0.2 / (2 * L), rel=5e-3)
    assert abs(holds[-1].measured[2]) < 2e-3
    # heading drift over the 5 s (less the ~0.1 s start-up) between odometry and truth
    drift = holds[-1].true[2] - holds[-1].measured[2]
    assert drift == pytest.approx(rate * 5.0, rel=0.03)
    # the simulated wheel really is larger, and the chassis stays level
    m = MujocoPlant(0.5, faults=Faults(radius_right_scale=1.02)).model
    assert m.geom("right_wheel_collision").size[0] == pytest.approx(1.02 * R)
    assert m.geom("left_wheel_collision").size[0] == R


def test_axle_mismatch_scales_the_yaw_rate():
    """Wheels 3 % further apart than the controller's 2l: setpoints from the nominal l give
    r (w_r - w_l) = 2 l u2, the robot turns at that / (2 * 1.03 l): the yaw rate ratio is
    1 / 1.03 = 0.97087 (measured against the nominal run, which cancels the 0.07 % rolling-radius
    loss). Measured: 0.97086."""
    tr0 = _run(Faults(), 0.1, 0.5, 4.0)[2]
    tr1 = _run(Faults(axle_scale=1.03), 0.1, 0.5, 4.0)[2]
    assert _rate(tr1) / _rate(tr0) == pytest.approx(1 / 1.03, rel=5e-4)


def test_payload_shifts_the_centre_of_mass():
    """2 kg at x = -0.05 m: chassis subtree mass 8.2 + 2 kg and centre of mass at
    (8.2 x0 + 2 (-0.05)) / 10.2 with x0 the nominal one (0.103 m)."""
    def com(faults):
        p = MujocoPlant(0.1, faults=faults)
        mujoco.mj_forward(p.model, p.data)
        b = p.model.body("chassis").id
        return p.model.body_subtreemass[b], p.data.subtree_com[b] - p.data.xpos[b]
    m0, c0 = com(Faults())
    m1, c1 = com(Faults(payload_mass=2.0, payload_pos=(-0.05, 0.0, 0.17)))
    assert m1 == pytest.approx(m0 + 2.0)
    assert c1[0] == pytest.approx((m0 * c0[0] + 2.0 * -0.05) / m1, abs=1e-3)  # level to ~mrad


# -- actuation --------------------------------------------------------------------------------
def test_delay_shows_as_lag_of_the_wheel_response():
    """Setpoint step from rest (0 -> 0.2 m/s) with a 0.2 s actuation delay: the true wheel angle
    (trace, not encoders) is the nominal response shifted by 0.2 s. Measured lag of the
    0.05 rad crossing: 0.19999 s; shifted curves agree to 3e-5 rad."""
    def crossing(tr, thr=0.05):
        k = int(np.argmax(tr[:, 4] > thr))
        t, ph = tr[:, 0], tr[:, 4]
        return t[k - 1] + (thr - ph[k - 1]) / (ph[k] - ph[k - 1]) * (t[k] - t[k - 1])
    a = _run(Faults(), 0.2, 0.0, 1.0)[2]
    b = _run(Faults(delay_s=0.2), 0.2, 0.0, 1.0)[2]
    assert crossing(b) - crossing(a) == pytest.approx(0.2, abs=1e-3)
    assert np.max(np.abs(b[200:, 4] - a[:800, 4])) < 1e-3
    assert np.max(np.abs(b[:199, 4])) < 1e-4  # nothing happens before the delay


def test_battery_sag_lowers_the_saturated_voltage_and_speed():
    """12 -> 10.5 V over 1 s, driven at 1.5 m/s (23 rad/s, beyond what either voltage can do):
    the duty saturates, so the applied voltage is the battery's at each sample's middle
    (11.625, 10.875, then 10.5 V) and the wheel settles at the DC motor's steady speed for
    10.5 V: (0.1 * 10.5 - 0.06) / 0.05 = 19.8 rad/s (22.8 at 12 V). Measured: 19.79999."""
    f = Faults(battery_end_v=10.5, battery_sag_s=1.0)
    sagged, holds, tr = _run(f, 1.5, 0.0, 6.0)
    assert all(h.extras["sat"] == 1.0 for h in holds)
    for k, h in enumerate(holds):
        assert h.extras["v_r"] == pytest.approx(f.battery_v(0.5 * k + 0.25), abs=1e-9)
    np.testing.assert_allclose(holds[-1].trace[:, 6], 10.5, rtol=0, atol=1e-9)
    w = np.diff(tr[-200:, 4]).mean() / 0.001
    assert w == pytest.approx(steady_speed(10.5, MotorParams()), rel=1e-4)

    # plants share one compiled model (cached) but each steps its own copy: the sag stays in its plant
    nominal, holds, _ = _run(Faults(), 1.5, 0.0, 1.0)
    assert holds[-1].extras["v_r"] == pytest.approx(NOMINAL_BATTERY_V, abs=1e-9)
    gain = nominal.model.actuator("right_motor").gainprm[0]
    assert sagged.model.actuator("right_motor").gainprm[0] == pytest.approx(gain * 10.5 / NOMINAL_BATTERY_V, rel=1e-12)


# -- sensing ----------------------------------------------------------------------------------
def test_encoder_noise_raises_the_speed_estimate_spread_by_the_window():
    """Reading noise sigma = 1 count. The window estimate w_k = (c_k - c_{k-W}) / (CPW W dt)
    changes from tick to tick by four independent readings' noise: std 2 sigma / (CPW W dt)
    = 2 / (4774.6 * 0.005) = 0.0838 rad/s; the PID passes it on as kp times that (kd = 0, the
    integrator adds ki dt / kp = 1.25 %): 2.68 V of extra tick-to-tick voltage spread, on top
    of the nominal quantisation's (~1.06 V, in quadrature). Measured: 2.71 V. With a 10-tick
    window the extra spread halves."""
    def spread(faults, window):
        tr = _run(faults, 0.2, 0.0, 2.0, loop=InnerLoopParams(speed_window=window))[2]
        return np.std(np.diff(tr[500:, 6]))
    for W in (5, 10):
        s0 = spread(Faults(), W)
        s1 = spread(Faults(encoder_noise_counts=1.0, seed=2), W)
        extra = math.sqrt(s1**2 - s0**2)
        assert extra == pytest.approx(32 * 2 * 1.0 / (CPW * W * 0.001), rel=0.06), W


def test_missed_counts_shorten_odometry_by_p():
    """p = 2 %: odometry reads the travelled distance 2 % short (the missed counts are lost for
    good); the PID, counting the same short counts, drives the wheels 2 % faster, so it is the
    truth that is 2 % longer. 1 m is ~73 000 counts per wheel: ~1470 misses +- 38, 0.05 % of
    the distance. Ratio odometry / truth against the nominal run's: 0.98026 measured."""
    def ratio(f):
        h = _run(f, 0.2, 0.0, 5.0)[1][-1]
        return np.linalg.norm(h.measured[:2]) / np.linalg.norm(h.true[:2]), np.linalg.norm(h.true[:2])
    r0, d0 = ratio(Faults())
    r1, d1 = ratio(Faults(missed_count_prob=0.02, seed=1))
    assert r1 / r0 == pytest.approx(0.98, abs=2e-3)
    assert d1 / d0 == pytest.approx(1 / 0.98, abs=3e-3)


# -- contact ----------------------------------------------------------------------------------
def test_slip_patch_limits_traction_where_it_is():
    """On a 0.05-friction patch a step to 0.5 m/s saturates and spins the wheels: the body can
    only accelerate at mu N_w / m, where the wheel load N_w = 52.8 N grows by the pitch load
    transfer m a h / b (COM height h = 0.113 m, castors b = 0.30 m ahead):
    a = mu (N_w / m) / (1 - mu h / b) = 0.05 * 6.44 / 0.981 = 0.328 m/s^2 (measured 0.329), and
    in 1 s the body moves 0.16 m while r phi is 0.49 m. Off the patch the same step rolls
    (body = r phi to 0.5 %)."""
    plant, holds, tr = _run(Faults(slip_patch=(0.0, 0.0, 2.0, 2.0, 0.05)), 0.5, 0.0, 1.0)
    t, x = tr[:, 0], tr[:, 1]
    acc = 2 * np.polyfit(t[100:], x[100:], 2)[0]
    mu = 0.05
    assert acc == pytest.approx(mu * 52.8 / 8.2 / (1 - mu * 0.113 / 0.30), rel=0.03)
    assert x[-1] < 0.5 * R * tr[-1, 4]
    # only the wheels touch the patch, and no wheel touches the floor under it (0.5 mm below).
    # Sliding fast, the wheels chatter on it (as on a 0.05 floor): in contact ~55 % of the
    # ticks, up to ~20 um off; the mean traction is still mu N (the acceleration above).
    plant = MujocoPlant(0.01, faults=Faults(slip_patch=(0.0, 0.0, 2.0, 2.0, 0.05)))
    plant.reset(np.zeros(3))
    seen = set()
    for _ in range(30):
        plant.hold(0.5, 0.0)
        seen |= {tuple(sorted((plant.model.geom(c.geom1).name, plant.model.geom(c.geom2).name)))
                 for c in plant.data.contact}
    assert seen == {("right_wheel_collision", "slip_patch"), ("left_wheel_collision", "slip_patch"),
                    ("floor", "left_castor_ball"), ("floor", "right_castor_ball")}
    tr_off = _run(Faults(slip_patch=(5.0, 5.0, 1.0, 1.0, 0.05)), 0.5, 0.0, 1.0)[2]
    assert tr_off[-1, 1] == pytest.approx(R * 0.5 * (tr_off[-1, 4] + tr_off[-1, 5]), rel=5e-3)


def test_lower_floor_friction_reaches_the_contacts():
    m = MujocoPlant(0.1, faults=Faults(floor_friction=0.3)).model
    assert m.geom("floor").friction[0] == 0.3 and m.geom("left_wheel_collision").friction[0] == 0.3


def test_castor_friction_drags_and_slows_turns():
    """Castor friction mu = 0.2 on 2 x 13.8 N: straight, a drag of 5.52 N, shared by the wheels:
    each needs 2.76 N * r / (N Kt / R) = 0.179 N m / 0.1 = 1.79 V more (measured 1.789 V).
    Turning on the spot the balls slide at rho = sqrt(0.30^2 + 0.11^2) = 0.320 m from the axle
    centre: a resisting yaw torque 2 mu N_c rho = 1.76 N m, made by the wheels as
    +-1.76 / (2 l) = 6.1 N each, +-3.98 V each: v_r - v_l rises by ~8 V; the yaw rate falls (the
    lateral force slides the wheels): 0.9916 against 0.9993 rad/s measured."""
    v0 = _run(Faults(), 0.2, 0.0, 3.0)[1][-1].extras
    v1 = _run(Faults(castor_friction=0.2), 0.2, 0.0, 3.0)[1][-1].extras
    drag = 0.2 * 2 * 13.8 / 2 * R / 0.1
    assert v1["v_r"] - v0["v_r"] == pytest.approx(drag, rel=0.03)
    assert v1["v_l"] - v0["v_l"] == pytest.approx(drag, rel=0.03)
    _, hs0, a = _run(Faults(), 0.0, 1.0, 3.0)
    p1, hs1, b = _run(Faults(castor_friction=0.2), 0.0, 1.0, 3.0)
    e0, e1 = hs0[-1].extras, hs1[-1].extras
    torque = 2 * 0.2 * 13.8 * math.hypot(0.30, 0.11)
    dv = torque / (2 * L) * R / 0.1
    assert (e1["v_r"] - e1["v_l"]) - (e0["v_r"] - e0["v_l"]) == pytest.approx(2 * dv, rel=0.1)
    assert _rate(b) < 0.997 * _rate(a)
    assert p1.model.geom("left_castor_ball").condim == 3


def test_numpy_integers_and_floats_are_accepted_as_faults():
    import numpy as np

    from dwmr.plants.prototype.faults import Faults

    f = Faults(seed=np.int64(3), encoder_noise_counts=np.float32(1.5), delay_s=np.int64(0))
    assert f.seed == 3 and type(f.seed) is int and f == Faults(seed=3, encoder_noise_counts=1.5)
    for bad in (np.bool_(True), np.float64(3.0), -1):
        with pytest.raises(ValueError, match="seed must be an integer >= 0"):
            Faults(seed=bad)
