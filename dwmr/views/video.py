"""Video of a MuJoCo run: the scene rendered offscreen after the run, `run.mp4`, and the video in run.rrd.

`dwmr run ... --video` (the MuJoCo plant only). The frames are made after the run, never during
it: frame f shows the simulated robot at sim time f / fps, posed from the plant's 1 kHz trace
(x1, x2, theta0, phi_r, phi_l, interpolated between its rows when 1000 / fps is not a whole
number of ticks) into a MjData of its own: a `RobotPhysics` built from the run's config (the same
compiled scene, the faults that edit it included: the slip patch is drawn, settled to the same
resting height and attitude). The simulation's MjData is never touched, and a run without
--video renders nothing. The trace holds no height, roll or pitch: the chassis is drawn at its
resting height and attitude (in driving they vary by micrometres; `dwmr.plants.prototype.physics`).

Views (`VideoOptions.views`), side by side in one frame, left to right in the order given:
    tracking  the MJCF's camera `track` (models/dwmr.xml: beside and above the robot, following
              its centre of mass, fixed in the world's orientation)
    top       straight down on the middle of the run's paths, framing them all (x1 right, x2 up);
              made here, at render time, since a camera in the MJCF cannot know a path's extent
Both draw the reference path (black, at the samples, drawn wider) and the true path so far (blue)
on the floor, and a light spoke on each wheel's outer face, so that the wheels are seen turning;
every frame carries its simulated time and controller sample in its top-left corner.

Encoding: H.264 (libx264, yuv420p, no B-frames) in an MP4 container, with PyAV (the optional
extra `pip install "dwmr[video]"`: its wheel ships FFmpeg). In run.rrd the same file is an
`AssetVideo` at the entity `video`, with one `VideoFrameReference` per frame on the sim_time
and sample timelines (video time = simulated time).

Rendering is mujoco.Renderer on the CPU through the OpenGL backend named by MUJOCO_GL, chosen
when mujoco is first imported (dwmr sets `egl` on Linux unless it is set: Mesa's software
renderer, no GPU or display needed; docs: Video).
"""
from __future__ import annotations

import functools
import os
import time
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from dwmr.validation import DIGITS

VIEWS = ("tracking", "top")
TRACK_CAMERA = "track"  # models/dwmr.xml
REFERENCE_RGBA = (0.02, 0.02, 0.02, 1.0)  # black on the grey floor, wider than the true path under it
TRUE_RGBA = (0.12, 0.47, 0.71, 1.0)
LINE_PX = {"reference": 5.0, "true": 2.5}  # drawn widths, pixels
SPOKE_RGBA = (0.88, 0.88, 0.88, 1.0)
MAX_SEGMENTS = 500  # per drawn path: smooth to the eye, a few hundred scene geoms at most
SHADOW_SIZE = 1024  # MuJoCo's default 4096 costs 2-3x the render time for no visible gain here
TOP_FOVY_MARGIN = 1.15  # the top view frames the paths with 15 % to spare


