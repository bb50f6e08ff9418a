"""The Rerun recording of a run: `write_rrd(path, log)` writes `run.rrd`; `LiveStream` streams the
same recording to a viewer while the run goes on (`dwmr run --spawn / --connect`).

One mechanism logs both: a `Recorder` sends a run to any rr.RecordingStream batch by batch (the
samples in columns, `rr.send_columns`); run.rrd is one batch of the whole run, written after it,
and the live stream's batches are slices of the log the loop grows (its `observe` hook). Open
the file with `rerun run.rrd`: an embedded default blueprint lays it out like Section 5.2's
figures. Recording observes the run and never steers it.

Timelines
    sim_time  duration, seconds of simulated time (the sample's `t`, or the trace row's time)
    sample    sequence, the controller sample k (trace rows get the k of the sample they lie in)

Entity paths (stable: tests and users rely on them)
    floor                   static ViewCoordinates RIGHT_HAND_Z_UP: the floor plan, x1 right, x2 up
    floor/reference         static LineStrips3D, the reference path (x1_d, x2_d) at the samples
    floor/true              static LineStrips3D, the true path (the trace when there is one,
                            decimated to <= 5000 points, else x1_true, x2_true at the samples;
                            while a live stream goes on, through the robot's poses sent so far)
    floor/odometry          static LineStrips3D, the measured pose the controller used (x1, x2)
    floor/snapshots         static LineStrips3D, the robot's outline every 7 s (as in Fig. 5)
    floor/slip_patch        static Boxes3D, the low-friction patch of a run with that fault
    floor/reference_pose    Points3D over time, the reference position at each sample
    floor/ground            static Boxes3D, a floor tile under the paths (1 m margin)
    floor/legend            static LineStrips3D + Points3D labels: the floor plan's key (a stroke
                            in each path's colour and its name), right of the paths
    floor/scale             static LineStrips3D + label: a 1 m scale bar under the key
    floor/axes              static Arrows3D: x1 and x2, 0.5 m long, beside the paths' lower left
                            (legend, scale and axes are on the floor plan, not in the 3D view)
    floor/robot             Transform3D over time, the chassis body frame (axle centre at its rest
                            height): the true pose (the trace, at most ROBOT_RATE_HZ, when present,
                            else the samples); under it the robot's bodies and geoms as the
                            compiled MuJoCo model has them (dwmr.views.drawing.model_bodies):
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
    fig9/<e>                Scalars, one row per sample: e1, e2 in mm and e3 in mrad, the errors of
                            signals/e1 e2 e3 in Fig. 9's units (its PNG's), which its plots show
    law                     StateChange at the first sample and at every change of the `law`
                            column ('w' / 'w_tilde'), with a static StateConfiguration; only for
                            a controller with that column (the paper's)
    events                  TextLog, one row per RunLog event (commutation INFO, saturation WARN,
                            failure ERROR), at the event's sample and time
    config                  static TextDocument (Markdown): configuration, metrics (those of
                            metrics.json, computed before the recording), failure
    video                   with --video: static AssetVideo (run.mp4's bytes) and a
                            VideoFrameReference per frame on sim_time (= video time) and sample
                            (dwmr.views.video)
"""
from __future__ import annotations

import json
import socket
import sys
import time
import urllib.parse
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from dwmr.model import geometry as geo
from dwmr.views import drawing
from dwmr.views.display import has_display
from dwmr.logs.runlog import GrowingLog, RunLog
from dwmr.validation import DIGITS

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
SNAPSHOT_COLOR = 0x404040A0
FLOOR_PLAN_ONLY = ("legend", "scale", "axes")  # drawn on the floor plan, not in the robot's 3D view
SLIP_COLOR = 0xE6C84C80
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


def _shape_archetype(shape: drawing.Shape):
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


