"""dwmr/Tracking-v0: the Gymnasium environment steps dwmr's own loop on the same plant and reference."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the optional extra dwmr[gym]")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import dwmr.gym  # noqa: E402,F401  (registers the environment)
from dwmr.plants.prototype.motor import MotorParams, steady_speed  # noqa: E402
from dwmr.runs.spec import RunSpec, build, simulate  # noqa: E402

ENCODER_FAULTS = {"faults": {"encoder_noise_counts": 2.0, "missed_count_prob": 0.01, "seed": 0}}


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["mujoco", "kinematic"])
def test_gymnasium_checker_passes(plant):
    """check_env raises on every failed check; its only remarks are advice this environment
    declines on purpose: an action Box in the paper's units (u1 m/s, u2 rad/s), not normalised to
    [-1, 1], and an unbounded observation Box (a pose on an open floor, a heading never wrapped)."""
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant=plant, T=0.5, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as remarks:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()
    advice = ("recommend using a symmetric and normalized space", "observation space minimum value is -infinity",
              "observation space maximum value is infinity")
    others = {str(w.message) for w in remarks if not any(a in str(w.message) for a in advice)}
    assert not others


def _drive(env, controller):
    """Run the episode with `controller`'s actions on the observed pose; the rows and rewards."""
    obs, _ = env.reset(seed=env.unwrapped.spec_run.plant_options.get("faults", {}).get("seed"))
    rows, rewards, done = [], [], False
    while not done:
        k = len(rows)
        if k == 0:
            controller.reset(env.unwrapped.reference, obs[:3])
        a = controller.act(k, obs[:3])
        obs, reward, terminated, truncated, info = env.step(np.array([a.u1, a.u2]))
        rows.append(info["row"])
        rewards.append(reward)
        done = terminated or truncated
    return rows, rewards, terminated


@pytest.mark.parametrize("plant, options", [("mujoco", {}), ("mujoco", ENCODER_FAULTS), ("kinematic", {})])
def test_the_exact_design_through_the_env_is_dwmr_run(plant, options):
    """The exact design's actions through the environment give `dwmr run`'s errors bit for bit:
    the same plant, reference and loop step; the reward is minus the next sample's squared
    position error, and the episode ends where the run does."""
    spec = RunSpec(path="circle", plant=plant, T=0.5, plant_options=options)
    log = simulate(spec)
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant=plant, T=0.5, plant_options=options)
    controller, _, _ = build(spec)
    rows, rewards, terminated = _drive(env, controller)
    s = log.signals
    assert not terminated and len(rows) == log.samples == len(s["e1"])
    for col in ("e1", "e2", "e3", "x1_true", "x2_true", "theta0_true", "u1", "u2"):
        np.testing.assert_array_equal([r[col] for r in rows], s[col], err_msg=col)
    np.testing.assert_array_equal(rewards[:-1], -(s["e1"][1:] ** 2 + s["e2"][1:] ** 2))


def test_reset_seed_seeds_the_faults():
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant="mujoco", T=0.5, plant_options=ENCODER_FAULTS)

    def observations(seed):
        obs = [env.reset(seed=seed)[0]]
        for _ in range(4):
            obs.append(env.step(np.array([0.2, 0.3]))[0])
        return np.array(obs)

    a, b, c = observations(3), observations(3), observations(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert env.unwrapped.plant.faults.seed == 4
    # the same as a plant built with that seed
    seeded = gymnasium.make("dwmr/Tracking-v0", path="circle", plant="mujoco", T=0.5,
                            plant_options={"faults": {**ENCODER_FAULTS["faults"], "seed": 3}})
    first = seeded.reset()[0]
    np.testing.assert_array_equal(np.array([first, *[seeded.step(np.array([0.2, 0.3]))[0] for _ in range(4)]]), a)


def test_actions_are_bounded_by_the_motors():
    """u1_max = r w_max, u2_max = r w_max / l with w_max the no-load wheel speed at 12 V after the
    gearbox's Coulomb friction: (0.1 x 12 - 0.06) / (0.048 + 0.002) = 22.8 rad/s (models/README.md)."""
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant="mujoco", T=0.5)
    w_max = steady_speed(12.0, MotorParams())
    assert w_max == pytest.approx(22.8, abs=1e-12)
    np.testing.assert_allclose(env.action_space.high, [0.065 * w_max, 0.065 * w_max / 0.144], rtol=1e-15)
    np.testing.assert_array_equal(env.action_space.low, -env.action_space.high)
    env.reset()
    with pytest.raises(ValueError, match=r"action \(u1, u2\) must be in \[-1\.482, 1\.482\] m/s"):
        env.step(np.array([1.5, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    # at the limit the wheels run at full voltage: the motors cannot do more
    env.reset()
    sat = [env.step(env.action_space.high * [1, 0])[-1]["row"]["sat"] for _ in range(2)]
    assert sat[-1] == 1.0


def test_render_shows_the_robot():
    env = gymnasium.make("dwmr/Tracking-v0", path="circle", plant="mujoco", T=0.5, render_mode="rgb_array",
                         width=160, height=120)
    env.reset()
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    # the camera tracks the chassis: the robot is at the centre, the floor moves under it
    centre = first[40:80, 50:110].reshape(-1, 3).astype(float)
    assert centre.std(axis=0).max() > 10  # not a blank patch of floor or sky
    for _ in range(3):
        env.step(np.array([0.3, 0.0]))
    assert not np.array_equal(env.render(), first)
    env.close()
