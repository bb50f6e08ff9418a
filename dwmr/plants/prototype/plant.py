"""The MuJoCo prototype plant: physics + inner loop + encoders + odometry behind `dwmr.plants.base.Plant`.

`hold(u1, u2)` turns (u1, u2) into wheel-speed setpoints with the controller's nominal r and l,
then runs T / timestep ticks of the inner-loop kernel (`kernel.py`: PID -> voltages -> one
mj_step -> encoders -> speed estimate and odometry; before each step the wheels' friction levels
from their speeds, `friction.py`), and checks the physics' health afterwards
(`physics.py`: MuJoCo warnings, non-finite state, robot off the floor). In the words of
dm_control's `control.Environment.step`: before the substeps the faults set the sample up
(`injection.py`: delay segments, battery scale, encoder noise), the kernel runs the substeps,
after them the trace is checked and the sample summarised.

Faults (`dwmr.plants.prototype.faults.Faults`, all off by default) that change the robot or the scene
act before compilation (radii, axle, friction, payload, castor friction, slip patch); the others
inside the hold (`injection.py`).

The controller sees only odometry (`Hold.measured`); the true pose of the axle centre
(`Hold.true`, heading unwrapped) is for evaluation. `Hold.trace` holds the true motion at every
physics tick (1 kHz, see `trace_every`).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dwmr.model.kinematics import body_velocity_pair, check_period
from dwmr.validation import build
from dwmr.plants.base import Hold
from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.friction import StribeckFriction
from dwmr.plants.prototype.injection import FaultInjection
from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.kernel import KernelConstants, LoopState, TraceBuffer, run_ticks
from dwmr.plants.prototype.kernel_choice import KERNELS, default_kernel
from dwmr.plants.prototype.model import ModelParams
from dwmr.plants.prototype.motor import feedforward_voltage, identified
from dwmr.plants.prototype.physics import RobotPhysics, unwrapped_yaw


def ticks_per_sample(T: float, timestep: float) -> int:
    """T / timestep as an integer, or ValueError if T is not a positive integer multiple."""
    T = check_period(T)
    n = round(T / timestep)
    if n < 1 or abs(n * timestep - T) > 1e-9 * max(1.0, T):
        raise ValueError(
            f"T must be a positive integer multiple of the physics timestep {timestep} s, got {T}"
        )
    return n


class MujocoPlant:
    """The prototype of Section 5.1 simulated in MuJoCo, held at (u1, u2) for T at a time.

    Parts, each public: `physics` (RobotPhysics: model, data, named addresses), `constants`
    (the kernel's KernelConstants), `injection` (FaultInjection), `friction` (StribeckFriction,
    or None for Coulomb-only gearboxes); `model`, `data` are the physics' own.

    kernel: "python" (`kernel.run_ticks`) or "compiled" (`compiled.CompiledKernel`, numba: the
    `fast` extra), the same ticks bit for bit; None: `kernel_choice.default_kernel()`.
    """

    name = "mujoco"
    trace_columns: tuple[str, ...] = ("t", "x1", "x2", "theta0", "phi_r", "phi_l", "v_r", "v_l")

    def __init__(
        self,
        T: float,
        params: ModelParams = ModelParams(),
        loop: InnerLoopParams = InnerLoopParams(),
        faults: Faults | dict = Faults(),
        trace_every: int = 1,
        kernel: str | None = None,
    ):
        if isinstance(faults, dict):
            faults = Faults.from_dict(faults)
        if not isinstance(faults, Faults):
            raise ValueError(f"faults must be a Faults (or its dict), got {type(faults).__name__}")
        if not isinstance(params, ModelParams):
            raise ValueError(f"params must be a ModelParams, got {type(params).__name__}")
        if not isinstance(loop, InnerLoopParams):
            raise ValueError(f"loop must be an InnerLoopParams, got {type(loop).__name__}")
        if not (isinstance(trace_every, int) and trace_every >= 1):
            raise ValueError(f"trace_every must be an integer >= 1 tick, got {trace_every}")
        self.faults = faults
        self.params = params = faults.model_params(params)  # the simulated robot
        self.loop = loop = faults.loop_params(loop, params)  # what the controller side knows
        self.dt = params.timestep
        self.n = ticks_per_sample(T, self.dt)
        self.T = self.n * self.dt
        if self.n % trace_every:
            raise ValueError(f"trace_every must divide the {self.n} ticks of a sample, got {trace_every}")
        self.trace_every = trace_every
        self.kernel = default_kernel() if kernel is None else kernel
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        self.injection = FaultInjection(faults, self.n, self.dt, loop.motor.v_max)
        self.physics = RobotPhysics(params, faults.scene)
        self.model, self.data = self.physics.model, self.physics.data
        # Encoders count the simulated motor shaft (simulated gear); the controller interprets
        # counts with its nominal gear, r and l.
        self.constants = KernelConstants.of(loop, params.motor.gear, self.dt)
        # the gearboxes' breakaway and Stribeck curve, rewritten per tick (None: Coulomb only)
        motors = params.wheel_motors
        self.friction = (StribeckFriction(self.model, self.physics.wheel_dof, motors)
                         if any(m.sticks for m in motors) else None)
        self._trace = TraceBuffer(self.n, trace_every, self.model.nq)
        # the trace rows' times from the sample's start, and the buffer column behind each trace
        # column (t and theta0, columns 0 and 3, are overwritten)
        self._tick_times = self.dt * trace_every * np.arange(1, self._trace.rows + 1)
        qr, ql = self.physics.wheel_qpos
        self._trace_source = np.array([0, 0, 1, 0, qr, ql, self.model.nq, self.model.nq + 1])
        self._compiled = None
        if self.kernel == "compiled":
            try:
                from dwmr.plants.prototype.compiled import CompiledKernel
            except ImportError as e:
                raise ValueError(f"kernel 'compiled' needs numba ({e}): pip install 'dwmr[fast]'") from None
            self._compiled = CompiledKernel(self.model, self.data, self.physics.wheel_qpos, self.physics.motor_ctrl,
                                            self.constants, self._trace, self.injection, self.friction)
        self.reset(np.zeros(3))

    @classmethod
    def from_options(cls, T: float, model: dict | None = None, inner_loop: dict | None = None,
                     faults: dict | None = None) -> MujocoPlant:
        """The plant from RunSpec.plant_options' typed groups, each a dict of fields (nested
        dataclasses as nested dicts); a bad or unknown field is a one-line ValueError naming it.

        model: ModelParams, the simulated robot (`motor`: MotorParams fields);
        inner_loop: InnerLoopParams, the controller side. Its wheel_radius, half_axle and motor
            default to the model's (the motor as identified, `motor.identified`): the controller
            knows the robot it drives, so a changed robot is not a model mismatch unless asked
            for (give them here, or use the faults' radius and axle scales);
        faults: Faults.
        """
        params = build(ModelParams, model, "--plant-option model")
        loop = build(InnerLoopParams, inner_loop, "--plant-option inner_loop")
        given = set(inner_loop) if isinstance(inner_loop, dict) else set() if inner_loop is None else None
        if given is not None:  # not an InnerLoopParams given whole
            own = {"wheel_radius": params.wheel_radius, "half_axle": 0.5 * params.wheel_separation,
                   "motor": identified(params.motor)}
            loop = replace(loop, **{k: v for k, v in own.items() if k not in given})
        return cls(T, params=params, loop=loop, faults=build(Faults, faults, "--fault / --plant-option faults"))

    def reset(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Place the axle centre at rest at pose (x1, x2, theta0); odometry starts there."""
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pose must be 3 finite numbers (x1, x2, theta0), got {pose!r}")
        x1, x2, th = (float(v) for v in pose)
        self.physics.place(x1, x2, th)
        qr, ql = self.physics.wheel_qpos
        kc = self.constants.counts_per_rad
        cr, cl = self.injection.reset(float(self.data.qpos[qr]) * kc, float(self.data.qpos[ql]) * kc)
        if self._compiled is None:
            self._state = LoopState(cr, cl, self.loop.speed_window, (x1, x2, th))
        else:  # the compiled kernel carries the same state in its arrays
            self._compiled.reset(cr, cl, (x1, x2, th))
            self._state = self._compiled
        self._theta_true = th
        return np.array([x1, x2, th]), np.array([x1, x2, th])

    def hold(self, u1: float, u2: float) -> Hold:
        u1 = float(u1)
        u2 = float(u2)
        if not (math.isfinite(u1) and math.isfinite(u2)):
            raise ValueError(f"(u1, u2) must be finite, got ({u1}, {u2})")
        lp, inj, phys = self.loop, self.injection, self.physics
        sp_r, sp_l = lp.setpoints(u1, u2)
        ff_r = feedforward_voltage(sp_r, lp.motor, lp.friction_compensation)
        ff_l = feedforward_voltage(sp_l, lp.motor, lp.friction_compensation)
        segments = inj.segments(sp_r, sp_l, ff_r, ff_l)
        t0 = self.data.time
        scale = inj.battery_scale(t0)
        if inj.battery_on:
            phys.scale_motor_gains(scale)
        c0r, c0l = self._state.pcr, self._state.pcl
        if self._compiled is None:
            sums = run_ticks(self.model, self.data, phys.wheel_qpos, phys.motor_ctrl, self.constants,
                             self._state, segments, self._trace, inj.encoder_reads(), self.friction)
        else:
            sums = self._compiled.run(segments)

        trace = self._make_trace(t0, sums.rows)
        self._theta_true = float(trace[-1, 3])
        n, T = self.n, self.T
        sum_vr, sum_vl = sums.sum_vr, sums.sum_vl
        if inj.battery_on:  # the trace and extras hold the applied voltage
            trace[:, 6:8] *= scale
            sum_vr *= scale
            sum_vl *= scale
        cpw = lp.counts_per_wheel_rad
        omega_r = (sums.cr - c0r) / (cpw * T)
        omega_l = (sums.cl - c0l) / (cpw * T)
        u1_meas, u2_meas = body_velocity_pair(omega_r, omega_l, lp.wheel_radius, lp.half_axle)
        extras = {
            "v_r": sum_vr / n,
            "v_l": sum_vl / n,
            "omega_r": omega_r,
            "omega_l": omega_l,
            "u1_meas": u1_meas,
            "u2_meas": u2_meas,
            "sat": sums.saturated / n,
        }
        s = self._state
        true = trace[-1, 1:4].copy()
        return Hold(measured=np.array([s.ox, s.oy, s.oth]), true=true, extras=extras, trace=trace)

    def _make_trace(self, t0: float, rows: int) -> np.ndarray:
        """The sample's trace rows, checked for health (PlantFailure naming the time)."""
        buf = self._trace
        block, q, v = buf.buf[:rows], buf.q(rows), buf.voltages(rows)
        t = t0 + self._tick_times[:rows]
        # t0 + T, not data.time: MuJoCo's reset of a diverged state zeroes it
        self.physics.check(q, v, t, t0, t0 + self.T)
        out = block.take(self._trace_source, axis=1)  # x1, x2, the wheels and the voltages in place, one copy
        out[:, 0] = t
        out[:, 3] = unwrapped_yaw(q, self._theta_true)
        return out

    def describe(self) -> dict:
        return {
            "plant": self.name,
            "T": self.T,
            "timestep": self.dt,
            "ticks_per_sample": self.n,
            "trace": f"true motion every {self.trace_every} physics tick(s) "
                     f"({1000 * self.dt * self.trace_every:g} ms)",
            "model": self.params.as_dict(),  # the simulated robot, faults applied
            "faults": self.faults.as_dict(),
            "slip_patch": self.faults.describe_patch(),
            "inner_loop": self.loop.as_dict(),
            "rest_height": self.physics.rest_z,
            "controller_sees": "odometry from quantised encoder counts",
            "motor_derived": {
                "torque_gain_Nm_per_V": self.params.motor.torque_gain,
                "emf_damping_Nms_per_rad": self.params.motor.emf_damping,
                "armature_kgm2": self.params.motor.armature,
            },
        }
