"""The .rrd written by dwmr.views.recording, read back without a viewer (rr.chunk.RrdReader)."""
from __future__ import annotations


import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from dwmr.views.recording import SIGNALS, write_rrd
from rrdtools import seconds, static, temporal

SIGNAL_COLUMNS = [col for col, _, _ in SIGNALS] + ["xi1", "xi2", "w1", "w2", "dist"]  # generic, then declared


pytestmark = pytest.mark.usefixtures("strict_rerun")  # tests/conftest.py


@pytest.fixture
def rrd(tmp_path, synthetic_log):
    path = tmp_path / "run.rrd"
    write_rrd(path, synthetic_log)
    return path


def test_file_has_footer_recording_and_blueprint(rrd):
    reader = rr.chunk.RrdReader(rrd)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1
    # store() needs the footer's manifest: it is there only if the stream was finished.
    assert len(reader.store()) > 0


def test_fresh_recording_id_per_call(tmp_path, synthetic_log):
    ids = set()
    for i in range(2):
        path = tmp_path / f"run{i}.rrd"
        write_rrd(path, synthetic_log)
        ids.add(rr.chunk.RrdReader(path).recordings()[0].recording_id)
    assert len(ids) == 2


@pytest.mark.parametrize("column", SIGNAL_COLUMNS)
def test_signal_one_value_per_sample_equal_to_runlog(rrd, synthetic_log, column):
    s = synthetic_log.signals
    table = temporal(rrd, f"/signals/{column}", "Scalars:scalars")
    assert table.num_rows == synthetic_log.samples
    np.testing.assert_array_equal(table.column("sample").to_numpy(), s["k"])
    np.testing.assert_allclose(seconds(table.column("sim_time")), s["t"], rtol=0, atol=1e-9)
    values = table.column("Scalars:scalars").to_pylist()
    assert all(len(v) == 1 for v in values)
    np.testing.assert_array_equal(np.array([v[0] for v in values]), np.asarray(s[column], dtype=np.float64))


def test_series_are_named(rrd):
    names = static(rrd, "/signals/e3", "SeriesLines:names")
    assert names == [["e3 = theta0 - theta0d [rad]"]]


def test_law_state_timeline(rrd, synthetic_log):
    s = synthetic_log.signals
    table = temporal(rrd, "/law", "StateChange:state")
    k_change = table.column("sample").to_numpy()
    states = [v[0] for v in table.column("StateChange:state").to_pylist()]
    assert k_change[0] == 0
    assert len(states) == 1 + sum(1 for e in synthetic_log.events if e.kind == "commutation")
    # Holding each state until the next change reproduces the law column sample by sample.
    held = np.array(states)[np.searchsorted(k_change, s["k"], side="right") - 1]
    np.testing.assert_array_equal(held, s["law"])
    config = static(rrd, "/law", "StateConfiguration:values")
    assert config == [["w", "w_tilde"]]


def test_events_text_log(rrd, synthetic_log):
    table = temporal(rrd, "/events", "TextLog:text")
    texts = [v[0] for v in table.column("TextLog:text").to_pylist()]
    assert len(texts) == len(synthetic_log.events)
    kinds = {e.kind for e in synthetic_log.events}
    assert {"commutation", "saturation"} <= kinds
    for ev in synthetic_log.events:
        assert any(f"[{ev.kind}] k={ev.k}" in t and ev.message in t for t in texts)
    levels = temporal(rrd, "/events", "TextLog:level").column("TextLog:level").to_pylist()
    assert ["WARN"] in levels and ["INFO"] in levels