def _extent(log: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """x1, x2 of every path the run has so far, and of the whole reference when it is known (a
    live stream's first batch already frames the whole run)."""
    s = log.signals
    xs = [np.asarray(s[c], dtype=float) for c in ("x1_d", "x1", "x1_true") if c in s]
    ys = [np.asarray(s[c], dtype=float) for c in ("x2_d", "x2", "x2_true") if c in s]
    if log.reference is not None:
        xs.append(np.asarray(log.reference.poses[:, 0], dtype=float))
        ys.append(np.asarray(log.reference.poses[:, 1], dtype=float))
    xs, ys = np.concatenate(xs), np.concatenate(ys)
    ok = np.isfinite(xs) & np.isfinite(ys)
    return xs[ok], ys[ok]


def _floor_view_eye(log: RunLog) -> rrb.archetypes.EyeControls3D:
    """An eye straight above the floor plan (the paths, their key right of them, the axes below),
    x1 right and x2 up on screen, framing it in the default layout's floor view."""
    box = _floor_layout(log)
    if box is None:
        cx, cy, height = 0.0, 0.0, 3.0
    else:
        (x_lo, y_lo), (x_hi, y_hi) = box["frame"]
        cx, cy = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
        # the viewer's vertical field of view is about 55 degrees (1.04 height per distance); the
        # default layout's floor view is about 1.3 times as wide as high
        height = 1.1 * max(y_hi - y_lo, (x_hi - x_lo) / 1.3) / 1.04
    return rrb.archetypes.EyeControls3D(
        position=[cx, cy, height],
        look_target=[cx, cy, 0.0],
        eye_up=[0.0, 1.0, 0.0],
    )


def _robot_view_eye(log: RunLog) -> rrb.archetypes.EyeControls3D:
    """An eye behind, left of and above the robot, in the robot's own frame (the view's origin):
    it follows the robot wherever it drives, and turns with it."""
    return rrb.archetypes.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=[-1.6, 0.8, 1.0],
        look_target=[0.0, 0.0, 0.1],
        eye_up=[0.0, 0.0, 1.0],
    )


def _whole_run(log: RunLog) -> rrb.archetypes.TimeAxis:
    """The time axis of every plot spans the whole run, as in the paper's figures (the viewer's
    default is a window around the time cursor): the reference's samples when it is known (a
    live stream's first batch), else those logged."""
    if log.reference is not None:
        end = (log.reference.last + 1) * log.T
    else:
        end = float(log.signals["t"][-1]) + log.T if log.samples else 1.0
    return rrb.archetypes.TimeAxis(view_range=rr.TimeRange(start=rr.TimeRangeBoundary.absolute(seconds=0.0),
                                                           end=rr.TimeRangeBoundary.absolute(seconds=end)))


