"""Faults and uncertainty of the MuJoCo plant: one frozen, validated, seeded option of a run.

`Faults()` (every default) is the nominal plant, bit for bit. Each field is one fault:

sensing (random, drawn from `seed`)
    encoder_noise_counts: std of Gaussian noise added to each encoder reading before
        quantisation, in counts: reading = floor(motor angle * counts/rad + n), n ~ N(0, s^2).
        Reading noise: it does not accumulate. [0, 50] counts.
    missed_count_prob: probability that each count of the true (quantised) motion is missed;
        a missed count is lost for good (the reading is offset by one for the rest of the run),
        so odometry falls short by about this fraction of the distance. [0, 0.5].
model mismatch (simulated robot / the nominal the controller uses)
    radius_right_scale, radius_left_scale: each wheel's radius, [0.9, 1.1].
    axle_scale: wheel separation, [0.9, 1.1].
    The scales multiply the ModelParams' values (by default those are the controller's nominal).
contact
    floor_friction: sliding friction of the wheel/floor contact; None: the ModelParams' (a change
        of ModelParams.floor_friction, checked by its one check).
    slip_patch: (x, y, half_size_x, half_size_y, friction) in m, m, m, m, (coefficient), or None:
        a box whose top is SLIP_PATCH_BUMP (0.5 mm) above the floor, centred at (x, y), aligned
        with the world axes. Its `priority` (2) is above the wheels' (0), so the wheel/patch
        contact takes the patch's friction (and condim, solref, solimp, copied from the wheels);
        only the wheels collide with it (contype/conaffinity bit 2), so castors and the chassis
        pass through it and stay on the floor. friction (0, 2], half sizes (0, 100] m.
    castor_friction: sliding friction of the two castor balls, [0, 2]; 0 is the nominal
        frictionless ball (condim 1). > 0 makes them condim 3 with this friction; their priority
        (1, above the floor's) keeps it theirs. The balls do not roll: this is sliding drag.
gearbox friction (models/README.md: the friction model and its default values)
    stiction_ratio: breakaway / Coulomb friction of the simulated gearboxes, [1, 5]; None: the
        ModelParams' (1.5). 1 is a Coulomb-only joint, as the model was before stiction.
    compensation_ratio: the inner loop's feed-forward Coulomb and viscous levels as a fraction
        of the simulated gearboxes' true ones, [0, 2]; None: the InnerLoopParams' own identified
        values (0.8 of the nominal). 1 is exact compensation, 0 none, > 1 over-compensation.
    gearbox_spread: two gearboxes unlike: the right one's Coulomb, breakaway and viscous levels
        x (1 + s), the left one's x (1 - s) (multiplying ModelParams.friction_scale_right /
        _left), [0, 0.9]; 0: alike. The feed-forward keeps one identified value for both.
    IDEALISED_FRICTION (both 1) is the friction of the model before stiction: it reproduces
    that model's numbers bit for bit (tested).
load
    payload_mass: kg, 0: none; payload_pos: its centre in the chassis frame, m; None: the
        ModelParams' (the centre-of-mass shift). A change of ModelParams' payload, the same
        0.1 m box, with its ranges (model.check_payload); give it in one of the two places.
actuation
    delay_s: the new wheel-speed setpoints (and feed-forward) take effect this long after the
        sample instant; until then the previous sample's act. A multiple of the physics timestep
        and <= T (checked by the plant), [0, 1] s.
    battery_start_v, battery_end_v, battery_sag_s: battery voltage falling linearly from start to
        end over battery_sag_s seconds from the run's start (reset), then constant. The PID's
        command is a PWM duty of the nominal 12 V (the controller's motor.v_max): applied voltage
        = command * V_batt / 12, so saturation is at V_batt. Voltages in [6, 14] V, sag time
        (0, 1e6] s.
seed: int >= 0, for every random fault (one numpy Generator stream per fault, reseeded at reset).
"""
from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from dwmr.plants.prototype.inner_loop import InnerLoopParams
from dwmr.plants.prototype.model import ModelParams, check_floor_friction, check_payload
from dwmr.validation import in_range

NOMINAL_BATTERY_V = 12.0
SLIP_PATCH_BUMP = 0.0005  # m: top of the slip patch above the floor (the bump a wheel climbs)
SLIP_PATCH_DEPTH = 0.02  # m: the patch box's full height (mostly under the floor)
SLIP_PATCH_PRIORITY = 2  # above the wheels (0) and castors (1)
SLIP_PATCH_BIT = 2  # contype bit only the wheels' conaffinity shares
# the friction of the model before stiction: Coulomb-only joints, exact compensation
IDEALISED_FRICTION = {"stiction_ratio": 1.0, "compensation_ratio": 1.0}


