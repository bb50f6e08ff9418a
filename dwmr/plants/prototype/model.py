"""Loading the prototype's MJCF and applying variations to it.

The XML files in models/ (installed as the package data `dwmr.models`) hold the nominal robot;
its geometry is read from there once (`dwmr.model.geometry.NOMINAL`), never restated. A variation (wheel radius or axle length of the
simulated robot, friction, payload, motor constants) is a `ModelParams`; `build_mjcf` loads the
scene with dm_control.mjcf and edits the loaded element tree, `compile_model` turns it into a raw
`mujoco.MjModel` for the hot loop. XML copies are never edited.
"""
from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import mujoco  # dm_control and mujoco pick an OpenGL backend on import: dwmr/__init__.py sets MUJOCO_GL

from dwmr.plants.prototype.friction import FRICTION_SOLIMP, MUJOCO_DEFAULT_SOLIMP
from dwmr.plants.prototype.motor import MotorParams, scaled_friction
from dwmr.model.geometry import NOMINAL, ROBOT_XML
from dwmr.validation import in_range, positive_value

if TYPE_CHECKING:
    from dm_control import mjcf

MODELS_DIR = ROBOT_XML.parent
SCENE_XML = MODELS_DIR / "scene.xml"

# As written in models/dwmr.xml (the paper's geometry, Section 5.1).
NOMINAL_WHEEL_RADIUS = NOMINAL.wheel_radius
NOMINAL_WHEEL_SEPARATION = NOMINAL.wheel_separation
CASTOR_RADIUS = NOMINAL.castor_radius


def check_payload(mass: float, pos) -> tuple[float, float, float]:
    """The payload knobs' one check (ModelParams' and a payload fault's): mass in [0, 20] kg, its
    centre 3 coordinates in the chassis frame, each in [-0.5, 0.5] m. Returns pos as floats."""
    in_range("payload_mass", mass, 0.0, 20.0, "kg")
    if isinstance(pos, (str, bytes)) or not hasattr(pos, "__len__") or len(pos) != 3:
        raise ValueError(f"payload_pos must be 3 finite coordinates in m, got {pos!r}")
    for c in pos:
        in_range("payload_pos", c, -0.5, 0.5, "m (each coordinate, chassis frame)")
    return tuple(float(c) for c in pos)


def check_floor_friction(mu: float) -> None:
    """The floor friction knob's one check (ModelParams' and a fault's): (0, 2]."""
    in_range("floor_friction", mu, 0.0, 2.0, "(coefficient)", lo_open=True)


@dataclass(frozen=True)
class ModelParams:
    """The simulated robot. Defaults reproduce models/dwmr.xml exactly (tested).

    wheel_radius, wheel_separation: of the simulated robot; the controller keeps the nominal ones,
        so changing these makes a model mismatch.
    wheel_radius_right, wheel_radius_left: per-wheel radii of the simulated robot, m; None (the
        default) is `wheel_radius`. With unequal radii each wheel's hinge sits at its own radius
        above the floor and the chassis frame at their mean, so the chassis stays level.
    chassis_mass: the aluminium shell (the rest: battery 2.3, motors 2 x 0.35, electronics 0.5,
        wheels 2 x 0.25, castors 2 x 0.1 kg).
    payload_mass, payload_pos: an extra 0.1 m box fixed to the chassis (body frame, m);
        `check_payload`'s ranges. A run's faults may set them instead (Faults: a change of these).
    floor_friction: sliding friction coefficient of the wheel/floor contacts, (0, 2].
    motor: the simulated motors (constants and gearbox friction: Coulomb, breakaway, Stribeck
        speed, viscous); each wheel's friction follows its own speed.
    friction_scale_right, friction_scale_left: each gearbox's friction (Coulomb, breakaway and
        viscous levels) as a multiple of `motor`'s, [0, 5]; 1 (the default): both gearboxes as
        `motor` says. Two gearboxes of one type differ; the controller's feed-forward does not
        know by how much (it uses `InnerLoopParams.motor` for both).
    timestep: physics timestep, s.
    """

    wheel_radius: float = NOMINAL_WHEEL_RADIUS
    wheel_separation: float = NOMINAL_WHEEL_SEPARATION
    wheel_radius_right: float | None = None
    wheel_radius_left: float | None = None
    chassis_mass: float = 4.0
    payload_mass: float = 0.0
    payload_pos: tuple[float, float, float] = (0.10, 0.0, 0.17)
    floor_friction: float = 1.0
    motor: MotorParams = field(default_factory=MotorParams)
    friction_scale_right: float = 1.0
    friction_scale_left: float = 1.0
    timestep: float = 0.001

    def __post_init__(self) -> None:
        positive_value("wheel_radius", self.wheel_radius, "m")
        if not self.wheel_radius <= 0.5:
            raise ValueError(f"wheel_radius must be in (0, 0.5] m, got {self.wheel_radius}")
        for name in ("wheel_radius_right", "wheel_radius_left"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and 0 < v <= 0.5):
                raise ValueError(f"{name} must be None or in (0, 0.5] m, got {v}")
        positive_value("wheel_separation", self.wheel_separation, "m")
        if not self.wheel_separation <= 2.0:
            raise ValueError(f"wheel_separation must be in (0, 2] m, got {self.wheel_separation}")
        positive_value("chassis_mass", self.chassis_mass, "kg")
        object.__setattr__(self, "payload_pos", check_payload(self.payload_mass, self.payload_pos))
        check_floor_friction(self.floor_friction)
        if not isinstance(self.motor, MotorParams):
            raise ValueError(f"motor must be a MotorParams, got {type(self.motor).__name__}")
        for name in ("friction_scale_right", "friction_scale_left"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, numbers.Real) and 0 <= v <= 5):
                raise ValueError(f"{name} must be in [0, 5] (a multiple of motor's friction), got {v!r}")
        positive_value("timestep", self.timestep, "s")
        if not self.timestep <= 0.01:
            raise ValueError(f"timestep must be in (0, 0.01] s, got {self.timestep}")

    @property
    def radii(self) -> tuple[float, float]:
        """(right, left) wheel radii of the simulated robot, m."""
        r = self.wheel_radius
        return (r if self.wheel_radius_right is None else float(self.wheel_radius_right),
                r if self.wheel_radius_left is None else float(self.wheel_radius_left))

    @property
    def wheel_motors(self) -> tuple[MotorParams, MotorParams]:
        """(right, left) motors with each gearbox's friction scaled (`scaled_friction`)."""
        return (scaled_friction(self.motor, self.friction_scale_right),
                scaled_friction(self.motor, self.friction_scale_left))

    def as_dict(self) -> dict:
        d = asdict(self)
        d["payload_pos"] = list(self.payload_pos)
        return d