def build_blueprint(log: RunLog, video: bool = False) -> rrb.Blueprint:
    """The default layout, after Section 5.2: Fig. 5 floor plan, Fig. 6 commutation, Figs. 7-9;
    with `video`, the rendered video in a tab before the 3D scene.

    `log` may be a live stream's first batch: the layout needs only the columns, the reference
    and the configuration, which it already has.
    """
    have = set(log.signals)
    axis = _whole_run(log)

    def _series(name: str, entities: list[str], legend: bool = True) -> rrb.TimeSeriesView:
        # a single series needs no legend (the title names it); where two share a plot the
        # legend sits in the top-left corner, where the errors and inputs of a run from rest are
        # near zero
        return rrb.TimeSeriesView(name=name, origin="/", contents=entities, axis_x=axis,
                                  plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=legend))

    def sig(*names: str) -> list[str]:
        return [f"/signals/{n}" for n in names]

    floor = rrb.Spatial3DView(
        name="Fig. 5 path (grid 0.5 m)",
        origin="/floor",
        eye_controls=_floor_view_eye(log),
        line_grid=rrb.archetypes.LineGrid3D(visible=True, spacing=0.5),
    )
    scene = rrb.Spatial3DView(
        name="Robot in 3D (true motion)",
        origin="/floor/robot",  # the robot's frame: the camera rides with it (the floor moves past)
        contents=["+ /floor/**", *(f"- /floor/{e}" for e in FLOOR_PLAN_ONLY)],
        eye_controls=_robot_view_eye(log),
    )
    if video:
        from dwmr.views.video import view

        scene = rrb.Tabs(scene, view())  # the 3D robot in front, the video one tab behind
    text = rrb.Tabs(
        rrb.TextLogView(name="Events", origin="/events"),
        rrb.TextDocumentView(name="Config", origin="/config"),
    )
    paper = set(log.controller_columns)
    if "law" in paper:
        law = rrb.StateTimelineView(name="Fig. 6 commutation between w and w~", origin="/", contents=["/law"],
                                    time_view=axis)
        left = rrb.Vertical(floor, rrb.Horizontal(scene, text, column_shares=[3, 2]), law, row_shares=[5, 4, 1])
    else:
        left = rrb.Vertical(floor, rrb.Horizontal(scene, text, column_shares=[3, 2]), row_shares=[5, 4])

    if {"w1", "w2"} <= paper:
        fig7 = rrb.Horizontal(
            _series("Fig. 7 w1 [m/s]", sig("w1"), legend=False),
            _series("Fig. 7 w2 [rad/s]", sig("w2"), legend=False),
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
    # e1 and e2 in plots of their own: a legend over one plot of both covered the trace
    # in the PNG's units (mm, mrad), titles short enough for a 1280 px window
    fig9 = rrb.Horizontal(
        _series("Fig. 9 e1 [mm]", ["/fig9/e1"], legend=False),
        _series("Fig. 9 e2 [mm]", ["/fig9/e2"], legend=False),
        _series("Fig. 9 e3 [mrad]", ["/fig9/e3"], legend=False),
        name="Fig. 9 errors (odometry)",
    )
    own = [c for c in log.numeric_columns() if c not in ("w1", "w2", "dist")]
    extra: list[rrb.View] = []
    if "dist" in paper:
        extra.append(_series("xi2 + w2 to S-bar [rad/s]", sig("dist"), legend=False))
    if {"w1", "w2"} <= paper:
        extra.append(rrb.Tabs(
            _series("u1 held / measured [m/s]", sig("u1", "u1_meas")),
            _series("u2 held / measured [rad/s]", sig("u2", "u2_meas")),
        ))
    if own:
        extra.append(_series(f"{log.part('controller')}: own signals", sig(*own)))
    right = rrb.Vertical(fig7, fig8, fig9, *([rrb.Horizontal(*extra)] if extra else []))
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def _legend_entries(log: RunLog) -> list[tuple[str, int]]:
    entries = [("reference", REFERENCE_COLOR),
               ("true path" + (" (1 kHz)" if log.trace is not None else ""), TRUE_COLOR),
               ("odometry (controller)", ODOMETRY_COLOR),
               ("robot every 7 s", SNAPSHOT_COLOR)]
    if drawing.slip_patch(log) is not None:
        entries.append(("slip patch", SLIP_COLOR))
    return entries


def _floor_layout(log: RunLog) -> dict | None:
    """Where the floor plan's key, scale and axes go, in metres, sized in `u`: about one line of
    label text in the default view (labels keep their size on screen, so they scale with the
    paths' span, which the eye frames). None for a run without a finite pose."""
    xs, ys = _extent(log)
    if not len(xs):
        return None
    u = max(np.ptp(xs), np.ptp(ys), 1.0) / 22.0
    entries = _legend_entries(log)
    x0 = xs.max() + 2.0 * u + 0.3  # the key's strokes start here, clear of the robot (0.3 m its half width)
    width = 3.0 * u + 0.6 * u * max(len(label) for label, _ in entries)  # a stroke, a gap, the text
    corner = (xs.min() - 1.5 * u, ys.min() - 1.5 * u)  # the axes' origin
    return {"u": u, "x0": x0, "top": ys.max(), "entries": entries, "corner": corner,
            "frame": ((corner[0] - u, corner[1] - u), (x0 + width + u, ys.max() + 1.5 * u))}


def _log_legend(rec: rr.RecordingStream, log: RunLog) -> None:
    """The floor plan's key, scale and axes, drawn on the floor (a 3D view has no legend): a
    coloured stroke per path with its name, a 1 m scale bar, and arrows along x1 and x2 (with
    the 0.5 m grid, the scale). Shown on the floor plan only (FLOOR_PLAN_ONLY)."""
    box = _floor_layout(log)
    if box is None:
        return
    u, x0, top = box["u"], box["x0"], box["top"]
    strokes, anchors, colors, labels = [], [], [], []
    for i, (label, color) in enumerate(box["entries"]):
        y = top - 1.6 * u * i
        strokes.append([[x0, y, 0.01], [x0 + 2.0 * u, y, 0.01]])
        # a label is drawn centred on its point and below it (the web viewer, checked): the point
        # half the text's width right of the stroke and most of a line above it
        anchors.append([x0 + 2.6 * u + 0.3 * u * len(label), y + 1.2 * u, 0.01])
        colors.append(color)
        labels.append(label)
    colors = np.array(colors, dtype=np.uint32)
    rec.log("floor/legend", rr.LineStrips3D(strokes, colors=colors, radii=0.25 * u),
            rr.Points3D(anchors, radii=0.001, colors=colors, labels=labels, show_labels=True), static=True)
    y = top - 1.6 * u * (len(strokes) + 0.5)
    tick = 0.4 * u
    rec.log("floor/scale", rr.LineStrips3D([[[x0, y, 0.01], [x0 + 1.0, y, 0.01]],
                                            [[x0, y - tick, 0.01], [x0, y + tick, 0.01]],
                                            [[x0 + 1.0, y - tick, 0.01], [x0 + 1.0, y + tick, 0.01]]],
                                           colors=0x000000FF, radii=0.1 * u),
            rr.Points3D([[x0 + 0.5, y - 1.2 * u, 0.01]], radii=0.001, colors=0x000000FF, labels="1 m (grid 0.5 m)",
                        show_labels=True), static=True)
    cx, cy = box["corner"]
    length = 4.0 * u
    axis_colors = np.array([0xC03030FF, 0x30A030FF], dtype=np.uint32)
    rec.log("floor/axes", rr.Arrows3D(origins=[[cx, cy, 0.012]] * 2, vectors=[[length, 0, 0], [0, length, 0]],
                                      colors=axis_colors, radii=0.12 * u),
            rr.Points3D([[cx + length + 2.0 * u, cy, 0.012], [cx, cy + length + 0.8 * u, 0.012]], radii=0.001,
                        colors=axis_colors, labels=["x1 [m]", "x2 [m]"], show_labels=True), static=True)


def _log_paths(rec: rr.RecordingStream, log: RunLog, drawn: dict) -> None:
    """The paths of the run so far (static: a live stream re-sends them with each batch). `drawn`
    holds what was sent before: what has not changed since (the reference when it is known in
    full, the snapshots between two of them, the floor tile) is not sent again."""
    # no text labels on the paths or wheels: on the floor plan they pile up on one another; the
    # legend beside the paths says which is which
    s = log.signals
    if "reference" not in drawn:
        ref = log.reference.poses if log.reference is not None else np.column_stack([s["x1_d"], s["x2_d"]])
        rec.log("floor/reference", rr.LineStrips3D([_path3d(ref[:, 0], ref[:, 1])], colors=REFERENCE_COLOR,
                                                   radii=0.01), static=True)
        if log.reference is not None:
            drawn["reference"] = True
    t_true, x_true, y_true, _ = drawing.true_motion(log)
    idx = _decimate(len(t_true))
    rec.log("floor/true", rr.LineStrips3D([_path3d(x_true[idx], y_true[idx], 0.002)], colors=TRUE_COLOR, radii=0.01),
            static=True)
    rec.log("floor/odometry", rr.LineStrips3D([_path3d(s["x1"], s["x2"], 0.004)], colors=ODOMETRY_COLOR, radii=0.008),
            static=True)
    poses = drawing.snapshot_poses(log)
    if len(poses) and len(poses) != drawn.get("snapshots"):
        robot = geo.of_run(log.config)  # as simulated: the run's wheel radii and separation
        snaps = [_path3d(p[:, 0], p[:, 1], 0.006) for _, x, y, th in poses for p in robot.outline_at(x, y, th)]
        rec.log("floor/snapshots", rr.LineStrips3D(snaps, colors=SNAPSHOT_COLOR, radii=0.004), static=True)
        drawn["snapshots"] = len(poses)
    # the floor: a tile under the paths with a margin (MuJoCo's floor plane is infinite)
    xs, ys = _extent(log)
    if len(xs):
        lo, hi = np.array([xs.min(), ys.min()]) - 1.0, np.array([xs.max(), ys.max()]) + 1.0
        if drawn.get("ground") != (*lo, *hi):
            rec.log("floor/ground", rr.Boxes3D(centers=[[*(0.5 * (lo + hi)), -0.0015]],
                                              half_sizes=[[*(0.5 * (hi - lo)), 0.001]], colors=0xDCD7CCFF,
                                              fill_mode="solid"), static=True)
            drawn["ground"] = (*lo, *hi)


def _log_scene(rec: rr.RecordingStream, log: RunLog, bodies: tuple[drawing.Body, ...]) -> None:
    """What does not change during a run: the view coordinates, the slip patch, the robot's bodies
    and geoms (the compiled MuJoCo model's), the reference marker's style."""
    rec.log("floor", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    patch = drawing.slip_patch(log)
    if patch is not None:
        x, y, hx, hy, mu = patch
        rec.log("floor/slip_patch", rr.Boxes3D(centers=[[x, y, 0.0]], half_sizes=[[hx, hy, 0.0005]],
                                              colors=SLIP_COLOR, labels=f"slip patch, friction {mu:g}"),
                static=True)
    for body in bodies:
        entity = f"floor/robot/{body.name}"
        if body.angle is None or body.angle not in log.trace_columns:
            rec.log(entity, rr.Transform3D(translation=body.pos, quaternion=_xyzw(np.array([body.quat]))[0]),
                    static=True)
        for shape in body.shapes:
            rec.log(f"{entity}/{shape.name}", rr.Transform3D(translation=shape.pos,
                                                             quaternion=_xyzw(np.array([shape.quat]))[0]),
                    _shape_archetype(shape), static=True)
        if body.angle is not None:
            # a spoke on the wheel's outer face shows it turning (a plain cylinder looks still)
            radius = max((sh.size[0] for sh in body.shapes if sh.kind == "cylinder"), default=0.0)
            half = max((sh.size[1] for sh in body.shapes if sh.kind == "cylinder"), default=0.0)
            side = 1.0 if body.pos[1] >= 0 else -1.0
            y = side * (half + 0.002)
            rec.log(f"{entity}/spoke", rr.LineStrips3D([[[0.0, y, 0.0], [radius, y, 0.0]]], colors=0xE0E0E0FF,
                                                       radii=0.006), static=True)
    rec.log("floor/reference_pose", rr.Points3D.from_fields(colors=REFERENCE_COLOR, radii=0.03), static=True)


def _log_motion(rec: rr.RecordingStream, batch: RunLog, bodies: tuple[drawing.Body, ...], height: float,
                phase: int, every: int) -> tuple[int, np.ndarray]:
    """The robot's pose over the batch's true motion (the chassis frame, the axle centre at its
    rest height) and its wheels' hinge angles, every `every`-th row of the run's true motion
    counting from `phase` in this batch; returns the next batch's phase and the rows sent
    (t, x1, x2, theta0)."""
    t_true, x_true, y_true, th_true = drawing.true_motion(batch)
    rows = np.arange(phase, len(t_true), every)
    if not len(rows):
        return phase - len(t_true), np.zeros((0, 4))
    # the sample of each row: the sample interval it lies in
    k = np.asarray(batch.signals["k"], dtype=np.int64)
    t_samples = np.asarray(batch.signals["t"], dtype=float)
    pos = np.clip(np.searchsorted(t_samples, t_true[rows] + 1e-12, side="right") - 1, 0, max(len(k) - 1, 0))
    indexes = _time_columns(t_true[rows], k[pos])
    rec.send_columns("floor/robot", indexes=indexes, columns=rr.Transform3D.columns(
        translation=_path3d(x_true[rows], y_true[rows], height), quaternion=_yaw_quaternions(th_true[rows])))
    for body in bodies:
        if body.angle is not None and batch.trace is not None and body.angle in batch.trace_columns:
            phi = np.asarray(batch.trace[rows, batch.trace_columns.index(body.angle)], dtype=float)
            rec.send_columns(f"floor/robot/{body.name}", indexes=indexes, columns=rr.Transform3D.columns(
                translation=np.tile(body.pos, (len(phi), 1)),
                quaternion=_xyzw(_mul_wxyz(body.quat, _axis_angle_wxyz(body.axis, phi)))))
    return int(rows[-1] + every - len(t_true)), np.column_stack([t_true[rows], x_true[rows], y_true[rows], th_true[rows]])


def signal_styles(log: RunLog) -> list[tuple[str, str, int]]:
    """(column, legend, colour) of every scalar series: the generic columns present, then the
    controller's numeric ones (the paper's with their units)."""
    generic = [row for row in SIGNALS if row[0] in log.signals]
    own = [(c, *PAPER_SIGNALS.get(c, (c, CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)])))
           for i, c in enumerate(log.numeric_columns())]
    return generic + own


