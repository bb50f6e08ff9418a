"""The robot's geometry, read from its one source: the MJCF (models/dwmr.xml).

`NOMINAL` is the robot as the MJCF writes it: wheel radius, separation and width, the chassis
shell's size and placement (its centre 0.12 m ahead of the axle), the castors. The simulated
robot's defaults (`ModelParams`) and the controller's nominal r and l (`InnerLoopParams`) are
taken from it, and the figures and the recording draw `of_run(config)`: the nominal robot with the
wheel radii and separation of the run's simulated robot, so a changed radius or axle is drawn as
it was simulated. Read with the standard library's XML parser: nothing here imports MuJoCo.

The body frame has its origin at the middle of the driving axle, x forward (towards the
castors), y to the left, z up: the frame of the pose (x1, x2, theta0).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from importlib.resources import files
from pathlib import Path

import numpy as np

ROBOT_XML = Path(str(files("dwmr.models"))) / "dwmr.xml"

# Every 7 s, as in Fig. 5.
SNAPSHOT_PERIOD = 7.0


@dataclass(frozen=True)
class RobotGeometry:
    """Sizes and placements in the body frame, m (wheel radii per side, as simulated).

    chassis_size: full length, width, height of the shell; chassis_centre: its centre (x, z),
    z above the axle. castors: (x, y) of each castor ball's centre; castor_radius its radius.
    """

    wheel_radius_right: float
    wheel_radius_left: float
    wheel_separation: float
    wheel_width: float
    chassis_size: tuple[float, float, float]
    chassis_centre: tuple[float, float]
    castors: tuple[tuple[float, float], ...]
    castor_radius: float

    @property
    def wheel_radius(self) -> float:
        """The mean radius: the axle centre's height above the floor."""
        return 0.5 * (self.wheel_radius_right + self.wheel_radius_left)

    @property
    def half_axle(self) -> float:
        """l: half the wheel separation."""
        return 0.5 * self.wheel_separation

    def with_robot(self, model: dict) -> RobotGeometry:
        """This geometry with the wheels of a simulated robot (a `ModelParams.as_dict()`)."""
        r = float(model.get("wheel_radius", self.wheel_radius))
        right, left = model.get("wheel_radius_right"), model.get("wheel_radius_left")
        return replace(self, wheel_radius_right=r if right is None else float(right),
                       wheel_radius_left=r if left is None else float(left),
                       wheel_separation=float(model.get("wheel_separation", self.wheel_separation)))

    def outline(self) -> list[np.ndarray]:
        """Polylines of the footprint in the body frame: chassis, right and left wheel, castors,
        heading mark (axle centre to the chassis front)."""
        length, width, _ = self.chassis_size
        cx = self.chassis_centre[0]
        chassis = _rectangle(cx, 0.0, length, width)
        wheels = [_rectangle(0.0, -self.half_axle, 2 * self.wheel_radius_right, self.wheel_width),
                  _rectangle(0.0, self.half_axle, 2 * self.wheel_radius_left, self.wheel_width)]
        a = np.linspace(0.0, 2 * np.pi, 17)
        castors = [np.column_stack([x + self.castor_radius * np.cos(a), y + self.castor_radius * np.sin(a)])
                   for x, y in self.castors]
        heading = np.array([[0.0, 0.0], [cx + length / 2, 0.0]])
        return [chassis, *wheels, *castors, heading]

    def outline_at(self, x1: float, x2: float, theta0: float) -> list[np.ndarray]:
        """The footprint polylines placed at pose (x1, x2, theta0) in the floor frame."""
        c, s = np.cos(theta0), np.sin(theta0)
        rot = np.array([[c, -s], [s, c]])
        return [pts @ rot.T + np.array([x1, x2]) for pts in self.outline()]


def _rectangle(cx: float, cy: float, length: float, width: float) -> np.ndarray:
    """Closed outline (5, 2) of an axis-aligned rectangle in the body frame."""
    hx, hy = length / 2, width / 2
    return np.array(
        [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy], [cx - hx, cy - hy]]
    )


def _floats(element: ET.Element, attribute: str) -> list[float]:
    return [float(v) for v in element.get(attribute).split()]


