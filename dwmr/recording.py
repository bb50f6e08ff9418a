"""The Rerun recording of a finished run: `write_rrd(path, log)` writes `run.rrd`.

Open it with `rerun run.rrd`: an embedded default blueprint lays it out like Section 5.2's
figures. Everything is sent in columns (`rr.send_columns`), once, after the run: recording
observes the run and never steers it.

Timelines
    sim_time  duration, seconds of simulated time (the sample's `t`, or the trace row's time)
    sample    sequence, the controller sample k (trace rows get the k of the sample they lie in)

Entity paths (stable: tests and users rely on them)
    floor                   static ViewCoordinates RIGHT_HAND_Z_UP: the floor plan, x1 right, x2 up
    floor/reference         static LineStrips3D, the reference path (x1_d, x2_d) at the samples
    floor/true              static LineStrips3D, the true path (the trace when there is one,
                            decimated to <= 5000 points, else x1_true, x2_true at the samples)
    floor/odometry          static LineStrips3D, the measured pose the controller used (x1, x2)
    floor/snapshots         static LineStrips3D, the robot's outline every 7 s (as in Fig. 5)
    floor/slip_patch        static Boxes3D, the low-friction patch of a run with that fault
    floor/reference_pose    Points3D over time, the reference position at each sample
    floor/ground            static Boxes3D, a floor tile under the paths (1 m margin)
    floor/robot             Transform3D over time, the chassis body frame (axle centre at its rest
                            height): the true pose (the trace, at most ROBOT_RATE_HZ, when present,
                            else the samples); under it the robot's bodies and geoms as the
                            compiled MuJoCo model has them (dwmr.robot_geometry.model_bodies):
    floor/robot/<body>      Transform3D of each body in the chassis frame: static for the chassis
                            and the castors, over time for the wheels (their hinge angle phi_r,
                            phi_l from the trace about the axle)
    floor/robot/<body>/<geom>  static Transform3D (the geom's pos, quat) and its shape: Boxes3D,
                            Cylinders3D, Ellipsoids3D (spheres too) or Capsules3D with the model's
                            sizes and colours (visual geoms; a body without any shows its collision
                            geoms: the castor balls)
    floor/robot/<wheel>/spoke  static LineStrips3D, a spoke on the wheel's face: shows it turning
    signals/<name>          Scalars, one row per sample, for the generic columns
                            u1 u2 u1_meas u2_meas v_r v_l e1 e2 e3 present in the log (v_r, v_l
                            only on the MuJoCo plant) and every numeric column the controller
                            declares (the paper's w1 w2 dist, say); styled by a static SeriesLines
    law                     StateChange at the first sample and at every change of the `law`
                            column ('w' / 'w_tilde'), with a static StateConfiguration; only for
                            a controller with that column (the paper's)
    events                  TextLog, one row per RunLog event (commutation INFO, saturation WARN,
                            failure ERROR), at the event's sample and time
    config                  static TextDocument (Markdown): configuration, metrics (those of
                            metrics.json, computed before the recording), failure
"""
from __future__ import annotations

import json
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from dwmr import robot_geometry as geo
from dwmr.runlog import RunLog

APP_ID = "dwmr"

# (column, legend name with unit, colour RGBA): the generic columns, then the paper's
SIGNALS: tuple[tuple[str, str, int], ...] = (
    ("u1", "u1 held [m/s]", 0x7F7F7FFF),
    ("u2", "u2 held [rad/s]", 0x7F7F7FFF),
    ("u1_meas", "u1 measured [m/s]", 0x1F77B4FF),
    ("u2_meas", "u2 measured [rad/s]", 0xD62728FF),
    ("v_r", "V_R [V]", 0x2CA02CFF),
    ("v_l", "V_L [V]", 0x9467BDFF),
    ("e1", "e1 = x1 - x1d [m]", 0x1F77B4FF),
    ("e2", "e2 = x2 - x2d [m]", 0xFF7F0EFF),
    ("e3", "e3 = theta0 - theta0d [rad]", 0x2CA02CFF),
)
PAPER_SIGNALS: dict[str, tuple[str, int]] = {
    "w1": ("w1 [m/s]", 0x1F77B4FF),
    "w2": ("w2 [rad/s]", 0xD62728FF),
    "dist": ("distance to S-bar [rad/s]", 0x8C564BFF),
}
CONTROLLER_COLORS = (0x1F77B4FF, 0xD62728FF, 0x2CA02CFF, 0x9467BDFF, 0x8C564BFF, 0xE377C2FF, 0x17BECFFF)