# Fig. 9 in its PNG's units: (column, scale, legend, colour)
FIG9 = (("e1", 1000.0, "e1 [mm]", 0x1F77B4FF), ("e2", 1000.0, "e2 [mm]", 0xFF7F0EFF), ("e3", 1000.0, "e3 [mrad]", 0x2CA02CFF))


def _log_styles(rec: rr.RecordingStream, log: RunLog) -> None:
    for col, name, color in signal_styles(log):
        rec.log(f"signals/{col}", rr.SeriesLines(names=name, colors=color), static=True)
    for col, _, name, color in FIG9:
        if col in log.signals:
            rec.log(f"fig9/{col}", rr.SeriesLines(names=name, colors=color), static=True)
    if "law" in log.controller_columns:
        rec.log("law", rr.StateConfiguration(values=list(LAW_VALUES), labels=list(LAW_LABELS),
                                             colors=list(LAW_COLORS)), static=True)


def _log_samples(rec: rr.RecordingStream, batch: RunLog, last_law: str | None) -> str | None:
    """The batch's samples: every scalar series, the reference marker, the law's changes (against
    `last_law`, the previous batch's last law), its events. Returns the batch's last law."""
    s = batch.signals
    times = _time_columns(s["t"], s["k"])
    for col, _, _ in signal_styles(batch):
        rec.send_columns(f"signals/{col}", indexes=times,
                         columns=rr.Scalars.columns(scalars=np.asarray(s[col], dtype=float)))
    for col, scale, _, _ in FIG9:
        if col in s:
            rec.send_columns(f"fig9/{col}", indexes=times,
                             columns=rr.Scalars.columns(scalars=scale * np.asarray(s[col], dtype=float)))
    rec.send_columns("floor/reference_pose", indexes=times,
                     columns=rr.Points3D.columns(positions=_path3d(s["x1_d"], s["x2_d"], 0.008)))
    if "law" in batch.controller_columns:
        law = np.asarray(s["law"]).astype(str)
        change = np.flatnonzero(np.concatenate([[law[0] != last_law], law[1:] != law[:-1]]))
        if len(change):
            rec.send_columns("law", indexes=_time_columns(np.asarray(s["t"])[change], np.asarray(s["k"])[change]),
                             columns=rr.StateChange.columns(state=law[change].tolist()))
        last_law = str(law[-1])
    return last_law


