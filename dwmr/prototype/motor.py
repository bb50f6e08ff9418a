"""DC gearmotor constants and their analytic consequences.

The motor is voltage driven with back-EMF and no inductance (L/R of such a motor is about 1 ms,
comparable to the 1 ms timestep, and the PID does not act faster than that):

    torque at the wheel = N Kt / R * V - N^2 Kt Ke / R * omega - (tau_c sign(omega) + b omega)

where omega is the wheel speed and the gearbox losses (Coulomb tau_c, viscous b) are referred to
the wheel. In MuJoCo the first two terms are a `general` actuator (gear = N, gainprm = Kt/R,
biasprm = (0, 0, -Kt Ke/R)), the losses are the joint's `frictionloss` and `damping`, and the
rotor inertia appears at the wheel as the joint's `armature` = N^2 J_rotor.

The constants are those of a plausible 12 V, 30:1 spur gearmotor of the 37 mm class (stated, not
taken from a datasheet): no-load wheel speed 22.8 rad/s (218 rpm) at 12 V, stall current 2.5 A,
stall torque 1.2 N m at the wheel. The stall torque is kept below what the tyres can transmit
(mu N r = 1.0 x ~27 N x 0.065 m = 1.7 N m per wheel) so that full reverse voltage while
driving at path speeds brakes without locking the wheels; with R = 2.4 ohm (2.4 N m) it did.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass


def _positive(name: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite value > 0 {unit}, got {value}")


def _non_negative(name: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite value >= 0 {unit}, got {value}")


@dataclass(frozen=True)
class MotorParams:
    """One gearmotor; all torques and speeds at the wheel unless the name says motor."""

    gear: float = 30.0  # N, reduction ratio (motor turns per wheel turn)
    kt: float = 0.016  # torque constant, N m / A (motor side)
    ke: float = 0.016  # back-EMF constant, V s / rad (motor side; = kt in SI)
    resistance: float = 4.8  # armature resistance, ohm
    rotor_inertia: float = 4e-6  # kg m^2 (motor side)
    coulomb: float = 0.06  # gearbox Coulomb friction at the wheel, N m
    viscous: float = 0.002  # gearbox viscous friction at the wheel, N m s / rad
    v_max: float = 12.0  # battery voltage = voltage saturation, V

    def __post_init__(self) -> None:
        _positive("motor gear", self.gear, "(ratio)")
        _positive("motor kt", self.kt, "N m/A")
        _positive("motor ke", self.ke, "V s/rad")
        _positive("motor resistance", self.resistance, "ohm")
        _non_negative("motor rotor_inertia", self.rotor_inertia, "kg m^2")
        _non_negative("motor coulomb", self.coulomb, "N m")
        _non_negative("motor viscous", self.viscous, "N m s/rad")
        _positive("motor v_max", self.v_max, "V")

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


def steady_speed(voltage: float, motor: MotorParams, load_torque: float = 0.0) -> float:
    """Steady wheel speed [rad/s] under a constant voltage, with the gearbox losses and a constant
    external load torque at the wheel (0 for a robot rolling freely on a level floor).

    Solves N Kt/R V = N^2 Kt Ke/R w + b w + tau_c sign(w) + load for w; 0 if Coulomb friction holds.
    """
    drive = motor.torque_gain * voltage - load_torque
    if abs(drive) <= motor.coulomb:
        return 0.0
    return (drive - math.copysign(motor.coulomb, drive)) / (motor.emf_damping + motor.viscous)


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
