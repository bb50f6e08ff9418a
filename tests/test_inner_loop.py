"""Motors, encoders, speed estimate, PID and odometry: alone and running on the physics."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from dwmr.model.kinematics import step_exact
from dwmr.plants.prototype.inner_loop import (
    InnerLoopParams,
    SpeedEstimator,
    WheelPID,
    encoder_counts,
)
from dwmr.plants.prototype.model import load_scene
from dwmr.plants.prototype.motor import MotorParams, feedforward_voltage, steady_speed
from dwmr.plants.prototype.odometry import Odometry
from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.injection import FaultyEncoder
from dwmr.plants.prototype.plant import MujocoPlant

R_NOM = 0.065


# -- motor --------------------------------------------------------------------------------------
@pytest.mark.parametrize("V", [3.0, 6.0, -9.0])
def test_steady_wheel_speed_matches_dc_motor(V):
    """Both wheels at constant V on the floor: at steady speed the only loads are the gearbox
    losses (no rolling resistance in MuJoCo's condim-3 contact, frictionless castors), so
    w = (N Kt/R V - tau_c) / (N^2 Kt Ke/R + b). Measured agreement is ~2e-7; frictionloss is a
    soft constraint that holds exactly its bound while sliding, so 1e-5 can only fail on a
    modelling error (e.g. 1 % in any constant)."""
    m = load_scene()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    d.ctrl[:] = V
    ws = []
    for k in range(7000):  # mechanical time constant ~0.42 s: 6.5 s is 15 of them (3e-7)
        mujoco.mj_step(m, d)
        if k >= 6500:
            ws.append(d.joint("left_wheel").qvel[0])
    expected = steady_speed(V, MotorParams())
    assert np.mean(ws) == pytest.approx(expected, rel=1e-5)


def test_feedforward_inverts_steady_speed():
    """The compensation block (Coulomb + viscous) inverts a gearbox without stiction exactly; with
    the default breakaway level it still does once the wheel slides (beyond 6 Stribeck speeds the
    friction is Coulomb to round-off), but alone it cannot start a wheel at rest for a slow speed:
    its drive there is below tau_s (the PI's integral has to do that)."""
    coulomb_only = MotorParams(static=MotorParams().coulomb)
    for w in (-12.0, -0.3, 0.01, 1.5, 12.0):
        assert steady_speed(feedforward_voltage(w, coulomb_only), coulomb_only) == pytest.approx(w, rel=1e-12)
    mot = MotorParams()
    for w in (-12.0, 1.5, 12.0):
        assert steady_speed(feedforward_voltage(w, mot), mot) == pytest.approx(w, rel=1e-12)
    for w in (-0.3, 0.01):
        assert mot.torque_gain * abs(feedforward_voltage(w, mot)) < mot.static
        assert steady_speed(feedforward_voltage(w, mot), mot) == 0.0
    assert feedforward_voltage(0.0, mot) == 0.0
    # the motor can do the reference paths with headroom: 0.5 m/s and 1 rad/s
    w_max = (0.5 + 0.144 * 1.0) / R_NOM
    assert feedforward_voltage(w_max, mot) < 0.6 * mot.v_max


# -- encoder and speed estimate -----------------------------------------------------------------
def test_encoder_quantisation():
    cpr = 1000
    step = 2 * math.pi / cpr
    assert encoder_counts(0.0, cpr) == 0
    assert encoder_counts(0.999 * step, cpr) == 0
    assert encoder_counts(1.001 * step, cpr) == 1
    assert encoder_counts(-0.001 * step, cpr) == -1  # floor, not truncation towards 0
    assert encoder_counts(30 * 2 * math.pi + 0.5 * step, cpr) == 30 * cpr  # a wheel turn at 30:1


def test_speed_estimate_from_counts():
    lp = InnerLoopParams()
    cpw = lp.counts_per_wheel_rad
    est = SpeedEstimator(lp.speed_window, cpw, 0.001)
    w_true = 1.5385  # 0.1 m/s
    vals = [est.update(encoder_counts(30 * w_true * 0.001 * k, 1000)) for k in range(200)]
    # after the window fills, within one count per window of the true speed
    res = 1.0 / (cpw * lp.speed_window * 0.001)
    assert np.max(np.abs(np.array(vals[10:]) - w_true)) <= res
    assert res < 0.05  # 0.042 rad/s with 1000 counts/rev, 30:1, 5 ms


# -- PID alone ---------------------------------------------------------------------------------
def test_pid_saturates_and_does_not_wind_up():
    lp = InnerLoopParams(integral_band=math.inf)  # test the saturation rule on its own
    pid = WheelPID(lp, 0.001)
    pid.set_setpoint(10.0)
    for _ in range(1000):  # wheel stuck at 0: error 10 rad/s for 1 s
        v, sat = pid.update(0.0)
        assert v == 12.0 and sat
    # conditional integration: the integrator did not grow while saturated
    assert pid.integral == 0.0
    v, sat = pid.update(10.0)  # at the setpoint: back to the feed-forward at once
    assert not sat and v == pytest.approx(feedforward_voltage(10.0, lp.motor), abs=1e-12)


def test_pid_integrates_only_inside_the_band():
    lp = InnerLoopParams(integral_band=0.2)
    pid = WheelPID(lp, 0.001)
    pid.set_setpoint(1.0)
    pid.update(1.0 - 2 * lp.integral_band)  # large error: no integration
    assert pid.integral == 0.0
    pid.update(1.0 - 0.5 * lp.integral_band)
    assert pid.integral == pytest.approx(lp.ki * 0.001 * 0.5 * lp.integral_band)


# -- odometry alone -----------------------------------------------------------------------------
def test_odometry_constant_arc_is_exact():
    """Increments of a constant arc composed by eq. 5 give the exact arc of the total."""
    lp = InnerLoopParams()
    cpw = lp.counts_per_wheel_rad
    odo = Odometry(*lp.geometry, cpw)
    odo.reset(0.2, -0.1, 0.4)
    dr, dl = 9, 3
    n = 2000
    for _ in range(n):
        odo.update(dr, dl)
    u1 = lp.wheel_radius * (dr + dl) / (2 * cpw)  # per unit "time" of one increment
    u2 = lp.wheel_radius * (dr - dl) / (2 * lp.half_axle * cpw)
    exact = step_exact(np.array([0.2, -0.1, 0.4]), np.array([u1, u2]), float(n))
    np.testing.assert_allclose(odo.pose, exact, rtol=0, atol=1e-12)


# -- the inlined loop equals the reference classes -----------------------------------------------
REPLAY_FAULTS = {
    "nominal": {},
    "delay": {"delay_s": 0.05},
    "battery": {"battery_start_v": 12.5, "battery_end_v": 9.0, "battery_sag_s": 0.6},
    "encoders": {"encoder_noise_counts": 3.0, "missed_count_prob": 0.02, "seed": 5},
    "missed counts only": {"missed_count_prob": 0.05, "seed": 2},
    "all in-hold faults": {"delay_s": 0.03, "battery_start_v": 11.0, "battery_end_v": 13.0, "battery_sag_s": 0.5,
                           "encoder_noise_counts": 1.0, "missed_count_prob": 0.01, "seed": 9},
}
CALIBRATED = {"calibrated_radius_right": 0.0651, "calibrated_radius_left": 0.0648, "calibrated_separation": 0.2891}
REPLAY_CASES = {**{name: (f, {}) for name, f in REPLAY_FAULTS.items()},
                "calibrated odometry": ({}, CALIBRATED),
                "calibrated odometry, noisy encoders": ({"encoder_noise_counts": 2.0, "seed": 4}, CALIBRATED),
                # the D term on the measured speed (0.002 V s^2/rad: 0.08 V per count of the
                # estimate's dither) and an integral band the steps leave
                "derivative and integral band": ({}, {"kd": 0.002, "integral_band": 2.0})}


def test_odometry_with_unequal_radii_integrates_the_exact_arc():
    """Calibrated (unequal) radii: constant increments still compose to the exact arc of the total,
    with u1 = (r_R dphi_r + r_L dphi_l) / 2 and u2 = (r_R dphi_r - r_L dphi_l) / b."""
    lp = InnerLoopParams(**CALIBRATED)
    cpw = lp.counts_per_wheel_rad
    r_r, r_l, b = lp.geometry
    for dr, dl in ((9, 3), (5, 5), (-4, 4)):
        odo = Odometry(*lp.geometry, cpw)
        odo.reset(0.2, -0.1, 0.4)
        n = 2000
        for _ in range(n):
            odo.update(dr, dl)
        u1 = (r_r * dr + r_l * dl) / (2 * cpw)
        u2 = (r_r * dr - r_l * dl) / (b * cpw)
        exact = step_exact(np.array([0.2, -0.1, 0.4]), np.array([u1, u2]), float(n))
        np.testing.assert_allclose(odo.pose, exact, rtol=0, atol=1e-11)


@pytest.mark.parametrize("faults, calibration", REPLAY_CASES.values(), ids=REPLAY_CASES.keys())
def test_plant_loop_replays_through_reference_classes(faults, calibration):
    """Encoder reads rebuilt from the 1 kHz trace, fed to SpeedEstimator/WheelPID/Odometry,
    reproduce the plant's voltages and odometry, nominal and with every fault that acts inside a
    hold: the inlined arithmetic is the documented one. The faults are replayed from their
    documented definitions: the previous setpoints for the first delay_s; applied voltage =
    command x V_batt(mid-sample) / 12 V; reading = floor(x + noise) - lost counts, with the noise
    and the misses drawn from the streams spawned from the seed (noise, right misses, left misses),
    one noise value per wheel at reset and per tick. 1e-9 V and 1e-12 m are round-off bounds: a
    count or a tick out of place moves a voltage by at least kp x 0.042 rad/s = 1.3 V."""
    f = Faults(**faults)
    lp = InnerLoopParams(**calibration)
    T = 0.2
    plant = MujocoPlant(T, loop=lp, faults=f)
    plant.reset(np.zeros(3))
    cmds = [(0.2, 0.0), (0.3, 0.8), (0.1, -0.5), (0.0, 0.0)]
    holds = [plant.hold(*c) for c in cmds]
    n, dt = round(T / 0.001), 0.001
    nd = round(f.delay_s / dt)
    cpw = lp.counts_per_wheel_rad
    counts_per_rad = 30 * 1000 / (2 * math.pi)  # the encoder counts the motor shaft, 30:1

    # the encoders, from the fault definitions
    if f.encoder_faulty:
        s_noise, s_r, s_l = np.random.SeedSequence(f.seed).spawn(3)
        noise_rng = np.random.default_rng(s_noise)
        enc_r = FaultyEncoder(f.missed_count_prob, np.random.default_rng(s_r), 0)
        enc_l = FaultyEncoder(f.missed_count_prob, np.random.default_rng(s_l), 0)

        def noise(k):
            if f.encoder_noise_counts == 0:
                return np.zeros((2, k))
            return noise_rng.normal(0.0, f.encoder_noise_counts, size=(2, k))

        def read(phi_r, phi_l, nz):
            return enc_r.read(phi_r * counts_per_rad, nz[0]), enc_l.read(phi_l * counts_per_rad, nz[1])
    else:
        def noise(k):
            return np.zeros((2, k))

        def read(phi_r, phi_l, nz):
            return encoder_counts(30 * phi_r, 1000), encoder_counts(30 * phi_l, 1000)

    cr, cl = read(0.0, 0.0, noise(1)[:, 0])  # the read at reset fills the speed window
    est_r = SpeedEstimator(lp.speed_window, cpw, dt, counts=cr)
    est_l = SpeedEstimator(lp.speed_window, cpw, dt, counts=cl)
    pid_r, pid_l = WheelPID(lp, dt), WheelPID(lp, dt)
    odo = Odometry(*lp.geometry, cpw)
    w_r, w_l = est_r.update(cr), est_l.update(cl)
    pr, pl = cr, cl
    prev_sp = (0.0, 0.0)
    saturated = 0
    for k, ((u1, u2), h) in enumerate(zip(cmds, holds)):
        new_sp = lp.setpoints(u1, u2)
        scale = f.battery_v(k * T + 0.5 * T) / 12.0
        nz = noise(n)
        assert len(h.trace) == n
        for i, row in enumerate(h.trace):
            sp = prev_sp if i < nd else new_sp
            pid_r.set_setpoint(sp[0])
            pid_l.set_setpoint(sp[1])
            (vr, sat_r), (vl, sat_l) = pid_r.update(w_r), pid_l.update(w_l)
            saturated += sat_r or sat_l
            assert (vr * scale, vl * scale) == pytest.approx((row[6], row[7]), abs=1e-9)
            cr, cl = read(row[4], row[5], nz[:, i])  # the encoders of the state after the step
            w_r, w_l = est_r.update(cr), est_l.update(cl)
            odo.update(cr - pr, cl - pl)
            pr, pl = cr, cl
        prev_sp = new_sp
        np.testing.assert_allclose(odo.pose, h.measured, rtol=0, atol=1e-12)
    assert saturated == round(sum(h.extras["sat"] for h in holds) * n)
    if f.encoder_faulty:
        # the faults acted: the faulty reading differs from the ideal count of the same angle
        ideal = encoder_counts(30 * holds[-1].trace[-1, 4], 1000)
        assert cr != ideal


# -- the inner loop on the physics ---------------------------------------------------------------
def _wheel_speed(trace: np.ndarray, col: int) -> tuple[np.ndarray, np.ndarray]:
    """True wheel speed from the 1 kHz trace, averaged over 5 ms (removes the count dither of the
    voltage, which is not the loop's response)."""
    t = trace[:, 0]
    w = np.gradient(trace[:, col], t)
    return t, np.convolve(w, np.ones(5) / 5, mode="same")


@pytest.mark.parametrize("u_from, u_to", [(0.0, 0.03), (0.0, 0.2), (0.1, 0.15), (0.3, 0.1)])
def test_wheel_speed_step_settles_in_100ms(u_from, u_to):
    """A step of the wheel-speed setpoint settles within 2 % of the new setpoint in 100 ms, and
    the steady error (true speed averaged over 200-400 ms after the step) is below 0.5 %."""
    plant = MujocoPlant(0.5)
    plant.reset(np.zeros(3))
    if u_from:
        plant.hold(u_from, 0.0)
    h = plant.hold(u_to, 0.0)
    t, w = _wheel_speed(h.trace, 4)
    t = t - t[0] + 0.001
    sp = u_to / R_NOM
    outside = np.abs(w[:-3] - sp) > 0.02 * sp  # the last 2 rows of the 5-ms mean are one-sided
    settle = t[np.nonzero(outside)[0][-1]] if outside.any() else 0.0
    assert settle <= 0.100, f"settled after {1000 * settle:.0f} ms"
    steady = np.mean(w[(t > 0.2) & (t < 0.4)])
    assert abs(steady - sp) / sp < 0.005
    # both wheels alike on a straight step
    _, w_l = _wheel_speed(h.trace, 5)
    assert np.max(np.abs(w_l - w)) < 0.02 * sp


def test_saturation_is_respected_and_reported():
    """From rest to 0.5 m/s (7.7 rad/s): the P term asks for ~120 V, the battery gives 12."""
    plant = MujocoPlant(0.5)
    plant.reset(np.zeros(3))
    h = plant.hold(0.5, 0.0)
    v = h.trace[:, 6:8]
    assert np.max(np.abs(v)) == 12.0
    sat_rows = np.mean(np.any(np.abs(v) == 12.0, axis=1))
    assert h.extras["sat"] == pytest.approx(sat_rows, abs=1e-12)
    assert 0.01 < h.extras["sat"] < 0.5
    # anti-windup: leaving saturation does not overshoot by more than a few percent
    t, w = _wheel_speed(h.trace, 4)
    assert np.max(w) < 1.05 * 0.5 / R_NOM
    # and the next sample at the same speed is not saturated
    assert plant.hold(0.5, 0.0).extras["sat"] == 0.0


def test_bad_loop_parameters_are_rejected():
    with pytest.raises(ValueError, match="speed_window"):
        InnerLoopParams(speed_window=0)
    with pytest.raises(ValueError, match="counts_per_rev"):
        InnerLoopParams(counts_per_rev=0)
    with pytest.raises(ValueError, match="kp"):
        InnerLoopParams(kp=-1.0)
    with pytest.raises(ValueError, match="wheel_radius"):
        InnerLoopParams(wheel_radius=0.0)