def _log_events(rec: rr.RecordingStream, batch: RunLog) -> None:
    if not batch.events:
        return
    evs = sorted(batch.events, key=lambda e: (e.k, e.t))
    rec.send_columns(
        "events",
        indexes=_time_columns(np.array([e.t for e in evs]), np.array([e.k for e in evs])),
        columns=rr.TextLog.columns(
            text=[f"[{e.kind}] k={e.k} t={e.t:.3f} s: {e.message}" for e in evs],
            level=[EVENT_LEVELS.get(e.kind, "INFO") for e in evs],
        ),
    )


def _joined(parts: list[RunLog]) -> RunLog:
    """The batches so far as one RunLog (what the static paths are drawn from at the end)."""
    full = [p for p in parts if p.samples]
    if len(full) <= 1:
        return full[0] if full else parts[-1]
    last = parts[-1]
    traces = [p.trace for p in full if p.trace is not None]
    return RunLog(config=last.config, signals={c: np.concatenate([p.signals[c] for p in full]) for c in last.signals},
                  T=last.T, controller_columns=last.controller_columns,
                  trace=np.concatenate(traces) if traces else None, trace_columns=last.trace_columns,
                  events=[e for p in parts for e in p.events], failure=last.failure, reference=last.reference)


PATH_COLUMNS = ("t", "x1", "x2", "x1_d", "x2_d", "x1_true", "x2_true", "theta0_true")
MOTION_COLUMNS = ("t", "x1", "x2", "theta0")


