"""DC gearmotor constants and their analytic consequences.

The motor is voltage driven with back-EMF and no inductance (L/R of such a motor is about 1 ms,
comparable to the 1 ms timestep, and the PID does not act faster than that):

    torque at the wheel = N Kt / R * V - N^2 Kt Ke / R * omega - (F(omega) sign(omega) + b omega)
    F(omega) = tau_c + (tau_s - tau_c) exp(-(omega / omega_s)^2)          (Stribeck curve)

where omega is the wheel speed and the gearbox losses are referred to the wheel: a dry friction
that holds the wheel up to the breakaway (static) level tau_s at rest and falls to the Coulomb
level tau_c once it slides faster than the Stribeck speed omega_s, plus viscous b. In MuJoCo the
first two terms are a `general` actuator (gear = N, gainprm = Kt/R, biasprm = (0, 0, -Kt Ke/R)),
F is the joint's `frictionloss` (`dwmr.plants.prototype.friction` rewrites it every tick from the joint
speed), b its `damping`, and the rotor inertia appears at the wheel as its `armature` = N^2 J_rotor.

The constants are those of a plausible 12 V, 30:1 spur gearmotor of the 37 mm class (stated, not
taken from a datasheet): no-load wheel speed 22.8 rad/s (218 rpm) at 12 V, stall current 2.5 A,
stall torque 1.2 N m at the wheel. The stall torque is kept below what the tyres can transmit
(mu N r = 1.0 x ~27 N x 0.065 m = 1.7 N m per wheel) so that full reverse voltage while
driving at path speeds brakes without locking the wheels; with R = 2.4 ohm (2.4 N m) it did.
The friction values and their sources are in models/README.md.

The inner loop's feed-forward does not know the true friction: it uses an identified MotorParams,
`identified(true, ratio)`, by default `IDENTIFIED_RATIO` = 0.8 of the true Coulomb and viscous
levels and no breakaway term (models/README.md says why).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from dwmr.validation import non_negative_value, positive_value

# identified / true friction of the default compensation block (models/README.md: why 0.8)
IDENTIFIED_RATIO = 0.8
# beyond this many Stribeck speeds exp(-x^2) < 2.4e-16: the friction is tau_c to round-off
STRIBECK_CUTOFF = 6.0


@dataclass(frozen=True)
class MotorParams:
    """One gearmotor; all torques and speeds at the wheel unless the name says motor."""

    gear: float = 30.0  # N, reduction ratio (motor turns per wheel turn)
    kt: float = 0.016  # torque constant, N m / A (motor side)
    ke: float = 0.016  # back-EMF constant, V s / rad (motor side; = kt in SI)
    resistance: float = 4.8  # armature resistance, ohm
    rotor_inertia: float = 4e-6  # kg m^2 (motor side)
    coulomb: float = 0.06  # gearbox Coulomb (kinetic) friction at the wheel, N m
    viscous: float = 0.002  # gearbox viscous friction at the wheel, N m s / rad
    static: float | None = 0.09  # breakaway (static) friction at the wheel, N m, >= coulomb; None: = coulomb
    stribeck_speed: float = 0.05  # Stribeck speed at the wheel, rad/s
    v_max: float = 12.0  # battery voltage = voltage saturation, V

    def __post_init__(self) -> None:
        positive_value("motor gear", self.gear, "(ratio)")
        positive_value("motor kt", self.kt, "N m/A")
        positive_value("motor ke", self.ke, "V s/rad")
        positive_value("motor resistance", self.resistance, "ohm")
        non_negative_value("motor rotor_inertia", self.rotor_inertia, "kg m^2")
        non_negative_value("motor coulomb", self.coulomb, "N m")
        non_negative_value("motor viscous", self.viscous, "N m s/rad")
        positive_value("motor v_max", self.v_max, "V")
        if self.static is not None and not (
                isinstance(self.static, (int, float)) and math.isfinite(self.static) and self.static >= self.coulomb):
            raise ValueError(f"motor static must be None (no breakaway above Coulomb) or a finite value "
                             f">= coulomb ({self.coulomb}) N m, got {self.static}")
        positive_value("motor stribeck_speed", self.stribeck_speed, "rad/s")

    @property
    def breakaway(self) -> float:
        """The breakaway level tau_s, N m (the Coulomb level when `static` is None)."""
        return self.coulomb if self.static is None else float(self.static)

    @property
    def sticks(self) -> bool:
        """Whether the breakaway level exceeds the Coulomb level (a Stribeck curve to apply)."""
        return self.breakaway > self.coulomb

    @property
    def torque_gain(self) -> float:
        """N Kt / R: wheel torque per volt at standstill, N m / V."""
        return self.gear * self.kt / self.resistance

    @property
    def emf_damping(self) -> float:
        """N^2 Kt Ke / R: back-EMF damping at the wheel, N m s / rad."""
        return self.gear**2 * self.kt * self.ke / self.resistance

    @property
    def armature(self) -> float:
        """Rotor inertia seen at the wheel, N^2 J_rotor, kg m^2."""
        return self.gear**2 * self.rotor_inertia

    @property
    def gainprm(self) -> float:
        """MuJoCo `general` actuator gain with gear = N: Kt / R."""
        return self.kt / self.resistance

    @property
    def biasprm2(self) -> float:
        """MuJoCo `general` actuator velocity bias with gear = N: -Kt Ke / R."""
        return -self.kt * self.ke / self.resistance

    def as_dict(self) -> dict:
        return asdict(self)


def identified(true: MotorParams, ratio: float = IDENTIFIED_RATIO) -> MotorParams:
    """The motor as a calibration knows it: `ratio` x the true Coulomb and viscous friction and no
    breakaway term (the paper's compensation block is Coulomb + viscous); other constants true."""
    return replace(true, coulomb=ratio * true.coulomb, viscous=ratio * true.viscous, static=None)


def scaled_friction(motor: MotorParams, scale: float) -> MotorParams:
    """`motor` with its gearbox friction (Coulomb, breakaway, viscous) times `scale`: one gearbox
    of a pair that differs from its twin. The Stribeck speed and electrical constants stay;
    `scale` 1 returns `motor` itself."""
    if scale == 1.0:
        return motor
    return replace(motor, coulomb=scale * motor.coulomb, viscous=scale * motor.viscous,
                   static=None if motor.static is None else scale * motor.static)


def stribeck_level(omega: float, motor: MotorParams) -> float:
    """F(omega) = tau_c + (tau_s - tau_c) exp(-(omega / omega_s)^2): the dry-friction level at wheel
    speed omega, N m (tau_s at rest, tau_c when sliding fast)."""
    x = omega / motor.stribeck_speed
    return motor.coulomb + (motor.breakaway - motor.coulomb) * math.exp(-x * x)


def steady_speed(voltage: float, motor: MotorParams, load_torque: float = 0.0) -> float:
    """Steady wheel speed [rad/s] reached from rest under a constant voltage, with the gearbox
    losses and a constant external load torque at the wheel (0 for a robot rolling freely on a
    level floor).

    The wheel starts only if the drive D = N Kt/R V - load exceeds tau_s, then accelerates until
    D = (N^2 Kt Ke/R + b) w + F(w): the first such w (found by bisection while the Stribeck term
    matters, in closed form beyond STRIBECK_CUTOFF omega_s, where F = tau_c to round-off).
    """
    drive = motor.torque_gain * voltage - load_torque
    d = abs(drive)
    if d <= motor.breakaway:
        return 0.0
    c = motor.emf_damping + motor.viscous
    closed = (d - motor.coulomb) / c
    w_cut = STRIBECK_CUTOFF * motor.stribeck_speed
    if not motor.sticks or (d - motor.breakaway) / c >= w_cut:
        return math.copysign(closed, drive)

    def g(w: float) -> float:  # < 0 while the wheel still accelerates
        return c * w + stribeck_level(w, motor) - d

    lo, hi = 0.0, None
    for i in range(1, 601):  # the first crossing from below, on a grid of omega_s / 100
        w = i * w_cut / 600
        if g(w) >= 0.0:
            hi = w
            break
        lo = w
    if hi is None:
        return math.copysign(closed, drive)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if g(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return math.copysign(0.5 * (lo + hi), drive)


def feedforward_voltage(omega: float, motor: MotorParams, friction: bool = True) -> float:
    """Voltage that holds wheel speed omega in steady state: back-EMF plus, if `friction`, the
    Coulomb + viscous compensation of the paper's "friction compensation block".

    V = N Ke omega + R / (N Kt) (tau_c sign(omega) + b omega). sign(0) = 0: no Coulomb
    compensation at a zero setpoint, so that a robot told to stand still is not pushed.
    """
    v = motor.gear * motor.ke * omega
    if friction:
        coul = motor.coulomb if omega > 0 else (-motor.coulomb if omega < 0 else 0.0)
        v += (coul + motor.viscous * omega) / motor.torque_gain
    return v