def test_paths_and_robot(rrd, synthetic_log):
    s = synthetic_log.signals
    for entity, xs, ys in (("/floor/reference", "x1_d", "x2_d"), ("/floor/odometry", "x1", "x2")):
        strips = static(rrd, entity, "LineStrips3D:strips")
        assert len(strips) == 1 and len(strips[0]) == 1
        pts = np.array(strips[0][0])
        np.testing.assert_allclose(pts[:, 0], s[xs], rtol=0, atol=1e-6)  # stored as float32
        np.testing.assert_allclose(pts[:, 1], s[ys], rtol=0, atol=1e-6)
    true = np.array(static(rrd, "/floor/true", "LineStrips3D:strips")[0][0])
    assert len(true) > synthetic_log.samples  # from the 1 kHz trace
    robot = temporal(rrd, "/floor/robot", "Transform3D:translation")
    # the 1 kHz trace, shown at ROBOT_RATE_HZ: every tenth row
    assert robot.num_rows == len(synthetic_log.trace[::10])
    half_sizes = static(rrd, "/floor/robot/chassis/chassis_visual", "Boxes3D:half_sizes")[0]
    np.testing.assert_allclose(half_sizes, [[0.21, 0.16, 0.13]], rtol=1e-6)
    for side in ("left", "right"):
        radii = static(rrd, f"/floor/robot/{side}_wheel_link/{side}_wheel_visual", "Cylinders3D:radii")[0]
        np.testing.assert_allclose(radii, [0.065], rtol=1e-6)


def test_config_document(rrd, synthetic_log):
    text = static(rrd, "/config", "TextDocument:text")[0][0]
    assert synthetic_log.config["reference"]["path"] in text
    assert "eps" in text and "max_position_error_true" in text  # metrics computed when not given
    assert static(rrd, "/config", "TextDocument:media_type") == [["text/markdown"]]