@dataclass(frozen=True)
class VideoOptions:
    """fps: frames per second of sim time (whole, 1-60; 25 divides the 1 kHz trace exactly);
    width, height: of each view, pixels (even, for yuv420p; 16-1920 x 16-1080);
    views: VIEWS' names, side by side in this order;
    progress: a progress bar over the frames (stderr), not part of what is written."""

    fps: int = 25
    width: int = 640
    height: int = 360
    views: tuple[str, ...] = ("tracking",)
    progress: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.fps, bool) or not isinstance(self.fps, int) or not 1 <= self.fps <= 60:
            raise ValueError(f"--video-fps must be a whole number of frames per second in [1, 60], got {self.fps!r}")
        for name, top in (("width", 1920), ("height", 1080)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= top or v % 2:
                raise ValueError(f"--video-size: the {name} must be an even number of pixels in [16, {top}], got {v!r}")
        views = tuple(self.views) if isinstance(self.views, (list, tuple)) else (self.views,)
        if not views or any(v not in VIEWS for v in views) or len(set(views)) != len(views):
            raise ValueError(f"--video-views must be one or both of {', '.join(VIEWS)} (comma-separated, "
                             f"each once), got {','.join(map(str, views)) or 'nothing'}")
        object.__setattr__(self, "views", views)

    @classmethod
    def parse(cls, fps: int | None = None, size: str | None = None, views: str | None = None) -> VideoOptions:
        """From the command line's --video-fps, --video-size WxH and --video-views A,B (None: the default)."""
        kw: dict = {}
        if fps is not None:
            kw["fps"] = fps
        if size is not None:
            w, x, h = size.partition("x")
            if not (x and DIGITS.fullmatch(w) and DIGITS.fullmatch(h)):
                raise ValueError(f"--video-size must be WIDTHxHEIGHT in pixels (e.g. 640x360), got {size!r}")
            kw["width"], kw["height"] = int(w), int(h)
        if views is not None:
            kw["views"] = tuple(v.strip() for v in views.split(","))
        return cls(**kw)


def gl_backend() -> str:
    return os.environ.get("MUJOCO_GL", "") or "default"


def check_renderer() -> None:
    """ValueError (one line) unless PyAV can encode H.264 and MuJoCo can render offscreen here."""
    try:
        import av
    except ImportError:
        raise ValueError('--video needs PyAV, the optional extra: pip install "dwmr[video]"') from None
    if "libx264" not in av.codecs_available:
        raise ValueError(f"--video: this PyAV ({av.__version__}) has no H.264 encoder (libx264)")
    import mujoco

    try:
        with mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16) as r:
            r.render()
    except Exception as exc:  # any backend failure (ImportError, FatalError, EGL errors) is one line
        message = " ".join(str(exc).split())[:200]
        raise ValueError(f"--video: MuJoCo cannot render offscreen with MUJOCO_GL={gl_backend()} "
                         f"({type(exc).__name__}: {message}); on Debian install libegl1 libopengl0 "
                         f"libegl-mesa0 libgl1-mesa-dri and use MUJOCO_GL=egl (docs: Video)") from None


def check_plant(plant: str) -> None:
    if plant != "mujoco":
        raise ValueError(f"--video renders the MuJoCo scene: it needs --plant mujoco, not --plant {plant} "
                         "(which has no bodies to draw)")


def frame_times(t_end: float, fps: int) -> np.ndarray:
    """0, 1/fps, ... up to t_end (a frame within 1e-9 s of t_end included)."""
    return np.arange(int(np.floor(t_end * fps + 1e-9)) + 1) / fps


def poses(log, times: np.ndarray) -> np.ndarray:
    """Rows (x1, x2, theta0, phi_r, phi_l) of the true motion at `times`: the trace, with the
    start pose at t = 0 (the reset: the sample-0 true pose, wheel angles 0) before its first row."""
    cols = ("x1", "x2", "theta0", "phi_r", "phi_l")
    missing = [c for c in ("t", *cols) if c not in log.trace_columns]
    if log.trace is None or len(log.trace) == 0 or missing:
        raise ValueError(f"--video: the run has no trace with {', '.join(missing) or 'rows'} (a MuJoCo run has)")
    tr = np.asarray(log.trace, dtype=float)
    s = log.signals
    start = [float(s["x1_true"][0]), float(s["x2_true"][0]), float(s["theta0_true"][0]), 0.0, 0.0]
    t = np.concatenate([[0.0], tr[:, log.trace_columns.index("t")]])
    return np.column_stack([np.interp(times, t, np.concatenate([[v], tr[:, log.trace_columns.index(c)]]))
                            for v, c in zip(start, cols)])


def _decimated(points: np.ndarray, n: int = MAX_SEGMENTS + 1) -> np.ndarray:
    if len(points) <= n:
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, n).round().astype(int))]


