"""The sweep runner: parallel, atomic run directories, no recomputation, failures recorded."""
import json

from dwmr.runs import rundir
from dwmr.runs.spec import RunSpec
from dwmr.runs.sweep import run_id, sweep


def specs():
    return [RunSpec(path="circle", plant="kinematic", T=T) for T in (0.5, 1.0)] + [
        RunSpec(path="paper", plant="kinematic", T=0.5, init_error=(0.0, 0.01, 0.0))]


def test_sweep_runs_in_parallel_and_collects_one_row_per_spec(tmp_path):
    rows = sweep(specs(), tmp_path, workers=2, progress=False)
    assert [r["T"] for r in rows] == [0.5, 1.0, 0.5]
    assert all(r["failure"] == "" for r in rows)
    assert rows[0]["max_position_error_true"] < 1e-9 and rows[2]["max_position_error_true"] > 1e-3
    for s in specs():
        assert json.loads((tmp_path / run_id(s) / "metrics.json").read_text())["T"] == s.T


def test_a_restarted_sweep_recomputes_only_what_did_not_finish(tmp_path):
    first = specs()
    sweep(first[:2], tmp_path, workers=1, progress=False)
    done = tmp_path / run_id(first[0]) / "metrics.json"
    stamp = done.stat().st_mtime_ns
    rows = sweep(first, tmp_path, workers=1, progress=False)
    assert done.stat().st_mtime_ns == stamp  # not recomputed
    assert rundir.verify_run(tmp_path / run_id(first[2]), first[2].as_config())[1] == ""
    assert len(rows) == 3 and all(r["failure"] == "" for r in rows)


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    bad = RunSpec(path="paper", plant="kinematic", T=0.5, plant_options={"model": "teleport"})
    rows = sweep([bad, specs()[0]], tmp_path, workers=1, progress=False)
    assert rows[0]["failure"].startswith("ValueError: model must be one of")
    assert rows[1]["failure"] == "" and rows[1]["samples"] > 0


def test_run_ids_are_stable_and_distinct():
    a, b = RunSpec(T=0.5), RunSpec(T=0.5, eps=0.06)
    assert run_id(a) == run_id(RunSpec(T=0.5)) and run_id(a) != run_id(b)


def test_ray_backend_runs_the_same_sweep_on_a_local_instance(tmp_path):
    """CI installs the `ray` extra; without it (a default install) there is nothing to test."""
    import pytest

    pytest.importorskip("ray")
    rows = sweep(specs()[:2], tmp_path, workers=2, backend="ray", progress=False)
    ref = sweep(specs()[:2], tmp_path / "processes", workers=1, progress=False)
    assert [r["failure"] for r in rows] == ["", ""]
    assert [r["max_position_error_true"] for r in rows] == [r["max_position_error_true"] for r in ref]


def test_unknown_backend_and_zero_workers_are_rejected(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="--backend must be one of process, ray"):
        sweep(specs()[:1], tmp_path, backend="dask")
    with pytest.raises(ValueError, match="--workers must be >= 1, got 0"):  # not "all cores"
        sweep(specs()[:1], tmp_path, workers=0)


def test_a_spec_listed_twice_is_run_once(tmp_path):
    s = specs()[0]
    rows = sweep([s, s], tmp_path, workers=2, progress=False)
    assert rows[0] == rows[1] and rows[0]["failure"] == ""
    assert len([p for p in tmp_path.iterdir() if not p.name.startswith(".")]) == 1


def test_the_batched_cost_model_does_the_plants_work():
    """`dwmr throughput`'s batched inner loop is only worth timing if it drives the robots as the
    plant does: after 1 s on the bench arc every robot's wheels turn at the PID's setpoints
    (within 2 %, the inner loop's settling tolerance), the robots, started alike, stay alike, and
    their odometry is the plant's own under the same command (to 1e-6 m: the same physics and
    counts; the two differ only in floating-point order)."""
    import numpy as np

    from dwmr.tools.bench import U1, U2
    from dwmr.tools.throughput import BatchedInnerLoop, batch_at_rest

    plant, batch = batch_at_rest(4, 1)
    tick = BatchedInnerLoop(plant, batch, 1000)
    for _ in range(1000):
        tick()
    m = plant.model
    qvel = batch.bind("qvel")
    wheel = [m.jnt_dofadr[m.joint(name).id] for name in ("right_wheel", "left_wheel")]
    np.testing.assert_allclose(qvel[:, wheel], np.tile(plant.loop.setpoints(U1, U2), (4, 1)), rtol=0.02)
    np.testing.assert_array_equal(qvel, np.tile(qvel[0], (4, 1)))
    plant.reset(np.zeros(3))
    measured = [plant.hold(U1, U2) for _ in range(2)][-1].measured
    np.testing.assert_allclose(tick.odo, np.tile(measured, (4, 1)), rtol=0, atol=1e-6)