LAW_VALUES = ("w", "w_tilde")
LAW_LABELS = ("w (eq. 13)", "w~ (eq. 18)")
LAW_COLORS = (0x1F77B4FF, 0xFF7F0EFF)

EVENT_LEVELS = {"commutation": "INFO", "saturation": "WARN", "failure": "ERROR"}

REFERENCE_COLOR = 0x404040FF
TRUE_COLOR = 0x1F77B4FF
ODOMETRY_COLOR = 0xFF7F0EFF
MAX_PATH_POINTS = 5000
ROBOT_RATE_HZ = 100.0  # the robot's pose is shown at most this often: smooth to the eye, cheap to write


def _durations(t: np.ndarray) -> np.ndarray:
    """Seconds to timedelta64[ns], rounded (Rerun truncates float seconds * 1e9)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _time_columns(t: np.ndarray, k: np.ndarray) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn("sim_time", duration=_durations(t)),
        rr.TimeColumn("sample", sequence=np.asarray(k, dtype=np.int64)),
    ]


def _path3d(x: np.ndarray, y: np.ndarray, z: float = 0.0) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.column_stack([x, np.asarray(y, dtype=float), np.full(len(x), z)])


def _decimate(n: int, max_points: int = MAX_PATH_POINTS) -> np.ndarray:
    """Indices of at most max_points rows of n, first and last included."""
    if n <= max_points:
        return np.arange(n)
    idx = np.unique(np.linspace(0, n - 1, max_points).round().astype(int))
    return idx


def _yaw_quaternions(theta: np.ndarray) -> np.ndarray:
    """Rotations about +z as xyzw quaternions (Rerun's order), shape (n, 4)."""
    half = 0.5 * np.asarray(theta, dtype=float)
    q = np.zeros((len(half), 4))
    q[:, 2] = np.sin(half)
    q[:, 3] = np.cos(half)
    return q


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions as Rerun's (x, y, z, w), shape (n, 4)."""
    q = np.asarray(q_wxyz, dtype=float).reshape(-1, 4)
    return np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0]])


def _axis_angle_wxyz(axis, angles: np.ndarray) -> np.ndarray:
    """Rotations by each of `angles` about `axis` as (w, x, y, z) quaternions, shape (n, 4)."""
    a = np.asarray(axis, dtype=float)
    half = 0.5 * np.asarray(angles, dtype=float)[:, None]
    return np.hstack([np.cos(half), np.sin(half) * (a / np.linalg.norm(a))])


def _mul_wxyz(p, q: np.ndarray) -> np.ndarray:
    """Hamilton products p q of a (w, x, y, z) quaternion p and rows q, shape (n, 4)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = np.asarray(q, dtype=float).T
    return np.column_stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw])


def _rgba(rgba) -> list[int]:
    return [int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba]


def _shape_archetype(shape: geo.Shape):
    """The Rerun archetype of a MuJoCo geom, centred in its own frame (its axis +z, as MuJoCo's)."""
    color = _rgba(shape.rgba)
    if shape.kind == "box":
        return rr.Boxes3D(half_sizes=[shape.size], colors=[color], fill_mode="solid")
    if shape.kind == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[shape.size], colors=[color], fill_mode="solid")
    if shape.kind == "sphere":
        return rr.Ellipsoids3D(radii=[shape.size[0]], colors=[color], fill_mode="solid")
    if shape.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * shape.size[1]], radii=[shape.size[0]], colors=[color], fill_mode="solid")
    return rr.Capsules3D(lengths=[2 * shape.size[1]], radii=[shape.size[0]], colors=[color])


