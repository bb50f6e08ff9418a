"""`dwmr run --video`: the MuJoCo scene rendered offscreen from the trace, run.mp4, the video in run.rrd.

The renderer needs OpenGL offscreen (EGL: Debian's libegl1, libopengl0, libegl-mesa0,
libgl1-mesa-dri) and PyAV (the extra `video`). Without them the tests here are skipped on a
developer's machine, but fail in CI (CI=true), which installs both (.ci/run).
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from dwmr.runs.spec import RunSpec, execute, simulate

# a short run that turns: a 0.5 m circle in 12 s at T = 0.1 s (122 samples, 12.2 s of trace)
SPEC = RunSpec(path="circle", path_options={"radius": 0.5, "duration": 12.0}, T=0.1)


@pytest.fixture(scope="module")
def renderer():
    from dwmr.views.video import check_renderer

    try:
        check_renderer()
    except ValueError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI must be able to render: {exc}")
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def log(renderer):
    return simulate(SPEC)


def _centroid(mask: np.ndarray) -> np.ndarray:
    """(column, row) of the mask's pixels' mean."""
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def test_frames_are_posed_from_the_trace_rows_at_their_times(log):
    """At 25 fps every frame falls on a 1 kHz trace row: its pose is that row's (to round-off: the
    trace's times are sums of 1 ms steps, the frame's f / 25, an ulp apart); frame
    0 is the start (the sample-0 true pose, wheels at 0); at 30 fps frames lie between rows, and
    their poses between those rows' values."""
    from dwmr.views.video import frame_times, poses

    cols = log.trace_columns
    tr = log.trace
    t_end = tr[-1, cols.index("t")]
    times = frame_times(t_end, 25)
    assert len(times) == round(t_end * 25) + 1 and times[-1] == pytest.approx(t_end, abs=1e-9)
    rows = poses(log, times)
    picked = [cols.index(c) for c in ("x1", "x2", "theta0", "phi_r", "phi_l")]
    for f in (1, 7, 100, len(times) - 1):
        i = int(np.argmin(np.abs(tr[:, 0] - times[f])))
        assert abs(tr[i, 0] - times[f]) < 1e-9
        np.testing.assert_allclose(rows[f], tr[i, picked], rtol=1e-12, atol=1e-15)
    s = log.signals
    np.testing.assert_array_equal(rows[0], [s["x1_true"][0], s["x2_true"][0], s["theta0_true"][0], 0.0, 0.0])
    between = poses(log, frame_times(t_end, 30))[1:]  # 1/30 s is no whole number of ticks
    after = np.searchsorted(tr[:, 0], frame_times(t_end, 30)[1:])
    lo, hi = tr[after - 1][:, picked], tr[np.minimum(after, len(tr) - 1)][:, picked]
    assert np.all((between >= np.minimum(lo, hi) - 1e-12) & (between <= np.maximum(lo, hi) + 1e-12))


