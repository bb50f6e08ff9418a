"""The gearbox's dry friction as MuJoCo integrates it: breakaway, then a Stribeck fall to Coulomb.

Each wheel joint carries F(omega) sign(omega) + b omega of `dwmr.plants.prototype.motor` (values and
sources in models/README.md). MuJoCo's `frictionloss` is a constraint-based dry friction: the
solver applies whatever torque up to its level keeps the joint still, and exactly its level while
the joint slides, so it integrates stably at 1 ms with no chatter and no smoothing of sign(omega).
Alone it is Coulomb only (one level). Here its level is made speed dependent: before every physics
step the level of each wheel's DOF is rewritten from the speed of the state about to be stepped,

    dof_frictionloss = F(omega) = tau_c + (tau_s - tau_c) exp(-(omega / omega_s)^2),

so a wheel at rest breaks away at tau_s and, once sliding, its friction falls to tau_c (beyond
STRIBECK_CUTOFF omega_s it is written as tau_c: the exponential is below round-off there, and the
loop skips the exp). Viscous friction is the joint's `damping`, handled implicitly by MuJoCo.

The level is one step behind the speed (1 ms), which matters only while a wheel crosses the
Stribeck region; the constraint itself is implicit. MuJoCo's friction constraint is soft: under a
held torque tau below its level the joint creeps at (1 - d) / d tau / (I b_ref), with impedance d
(solimpfriction) and reference damping b_ref = 2 / (d timeconst) (solreffriction). With MuJoCo's
default d = 0.9 a wheel held at 0.94 tau_s creeps 2.5 mm in 10 s; the model's wheels stick with
`FRICTION_SOLIMP` (d = 0.9999, the largest MuJoCo accepts): 2 um.

`StribeckFriction` is the readable definition; the inner-loop kernel (`kernel.run_ticks`) runs the
same arithmetic inlined on plain floats, and tests/test_friction.py checks that both write the
same levels.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco

from dwmr.plants.prototype.motor import STRIBECK_CUTOFF, MotorParams

# solimpfriction of a wheel joint whose gearbox sticks (dmin = dmax = 0.9999, width 1 mm);
# a Coulomb-only joint keeps MuJoCo's default, as the model did before stiction was added
FRICTION_SOLIMP = (0.9999, 0.9999, 0.001)
MUJOCO_DEFAULT_SOLIMP = (0.9, 0.95, 0.001)


class StribeckFriction:
    """Writes each of `dofs`' frictionloss from its speed: call `apply(data)` before `mj_step`.

    motors: one MotorParams per DOF (its gearbox's levels), or one for all of them."""

    def __init__(self, model: mujoco.MjModel, dofs: tuple[int, ...], motors: MotorParams | Sequence[MotorParams]):
        self.model = model
        self.dofs = tuple(int(i) for i in dofs)
        self.motors = (motors,) * len(self.dofs) if isinstance(motors, MotorParams) else tuple(motors)
        if len(self.motors) != len(self.dofs):
            raise ValueError(f"motors must be one MotorParams or one per DOF ({len(self.dofs)}), got {len(self.motors)}")
        # what the kernel's inlined copy reads, per DOF, in its operation order (same floats)
        self.coulomb = tuple(m.coulomb for m in self.motors)
        self.drop = tuple(m.breakaway - m.coulomb for m in self.motors)
        self.inv_speed = tuple(1.0 / m.stribeck_speed for m in self.motors)
        self.cutoff_speed = tuple(STRIBECK_CUTOFF * m.stribeck_speed for m in self.motors)

    def level(self, omega: float, i: int = 0) -> float:
        """The level written for DOF number i (of `dofs`) at joint speed omega (rad/s): F(omega),
        tau_c beyond the cutoff."""
        if not -self.cutoff_speed[i] < omega < self.cutoff_speed[i]:
            return self.coulomb[i]
        x = omega * self.inv_speed[i]
        return self.coulomb[i] + self.drop[i] * math.exp(-x * x)

    def apply(self, data: mujoco.MjData) -> None:
        for i, dof in enumerate(self.dofs):
            self.model.dof_frictionloss[dof] = self.level(float(data.qvel[dof]), i)