def read_mjcf(path: Path = ROBOT_XML) -> RobotGeometry:
    """The geometry written in the robot's MJCF (named elements of models/dwmr.xml)."""
    root = ET.parse(path).getroot()
    named = {e.get("name"): e for e in root.iter() if e.get("name")}
    radius = {side: _floats(named[f"{side}_wheel_collision"], "size")[0] for side in ("right", "left")}
    half_width = _floats(named["right_wheel_collision"], "size")[1]
    y_left = _floats(named["left_wheel_link"], "pos")[1]
    y_right = _floats(named["right_wheel_link"], "pos")[1]
    shell = named["chassis_shell"]
    hx, hy, hz = _floats(shell, "size")
    sx, _, sz = _floats(shell, "pos")
    castors = tuple(tuple(_floats(named[f"{side}_castor"], "pos")[:2]) for side in ("left", "right"))
    return RobotGeometry(
        wheel_radius_right=radius["right"],
        wheel_radius_left=radius["left"],
        wheel_separation=y_left - y_right,
        wheel_width=2 * half_width,
        chassis_size=(2 * hx, 2 * hy, 2 * hz),
        chassis_centre=(sx, sz),
        castors=castors,
        castor_radius=_floats(named["left_castor_ball"], "size")[0],
    )


NOMINAL = read_mjcf()


def of_run(config: dict) -> RobotGeometry:
    """The robot a run simulated: NOMINAL with the wheels of its plant's model parameters (a run
    config's `plant` part, the MuJoCo plant's describe(), holds them as `model`); NOMINAL for a
    plant without a physical robot."""
    model = (config.get("plant") or {}).get("model")
    return NOMINAL.with_robot(model) if isinstance(model, dict) else NOMINAL


def true_motion(log) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, x1, x2, theta0) of the true motion: the trace when there is one, else the samples."""
    if log.trace is not None and len(log.trace) > 0:
        cols = {name: i for i, name in enumerate(log.trace_columns)}
        tr = np.asarray(log.trace, dtype=float)
        return tr[:, cols["t"]], tr[:, cols["x1"]], tr[:, cols["x2"]], tr[:, cols["theta0"]]
    s = log.signals
    return (
        np.asarray(s["t"], dtype=float),
        np.asarray(s["x1_true"], dtype=float),
        np.asarray(s["x2_true"], dtype=float),
        np.asarray(s["theta0_true"], dtype=float),
    )


def snapshot_poses(log, period: float = SNAPSHOT_PERIOD) -> np.ndarray:
    """True poses (n, 4) as rows (t, x1, x2, theta0) every `period` seconds from the start, as in Fig. 5.

    Interpolated linearly in time (theta0 is continuous, so this is safe).
    """
    t, x1, x2, th = true_motion(log)
    if len(t) == 0:
        return np.zeros((0, 4))
    # multiples of the period from the run's start (a trace's first row is one physics step in)
    times = np.arange(0.0, t[-1] + 1e-9, period)
    return np.column_stack(
        [times, np.interp(times, t, x1), np.interp(times, t, x2), np.interp(times, t, th)]
    )


def slip_patch(log) -> tuple[float, float, float, float, float] | None:
    """The run's low-friction patch (x, y, half_size_x, half_size_y, friction), if it has one."""
    patch = (log.part("plant", "faults") or {}).get("slip_patch")
    return None if patch is None else tuple(float(v) for v in patch)


# -- the robot's bodies in 3D, from the compiled MuJoCo model -----------------------------------

# mjtGeom codes of the shapes drawn (MuJoCo's mjGEOM_PLANE 0, HFIELD 1, SPHERE 2, CAPSULE 3,
# ELLIPSOID 4, CYLINDER 5, BOX 6, MESH 7)
GEOM_KINDS = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box"}
VISUAL_GROUPS = (0, 1, 2)  # geoms drawn; a body without any shows its collision geoms (the castors)


