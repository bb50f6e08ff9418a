"""The prototype's inner loop: encoders, wheel-speed estimate and per-wheel PID with feed-forward.

Everything here runs at the physics rate (1 kHz). These classes are the reference, readable
definition; `dwmr.plants.prototype.kernel.run_ticks` (the MuJoCo plant's hold) runs the same arithmetic
inlined on plain floats for speed, and tests/test_inner_loop.py checks that the two agree tick by
tick, nominal and with the faults that act inside a hold.

Encoder: `counts_per_rev` counts per motor revolution (on the motor shaft, before the gear, as on
the prototype), counted as floor(motor angle * counts_per_rev / 2 pi). Wheel speed: count
difference over a window of `speed_window` ticks, divided by the window's duration; with 1000
counts/rev and a 30:1 gear, one count is 2.09e-4 rad of wheel, so the 5 ms window resolves
0.042 rad/s (2.7 % of the 1.54 rad/s of 0.1 m/s) with ~3 ms of delay; means over longer spans
are exact to one count.

PID (per wheel, on wheel speed, rad/s in, volts out):
    V = FF(w*) + kp e + I - kd (w_hat - w_hat_prev) / dt,   e = w* - w_hat
    FF(w*) = N Ke w* + R/(N Kt) (tau_c sign(w*) + b w*)    (back-EMF + friction compensation)
    with the controller's identified tau_c and b (`InnerLoopParams.motor`), not the plant's: by
    default 0.8 of the true levels, and no breakaway term (motor.identified, models/README.md)
    I += ki dt e, but not while V is saturated and e pushes further into saturation (anti-windup
    by conditional integration); V is clipped to +-v_max (the battery voltage). Optionally the
    integrator runs only while |e| < integral_band (integral separation). It is off by default
    (band = inf): the integral of the speed error is the wheel's angle lag, and an integrator
    that repays it after every setpoint change makes each sample's displacement the commanded
    one; with a 0.2 rad/s band the paper's run tracked twice as badly (14.6 vs 7.5 mm).
The derivative acts on the measurement (no kick on setpoint steps).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from dwmr.model.kinematics import wheel_speed_pair
from dwmr.plants.prototype.motor import MotorParams, feedforward_voltage, identified
from dwmr.model.geometry import NOMINAL
from dwmr.validation import non_negative_value, positive_value

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class InnerLoopParams:
    """The controller side: what the DSP board knows and does.

    wheel_radius, half_axle: the controller's nominal r and l (setpoints and odometry); the
        simulated robot may differ (ModelParams), which is how model mismatch is made.
    motor: the constants the feed-forward assumes: the nominal motor with its friction as a
        calibration identified it (`motor.identified`: 0.8 x the true Coulomb and viscous
        levels, no breakaway term); `motor.identified(MotorParams(), 1.0)` is exact compensation.
    calibrated_radius_right, calibrated_radius_left, calibrated_separation: the effective geometry
        an odometry calibration found (dwmr.model.calibration), m, used by the wheel-speed setpoints and
        the odometry in place of the nominal; None: the nominal wheel_radius and 2 half_axle.
    """

    kp: float = 32.0  # V per rad/s of wheel-speed error
    ki: float = 400.0  # V per rad of integrated error (V / (rad/s) / s)
    kd: float = 0.0  # V per rad/s^2; see module docstring (differentiates a quantised estimate)
    speed_window: int = 5  # ticks (ms at 1 kHz) of the count-difference speed estimate
    counts_per_rev: int = 1000  # encoder counts per motor revolution
    integral_band: float = math.inf  # rad/s; integrate only while |error| < band (inf: always)
    friction_compensation: bool = True
    wheel_radius: float = NOMINAL.wheel_radius  # m, nominal: the MJCF's (the paper's 0.065)
    half_axle: float = NOMINAL.half_axle  # m, l: half the MJCF's separation (the paper's 0.288 / 2)
    motor: MotorParams = field(default_factory=lambda: identified(MotorParams()))
    calibrated_radius_right: float | None = None
    calibrated_radius_left: float | None = None
    calibrated_separation: float | None = None

    def __post_init__(self) -> None:
        non_negative_value("kp", self.kp, "V s/rad")
        non_negative_value("ki", self.ki, "V/rad")
        non_negative_value("kd", self.kd, "V s^2/rad")
        if not self.integral_band > 0:
            raise ValueError(f"integral_band must be > 0 rad/s (inf: always integrate), got {self.integral_band}")
        if not (isinstance(self.speed_window, int) and 1 <= self.speed_window <= 1000):
            raise ValueError(f"speed_window must be an integer in [1, 1000] ticks, got {self.speed_window}")
        if not (isinstance(self.counts_per_rev, int) and self.counts_per_rev >= 1):
            raise ValueError(f"counts_per_rev must be an integer >= 1, got {self.counts_per_rev}")
        positive_value("controller wheel_radius", self.wheel_radius, "m")
        positive_value("controller half_axle", self.half_axle, "m")
        if not isinstance(self.motor, MotorParams):
            raise ValueError(f"motor must be a MotorParams, got {type(self.motor).__name__}")
        for name in ("calibrated_radius_right", "calibrated_radius_left", "calibrated_separation"):
            if getattr(self, name) is not None:
                positive_value(name, getattr(self, name), "m")

    @property
    def geometry(self) -> tuple[float, float, float]:
        """(right radius, left radius, separation) of the setpoints and the odometry, m."""
        r, b = self.wheel_radius, 2.0 * self.half_axle
        return (r if self.calibrated_radius_right is None else self.calibrated_radius_right,
                r if self.calibrated_radius_left is None else self.calibrated_radius_left,
                b if self.calibrated_separation is None else self.calibrated_separation)

    @property
    def counts_per_wheel_rad(self) -> float:
        """Encoder counts per radian of wheel rotation: N * counts_per_rev / 2 pi."""
        return self.motor.gear * self.counts_per_rev / TWO_PI

    def setpoints(self, u1: float, u2: float) -> tuple[float, float]:
        """(omega_r, omega_l) from (u1, u2) with the nominal (or calibrated) geometry, docs/paper/errata.md:
        Section 5.1's matrix is the forward map; this is its inverse, with a radius per wheel:
        omega_r = (u1 + l u2) / r_R, omega_l = (u1 - l u2) / r_L, l = half the separation."""
        r_r, r_l, b = self.geometry  # x / 1.0 / r is x / r: the nominal arithmetic, bit for bit
        w_r, w_l = wheel_speed_pair(u1, u2, 1.0, 0.5 * b)
        return w_r / r_r, w_l / r_l

    def as_dict(self) -> dict:
        return asdict(self)


def encoder_counts(motor_angle: float, counts_per_rev: int) -> int:
    """Quantised count of an incremental encoder at motor-shaft angle `motor_angle` [rad]."""
    return math.floor(motor_angle * counts_per_rev / TWO_PI)


class SpeedEstimator:
    """Wheel speed from encoder counts: difference over a sliding window of `window` ticks."""

    def __init__(self, window: int, counts_per_wheel_rad: float, dt: float, counts: int = 0):
        self.window = window
        self.scale = 1.0 / (counts_per_wheel_rad * window * dt)
        self.ring = [counts] * window
        self.j = 0

    def update(self, counts: int) -> float:
        w = (counts - self.ring[self.j]) * self.scale
        self.ring[self.j] = counts
        self.j = (self.j + 1) % self.window
        return w


class WheelPID:
    """The per-wheel speed PID with feed-forward, anti-windup and voltage saturation."""

    def __init__(self, params: InnerLoopParams, dt: float):
        self.p = params
        self.dt = dt
        self.v_max = params.motor.v_max
        self.integral = 0.0
        self.prev_w = 0.0
        self.setpoint = 0.0
        self.ff = 0.0

    def set_setpoint(self, w_star: float) -> None:
        self.setpoint = w_star
        self.ff = feedforward_voltage(w_star, self.p.motor, self.p.friction_compensation)

    def update(self, w_hat: float) -> tuple[float, bool]:
        """Voltage for this tick and whether it is saturated."""
        p = self.p
        e = self.setpoint - w_hat
        integral = self.integral + p.ki * self.dt * e if abs(e) < p.integral_band else self.integral
        v = self.ff + p.kp * e + integral - p.kd * (w_hat - self.prev_w) / self.dt
        self.prev_w = w_hat
        if v > self.v_max:
            if e <= 0.0:
                self.integral = integral
            return self.v_max, True
        if v < -self.v_max:
            if e >= 0.0:
                self.integral = integral
            return -self.v_max, True
        self.integral = integral
        return v, False
