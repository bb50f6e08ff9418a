"""`dwmr calibrate` on the MuJoCo prototype: the fitted geometry against the simulated robot's
effective geometry measured independently, the targets of a calibrated run, the command line."""
import json

import numpy as np
import pytest

from dwmr.studies.calibrate import calibrate, main as calibrate_main
from dwmr.model.calibration import read_calibration, read_drive
from dwmr.studies.drive_steps import STEPS
from dwmr.cli import main as dwmr_main
from dwmr.runs.spec import RunSpec, simulate


def effective_geometry(faults: dict) -> np.ndarray:
    """The simulated robot's effective (r_R, r_L, b), measured from the physics alone: per 1 ms tick
    of both UMBmark squares, the distance the axle centre moved along its heading against the two
    wheels' true rotations, ds = (r_R dphi_r + r_L dphi_l) / 2 (least squares), then the heading
    change against r_R dphi_r - r_L dphi_l = b dtheta. No odometry, no encoder, no fit of end points."""
    A, ds, dth, dphi = [], [], [], []
    for path in ("umbmark_ccw", "umbmark_cw"):
        tr = simulate(RunSpec(path=path, controller="kanayama", plant_options={"faults": faults})).trace
        d = np.diff(tr, axis=0)
        heading = tr[:-1, 3] + 0.5 * d[:, 3]
        A.append(0.5 * d[:, 4:6])
        ds.append(d[:, 1] * np.cos(heading) + d[:, 2] * np.sin(heading))
        dth.append(d[:, 3])
        dphi.append(d[:, 4:6])
    A, ds, dth, dphi = map(np.concatenate, (A, ds, dth, dphi))
    (r_r, r_l), *_ = np.linalg.lstsq(A, ds, rcond=None)
    turn = r_r * dphi[:, 0] - r_l * dphi[:, 1]
    return np.array([r_r, r_l, turn @ dth / (dth @ dth)])


def paper_error(controller: str, faults: dict, calibration: dict | None) -> float:
    log = simulate(RunSpec(path="paper", controller=controller, plant_options={"faults": faults} if faults else {},
                           calibration=calibration))
    s = log.signals
    return float(np.max(np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"])))


# the calibration's targets: radii within 0.01 %, axle within 0.05 %; the paper path with the calibrated
# odometry and the best design within 2 mm (nominal) and 1 cm (1 % radius and 2 % axle faults)
ROBOTS = {"nominal": ({}, 0.002), "radius 1 % and axle 2 %": ({"radius_right_scale": 1.01, "axle_scale": 1.02}, 0.01)}


@pytest.mark.slow
@pytest.mark.parametrize("faults, target", ROBOTS.values(), ids=ROBOTS.keys())
def test_calibration_finds_the_effective_geometry_and_removes_the_error_floor(tmp_path, faults, target):
    [history] = calibrate([faults], tmp_path, runs=1, rounds=3)
    fitted = history[-1].fitted.as_array()
    truth = effective_geometry(faults)
    rel = fitted / truth - 1
    assert np.all(np.abs(rel[:2]) < 1e-4), rel
    assert abs(rel[2]) < 5e-4, rel
    # the effective radius is below the geometric one by about half the contact penetration
    # (~0.1 mm): calibration finds what the MJCF's nominal 65 mm does not say
    geometric = 0.065 * np.array([faults.get("radius_right_scale", 1.0), 1.0])
    assert np.all((fitted[:2] < geometric) & (fitted[:2] > geometric * (1 - 2e-3)))
    # the best design of the paper path on calibrated odometry (the linear MPC, dwmr/controllers/mpc.py)
    calibration = history[-1].fitted.as_dict()
    assert paper_error("mpc", faults, calibration) <= target
    if faults:  # without calibration the same robot misses by decimetres
        assert paper_error("mpc", faults, None) > 10 * target


@pytest.mark.slow
def test_dwmr_calibrate_writes_a_calibration_that_dwmr_run_reads(tmp_path, capsys):
    out = tmp_path / "cal"
    assert calibrate_main(["--fault", "axle_scale=1.01", "--side", "2", "--runs", "1", "--rounds", "2",
                           "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["fitted"] == read_calibration(out / "calibration.toml").as_dict()
    # the drive identified on the same robot is the file's [drive] table, with the report's step lags
    assert report["drive"]["params"] == read_drive(out / "calibration.toml").as_dict()
    assert len(report["drive"]["steps"]) == len(STEPS) and "## Drive" in (out / "report.md").read_text()
    # the fitted separation carries the 1 % fault (and the contact's small effective offset)
    assert abs(report["fitted"]["wheel_separation"] / 0.288 / 1.01 - 1) < 1e-3
    assert report["max_end_error_after_m"]["umbmark_ccw"] < 0.1 * report["max_end_error_before_m"]["umbmark_ccw"]
    capsys.readouterr()
    assert dwmr_main(["run", "circle", "--fault", "axle_scale=1.01", "--calibration", str(out / "calibration.toml"),
                      "--no-rrd", "--no-figures", "--out", str(tmp_path / "run")]) == 0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["config"]["spec"]["calibration"] == report["fitted"]


@pytest.mark.parametrize("argv, why", [
    (["--side", "0"], "--side"),
    (["--side", "nan"], "--side"),
    (["--runs", "0"], "--runs"),
    (["--rounds", "11"], "--rounds"),
    (["--fault", "bogus=1"], "bogus"),
    (["--fault", "axle_scale=3"], "axle_scale"),
    (["--controller", "nope"], "--controller"),
    (["--fault", "axle_scale=1.01", "--fault", "axle_scale=1.02"], "given twice"),
])
def test_bad_calibrate_arguments_exit_2_with_one_line(tmp_path, capsys, argv, why):
    with pytest.raises(SystemExit) as exc:
        code = calibrate_main([*argv, "--out", str(tmp_path / "cal")])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and why in err
    assert not (tmp_path / "cal").exists()


def test_calibrate_never_writes_into_a_users_folder(tmp_path, capsys):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("x")
    assert calibrate_main(["--out", str(mine)]) == 2
    assert "not a dwmr study folder" in capsys.readouterr().err
    assert sorted(p.name for p in mine.iterdir()) == ["chapter1.tex"]