def build_mjcf(params: ModelParams = ModelParams()) -> mjcf.RootElement:
    """The scene as a dm_control.mjcf tree with `params` applied to the robot."""
    from dm_control import mjcf  # imported by the robots that need a tree: a nominal one is the XML itself

    root = mjcf.from_path(str(SCENE_XML))
    p = params
    r_right, r_left = p.radii
    # the chassis frame (axle centre) at the mean radius; (r + r) / 2 == r exactly, so equal
    # radii give the nominal tree
    r = 0.5 * (r_right + r_left)
    root.option.timestep = p.timestep

    chassis = root.find("body", "chassis")
    chassis.pos = [0.0, 0.0, r]
    half = 0.5 * p.wheel_separation
    for side, sign, r_side in (("left", 1.0, r_left), ("right", -1.0, r_right)):
        wheel = root.find("body", f"{side}_wheel_link")
        wheel.pos = [0.0, sign * half, r_side - r]
        col = root.find("geom", f"{side}_wheel_collision")
        width2 = col.size[1]
        col.size = [r_side, width2, r_side]
        col.friction = [p.floor_friction, 0.005, 0.0001]
        vis = root.find("geom", f"{side}_wheel_visual")
        vis.size = [r_side, width2]
        # castors keep their bottom on the floor whatever the wheel radius
        castor = root.find("body", f"{side}_castor")
        castor.pos = [castor.pos[0], castor.pos[1], CASTOR_RADIUS - r]

    root.find("geom", "chassis_shell").mass = p.chassis_mass
    root.find("geom", "floor").friction = [p.floor_friction, 0.005, 0.0001]

    m = p.motor
    jdef = root.default.find("default", "dwmr").joint
    jdef.damping = m.viscous
    jdef.frictionloss = m.coulomb  # the kinetic level; the plant writes F(omega) per tick
    jdef.solimpfriction = list(FRICTION_SOLIMP if m.sticks else MUJOCO_DEFAULT_SOLIMP)
    jdef.armature = m.armature
    for side, wheel in zip(("right", "left"), p.wheel_motors):
        if wheel is not m:  # a gearbox unlike its twin: its joint's own levels over the class's
            joint = root.find("joint", f"{side}_wheel")
            joint.damping = wheel.viscous
            joint.frictionloss = wheel.coulomb
    gdef = root.default.find("default", "dwmr").general
    gdef.gear = [m.gear]
    gdef.gainprm = [m.gainprm]
    gdef.biasprm = [0.0, 0.0, m.biasprm2]
    gdef.ctrlrange = [-m.v_max, m.v_max]

    if p.payload_mass > 0:
        body = chassis.add("body", name="payload", pos=list(p.payload_pos))
        body.add("geom", name="payload_box", type="box", size=[0.05, 0.05, 0.05],
                 mass=p.payload_mass, contype=0, conaffinity=0, group=1,
                 rgba=[0.8, 0.4, 0.1, 1])

    key = root.find("key", "home")
    qpos = list(key.qpos)
    qpos[2] = r
    key.qpos = qpos
    return root


def compile_model(params: ModelParams = ModelParams()) -> mujoco.MjModel:
    """A raw MjModel of the scene with `params` applied (for stepping with plain mujoco)."""
    root = build_mjcf(params)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


def load_scene() -> mujoco.MjModel:
    """The nominal scene straight from XML, without dm_control."""
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))