def _md_value(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (dict, list, tuple)):
        return "`" + json.dumps(v, default=str) + "`"
    return str(v).replace("|", "\\|")


def _md_table(d: dict) -> str:
    """Scalar entries as a key | value table (nested ones go to the JSON block)."""
    flat = {k: v for k, v in d.items() if not isinstance(v, (dict, list, tuple))}
    short = {k: v for k, v in d.items() if isinstance(v, (list, tuple)) and len(json.dumps(v, default=str)) <= 60}
    rows = {**flat, **short}
    if not rows:
        return "_none_\n"
    lines = ["| key | value |", "|---|---|"]
    lines += [f"| {k} | {_md_value(v)} |" for k, v in rows.items()]
    return "\n".join(lines) + "\n"


def _md_json(d: dict) -> str:
    return "```json\n" + json.dumps(d, indent=2, default=str) + "\n```\n"


def config_markdown(log: RunLog, metrics: dict) -> str:
    """The run's configuration, metrics and outcome as Markdown."""
    cfg = log.config or {}
    title = " ".join(str(v) for v in (log.part("reference"), log.part("plant"), log.part("controller")) if v)
    parts = [f"# dwmr run: {title}\n"]
    if log.failure:
        parts.append(f"**Failed:** {log.failure}\n")
    else:
        parts.append(f"Completed: {log.samples} samples.\n")
    counts: dict[str, int] = {}
    for ev in log.events:
        counts[ev.kind] = counts.get(ev.kind, 0) + 1
    parts.append("## Events\n")
    parts.append(_md_table(counts))
    shown = {k: v for k, v in metrics.items() if k != "config"}  # the configuration is the next section
    parts.append("## Metrics\n")
    parts.append(_md_table(shown))
    parts.append(_md_json(shown))
    parts.append("## Configuration\n")
    for name, part in cfg.items():
        parts.append(f"### {name}\n")
        parts.append(_md_table(part) if isinstance(part, dict) else _md_value(part) + "\n")
    parts.append(_md_json(cfg))
    return "\n".join(parts)


def _floor_view_eye(log: RunLog) -> rrb.archetypes.EyeControls3D:
    """An eye straight above the middle of the paths, x1 right and x2 up on screen."""
    s = log.signals
    xs = np.concatenate([np.asarray(s[c], dtype=float) for c in ("x1_d", "x1", "x1_true") if c in s])
    ys = np.concatenate([np.asarray(s[c], dtype=float) for c in ("x2_d", "x2", "x2_true") if c in s])
    finite = np.isfinite(xs) & np.isfinite(ys)
    if finite.any():
        xs, ys = xs[finite], ys[finite]
        cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
        span = max(xs.max() - xs.min(), ys.max() - ys.min(), 1.0)
    else:
        cx, cy, span = 0.0, 0.0, 1.0
    return rrb.archetypes.EyeControls3D(
        position=[cx, cy, 1.6 * span + 1.0],
        look_target=[cx, cy, 0.0],
        eye_up=[0.0, 1.0, 0.0],
    )


def _robot_view_eye(log: RunLog) -> rrb.archetypes.EyeControls3D:
    """An eye behind and above the robot's start, following the robot."""
    s = log.signals
    x0 = float(s["x1_true"][0]) if "x1_true" in s and log.samples else 0.0
    y0 = float(s["x2_true"][0]) if "x2_true" in s and log.samples else 0.0
    th0 = float(s["theta0_true"][0]) if "theta0_true" in s and log.samples else 0.0
    back = np.array([np.cos(th0), np.sin(th0)])
    return rrb.archetypes.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=[x0 - 1.6 * back[0] + 0.8 * back[1], y0 - 1.6 * back[1] - 0.8 * back[0], 1.0],
        look_target=[x0, y0, 0.1],
        eye_up=[0.0, 0.0, 1.0],
        tracking_entity="/floor/robot",
    )


def _whole_run(log: RunLog) -> rrb.archetypes.TimeAxis:
    """The time axis of every plot spans the whole run, as in the paper's figures (the viewer's
    default is a window around the time cursor)."""
    end = float(log.signals["t"][-1]) + log.T if log.samples else 1.0
    return rrb.archetypes.TimeAxis(view_range=rr.TimeRange(start=rr.TimeRangeBoundary.absolute(seconds=0.0),
                                                           end=rr.TimeRangeBoundary.absolute(seconds=end)))