def _sketch(parts: list[RunLog], motion: list[np.ndarray]) -> RunLog:
    """The batches so far for the paths while a run goes on: the samples' pose columns and, as its
    true motion, the robot's poses sent (at most ROBOT_RATE_HZ): cheap to join batch after batch."""
    last = parts[-1]
    full = [p for p in parts if p.samples] or [last]
    return RunLog(config=last.config, T=last.T, reference=last.reference,
                  signals={c: np.concatenate([p.signals[c] for p in full]) for c in PATH_COLUMNS if c in last.signals},
                  trace=np.concatenate(motion) if motion else None, trace_columns=MOTION_COLUMNS)


class Recorder:
    """Logs one run to one rr.RecordingStream (a file, a spawned viewer, a gRPC server), batch by
    batch: `send(batch)` with the run's next samples (a RunLog of them, in order), `finish(log,
    metrics)` at the end. run.rrd is one batch of the whole run (write_rrd); the live stream
    (LiveStream) sends the batches while the loop runs: the same entities, timelines and blueprint.

    The first batch sends the blueprint when `blueprint` (as a live stream's active layout: a file
    gets it as its default from `rec.save`, which a viewer applies where a later send_blueprint
    into a file is not) and what does not change; every batch sends its
    samples in columns (rr.send_columns) and re-sends the paths so far: drawn through the robot's
    poses sent while the run goes on, and as run.rrd has them (the true path from the whole
    trace) with the `final` batch.
    """

    def __init__(self, rec: rr.RecordingStream, blueprint: bool = False) -> None:
        self.rec, self.blueprint = rec, blueprint
        self.sent = 0  # samples sent
        self._parts: list[RunLog] = []
        self._law: str | None = None
        self._phase, self._every = 0, None
        self._drawn: dict = {}
        self._motion: list[np.ndarray] = []
        self._height, self._bodies = 0.0, ()

    def send(self, batch: RunLog, final: bool = False) -> None:
        rec = self.rec
        if not self._parts:
            if self.blueprint:
                rec.send_blueprint(build_blueprint(batch), make_active=True, make_default=True)
            self._height, self._bodies = drawing.model_bodies(batch.config)
            _log_scene(rec, batch, self._bodies)
            _log_styles(rec, batch)
            _log_legend(rec, batch)
        self._parts.append(batch)
        if batch.samples:
            if self._every is None:
                t = drawing.true_motion(batch)[0]
                self._every = max(1, int(round(1.0 / (ROBOT_RATE_HZ * float(np.median(np.diff(t))))))) \
                    if len(t) > 1 else 1
            self._phase, motion = _log_motion(rec, batch, self._bodies, self._height, self._phase, self._every)
            self._motion.append(motion)
            self._law = _log_samples(rec, batch, self._law)
        _log_events(rec, batch)
        if final:
            self._drawn.pop("snapshots", None)  # drawn again from the whole trace
        _log_paths(rec, _joined(self._parts) if final else _sketch(self._parts, self._motion), self._drawn)
        self.sent += batch.samples

    @property
    def batches(self) -> int:
        return len(self._parts)

    def finish(self, log: RunLog, metrics: dict) -> None:
        """The configuration, metrics and outcome of the whole run `log`."""
        self.rec.log("config", rr.TextDocument(config_markdown(log, metrics), media_type=rr.MediaType.MARKDOWN),
                     static=True)