@dataclass(frozen=True)
class Faults:
    """Faults of one run; see the module docstring for units, ranges and implementation."""

    encoder_noise_counts: float = 0.0
    missed_count_prob: float = 0.0
    radius_right_scale: float = 1.0
    radius_left_scale: float = 1.0
    axle_scale: float = 1.0
    floor_friction: float | None = None
    slip_patch: tuple[float, float, float, float, float] | None = None
    castor_friction: float = 0.0
    stiction_ratio: float | None = None
    compensation_ratio: float | None = None
    gearbox_spread: float = 0.0
    payload_mass: float = 0.0
    payload_pos: tuple[float, float, float] | None = None
    delay_s: float = 0.0
    battery_start_v: float = NOMINAL_BATTERY_V
    battery_end_v: float = NOMINAL_BATTERY_V
    battery_sag_s: float = 60.0
    seed: int = 0

    def __post_init__(self) -> None:
        in_range("encoder_noise_counts", self.encoder_noise_counts, 0.0, 50.0, "counts")
        in_range("missed_count_prob", self.missed_count_prob, 0.0, 0.5, "(probability)")
        for name in ("radius_right_scale", "radius_left_scale", "axle_scale"):
            in_range(name, getattr(self, name), 0.9, 1.1, "(simulated / nominal)")
        if self.floor_friction is not None:
            check_floor_friction(self.floor_friction)
        if self.slip_patch is not None:
            sp = self.slip_patch
            if isinstance(sp, (str, bytes)) or not hasattr(sp, "__len__") or len(sp) != 5:
                raise ValueError("slip_patch must be None or (x, y, half_size_x, half_size_y, "
                                 f"friction), got {sp!r}")
            for i, part in enumerate(("x", "y")):
                in_range(f"slip_patch {part}", sp[i], -1e4, 1e4, "m")
            for i, part in ((2, "half_size_x"), (3, "half_size_y")):
                in_range(f"slip_patch {part}", sp[i], 0.0, 100.0, "m", lo_open=True)
            in_range("slip_patch friction", sp[4], 0.0, 2.0, "(coefficient)", lo_open=True)
            object.__setattr__(self, "slip_patch", tuple(float(v) for v in sp))
        in_range("castor_friction", self.castor_friction, 0.0, 2.0, "(coefficient)")
        if self.stiction_ratio is not None:
            in_range("stiction_ratio", self.stiction_ratio, 1.0, 5.0, "(breakaway / Coulomb) or None")
        if self.compensation_ratio is not None:
            in_range("compensation_ratio", self.compensation_ratio, 0.0, 2.0, "(identified / true) or None")
        in_range("gearbox_spread", self.gearbox_spread, 0.0, 0.9, "(right x (1 + s), left x (1 - s))")
        pos = check_payload(self.payload_mass, (0.0, 0.0, 0.0) if self.payload_pos is None else self.payload_pos)
        if self.payload_pos is not None:
            object.__setattr__(self, "payload_pos", pos)
        in_range("delay_s", self.delay_s, 0.0, 1.0, "s (a multiple of the timestep, <= T)")
        in_range("battery_start_v", self.battery_start_v, 6.0, 14.0, "V")
        in_range("battery_end_v", self.battery_end_v, 6.0, 14.0, "V")
        in_range("battery_sag_s", self.battery_sag_s, 0.0, 1e6, "s", lo_open=True)
        if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))  # np.int64(3) is 3

    # -- what is on ---------------------------------------------------------------------------
    @property
    def encoder_faulty(self) -> bool:
        return self.encoder_noise_counts > 0 or self.missed_count_prob > 0

    @property
    def battery_faulty(self) -> bool:
        return self.battery_start_v != NOMINAL_BATTERY_V or self.battery_end_v != NOMINAL_BATTERY_V

    def battery_v(self, t: float) -> float:
        """Battery voltage at time t from the run's start, V."""
        a = min(max(t / self.battery_sag_s, 0.0), 1.0)
        return self.battery_start_v + (self.battery_end_v - self.battery_start_v) * a

    # -- serialisation ------------------------------------------------------------------------
    def as_dict(self) -> dict:
        d = asdict(self)
        d["payload_pos"] = None if self.payload_pos is None else list(self.payload_pos)
        d["slip_patch"] = None if self.slip_patch is None else list(self.slip_patch)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Faults:
        if not isinstance(d, dict):
            raise ValueError(f"faults must be a mapping of field names, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown Faults field(s) {', '.join(map(str, unknown))}; "
                             f"known: {', '.join(sorted(known))}")
        kw = dict(d)
        for k in ("slip_patch", "payload_pos"):
            if isinstance(kw.get(k), list):
                kw[k] = tuple(kw[k])
        return cls(**kw)

    # -- applying to the model ----------------------------------------------------------------
    def model_params(self, params: ModelParams) -> ModelParams:
        """The simulated robot: `params` with the geometry, friction and payload faults applied.
        Zero-level faults return `params` itself."""
        kw: dict[str, Any] = {}
        r_right, r_left = params.radii
        if self.radius_right_scale != 1.0:
            kw["wheel_radius_right"] = r_right * self.radius_right_scale
        if self.radius_left_scale != 1.0:
            kw["wheel_radius_left"] = r_left * self.radius_left_scale
        if self.axle_scale != 1.0:
            kw["wheel_separation"] = params.wheel_separation * self.axle_scale
        if self.floor_friction is not None:
            kw["floor_friction"] = self.floor_friction
        if self.stiction_ratio is not None:
            kw["motor"] = replace(params.motor, static=self.stiction_ratio * params.motor.coulomb)
        if self.gearbox_spread != 0.0:
            kw["friction_scale_right"] = params.friction_scale_right * (1.0 + self.gearbox_spread)
            kw["friction_scale_left"] = params.friction_scale_left * (1.0 - self.gearbox_spread)
        if self.payload_mass > 0:
            if params.payload_mass > 0:
                raise ValueError("payload_mass is given both in ModelParams and in Faults: use one")
            kw["payload_mass"] = self.payload_mass
        if self.payload_pos is not None:
            kw["payload_pos"] = self.payload_pos
        return replace(params, **kw) if kw else params

    def loop_params(self, loop: InnerLoopParams, params: ModelParams) -> InnerLoopParams:
        """The inner loop with the compensation fault applied against the simulated robot
        `params` (its true friction); `loop` itself when the fault is off."""
        if self.compensation_ratio is None:
            return loop
        return replace(loop, motor=replace(
            loop.motor, coulomb=self.compensation_ratio * params.motor.coulomb,
            viscous=self.compensation_ratio * params.motor.viscous, static=None))

    @property
    def scene(self) -> Faults:
        """The faults that edit the scene tree (edit_mjcf), all others at their zero level."""
        return Faults(castor_friction=self.castor_friction, slip_patch=self.slip_patch)

    def edit_mjcf(self, root) -> None:
        """Castor friction and the slip patch on a dm_control.mjcf scene tree (in place).
        Zero-level faults leave the tree untouched."""
        if self.castor_friction > 0:
            for side in ("left", "right"):
                g = root.find("geom", f"{side}_castor_ball")
                g.condim = 3
                g.friction = [self.castor_friction, 0.005, 0.0001]
        if self.slip_patch is not None:
            x, y, hx, hy, mu = self.slip_patch
            wheel = root.find("geom", "right_wheel_collision")
            wdef = wheel.dclass
            solref = list(wdef.geom.solref) if wdef.geom.solref is not None else [0.005, 1]
            solimp = list(wdef.geom.solimp) if wdef.geom.solimp is not None else [0.95, 0.99, 0.001]
            hz = 0.5 * SLIP_PATCH_DEPTH
            root.worldbody.add(
                "geom", name="slip_patch", type="box", pos=[x, y, SLIP_PATCH_BUMP - hz],
                size=[hx, hy, hz], contype=SLIP_PATCH_BIT, conaffinity=0,
                priority=SLIP_PATCH_PRIORITY, condim=3, friction=[mu, 0.005, 0.0001],
                solref=solref, solimp=solimp, rgba=[0.9, 0.8, 0.3, 0.6])
            for side in ("left", "right"):
                g = root.find("geom", f"{side}_wheel_collision")
                g.conaffinity = 1 | SLIP_PATCH_BIT

    def describe_patch(self) -> dict | None:
        """The slip patch for recordings: rectangle (world frame, m), friction, bump height."""
        if self.slip_patch is None:
            return None
        x, y, hx, hy, mu = self.slip_patch
        return {"x_min": x - hx, "x_max": x + hx, "y_min": y - hy, "y_max": y + hy,
                "centre": [x, y], "half_size": [hx, hy], "friction": mu,
                "bump_m": SLIP_PATCH_BUMP}
