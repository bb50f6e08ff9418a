"""A Gymnasium environment: dwmr's plant and reference, driven by an external controller.

    import gymnasium
    import dwmr.gym  # registers dwmr/Tracking-v0
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant="mujoco", T=0.5)

One step is one sample of dwmr's zero-order-hold loop (`dwmr.runs.loop.step`, the code `dwmr run`
uses): the action (u1 [m/s], u2 [rad/s]) is held for T on the same plant (`RunSpec.plant`, with
its options) against the same reference (`RunSpec.path`). An episode is the reference's samples
0 .. last, as in `dwmr run` (the last step holds the reference at rest); it is truncated there,
and terminated early if the plant fails (a robot leaving the floor: `info["failure"]`). A step
before the first reset, or after the episode's end, raises gymnasium.error.ResetNeeded.

Action: Box [-u1_max, u1_max] x [-u2_max, u2_max], what the motors can do: u1_max = r w_max,
    u2_max = r w_max / l, with w_max the wheels' no-load speed at the battery voltage (22.8 rad/s
    for the prototype after gearbox friction), r and l the controller's nominal. Inside the box
    (u1, u2) may still ask one wheel for more than w_max: the motors then saturate, as on the
    robot. An action outside the box is a ValueError, never clipped.
Observation (float64, `observation_names`): the measured pose (x1, x2, theta0: odometry on the
    MuJoCo plant, what dwmr's controllers see), then for each of the `preview` samples k .. k +
    preview - 1 the reference pose and held inputs (x1_d, x2_d, theta0_d, u1_d, u2_d), then the
    errors e1, e2, e3 = measured pose - reference pose at k (signals.csv's e1, e2, e3).
Reward: minus the squared position error after the hold, -(e1^2 + e2^2) [m^2] of the next
    sample (odometry, as observed). `info` holds the loop's row of the sample just held (every
    signals.csv column, with the true pose: `x1_true`, ...) and `position_error_true` [m].
reset(seed=...): the seed of the plant's random faults (`Faults.seed`: encoder noise, missed
    counts); without a seed the plant keeps its options' seed. The kinematic plant has none.
render_mode="rgb_array": the MuJoCo scene offscreen (EGL, set before MuJoCo is imported)
    from the MJCF's camera `track` (following the robot, as `dwmr run --video` does); on the
    kinematic plant the nominal robot placed at its pose.
"""
from __future__ import annotations

import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo or dm_control is imported

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from dwmr.controllers.base import Action  # noqa: E402
from dwmr.runs.loop import step  # noqa: E402
from dwmr.plants.base import PlantFailure  # noqa: E402
from dwmr.runs.spec import RunSpec, build  # noqa: E402
from dwmr.views.video import TRACK_CAMERA  # noqa: E402

ENV_ID = "dwmr/Tracking-v0"
PREVIEW_FIELDS = ("x1_d", "x2_d", "theta0_d", "u1_d", "u2_d")