def test_the_robot_is_in_view_and_moves_as_the_trace_says(log):
    """Top view: the robot's pixels (segmentation rendering) move across the image by the trace's
    displacement through the camera's own projection (worked out here from its lookat, distance
    and field of view, not by MuJoCo); tracking view: the robot stays in the middle while the
    frames change (the floor moves under it)."""
    from dwmr.views.video import SceneRenderer, VideoOptions, poses

    W, H = 160, 120
    opt = VideoOptions(width=W, height=H, views=("tracking", "top"))
    times = np.array([0.0, 3.0, 6.0, 9.0, 12.0])
    rows = poses(log, times)
    tops, tracks, frames = [], [], []
    with SceneRenderer(log, opt) as scene:
        cam = scene.cameras["top"]
        fovy = np.radians(float(scene.model.vis.global_.fovy))
        shell = scene.model.geom("chassis_visual")
        roof = scene.physics.rest_z + shell.pos[2] + shell.size[2]  # what the top view sees first
        for t, row in zip(times, rows):
            scene.pose(row)
            frames.append(scene.frame(float(t)))
            tops.append(scene.robot_mask("top"))
            tracks.append(scene.robot_mask("tracking"))
    assert frames[0].shape == (H, 2 * W, 3) and frames[0].dtype == np.uint8

    # pixels per metre, at the chassis roof, of a camera straight down from `distance` above the
    # floor with vertical field of view fovy
    f = 0.5 * H / ((cam.distance - roof) * np.tan(0.5 * fovy))
    # where the chassis' silhouette centre is: 0.08-0.12 m ahead of the axle (shell centred 0.12 m
    # ahead, wheels and motors on the axle), so 0.1 +- 0.05 m
    ahead = 0.1
    pred = np.column_stack([rows[:, 0] + ahead * np.cos(rows[:, 2]), rows[:, 1] + ahead * np.sin(rows[:, 2])])
    pixel = np.column_stack([0.5 * W + f * (pred[:, 0] - cam.lookat[0]), 0.5 * H - f * (pred[:, 1] - cam.lookat[1])])
    seen = np.array([_centroid(m) for m in tops])
    robot_px = f * 0.42 * 0.32 * f  # the shell's footprint, pixels
    for m in tops:
        assert m.sum() > 0.5 * robot_px, "the robot is not in the top view"
    tol = 0.05 * f + 1.5  # the silhouette centre's uncertainty along the robot, and a pixel's rounding
    np.testing.assert_allclose(seen, pixel, rtol=0, atol=tol)
    # and the check has teeth: between frames the robot moves by more than the tolerance, and
    # across the run by ten times more
    assert np.all(np.linalg.norm(pixel[1:] - pixel[:-1], axis=1) > 2 * tol)
    assert np.linalg.norm(pixel[:, None] - pixel[None], axis=2).max() > 10 * tol

    for m in tracks:  # the tracking camera keeps the robot in the middle third of its view
        assert m.sum() > 0.02 * W * H
        c = _centroid(m)
        assert W / 3 < c[0] < 2 * W / 3 and H / 3 < c[1] < 2 * H / 3, c
    left = [fr[:, :W].astype(int) for fr in frames]
    assert all(np.abs(a - b).mean() > 2.0 for a, b in zip(left[:-1], left[1:]))  # the scene moves


@pytest.mark.slow
def test_run_writes_run_mp4_and_the_video_on_sim_time(renderer, tmp_path):
    import av
    import rerun as rr
    from rrdtools import seconds, static, temporal

    from dwmr.views.video import VideoOptions

    opt = VideoOptions(fps=5, width=64, height=48, views=("tracking", "top"))
    metrics = execute(SPEC, tmp_path / "run", figures=False, video=opt)
    out = tmp_path / "run"
    # frames at 0, 1/fps, ... to the trace's end: the plant holds every sample for T
    t_end = metrics["samples"] * SPEC.T
    expected = int(np.floor(t_end * opt.fps + 1e-9)) + 1
    assert metrics["video"]["frames"] == expected == 62
    with av.open(str(out / "run.mp4")) as c:
        stream = c.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert (stream.width, stream.height) == (2 * opt.width, opt.height)
        pts = [fr.time for fr in c.decode(video=0)]
    assert len(pts) == expected
    np.testing.assert_allclose(pts, np.arange(expected) / opt.fps, rtol=0, atol=1e-6)

    rrd = out / "run.rrd"
    refs = temporal(rrd, "/video", "VideoFrameReference:timestamp")
    sim_time = seconds(refs.column("sim_time"))
    np.testing.assert_allclose(sim_time, np.arange(expected) / opt.fps, rtol=0, atol=1e-9)
    video_time = np.array(refs.column("VideoFrameReference:timestamp").to_pylist(), dtype=float).ravel() / 1e9
    np.testing.assert_allclose(video_time, sim_time, rtol=0, atol=1e-9)
    k = refs.column("sample").to_numpy()
    np.testing.assert_array_equal(k, np.minimum(np.floor(sim_time / SPEC.T + 1e-9), metrics["samples"] - 1))
    blob = static(rrd, "/video", "AssetVideo:blob")[0]
    assert bytes(np.asarray(blob, dtype=np.uint8).ravel()) == (out / "run.mp4").read_bytes()
    assert rr.__version__.startswith("0.41")

    # the video observes: the run's signals are those of the same run without it
    plain = execute(SPEC, tmp_path / "plain", rrd=False, figures=False)
    assert plain["samples"] == metrics["samples"]
    assert (tmp_path / "plain" / "signals.csv").read_bytes() == (out / "signals.csv").read_bytes()


