"""MujocoPlant.from_options: the MuJoCo plant from typed option groups (model, inner_loop, faults)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.model import ModelParams
from dwmr.plants.prototype.motor import MotorParams
from dwmr.plants.prototype.plant import MujocoPlant


def _drive(plant: MujocoPlant) -> list:
    plant.reset(np.zeros(3))
    return [plant.hold(0.2, 0.4) for _ in range(3)]


def _same(a, b) -> None:
    for ha, hb in zip(_drive(a), _drive(b)):
        np.testing.assert_array_equal(ha.measured, hb.measured)
        np.testing.assert_array_equal(ha.trace, hb.trace)


def test_no_options_is_the_nominal_plant_bit_for_bit():
    plant = MujocoPlant.from_options(0.5)
    assert (plant.params, plant.loop, plant.faults) == (ModelParams(), InnerLoopParams(), Faults())
    _same(plant, MujocoPlant(0.5))


def test_groups_reach_their_dataclasses():
    plant = MujocoPlant.from_options(
        0.5,
        model={"wheel_radius": 0.07, "chassis_mass": 5, "motor": {"gear": 25, "coulomb": 0.05}},
        inner_loop={"kp": 20, "speed_window": 10},
        faults={"encoder_noise_counts": 1, "seed": 4, "payload_pos": [0.0, 0.0, 0.1], "payload_mass": 1.0},
    )
    assert plant.params.wheel_radius == 0.07 and plant.params.chassis_mass == 5.0
    assert plant.params.motor == MotorParams(gear=25.0, coulomb=0.05)
    assert (plant.loop.kp, plant.loop.speed_window) == (20.0, 10)
    assert plant.faults == Faults(encoder_noise_counts=1.0, seed=4, payload_pos=(0.0, 0.0, 0.1), payload_mass=1.0)


def test_the_controller_knows_the_robot_unless_told_otherwise():
    """A changed robot is not a model mismatch by default: the inner loop's r, l and motor are the
    model's; given explicitly, the inner loop's values stand (a deliberate mismatch)."""
    own = MujocoPlant.from_options(0.5, model={"wheel_radius": 0.08, "wheel_separation": 0.4, "motor": {"gear": 20}})
    assert (own.loop.wheel_radius, own.loop.half_axle, own.loop.motor.gear) == (0.08, 0.2, 20.0)
    # and so it goes as far as commanded (0.2 m/s for 2 s, then at rest while the PID's integrator
    # repays the start-up lag, to 1 %), and its odometry agrees with the truth to the contact's
    # rolling-radius effect (0.067 % of the distance, models/README.md; bound 0.2 %), where a
    # 0.065 m nominal radius on these 0.08 m wheels would be 23 % off
    own.reset(np.zeros(3))
    for u1 in (0.2, 0.2, 0.2, 0.2, 0.0, 0.0):
        h = own.hold(u1, 0.0)
    assert h.true[0] == pytest.approx(4 * 0.5 * 0.2, rel=0.01)
    assert abs(h.measured[0] - h.true[0]) < 2e-3 * h.true[0]
    mismatch = MujocoPlant.from_options(0.5, model={"wheel_radius": 0.08}, inner_loop={"wheel_radius": 0.065})
    assert mismatch.loop.wheel_radius == 0.065 and mismatch.loop.half_axle == 0.144


def test_describe_round_trips_through_json():
    plant = MujocoPlant.from_options(0.5, model={"wheel_radius": 0.07, "payload_mass": 1.0},
                                     inner_loop={"integral_band": math.inf, "ki": 300})
    d = json.loads(json.dumps(plant.describe()))
    again = MujocoPlant.from_options(0.5, model=d["model"], inner_loop=d["inner_loop"], faults=d["faults"])
    assert (again.params, again.loop, again.faults) == (plant.params, plant.loop, plant.faults)


@pytest.mark.parametrize("options, message", [
    ({"model": {"wheel_radious": 0.07}}, "--plant-option model has no field 'wheel_radious' (its fields: wheel_radius, "),
    ({"model": {"wheel_radius": "big"}}, "--plant-option model.wheel_radius must be a number, got 'big'"),
    ({"model": {"wheel_radius": True}}, "--plant-option model.wheel_radius must be a number, got True"),
    ({"model": {"wheel_radius": 0.9}}, "--plant-option model: wheel_radius must be in (0, 0.5] m, got 0.9"),
    ({"model": {"motor": {"gearing": 2}}}, "--plant-option model.motor has no field 'gearing'"),
    ({"model": {"motor": {"gear": -1}}}, "--plant-option model.motor: motor gear must be a finite value > 0"),
    ({"model": {"motor": 3}}, "--plant-option model.motor must be a table of MotorParams fields, got int 3"),
    ({"model": {"payload_pos": [0.1, 0.2]}}, "--plant-option model: payload_pos must be 3 finite coordinates in m"),
    ({"model": {"timestep": float("nan")}}, "--plant-option model: timestep must be a finite value > 0 s, got nan"),
    ({"inner_loop": {"speed_window": 2.5}}, "--plant-option inner_loop: speed_window must be an integer in [1, 1000] ticks, got 2.5"),
    ({"inner_loop": {"friction_compensation": 1}}, "--plant-option inner_loop.friction_compensation must be true or false, got 1"),
    ({"inner_loop": {"counts_per_rev": 0}}, "--plant-option inner_loop: counts_per_rev must be an integer >= 1"),
    ({"faults": {"delay_s": 2.0}}, "--fault / --plant-option faults: delay_s must be in [0.0, 1.0] s"),
    ({"faults": {"seed": "x"}}, "--fault / --plant-option faults.seed must be a number, got 'x'"),
    ({"faults": {"slip_patch": [1, 2, 3]}}, "--fault / --plant-option faults: slip_patch must be None or (x, y, half_size_x"),
    ({"faults": {"noise": 1}}, "--fault / --plant-option faults has no field 'noise'"),
    ({"faults": [1, 2]}, "--fault / --plant-option faults must be a table of Faults fields, got list [1, 2]"),
])
def test_bad_options_are_one_line_errors_naming_the_field(options, message):
    with pytest.raises(ValueError) as exc:
        MujocoPlant.from_options(0.5, **options)
    text = str(exc.value)
    assert "\n" not in text
    assert text.startswith(message), text


def test_numpy_numbers_are_numbers():
    plant = MujocoPlant.from_options(0.5, model={"wheel_radius": np.float64(0.07)},
                                     inner_loop={"speed_window": np.int64(8)}, faults={"seed": np.int32(3)})
    assert type(plant.params.wheel_radius) is float and type(plant.loop.speed_window) is int
    assert type(plant.faults.seed) is int and plant.faults.seed == 3