def test_kinematic_plant_logs_what_is_there(tmp_path, kinematic_log):
    path = tmp_path / "run.rrd"
    write_rrd(path, kinematic_log)
    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(path).stream()}
    assert "/signals/w1" in entities and "/signals/e3" in entities
    assert "/signals/v_r" not in entities and "/signals/v_l" not in entities
    robot = temporal(path, "/floor/robot", "Transform3D:translation")
    assert robot.num_rows == kinematic_log.samples  # from the samples: no trace
    xyz = np.array(robot.column("Transform3D:translation").to_pylist()).reshape(-1, 3)
    np.testing.assert_allclose(xyz[:, 0], kinematic_log.signals["x1_true"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(xyz[:, 1], kinematic_log.signals["x2_true"], rtol=0, atol=1e-6)


def test_default_blueprint_has_the_paper_layout(rrd):
    reader = rr.chunk.RrdReader(rrd)
    stream = reader.stream(store=reader.blueprints()[0]).filter(components="ViewBlueprint:class_identifier")
    kinds = [v[0] for chunk in stream for v in chunk.to_record_batch().column("ViewBlueprint:class_identifier").to_pylist()]
    assert kinds.count("3D") == 2  # the floor plan, looking down, and the robot in 3D
    assert "StateTimeline" in kinds and "TextLog" in kinds and "TextDocument" in kinds
    assert kinds.count("TimeSeries") >= 6  # Figs. 7 (2), 8, 9 (2), distance to S-bar
    names = [
        v[0]
        for chunk in reader.stream(store=reader.blueprints()[0]).filter(components="ViewBlueprint:display_name")
        for v in chunk.to_record_batch().column("ViewBlueprint:display_name").to_pylist()
    ]
    for fig in ("Fig. 5", "Fig. 6", "Fig. 7", "Fig. 8", "Fig. 9"):
        assert any(n.startswith(fig) for n in names), fig


def test_the_viewer_opens_the_recording_in_its_layout(rrd):
    """The recording activates its blueprint (a default one alone is not applied by the viewer
    when it comes after the data, as an in-memory recording sends it; seen in the web viewer)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    rerun = Path(sys.executable).parent / "rerun"
    rerun = str(rerun) if rerun.exists() else shutil.which("rerun")
    if rerun is None:
        pytest.skip("no rerun executable beside this Python or on PATH")
    printed = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, check=True).stdout
    blueprint = rr.chunk.RrdReader(rrd).blueprints()[0].recording_id
    commands = [line for line in printed.splitlines() if line.startswith("BlueprintActivationCommand")]
    assert len(commands) == 1 and blueprint in commands[0] and "make_active: true" in commands[0], commands


def test_the_3d_view_rides_with_the_robot(rrd):
    """The 3D view's origin is the robot's own frame, so its camera follows the robot to the end of
    any path (an eye in world coordinates left it a speck at the end of the paper's 71 s)."""
    reader = rr.chunk.RrdReader(rrd)
    views = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).filter(
            components=["ViewBlueprint:display_name", "ViewBlueprint:space_origin"]):
        batch = chunk.to_record_batch()
        for name, origin in zip(batch.column("ViewBlueprint:display_name").to_pylist(),
                                batch.column("ViewBlueprint:space_origin").to_pylist()):
            views[name[0]] = origin[0]
    assert views["Robot in 3D (true motion)"] == "/floor/robot"


def test_slip_patch_is_drawn_on_the_floor_plan(tmp_path, synthetic_log):
    synthetic_log.config["plant"]["faults"] = {"slip_patch": [1.0, 0.5, 0.25, 0.2, 0.1]}
    path = tmp_path / "patch.rrd"
    write_rrd(path, synthetic_log)
    centers = static(path, "/floor/slip_patch", "Boxes3D:centers")[0]
    half = static(path, "/floor/slip_patch", "Boxes3D:half_sizes")[0]
    np.testing.assert_allclose(np.ravel(centers)[:2], [1.0, 0.5])
    np.testing.assert_allclose(np.ravel(half)[:2], [0.25, 0.2])


def test_wheels_turn_with_the_simulated_wheel_angles(rrd, synthetic_log):
    """Each wheel body's rotation is its hinge angle from the trace about the axle (+y), xyzw."""
    cols = synthetic_log.trace_columns
    for side in ("right", "left"):
        table = temporal(rrd, f"/floor/robot/{side}_wheel_link", "Transform3D:quaternion")
        q = np.array(table.column("Transform3D:quaternion").to_pylist()).reshape(-1, 4)
        phi = synthetic_log.trace[::10, cols.index(f"phi_{side[0]}")]  # at ROBOT_RATE_HZ
        np.testing.assert_allclose(q[:, 1], np.sin(phi / 2), rtol=0, atol=1e-6)
        np.testing.assert_allclose(q[:, 3], np.cos(phi / 2), rtol=0, atol=1e-6)
        np.testing.assert_allclose(q[:, [0, 2]], 0.0, rtol=0, atol=1e-7)
        assert static(rrd, f"/floor/robot/{side}_wheel_link/spoke", "LineStrips3D:strips")


def test_a_real_runs_recording_shows_its_metrics_and_namespaced_config(tmp_path):
    """Not the synthetic fixture: a run through `execute`. The Metrics section is metrics.json's
    (computed once, before the recording was written), not just the loop's wall time, and the
    configuration is shown per part."""
    import json

    from dwmr.runs.spec import RunSpec, execute

    out = tmp_path / "run"
    metrics = execute(RunSpec(path="circle", plant="kinematic", controller="exact"), out, figures=False)
    assert metrics == json.loads((out / "metrics.json").read_text())
    text = static(out / "run.rrd", "/config", "TextDocument:text")[0][0]
    section = text.split("## Metrics")[1].split("## Configuration")[0]
    for key in ("max_position_error_true", "max_path_deviation", "iae", "effort", "switches", "wall_s"):
        assert f"| {key} | " in section, key
    assert f"| switches | {metrics['switches']} |" in section and '"law_counts"' in section
    config = text.split("## Configuration")[1]
    for part in ("### spec", "### controller", "### plant", "### reference"):
        assert part in config
    assert set(metrics["config"]) == {"spec", "controller", "plant", "reference", "init_error"}