def dwmr(*args):
    return subprocess.run([sys.executable, "-m", "dwmr", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.slow
@pytest.mark.parametrize("args, name", [
    (["--plant", "kinematic", "--video"], "--video"),
    (["--video", "--video-size", "641x360"], "--video-size"),
    (["--video", "--video-size", "big"], "--video-size"),
    (["--video", "--video-views", "side"], "--video-views"),
    (["--video", "--video-views", "top,top"], "--video-views"),
    (["--video", "--video-fps", "0"], "--video-fps"),
    (["--video", "--video-fps", "120"], "--video-fps"),
    (["--video-fps", "30"], "--video-fps"),  # without --video
])
def test_bad_video_options_are_one_line_and_exit_2_before_anything_runs(tmp_path, args, name):
    out = tmp_path / "run"
    res = dwmr("run", "circle", "--no-figures", "--out", str(out), *args)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in res.stderr, res.stderr
    assert not out.exists()


@pytest.mark.slow
def test_a_live_stream_gets_the_video_at_the_end(renderer, tmp_path):
    """With --video and --spawn / --connect the viewer gets the video too, after the run (it is
    rendered then): the stream holds run.rrd's video entity, frame for frame."""
    import uuid

    import rerun as rr
    from rrdtools import temporal

    from dwmr.runs import rundir
    from dwmr.views.recording import APP_ID, LiveStream
    from dwmr.views.video import VideoOptions

    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    streamed = tmp_path / "streamed.rrd"
    rec.save(streamed)  # a stand-in for a viewer: what the stream sends, in a file
    live = LiveStream(rec)
    log = simulate(SPEC, observe=live)
    live.catch_up(log)
    out = tmp_path / "run"
    metrics = rundir.write_run_dir(out, log, figures=False, video=VideoOptions(fps=5, width=64, height=48))
    live.finish(log, metrics, video=out / "run.mp4")
    live.close()
    got = temporal(streamed, "/video", "VideoFrameReference:timestamp")
    want = temporal(out / "run.rrd", "/video", "VideoFrameReference:timestamp")
    assert got.num_rows == want.num_rows == metrics["video"]["frames"]
    assert got.column("sim_time").to_pylist() == want.column("sim_time").to_pylist()


def test_every_frame_carries_its_time_in_the_top_left_corner():
    """time_overlay writes `t = ... s   k = ...` white on a dark box in the corner and touches nothing
    else; two times give two different corners."""
    from dwmr.views.video import time_overlay

    grey = np.full((360, 640, 3), 128, dtype=np.uint8)
    a, b = time_overlay(grey, 1.0, 2), time_overlay(grey, 12.5, 25)
    corner = (slice(0, 40), slice(0, 260))
    assert (a[corner] >= 250).all(axis=-1).sum() > 20  # the text's white pixels
    assert (a[corner] <= 30).all(axis=-1).sum() > 200  # its dark box
    assert not np.array_equal(a[corner], b[corner])
    rest = np.ones(grey.shape[:2], dtype=bool)
    rest[:60, :320] = False
    assert (a[rest] == 128).all() and (grey == 128).all()  # the input is not drawn on
