"""Watching a run live: the run streamed in batches (dwmr.views.recording.LiveStream) holds what run.rrd
holds; `dwmr run --connect` to a local `rerun --serve-grpc`; one-line errors for --spawn and
--connect where they cannot work."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from dwmr.logs.metrics import compute_metrics
from dwmr.views.recording import APP_ID, LiveStream, grpc_url, write_rrd
from dwmr.runs.spec import RunSpec, simulate

# the time columns of a temporal component, and the component: what a viewer shows over time
TEMPORAL = [
    ("/signals/e1", "Scalars:scalars"),
    ("/signals/v_r", "Scalars:scalars"),
    ("/signals/w2", "Scalars:scalars"),
    ("/law", "StateChange:state"),
    ("/events", "TextLog:text"),
    ("/floor/reference_pose", "Points3D:positions"),
    ("/floor/robot", "Transform3D:translation"),
    ("/floor/robot", "Transform3D:quaternion"),
    ("/floor/robot/right_wheel_link", "Transform3D:quaternion"),
]
# static components the stream re-sends with its batches: the last one sent must be run.rrd's
STATIC = [
    ("/floor/true", "LineStrips3D:strips"),
    ("/floor/odometry", "LineStrips3D:strips"),
    ("/floor/reference", "LineStrips3D:strips"),
    ("/floor/snapshots", "LineStrips3D:strips"),
    ("/floor/legend", "Points3D:labels"),
    ("/config", "TextDocument:text"),
]


def _chunks(path: Path) -> list:
    return list(rr.chunk.RrdReader(path).stream())


def _temporal(chunks, entity: str, component: str) -> pa.Table:
    batches = [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static
               and component in c.to_record_batch().schema.names]
    assert batches, f"no temporal {component} at {entity}"
    table = pa.concat_tables([pa.Table.from_batches([b]).select(["sample", "sim_time", component]) for b in batches])
    return table.sort_by([("sample", "ascending"), ("sim_time", "ascending")])


def _last_static(chunks, entity: str, component: str):
    values = [c.to_record_batch().column(component).to_pylist()[-1] for c in chunks
              if c.entity_path == entity and c.is_static and component in c.to_record_batch().schema.names]
    assert values, f"no static {component} at {entity}"
    return values[-1]


def _entities(chunks) -> set[str]:
    return {c.entity_path for c in chunks} - {"/__properties"}


def _view_names(path: Path) -> list[str]:
    reader = rr.chunk.RrdReader(path)
    assert reader.blueprints(), "no blueprint"
    return sorted(v[0] for chunk in reader.stream(store=reader.blueprints()[0]).filter(
        components="ViewBlueprint:display_name")
                  for v in chunk.to_record_batch().column("ViewBlueprint:display_name").to_pylist())


def _assert_same_recording(streamed: list, streamed_views: list[str], written: Path) -> None:
    """What was streamed holds what run.rrd holds: its entities, the same rows over time on both
    timelines, the same final static content, the same layout."""
    file_chunks = _chunks(written)
    assert _entities(streamed) == _entities(file_chunks)
    for entity, component in TEMPORAL:
        a, b = _temporal(streamed, entity, component), _temporal(file_chunks, entity, component)
        assert a.num_rows == b.num_rows, (entity, component)
        for col in ("sample", "sim_time"):
            assert a.column(col).to_pylist() == b.column(col).to_pylist(), (entity, component, col)
        assert a.column(component).to_pylist() == b.column(component).to_pylist(), (entity, component)
    for entity, component in STATIC:
        assert _last_static(streamed, entity, component) == _last_static(file_chunks, entity, component), entity
    assert streamed_views == _view_names(written)


@pytest.fixture(scope="module")
def paper_run():
    log = simulate(RunSpec())
    return log, compute_metrics(log)


@pytest.mark.slow
def test_the_loop_is_not_steered_by_its_observer(paper_run):
    """A run observed after every sample (a batch each time) logs exactly the same signals."""
    log, _ = paper_run
    seen = []
    observed = simulate(RunSpec(), observe=lambda g: seen.append(g.samples))
    assert seen == list(range(1, log.samples + 1))
    assert observed.signals.keys() == log.signals.keys()
    for col, values in log.signals.items():
        np.testing.assert_array_equal(observed.signals[col], values, err_msg=col)
    np.testing.assert_array_equal(observed.trace, log.trace)
    assert [(e.k, e.kind, e.message) for e in observed.events] == [(e.k, e.kind, e.message) for e in log.events]


@pytest.mark.slow
@pytest.mark.parametrize("interval_s", [0.0, 0.05])
def test_a_run_streamed_in_batches_holds_what_run_rrd_holds(tmp_path, interval_s):
    """The live stream's batches (here into a file sink: a batch after every sample, or every
    50 ms) hold the same entities, rows over time, final paths and layout as run.rrd."""
    stream_path = tmp_path / "stream.rrd"
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    rec.save(stream_path)
    live = LiveStream(rec, interval_s=interval_s, budget=1.0)  # every batch the interval allows
    log = simulate(RunSpec(), observe=live)
    live.catch_up(log)
    metrics = compute_metrics(log)
    live.finish(log, metrics)
    live.close()
    batches = live.recorder.batches
    assert batches > (log.samples if interval_s == 0 else 2)  # the run went out in many batches
    write_rrd(tmp_path / "run.rrd", log, metrics)
    _assert_same_recording(_chunks(stream_path), _view_names(stream_path), tmp_path / "run.rrd")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
    except OSError:
        return False


@pytest.mark.slow
def test_dwmr_run_streams_to_a_local_rerun_server(tmp_path):
    """`dwmr run --connect` to `rerun --serve-grpc` on a free loopback port: exit 0, and what the
    server received (it saves its incoming stream with --save) holds what run.rrd holds."""
    port = _free_port()
    received = tmp_path / "received.rrd"
    server = subprocess.Popen([sys.executable, "-m", "rerun_cli", "--serve-grpc", "--port", str(port), "--bind",
                               "127.0.0.1", "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not _listening(port):
            assert server.poll() is None, "rerun --serve-grpc exited"
            assert time.monotonic() < deadline, "rerun --serve-grpc did not listen within 60 s"
            time.sleep(0.2)
        out = tmp_path / "run"
        done = subprocess.run([sys.executable, "-m", "dwmr", "run", "--no-figures", "--out", str(out),
                               "--connect", f"rerun+http://127.0.0.1:{port}/proxy"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        # the server writes what it received as it arrives: wait until the run's last entity is in
        deadline = time.monotonic() + 60
        while True:
            chunks = []
            if received.exists() and received.stat().st_size:
                with pytest.warns(rr.error_utils.RerunWarning, match="no footer"):  # the server's file is open
                    chunks = _chunks(received)
            if any(c.entity_path == "/config" for c in chunks) or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        time.sleep(1.0)  # let the tail of the stream land, then read it all
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    with pytest.warns(rr.error_utils.RerunWarning, match="no footer"):
        chunks = _chunks(received)
        views = _view_names(received)
    _assert_same_recording(chunks, views, out / "run.rrd")


def _dwmr(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", "--plant", "kinematic", "--no-figures",
                           *args], capture_output=True, text=True, timeout=300, env=env)


@pytest.mark.slow
def test_spawn_without_a_display_is_a_one_line_error(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = _dwmr("--out", str(tmp_path / "run"), "--spawn", env=env)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "--spawn: no display here" in done.stderr
    assert "--connect" in done.stderr and "--web-viewer" in done.stderr
    assert not (tmp_path / "run").exists()  # refused before the run


@pytest.mark.slow
def test_connect_to_nothing_or_a_bad_url_is_a_one_line_error(tmp_path):
    port = _free_port()  # free: nothing listens there
    done = _dwmr("--out", str(tmp_path / "run"), "--connect", str(port))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "nothing listens there" in done.stderr
    assert not (tmp_path / "run").exists()
    for bad in ("http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1:9876/", "rerun+http://127.0.0.1/proxy"):
        done = _dwmr("--out", str(tmp_path / "run"), f"--connect={bad}")
        assert done.returncode == 2 and done.stderr.startswith("dwmr: error: --connect must be"), bad
    done = _dwmr("--spawn", "--connect")
    assert done.returncode == 2 and "give one" in done.stderr


def test_grpc_urls():
    assert grpc_url("") == "rerun+http://127.0.0.1:9876/proxy"  # rerun's default
    assert grpc_url("9000") == "rerun+http://127.0.0.1:9000/proxy"
    assert grpc_url("rerun+https://host.example:443/proxy") == "rerun+https://host.example:443/proxy"
    for bad in ("99999", "rerun+http://:9876/proxy", "rerun+http://h:x/proxy", "paper"):
        with pytest.raises(ValueError, match="--connect"):
            grpc_url(bad)