def write_rrd(path: Path, log: RunLog, metrics: dict | None = None, video: Path | None = None) -> None:
    """Write the recording of `log` to `path` (a fresh recording id each call), with its footer.

    `metrics`: the run's metrics.json content (dwmr.logs.metrics.compute_metrics(log) when not given);
    `video`: the run's run.mp4 (dwmr.views.video), logged at `video` on sim_time, or None.
    """
    if metrics is None:
        from dwmr.logs.metrics import compute_metrics

        metrics = compute_metrics(log)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    # The recording is encoded in memory and written by Python, not by rerun's file sink: on a full
    # disk that sink blocks in its flush and holds off Ctrl-C and SIGTERM; a write from here fails
    # with one OSError. It is the recording `rec.save` writes, footer included.
    stream = rec.binary_stream()
    with rec:
        rec.send_blueprint(build_blueprint(log, video=video is not None), make_active=True, make_default=True)
        recorder = Recorder(rec)
        recorder.send(log, final=True)
        recorder.finish(log, metrics)
        if video is not None:
            from dwmr.views.video import log_video

            log_video(rec, video, log)
    rec.disconnect()
    path.write_bytes(stream.read(flush=True) or b"")


DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"  # rerun's own default (a viewer's or `rerun --serve-grpc`'s)
LIVE_INTERVAL_S = 0.1  # a live batch at most this often (wall clock): ten updates a second look live
LIVE_BUDGET = 0.03  # ... and no more often than keeps the stream's own time under this share of the run's


def grpc_url(text: str) -> str:
    """A viewer's gRPC address: a URL rerun+http[s]://HOST:PORT/proxy or rerun://..., or a port
    (on this machine, as `rerun --connect` takes it); empty: DEFAULT_URL. ValueError naming
    --connect otherwise."""
    text = str(text).strip() or DEFAULT_URL
    if DIGITS.fullmatch(text):
        text = f"rerun+http://127.0.0.1:{text}/proxy"
    url = urllib.parse.urlsplit(text)
    try:
        port = url.port
    except ValueError:
        port = None
    if url.scheme not in ("rerun", "rerun+http", "rerun+https") or url.path != "/proxy" or not url.hostname \
            or port is None or not 0 < port < 65536:
        raise ValueError(f"--connect must be a port or a URL rerun+http://HOST:PORT/proxy (rerun:// or "
                         f"rerun+https:// also), got {text!r}")
    return text


def _listening(url: str, timeout: float = 2.0) -> bool:
    u = urllib.parse.urlsplit(url)
    try:
        with socket.create_connection((u.hostname, u.port), timeout=timeout):
            return True
    except OSError:
        return False


def _rerun_executable() -> str | None:
    """The `rerun` beside this Python (its venv need not be on PATH), else PATH's."""
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else None