class TrackingEnv(gymnasium.Env):
    """Track a dwmr reference with an external controller; see the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, path: str = "paper", plant: str = "mujoco", T: float = 0.5,
                 plant_options: dict | None = None, path_options: dict | None = None,
                 init_error: tuple[float, float, float] = (0.0, 0.0, 0.0), preview: int = 3,
                 render_mode: str | None = None, width: int = 320, height: int = 240):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not (isinstance(preview, int) and not isinstance(preview, bool) and 1 <= preview <= 4):
            raise ValueError(f"preview must be an integer in [1, 4] samples, got {preview!r}")
        self.spec_run = RunSpec(path=path, plant=plant, T=T, init_error=tuple(init_error),
                                plant_options=dict(plant_options or {}), path_options=dict(path_options or {}))
        _, self.plant, self.reference = build(self.spec_run)
        self.preview, self.render_mode = preview, render_mode
        self._size = (height, width)
        self._renderer = None
        self.observation_names = ("x1", "x2", "theta0",
                                  *(f"{f}[k+{j}]" for j in range(preview) for f in PREVIEW_FIELDS),
                                  "e1", "e2", "e3")
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(self.observation_names),), dtype=np.float64)
        u1_max, u2_max = motor_limits(self.plant)
        self.action_space = spaces.Box(np.array([-u1_max, -u2_max]), np.array([u1_max, u2_max]), dtype=np.float64)
        # no episode until reset(): None is "not started", as Gymnasium's order checks expect
        self._k: int | None = None
        self._measured, self._true = np.zeros(3), np.zeros(3)

    # -- the episode -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None and hasattr(self.plant, "faults"):
            faults = dataclasses.replace(self.plant.faults, seed=int(seed))
            if faults != self.plant.faults:
                plant_options = {**self.spec_run.plant_options, "faults": faults.as_dict()}
                self.spec_run = dataclasses.replace(self.spec_run, plant_options=plant_options)
                _, self.plant, _ = build(self.spec_run)
                self.close()  # the renderer drew the previous plant's model
        self._k = 0
        start = self.reference.poses[0] + np.asarray(self.spec_run.init_error, dtype=float)
        self._measured, self._true = self.plant.reset(start)
        return self._observation(), {}

    def step(self, action):
        if self._k is None:
            raise gymnasium.error.ResetNeeded("cannot call step() before reset(): reset() starts the episode")
        a = np.asarray(action, dtype=float)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 2 finite numbers (u1 m/s, u2 rad/s), got {action!r}")
        if not self.action_space.contains(a):
            lo, hi = self.action_space.low, self.action_space.high
            raise ValueError(f"action (u1, u2) must be in [{lo[0]:.4g}, {hi[0]:.4g}] m/s x "
                             f"[{lo[1]:.4g}, {hi[1]:.4g}] rad/s (the motors' limits), got ({a[0]}, {a[1]})")
        if self._k > self.reference.last:
            raise gymnasium.error.ResetNeeded("the episode is over: call reset()")
        k = self._k
        try:
            row, hold = step(k, Action(float(a[0]), float(a[1]), {}), (), self.plant, self.reference,
                             self._measured, self._true)
        except PlantFailure as exc:
            return self._observation(), 0.0, True, False, {"failure": f"sample {k}: {exc}"}
        self._measured, self._true = hold.measured, hold.true
        self._k = k + 1
        obs = self._observation()
        e1, e2 = obs[-3], obs[-2]
        ref = self.reference.poses[min(self._k, len(self.reference.poses) - 1)]
        info = {"row": row, "position_error_true": float(np.hypot(*(hold.true[:2] - ref[:2])))}
        return obs, -float(e1 * e1 + e2 * e2), False, self._k > self.reference.last, info

    def _observation(self) -> np.ndarray:
        ref = self.reference
        last = len(ref.poses) - 1
        preview = []
        for j in range(self.preview):
            i = min(self._k + j, last)
            preview.extend([*ref.poses[i], *ref.inputs[min(i, len(ref.inputs) - 1)]])
        error = self._measured - ref.poses[min(self._k, last)]
        return np.array([*self._measured, *preview, *error], dtype=np.float64)

    # -- rendering -------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            if hasattr(self.plant, "physics"):
                self._physics = self.plant.physics
            else:  # the kinematic plant: the nominal robot placed at its pose
                from dwmr.plants.prototype.model import ModelParams
                from dwmr.plants.prototype.physics import RobotPhysics

                self._physics = RobotPhysics(ModelParams())
            m = self._physics.model
            try:
                self._renderer = mujoco.Renderer(m, *self._size)
            except mujoco.FatalError as exc:  # MuJoCo chose its OpenGL backend when first imported
                raise RuntimeError(f"cannot render offscreen ({exc}): without a display, set MUJOCO_GL=egl "
                                   "before mujoco is first imported (dwmr.gym does, if imported first)") from None
        if not hasattr(self.plant, "physics"):
            self._physics.place(*self._true)
        self._renderer.update_scene(self._physics.data, camera=TRACK_CAMERA)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def motor_limits(plant) -> tuple[float, float]:
    """(u1_max m/s, u2_max rad/s): each alone at the wheels' no-load speed (the simulated motors
    at the battery voltage; the prototype's for a plant without motors), with the controller's r, l."""
    from dwmr.plants.prototype.inner_loop import InnerLoopParams
    from dwmr.plants.prototype.motor import steady_speed

    loop = getattr(plant, "loop", InnerLoopParams())
    motor = plant.params.motor if hasattr(plant, "params") else loop.motor
    w_max = steady_speed(motor.v_max, motor)
    return loop.wheel_radius * w_max, loop.wheel_radius * w_max / loop.half_axle


gymnasium.register(id=ENV_ID, entry_point="dwmr.gym:TrackingEnv")