def build_blueprint(log: RunLog) -> rrb.Blueprint:
    """The default layout, after Section 5.2: Fig. 5 floor plan, Fig. 6 commutation, Figs. 7-9."""
    have = set(log.signals)
    axis = _whole_run(log)

    def _series(name: str, entities: list[str]) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin="/", contents=entities, axis_x=axis)

    def sig(*names: str) -> list[str]:
        return [f"/signals/{n}" for n in names]

    floor = rrb.Spatial3DView(
        name="Fig. 5 path on the floor (x1 right, x2 up)",
        origin="/floor",
        eye_controls=_floor_view_eye(log),
        line_grid=rrb.archetypes.LineGrid3D(visible=True, spacing=0.5),
    )
    scene = rrb.Spatial3DView(
        name="The robot in 3D (MuJoCo model's bodies, true motion)",
        origin="/floor",
        eye_controls=_robot_view_eye(log),
    )
    text = rrb.Tabs(
        rrb.TextLogView(name="Events", origin="/events"),
        rrb.TextDocumentView(name="Config", origin="/config"),
    )
    paper = set(log.controller_columns)
    if "law" in paper:
        law = rrb.StateTimelineView(name="Fig. 6 commutation between w and w~", origin="/", contents=["/law"],
                                    time_view=axis)
        left = rrb.Vertical(rrb.Horizontal(floor, scene), law, text, row_shares=[5, 1, 2])
    else:
        left = rrb.Vertical(rrb.Horizontal(floor, scene), text, row_shares=[5, 2])

    if {"w1", "w2"} <= paper:
        fig7 = rrb.Horizontal(
            _series("Fig. 7 w1 [m/s]", sig("w1")),
            _series("Fig. 7 w2 [rad/s]", sig("w2")),
            name="Fig. 7 inputs",
        )
    else:
        fig7 = rrb.Horizontal(
            _series("u1 held / measured [m/s]", sig("u1", "u1_meas")),
            _series("u2 held / measured [rad/s]", sig("u2", "u2_meas")),
            name="inputs",
        )
    if {"v_r", "v_l"} & have:
        fig8: rrb.View | rrb.Container = _series("Fig. 8 motor voltages V_R, V_L [V]", sig("v_r", "v_l"))
    else:
        fig8 = _series("Fig. 8 voltages: not on the kinematic plant; held u1, measured u1 [m/s]", sig("u1", "u1_meas"))
    fig9 = rrb.Horizontal(
        _series("Fig. 9 e1, e2 [m]", sig("e1", "e2")),
        _series("Fig. 9 e3 [rad]", sig("e3")),
        name="Fig. 9 errors",
    )
    own = [c for c in log.numeric_columns() if c not in ("w1", "w2", "dist")]
    extra: list[rrb.View] = []
    if "dist" in paper:
        extra.append(_series("distance of xi2 + w2 to S-bar [rad/s]", sig("dist")))
    if {"w1", "w2"} <= paper:
        extra.append(rrb.Tabs(
            _series("u1 held / measured [m/s]", sig("u1", "u1_meas")),
            _series("u2 held / measured [rad/s]", sig("u2", "u2_meas")),
        ))
    if own:
        extra.append(_series(f"{log.part('controller')} controller: {', '.join(own)}", sig(*own)))
    right = rrb.Vertical(fig7, fig8, fig9, *([rrb.Horizontal(*extra)] if extra else []))
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def _log_floor(rec: rr.RecordingStream, log: RunLog) -> None:
    # no text labels on the paths or wheels: on the floor plan they pile up on one another; the
    # entity names say what each line is
    s = log.signals
    rec.log("floor", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        "floor/reference",
        rr.LineStrips3D([_path3d(s["x1_d"], s["x2_d"])], colors=REFERENCE_COLOR, radii=0.01),
        static=True,
    )
    t_true, x_true, y_true, th_true = geo.true_motion(log)
    idx = _decimate(len(t_true))
    rec.log(
        "floor/true",
        rr.LineStrips3D([_path3d(x_true[idx], y_true[idx], 0.002)], colors=TRUE_COLOR, radii=0.01),
        static=True,
    )
    rec.log(
        "floor/odometry",
        rr.LineStrips3D([_path3d(s["x1"], s["x2"], 0.004)], colors=ODOMETRY_COLOR, radii=0.008),
        static=True,
    )
    robot = geo.of_run(log.config)  # as simulated: the run's wheel radii and separation
    snaps = [
        _path3d(p[:, 0], p[:, 1], 0.006)
        for _, x, y, th in geo.snapshot_poses(log)
        for p in robot.outline_at(x, y, th)
    ]
    if snaps:
        rec.log("floor/snapshots", rr.LineStrips3D(snaps, colors=0x404040A0, radii=0.004), static=True)
    # the floor: a tile under the paths with a margin (MuJoCo's floor plane is infinite)
    xs = np.concatenate([np.asarray(s["x1_d"], dtype=float), x_true])
    ys = np.concatenate([np.asarray(s["x2_d"], dtype=float), y_true])
    ok = np.isfinite(xs) & np.isfinite(ys)
    if ok.any():
        lo, hi = np.array([xs[ok].min(), ys[ok].min()]) - 1.0, np.array([xs[ok].max(), ys[ok].max()]) + 1.0
        rec.log("floor/ground", rr.Boxes3D(centers=[[*(0.5 * (lo + hi)), -0.0015]],
                                          half_sizes=[[*(0.5 * (hi - lo)), 0.001]], colors=0xDCD7CCFF,
                                          fill_mode="solid"), static=True)
    patch = geo.slip_patch(log)
    if patch is not None:
        x, y, hx, hy, mu = patch
        rec.log("floor/slip_patch", rr.Boxes3D(centers=[[x, y, 0.0]], half_sizes=[[hx, hy, 0.0005]],
                                              colors=0xE6C84C80, labels=f"slip patch, friction {mu:g}"),
                static=True)

    # The robot in 3D: its bodies as the compiled MuJoCo model has them, under a moving frame
    # (the chassis body frame: the axle centre at its rest height).
    every = 1
    if len(t_true) > 1:
        every = max(1, int(round(1.0 / (ROBOT_RATE_HZ * float(np.median(np.diff(t_true)))))))
        t_true, x_true, y_true, th_true = (a[::every] for a in (t_true, x_true, y_true, th_true))
    # Sample index of each true-motion row: the sample interval it lies in.
    k = np.asarray(s["k"], dtype=np.int64)
    t_samples = np.asarray(s["t"], dtype=float)
    pos = np.clip(np.searchsorted(t_samples, t_true + 1e-12, side="right") - 1, 0, max(len(k) - 1, 0))
    k_rows = k[pos] if len(k) else np.zeros(len(t_true), dtype=np.int64)
    height, bodies = geo.model_bodies(log.config)
    rec.send_columns(
        "floor/robot",
        indexes=_time_columns(t_true, k_rows),
        columns=rr.Transform3D.columns(
            translation=_path3d(x_true, y_true, height), quaternion=_yaw_quaternions(th_true)
        ),
    )
    traced = log.trace is not None and len(log.trace) > 0
    for body in bodies:
        entity = f"floor/robot/{body.name}"
        if body.angle is not None and traced and body.angle in log.trace_columns:
            phi = np.asarray(log.trace[::every, log.trace_columns.index(body.angle)], dtype=float)
            quats = _mul_wxyz(body.quat, _axis_angle_wxyz(body.axis, phi))
            rec.send_columns(entity, indexes=_time_columns(t_true, k_rows),
                             columns=rr.Transform3D.columns(translation=np.tile(body.pos, (len(phi), 1)),
                                                            quaternion=_xyzw(quats)))
        else:
            rec.log(entity, rr.Transform3D(translation=body.pos, quaternion=_xyzw(np.array([body.quat]))[0]),
                    static=True)
        for shape in body.shapes:
            rec.log(f"{entity}/{shape.name}", rr.Transform3D(translation=shape.pos,
                                                             quaternion=_xyzw(np.array([shape.quat]))[0]),
                    static=True)
            rec.log(f"{entity}/{shape.name}", _shape_archetype(shape), static=True)
        if body.angle is not None:
            # a spoke on the wheel's outer face shows it turning (a plain cylinder looks still)
            radius = max((sh.size[0] for sh in body.shapes if sh.kind == "cylinder"), default=0.0)
            half = max((sh.size[1] for sh in body.shapes if sh.kind == "cylinder"), default=0.0)
            side = 1.0 if body.pos[1] >= 0 else -1.0
            y = side * (half + 0.002)
            rec.log(f"{entity}/spoke", rr.LineStrips3D([[[0.0, y, 0.0], [radius, y, 0.0]]], colors=0xE0E0E0FF,
                                                       radii=0.006), static=True)
    rec.send_columns(
        "floor/reference_pose",
        indexes=_time_columns(s["t"], k),
        columns=rr.Points3D.columns(positions=_path3d(s["x1_d"], s["x2_d"], 0.008)),
    )
    rec.log("floor/reference_pose", rr.Points3D.from_fields(colors=REFERENCE_COLOR, radii=0.03), static=True)


