"""Drive identification: setpoint step tests on the simulated prototype, as a lab makes them.

The robot drives at a base setpoint (u1, u2) until its wheels have settled (SETTLE_S), then the
setpoint steps and is held for HOLD_S while the lab logs both encoders at the inner loop's rate
(1 kHz). The steps are of several sizes, accelerating and decelerating, both wheels alike (u1),
differential (u2) and both, from rest and to rest: STEPS. Each wheel's measured rim travel since
the step (its encoder counts, read as the controller reads them, times the nominal radius: the
angle the pose depends on, exact to a count, where a count-difference speed is quantised) is what
`dwmr.model.drive.fit` fits the drive model to; the fraction of the held ticks at the voltage
limit is reported with each step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwmr.model.drive import DriveFit, DriveParams, StepTest, fit, setpoints, travel

SETTLE_S = 1.0  # s at the base setpoint before the step: the PI's integrator has settled
HOLD_S = 0.5  # s logged after the step (the transient is over in < 0.2 s)
# (base (u1, u2), step to (u1, u2)): m/s, rad/s. Steps within the PI's proportional band (0.005 and
# 0.01 m/s, 0.05 and 0.1 rad/s: they set the lead), common-mode steps of 0.02 to 0.15 m/s up and
# down, differential ones of 0.2 to 1 rad/s, both at once (the figure-eight's worst hold is
# 0.125 m/s and 0.41 rad/s), from rest and to rest.
STEPS: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((0.1, 0.0), (0.105, 0.0)), ((0.2, 0.0), (0.19, 0.0)), ((0.1, 0.0), (0.1, 0.05)), ((0.3, 0.1), (0.3, 0.0)),
    ((0.1, 0.0), (0.12, 0.0)), ((0.1, 0.0), (0.15, 0.0)), ((0.1, 0.0), (0.25, 0.0)),
    ((0.12, 0.0), (0.1, 0.0)), ((0.25, 0.0), (0.1, 0.0)), ((0.2, 0.0), (0.05, 0.0)),
    ((0.0, 0.0), (0.1, 0.0)), ((0.1, 0.0), (0.0, 0.0)),
    ((0.1, 0.0), (0.1, 0.2)), ((0.1, 0.0), (0.1, -0.5)), ((0.1, 0.0), (0.1, 1.0)), ((0.1, 0.5), (0.1, 0.0)),
    ((0.1, 0.0), (0.225, 0.41)), ((0.225, 0.41), (0.1, 0.0)), ((0.2, -0.3), (0.1, 0.3)),
    ((0.3, 0.0), (0.45, 0.0)), ((0.45, 0.0), (0.3, 0.0)), ((0.3, 0.6), (0.45, 0.1)), ((0.4, -0.4), (0.3, 0.2)),
)


@dataclass(frozen=True)
class Measured:
    """One step test as logged: its StepTest (rim speeds of the setpoints, measured travel) and the
    fraction of the held ticks at the voltage limit."""

    base: tuple[float, float]
    step: tuple[float, float]
    test: StepTest
    saturated: float


def step_test(plant, base: tuple[float, float], step: tuple[float, float]) -> Measured:
    """Settle `plant` (a MujocoPlant, trace at every tick) at `base`, step to `step`, log the encoders."""
    plant.reset(np.zeros(3))
    h = None
    for _ in range(round(SETTLE_S / plant.T)):
        h = plant.hold(*base)
    before = h.trace[-1]
    rows, sat, held = [], 0.0, 0
    for _ in range(round(HOLD_S / plant.T)):
        h = plant.hold(*step)
        rows.append(h.trace)
        sat += h.extras["sat"]
        held += 1
    trace = np.vstack(rows)
    kc, cpw = plant.constants.counts_per_rad, plant.loop.counts_per_wheel_rad
    r = plant.loop.wheel_radius
    cols = [plant.trace_columns.index(c) for c in ("phi_r", "phi_l")]
    # the encoders as the kernel reads them: floor of the simulated shaft angle in counts
    counts = np.floor(trace[:, cols] * kc) - np.floor(before[cols] * kc)
    times = trace[:, 0] - before[0]
    l = plant.loop.half_axle
    test = StepTest(setpoints(*base, l), setpoints(*step, l), times, counts / cpw * r)
    return Measured(base, step, test, sat / held)


def identify(faults: dict | None = None, inner_loop: dict | None = None,
             steps=STEPS, T: float = 0.1) -> tuple[DriveFit, list[Measured]]:
    """Run the step tests on the MuJoCo robot (with `faults`, and inner-loop fields such as a
    calibration's radii) and fit the drive model."""
    from dwmr.plants.prototype.plant import MujocoPlant

    plant = MujocoPlant.from_options(T, inner_loop=inner_loop or {}, faults=faults or {})
    measured = [step_test(plant, base, step) for base, step in steps]
    return fit([m.test for m in measured]), measured


def lag_ms(p: DriveParams, m: Measured) -> tuple[list[float], list[float]]:
    """Per wheel, the net lag of the step at its end (setpoint travel minus travel, over the
    step's size, ms), measured and predicted by `p` (nan for a wheel whose setpoint does not change)."""
    t = m.test
    ideal = np.asarray(t.target) * t.times[-1]
    size = np.asarray(t.target) - np.asarray(t.start)
    pred = travel(p, t.start, t.target, t.times[-1:])[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        measured = np.where(size != 0, 1000 * (ideal - t.measured[-1]) / size, np.nan)
        predicted = np.where(size != 0, 1000 * (ideal - pred) / size, np.nan)
    return measured.tolist(), predicted.tolist()