@dataclass(frozen=True)
class Shape:
    """One geom in its body's frame: kind (GEOM_KINDS' values), MuJoCo's size (half sizes for a
    box, semi-axes for an ellipsoid, radius [, half length] otherwise), pos, quat (w, x, y, z
    as MuJoCo stores it), rgba in 0..1."""

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Body:
    """A body of the robot in the chassis frame (the axle centre): pos, quat (w, x, y, z) at zero
    wheel angles; `angle` the trace column of the hinge turning it about `axis` (the wheels), or
    None for a body fixed to the chassis (its free joints are not traced: the castors)."""

    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    angle: str | None
    axis: tuple[float, float, float]
    shapes: tuple[Shape, ...]


def _model_params(config: dict):
    from dwmr.validation import build
    from dwmr.plants.prototype.model import ModelParams

    model = (config.get("plant") or {}).get("model")
    if not isinstance(model, dict):
        return ModelParams()
    try:
        return build(ModelParams, model, "model")
    except (TypeError, ValueError):  # an older run's config: the nominal robot
        return ModelParams()


def _scene_faults(config: dict):
    from dwmr.validation import build
    from dwmr.plants.prototype.faults import Faults

    faults = (config.get("plant") or {}).get("faults")
    try:
        return build(Faults, faults, "faults").scene if isinstance(faults, dict) else Faults()
    except (TypeError, ValueError):  # an older run's config: the scene without faults
        return Faults()


def model_bodies(config: dict | None = None) -> tuple[float, tuple[Body, ...]]:
    """(chassis height above the floor, the robot's bodies) of the run's simulated robot, read
    from the compiled MuJoCo model (`dwmr.plants.prototype.physics.compiled` of the config's plant model
    and scene faults, the nominal robot for a plant without one: in the process that ran the
    plant, the very model it stepped, from the compile cache): geom types, sizes, positions and
    orientations and body placements as MuJoCo compiled them, not a second copy."""
    import mujoco

    from dwmr.plants.prototype.physics import compiled

    config = config or {}
    m = compiled(_model_params(config), _scene_faults(config))  # read only: no copy needed
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0) if m.nkey else mujoco.mj_resetData(m, d)
    mujoco.mj_kinematics(m, d)
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    hinges = {"right_wheel": "phi_r", "left_wheel": "phi_l"}

    def rel(b: int) -> tuple[np.ndarray, np.ndarray]:
        """Body b's pose in the chassis frame."""
        q_inv = np.zeros(4)
        mujoco.mju_negQuat(q_inv, d.xquat[root])
        p = np.zeros(3)
        mujoco.mju_rotVecQuat(p, d.xpos[b] - d.xpos[root], q_inv)
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, q_inv, d.xquat[b])
        return p, q

    bodies = []
    for b in range(m.nbody):
        # the chassis and the bodies under it
        a = b
        while a not in (0, root):
            a = int(m.body_parentid[a])
        if a != root:
            continue
        geoms = [g for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])
                 if int(m.geom_type[g]) in GEOM_KINDS]
        shown = [g for g in geoms if int(m.geom_group[g]) in VISUAL_GROUPS] or geoms
        shapes = []
        for g in shown:
            kind = GEOM_KINDS[int(m.geom_type[g])]
            n = {"box": 3, "ellipsoid": 3, "sphere": 1}.get(kind, 2)
            shapes.append(Shape(name=m.geom(g).name or f"geom{g}", kind=kind,
                                size=tuple(float(v) for v in m.geom_size[g][:n]),
                                pos=tuple(float(v) for v in m.geom_pos[g]),
                                quat=tuple(float(v) for v in m.geom_quat[g]),
                                rgba=tuple(float(v) for v in m.geom_rgba[g])))
        angle, axis = None, (0.0, 1.0, 0.0)
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE and m.joint(j).name in hinges:
                angle, axis = hinges[m.joint(j).name], tuple(float(v) for v in m.jnt_axis[j])
        p, q = rel(b)
        bodies.append(Body(name=m.body(b).name or f"body{b}", pos=tuple(float(v) for v in p),
                           quat=tuple(float(v) for v in q), angle=angle,
                           axis=axis, shapes=tuple(shapes)))
    height = (config.get("plant") or {}).get("rest_height")
    z = float(height) if isinstance(height, (int, float)) else float(d.xpos[root][2])
    return z, tuple(bodies)