def signal_styles(log: RunLog) -> list[tuple[str, str, int]]:
    """(column, legend, colour) of every scalar series: the generic columns present, then the
    controller's numeric ones (the paper's with their units)."""
    generic = [row for row in SIGNALS if row[0] in log.signals]
    own = [(c, *PAPER_SIGNALS.get(c, (c, CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)])))
           for i, c in enumerate(log.numeric_columns())]
    return generic + own


def _log_signals(rec: rr.RecordingStream, log: RunLog) -> None:
    s = log.signals
    times = _time_columns(s["t"], s["k"])
    for col, name, color in signal_styles(log):
        entity = f"signals/{col}"
        rec.log(entity, rr.SeriesLines(names=name, colors=color), static=True)
        rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=np.asarray(s[col], dtype=float)))


def _log_law(rec: rr.RecordingStream, log: RunLog) -> None:
    s = log.signals
    if "law" not in log.controller_columns or log.samples == 0:
        return
    law = np.asarray(s["law"]).astype(str)
    rec.log(
        "law",
        rr.StateConfiguration(values=list(LAW_VALUES), labels=list(LAW_LABELS), colors=list(LAW_COLORS)),
        static=True,
    )
    change = np.flatnonzero(np.concatenate([[True], law[1:] != law[:-1]]))
    rec.send_columns(
        "law",
        indexes=_time_columns(np.asarray(s["t"])[change], np.asarray(s["k"])[change]),
        columns=rr.StateChange.columns(state=law[change].tolist()),
    )


