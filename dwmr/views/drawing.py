"""What the views draw of a run's robot: its true motion, its poses every 7 s (Fig. 5), the
low-friction patch, and its bodies in 3D as MuJoCo compiled them.

The footprint and the nominal sizes are dwmr.model.geometry's (read from the MJCF without
MuJoCo); the bodies here come from the compiled model of the run's simulated robot
(`model_bodies`), so this module imports MuJoCo, lazily, when the 3D scene is drawn.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwmr.validation import build

# Every 7 s, as in Fig. 5.
SNAPSHOT_PERIOD = 7.0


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
    from dwmr.plants.prototype.model import ModelParams

    model = (config.get("plant") or {}).get("model")
    if not isinstance(model, dict):
        return ModelParams()
    try:
        return build(ModelParams, model, "model")
    except (TypeError, ValueError):  # an older run's config: the nominal robot
        return ModelParams()


def _scene_faults(config: dict):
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