class SceneRenderer:
    """The run's scene in a MjData of its own, posed from trace rows and rendered per view.

    `pose(row)` places the robot (a row of `poses`), `frame(t)` renders the views side by side
    (H, W * len(views), 3) uint8, with the paths drawn up to sim time t; `robot_mask(view)` is
    the robot's pixels in one view (segmentation rendering: geoms of the chassis and its bodies);
    `cameras[view]` the camera of each view (the MJCF camera's id, or the top view's MjvCamera).
    """

    def __init__(self, log, options: VideoOptions):
        import mujoco

        from dwmr.validation import build
        from dwmr.plants.prototype.faults import Faults
        from dwmr.plants.prototype.model import ModelParams
        from dwmr.plants.prototype.physics import RobotPhysics

        plant = log.config.get("plant") or {}
        params = build(ModelParams, plant.get("model"), "model")  # the simulated robot, faults applied
        self.physics = RobotPhysics(params, Faults.from_dict(plant.get("faults") or {}).scene)
        self.model = m = self.physics.model  # this renderer's own copy (RobotPhysics copies)
        self.data = mujoco.MjData(m)
        self.options, self.T = options, log.T
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), options.width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), options.height)
        m.vis.quality.shadowsize = SHADOW_SIZE
        self.renderer = mujoco.Renderer(m, options.height, options.width)
        root = m.body("chassis").id
        self._robot_bodies = np.array([b == root or _below(m, b, root) for b in range(m.nbody)])
        # a spoke on each wheel's outer face shows it turning (a plain cylinder looks still):
        # (body, its cylinder's radius, the face's side offset along the axle)
        self._spokes = []
        for side, sign in (("right", -1.0), ("left", 1.0)):
            g = m.geom(f"{side}_wheel_visual")
            self._spokes.append((int(g.bodyid[0]), float(g.size[0]), sign * (float(g.size[1]) + 0.001)))
        s = log.signals
        self._reference = _decimated(np.column_stack([s["x1_d"], s["x2_d"]]).astype(float))
        tr = np.asarray(log.trace, dtype=float)
        cols = log.trace_columns
        self._true = _decimated(tr[:, [cols.index("t"), cols.index("x1"), cols.index("x2")]])
        self.cameras = {"tracking": m.camera(TRACK_CAMERA).id, "top": self._top_camera(mujoco)}

    def _top_camera(self, mujoco):
        """A free camera straight above the middle of the paths (x1 right, x2 up), framing them."""
        pts = np.vstack([self._reference, self._true[:, 1:]])
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        lo, hi = pts.min(axis=0) - 0.4, pts.max(axis=0) + 0.4  # the robot's size beyond its path
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = [*(0.5 * (lo + hi)), 0.0]
        cam.elevation, cam.azimuth = -90.0, 90.0
        half_fov = np.radians(0.5 * float(self.model.vis.global_.fovy))
        aspect = self.options.width / self.options.height
        half_h = 0.5 * max(hi[1] - lo[1], (hi[0] - lo[0]) / aspect)
        cam.distance = TOP_FOVY_MARGIN * half_h / np.tan(half_fov)
        return cam

    def pose(self, row: np.ndarray) -> None:
        """Place the robot at (x1, x2, theta0) resting, wheel angles (phi_r, phi_l)."""
        import mujoco

        x1, x2, th, phi_r, phi_l = (float(v) for v in row)
        d, ph = self.data, self.physics
        q = np.empty(4)
        mujoco.mju_mulQuat(q, np.array([np.cos(th / 2), 0.0, 0.0, np.sin(th / 2)]), ph.rest_quat)
        d.qpos[0:3] = (x1, x2, ph.rest_z)
        d.qpos[3:7] = q
        d.qpos[ph.wheel_qpos[0]] = phi_r
        d.qpos[ph.wheel_qpos[1]] = phi_l
        mujoco.mj_forward(self.model, d)

    def _scene(self, view: str, t: float) -> None:
        import mujoco

        r = self.renderer
        r.update_scene(self.data, camera=self.cameras[view])
        scn = r.scene
        d = self.data
        for body, radius, y in self._spokes:
            g = scn.geoms[scn.ngeom]
            mat = d.xmat[body].reshape(3, 3)
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_BOX, np.array([0.5 * radius, 0.001, 0.006]),
                                d.xpos[body] + mat @ np.array([0.5 * radius, y, 0.0]), d.xmat[body],
                                np.array(SPOKE_RGBA, dtype=np.float32))
            scn.ngeom += 1
        true = self._true[self._true[:, 0] <= t + 1e-12, 1:]
        for pts, rgba, z, px in ((self._reference, REFERENCE_RGBA, 0.002, LINE_PX["reference"]),
                                 (true, TRUE_RGBA, 0.004, LINE_PX["true"])):
            for a, b in zip(pts[:-1], pts[1:]):
                if scn.ngeom >= scn.maxgeom:
                    return
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.zeros(9),
                                    np.array(rgba, dtype=np.float32))
                mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, px, np.array([a[0], a[1], z]),
                                     np.array([b[0], b[1], z]))
                scn.ngeom += 1

    def frame(self, t: float) -> np.ndarray:
        views = []
        for view in self.options.views:
            self._scene(view, t)
            views.append(self.renderer.render())
        return time_overlay(np.concatenate(views, axis=1), t, int(t / self.T + 1e-9))

    def robot_mask(self, view: str) -> np.ndarray:
        """(H, W) bool: the pixels showing one of the robot's geoms in `view`."""
        import mujoco

        r = self.renderer
        r.update_scene(self.data, camera=self.cameras[view])
        r.enable_segmentation_rendering()
        try:
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        ids, types = seg[..., 0], seg[..., 1]
        geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        body = np.where(geom, self.model.geom_bodyid[np.clip(ids, 0, self.model.ngeom - 1)], 0)
        return geom & self._robot_bodies[body]

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@functools.lru_cache(maxsize=4)
def _font(size: int):
    """Pillow's bundled font at `size` px, loaded once (not for every frame)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def time_overlay(image: np.ndarray, t: float, k: int) -> np.ndarray:
    """`image` with `t = ... s   k = ...` in its top-left corner, white on a dark box (Pillow, which
    matplotlib brings)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(image)
    draw = ImageDraw.Draw(im)
    size = max(10, image.shape[0] // 22)
    font = _font(size)
    text = f"t = {t:6.2f} s   k = {k}"
    box = draw.textbbox((0, 0), text, font=font)
    pad = size // 3
    draw.rectangle((0, 0, box[2] + 2 * pad, box[3] + 2 * pad), fill=(20, 20, 20))
    draw.text((pad, pad), text, fill=(255, 255, 255), font=font)
    return np.asarray(im)


def _below(m, b: int, root: int) -> bool:
    while b not in (0, root):
        b = int(m.body_parentid[b])
    return b == root


def write_video(path: Path, log, options: VideoOptions) -> dict:
    """Render the run (frames at 0, 1/fps, ... up to the trace's end) and write them to `path`
    as H.264 MP4; returns what metrics.json's `video` holds."""
    import av

    t_end = float(log.trace[-1, log.trace_columns.index("t")]) if log.trace is not None and len(log.trace) else 0.0
    times = frame_times(t_end, options.fps)
    rows = poses(log, times)
    render_s = encode_s = 0.0
    bar = None
    if options.progress:
        from tqdm import tqdm

        bar = tqdm(total=len(times), unit="frame", desc="video", leave=False)
    with SceneRenderer(log, options) as scene, av.open(str(path), "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=Fraction(options.fps), options={"bf": "0", "preset": "fast"})
        stream.width, stream.height = options.width * len(options.views), options.height
        stream.pix_fmt = "yuv420p"
        stream.codec_context.time_base = Fraction(1, options.fps)
        for f, (t, row) in enumerate(zip(times, rows)):
            t0 = time.perf_counter()
            scene.pose(row)
            image = scene.frame(float(t))
            t1 = time.perf_counter()
            frame = av.VideoFrame.from_ndarray(image, format="rgb24")
            frame.pts = f
            frame.time_base = Fraction(1, options.fps)
            container.mux(stream.encode(frame))
            encode_s += time.perf_counter() - t1
            render_s += t1 - t0
            if bar is not None:
                bar.update(1)
        t1 = time.perf_counter()
        container.mux(stream.encode(None))
        encode_s += time.perf_counter() - t1
    if bar is not None:
        bar.close()
    written = {k: v for k, v in asdict(options).items() if k != "progress"}
    return {"file": Path(path).name, "frames": len(times), **written, "views": list(options.views),
            "codec": "h264", "encoder": f"libx264 (PyAV {av.__version__})", "gl": gl_backend(),
            "render_s": render_s, "encode_s": encode_s}


def log_video(rec, path: Path, log) -> None:
    """`path` (an MP4 written by write_video) into the recording `rec`: a static AssetVideo at
    `video` and a VideoFrameReference per frame at the frame's sim_time (its video time) and
    sample (the controller sample it lies in)."""
    import rerun as rr

    asset = rr.AssetVideo(path=path)
    rec.log("video", asset, static=True)
    ns = asset.read_frame_timestamps_nanos()
    t = ns / 1e9
    k = np.asarray(log.signals["k"], dtype=np.int64)
    pos = np.clip(np.searchsorted(np.asarray(log.signals["t"], dtype=float), t + 1e-12, side="right") - 1,
                  0, max(len(k) - 1, 0))
    rec.send_columns(
        "video",
        indexes=[rr.TimeColumn("sim_time", duration=ns.astype("timedelta64[ns]")),
                 rr.TimeColumn("sample", sequence=k[pos])],
        columns=rr.VideoFrameReference.columns_nanos(ns),
    )


def view():
    """The blueprint's view of the video."""
    import rerun.blueprint as rrb

    return rrb.Spatial2DView(name="Video: the MuJoCo scene rendered (run.mp4)", origin="/video")