def _log_events(rec: rr.RecordingStream, log: RunLog) -> None:
    if not log.events:
        return
    evs = sorted(log.events, key=lambda e: (e.k, e.t))
    rec.send_columns(
        "events",
        indexes=_time_columns(np.array([e.t for e in evs]), np.array([e.k for e in evs])),
        columns=rr.TextLog.columns(
            text=[f"[{e.kind}] k={e.k} t={e.t:.3f} s: {e.message}" for e in evs],
            level=[EVENT_LEVELS.get(e.kind, "INFO") for e in evs],
        ),
    )


def write_rrd(path: Path, log: RunLog, metrics: dict | None = None) -> None:
    """Write the recording of `log` to `path` (a fresh recording id each call), with its footer.

    `metrics`: the run's metrics.json content (dwmr.metrics.compute_metrics(log) when not given).
    """
    if metrics is None:
        from dwmr.metrics import compute_metrics

        metrics = compute_metrics(log)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    with rec:
        rec.save(path, default_blueprint=build_blueprint(log))
        rec.log("config", rr.TextDocument(config_markdown(log, metrics), media_type=rr.MediaType.MARKDOWN), static=True)
        _log_floor(rec, log)
        _log_signals(rec, log)
        _log_law(rec, log)
        _log_events(rec, log)
    rec.disconnect()