class LiveStream:
    """A run streamed to a viewer while it runs: the loop's observer (dwmr.runs.loop.run's `observe`).

    After each sample it looks at the growing log and sends the samples not yet sent as one batch
    through a Recorder (the mechanism that writes run.rrd) when `interval_s` of wall time have
    passed since the last batch and the stream's time so far is at most `budget` of the run's
    (a batch costs a few milliseconds: on a fast run the batches are fewer, never the cost more).
    `catch_up(log)` sends the rest when the loop has ended, `finish(log, metrics)` the run's
    configuration and metrics, `close()` flushes and disconnects. It reads the log and never
    steers the loop. `busy_s` is the wall time it spent in the loop. A stream that breaks (the
    viewer closed, or --connect named a server that is not Rerun's: "gRPC connection severed")
    stops sending and says why in `failure`; the run goes on and its run directory is written.
    """

    def __init__(self, rec: rr.RecordingStream, interval_s: float = LIVE_INTERVAL_S,
                 budget: float = LIVE_BUDGET) -> None:
        self.rec, self.interval_s, self.budget = rec, interval_s, budget
        self.recorder = Recorder(rec, blueprint=True)
        self.busy_s = 0.0
        self.failure: str | None = None
        self._growing: GrowingLog | None = None
        self._start = self._last = None

    @classmethod
    def open(cls, spawn: bool = False, connect: str | None = None, interval_s: float = LIVE_INTERVAL_S,
             budget: float = LIVE_BUDGET) -> LiveStream:
        """Start a native viewer (`spawn`; it needs a display) or connect to the viewer or gRPC server
        at `connect` (a URL or port, grpc_url). ValueError, before anything is sent, when the
        viewer cannot open or nothing listens at the URL."""
        if spawn and connect is not None:
            raise ValueError("--spawn and --connect: give one (--spawn starts a viewer, --connect uses a running one)")
        rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
        if spawn:
            if not has_display():
                raise ValueError("--spawn: no display here (DISPLAY and WAYLAND_DISPLAY are unset), so the native "
                                 "viewer cannot open; start a web viewer with `rerun --web-viewer --bind 127.0.0.1` "
                                 "and run with --connect instead (docs: Viewing and live view)")
            rr.spawn(recording=rec, executable_path=_rerun_executable())
        else:
            url = grpc_url(connect or "")
            if not _listening(url):
                raise ValueError(f"--connect {url}: nothing listens there; start a viewer (`rerun`) or a server "
                                 "(`rerun --serve-grpc`, or `rerun --web-viewer` for a browser) first")
            rec.connect_grpc(url)
        return cls(rec, interval_s, budget)

    def __call__(self, log: GrowingLog) -> None:
        self._growing = log
        now = time.perf_counter()
        if self._start is None:  # the first sample: the layout and the scene go out at once
            self._start = now
        elif now - self._last < self.interval_s or self.busy_s > self.budget * (now - self._start):
            return
        self._sending(lambda: self.recorder.send(log.log(self.recorder.sent)))
        self._last = time.perf_counter()
        self.busy_s += self._last - now

    def catch_up(self, log: RunLog) -> None:
        """Send the samples not yet sent: those of the growing log the loop ended with (`log`, its
        final RunLog, when the loop never reached the observer)."""
        rest = log if self._growing is None else self._growing.log(self.recorder.sent)
        self._sending(lambda: self.recorder.send(rest, final=True))

    def finish(self, log: RunLog, metrics: dict, video: Path | None = None) -> None:
        """The run's configuration, metrics and outcome (as in run.rrd's `config`); with `video`
        (the run's run.mp4, rendered after the run) the video and the layout with its tab."""
        self._sending(lambda: self.recorder.finish(log, metrics))
        if video is not None:
            from dwmr.views.video import log_video

            def send_video() -> None:
                log_video(self.rec, video, log)
                self.rec.send_blueprint(build_blueprint(log, video=True), make_active=True, make_default=True)

            self._sending(send_video)

    def close(self) -> None:
        """Flush (bounded in time: a viewer that went away does not hold the run) and disconnect."""
        try:
            self._sending(lambda: self.rec.flush(timeout_sec=10.0))
        finally:
            self._sending(self.rec.disconnect, always=True)

    def _sending(self, send, always: bool = False) -> None:
        """send(), unless the stream has already broken (`always`: even then); Rerun's RuntimeError
        breaks it: `failure` keeps the first reason."""
        if self.failure is not None and not always:
            return
        try:
            send()
        except RuntimeError as exc:
            self.failure = self.failure or str(exc).splitlines()[0]
