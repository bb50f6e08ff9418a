"""The drive model (dwmr.model.drive), its identification from step tests on the MuJoCo robot
(dwmr.studies.drive_steps) and the drive-aware design `exact_drive` (dwmr.controllers.drive_point)."""
import json
import math
from dataclasses import fields

import numpy as np
import pytest

from clitools import run_cli
from dwmr.controllers.drive_point import TOL_M, ExactDrive
from dwmr.controllers.point import ExactPoint
from dwmr.model.calibration import OdometryParams, read_calibration, read_drive, write_calibration
from dwmr.model.drive import DriveParams, hold_pose, setpoints, travel
from dwmr.model.kinematics import step_exact
from dwmr.runs.registry import make_reference
from dwmr.runs.spec import RunSpec, simulate

L = 0.144  # the nominal half axle, m


def test_a_step_ramps_to_the_setpoint_and_the_ideal_drive_is_eq6():
    p = DriveParams()
    times = np.linspace(0.0, 0.5, 501)
    s = travel(p, (0.1, 0.1), (0.3, 0.3), times)
    assert np.allclose(s[:, 0], s[:, 1], rtol=0, atol=1e-15)  # the common mode: both wheels alike
    v = np.diff(s[:, 0]) / np.diff(times)
    assert v[-1] == pytest.approx(0.3, abs=1e-12) and np.all(np.diff(v) >= -1e-12)  # there, monotonically
    # it starts at the full-voltage rate of the common mode, a_c (1 - v/v0 - f): the first ms's mean speed
    assert (v[0] - 0.1) / 0.5e-3 == pytest.approx(p.accel_common * (1 - 0.1 / p.no_load_speed - p.friction), rel=1e-2)
    # the lost travel of a ramp at about constant rate a is D^2 / (2 a), less the lead (lead band for a
    # step far beyond the band): far below a first-order lag's tau D
    lost = 0.3 * 0.5 - s[-1, 0]
    a = p.accel_common * (1 - 0.2 / p.no_load_speed - p.friction)
    assert lost == pytest.approx(0.2 ** 2 / (2 * a) - p.lead * p.band, rel=0.1)
    # a step of one wheel within the band: its lead band tanh(D / band), less the ramp's D^2 / (2 a)
    # with the other wheel held (the harmonic mean of the modes)
    D = p.band / 2
    small = travel(p, (0.1, 0.1), (0.1 + D, 0.1), np.array([0.5]))[0]
    a1 = 2 * p.accel_common * p.accel_differential / (p.accel_common + p.accel_differential) * (
        1 - 0.1 / p.no_load_speed - p.friction)
    assert small[0] - (0.1 + D) * 0.5 == pytest.approx(p.lead * p.band * math.tanh(0.5) - D ** 2 / (2 * a1), rel=1e-2)
    assert small[1] == pytest.approx(0.1 * 0.5, abs=1e-15)
    pose = (0.3, -0.2, 0.7)
    end, v_end = hold_pose(pose, (0.0, 0.4), (0.25, 0.6), 0.5, DriveParams.instantaneous(), L)
    assert np.array(end) == pytest.approx(step_exact(np.array(pose), np.array([0.25, 0.6]), 0.5), abs=1e-15)
    assert v_end == setpoints(0.25, 0.6, L)


@pytest.mark.parametrize("bad, why", [
    ({"accel_common": -1.0}, "accel_common"), ({"accel_common": math.nan}, "accel_common"),
    ({"accel_common": math.inf}, "both finite or both inf"), ({"friction": 1.0}, "friction"),
    ({"no_load_speed": 0}, "no_load_speed"), ({"bogus": 1.0}, "bogus"), ({"friction": True}, "friction"),
    ({"lead": 0.5}, "lead"), ({"band": -0.01}, "band"),
])
def test_bad_drive_fields_are_named(bad, why):
    with pytest.raises(ValueError, match=why):
        DriveParams.from_mapping(bad)


@pytest.mark.parametrize("path, T", [("figure8", 1.0), ("paper", 0.5), ("circle", 0.05)])
def test_with_an_instantaneous_drive_it_is_exact_point_to_round_off(path, T):
    reference = make_reference(path, T)
    drive = ExactDrive(T, drive=DriveParams.instantaneous().as_dict())
    point = ExactPoint(T)
    pose = reference.poses[0] + np.array([0.05, -0.05, 0.1])
    drive.reset(reference, pose)
    point.reset(reference, pose)
    for k in range(min(reference.last + 1, 200)):
        a, b = drive.act(k, pose), point.act(k, pose)
        assert a.columns["iterations"] == 0
        assert (a.u1, a.u2) == pytest.approx((b.u1, b.u2), rel=1e-12, abs=1e-15)
        pose = step_exact(pose, np.array([b.u1, b.u2]), T)


@pytest.mark.parametrize("T", [1.0, 0.5, 0.05])
def test_on_its_own_model_the_points_error_contracts_by_z_every_sample(T):
    """The plant is the drive model itself (wheels ramp, carried across samples): the design is exact there."""
    reference = make_reference("figure8", T)
    ctl = ExactDrive(T)
    # from 5 cm a 50 ms hold cannot put the point on target at the voltage limit: 5 mm can
    pose = reference.poses[0] + np.array([0.05, -0.05, 0.1]) * min(1.0, T / 0.5)
    ctl.reset(reference, pose)
    v = (0.0, 0.0)
    errors = []
    for k in range(min(reference.last, 200)):
        act = ctl.act(k, pose)
        errors.append(np.array([act.columns["eP1"], act.columns["eP2"]]))
        pose, v = hold_pose(pose, v, (act.u1, act.u2), T, ctl.drive, ctl.half_axle)
    # the Newton tolerance bounds each sample's miss; errors add up at most geometrically
    for e0, e1 in zip(errors, errors[1:]):
        assert np.linalg.norm(e1 - ctl.z * e0) <= 2 * TOL_M


def test_calibration_files_carry_the_drive_and_old_ones_still_load(tmp_path):
    odometry = OdometryParams(0.065, 0.0651, 0.289)
    drive = DriveParams(3.0, 2.0, 1.3, 0.02)
    for name in ("c.toml", "c.json"):
        write_calibration(tmp_path / name, odometry, drive=drive)
        assert read_calibration(tmp_path / name) == odometry and read_drive(tmp_path / name) == drive
    write_calibration(tmp_path / "old.toml", odometry)  # as written before drives were identified
    assert read_calibration(tmp_path / "old.toml") == odometry and read_drive(tmp_path / "old.toml") is None
    bad = tmp_path / "bad.toml"
    bad.write_text((tmp_path / "c.toml").read_text().replace("friction = 0.02", "friction = 2.0"))
    with pytest.raises(ValueError, match="drive: drive friction"):
        read_drive(bad)


@pytest.mark.parametrize("args, why", [
    (["--controller-option", "drive.accel_common=-1"], "accel_common"),
    (["--controller-option", "drive.bogus=1"], "bogus"),
    (["--controller-option", "drive=fast"], "drive"),
    (["--controller-option", "lam=0"], "lam"),
])
def test_bad_options_get_one_line_and_exit_2(tmp_path, capsys, args, why):
    code, _, err = run_cli(capsys, "run", "circle", "--plant", "kinematic", "--controller", "exact_drive", "--T", "1",
                           "--no-rrd", "--no-figures", "--out", str(tmp_path / "run"), *args)
    assert code == 2 and why in err and len(err.strip().splitlines()) == 1


def test_a_calibration_files_drive_reaches_the_controller(tmp_path, capsys):
    drive = DriveParams(3.0, 2.0, 1.3, 0.02)
    write_calibration(tmp_path / "c.toml", OdometryParams.nominal(0.065, 0.144), drive=drive)
    code, _, err = run_cli(capsys, "run", "circle", "--controller", "exact_drive", "--T", "1", "--ensemble", "1",
                           "--calibration", str(tmp_path / "c.toml"), "--no-rrd", "--no-figures",
                           "--out", str(tmp_path / "run"))
    assert code == 0, err
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["config"]["controller"]["drive"] == drive.as_dict()
    bad = tmp_path / "bad.toml"
    bad.write_text((tmp_path / "c.toml").read_text().replace("accel_common = 3.0", "accel_common = -3.0"))
    code, _, err = run_cli(capsys, "run", "circle", "--controller", "exact_drive", "--T", "1",
                           "--calibration", str(bad), "--no-rrd", "--no-figures", "--out", str(tmp_path / "run2"))
    assert code == 2 and "accel_common" in err and len(err.strip().splitlines()) == 1


# --- identification on the MuJoCo robot -------------------------------------------------------

@pytest.fixture(scope="module")
def identified():
    from dwmr.studies.drive_steps import identify

    return identify()


@pytest.mark.slow
def test_the_defaults_are_what_identification_gives_on_the_nominal_robot(identified):
    fitted, _ = identified
    default = DriveParams()
    for f in fields(DriveParams):
        value, sigma = getattr(fitted.params, f.name), fitted.sigma[f.name]
        # within three standard errors of the fit, or the rounding of the written default
        rounding = 0.5 * 10 ** (math.floor(math.log10(abs(getattr(default, f.name)))) - 3)
        assert abs(getattr(default, f.name) - value) <= 3 * sigma + rounding, f.name


def replay(u_before, u_step, frame: str, T: float = 1.0):
    """The MuJoCo robot settled at u_before, then one hold of u_step: (start pose, end pose), the
    true poses or the odometry's (frame "true" or "measured")."""
    from dwmr.plants.prototype.plant import MujocoPlant

    plant = MujocoPlant(T)
    plant.reset(np.zeros(3))
    for _ in range(math.ceil(2.0 / T)):
        h = plant.hold(*u_before)
    start = getattr(h, frame).copy()
    return start, getattr(plant.hold(*u_step), frame)


def check_prediction(params: DriveParams, u_before, u_step, frame: str = "true", T: float = 1.0) -> tuple[float, float]:
    """(the hold's departure from eq. 6, the drive model's miss), m."""
    start, end = replay(u_before, u_step, frame, T)
    eq6 = step_exact(start, np.asarray(u_step, dtype=float), T)
    predicted, _ = hold_pose(start, setpoints(*u_before, L), u_step, T, params, L)
    return float(np.hypot(*(end[:2] - eq6[:2]))), float(np.hypot(*(end[:2] - np.array(predicted[:2]))))


@pytest.mark.slow
@pytest.mark.parametrize("u_before, u_step", [((0.15, 0.2), (0.3, -0.2)), ((0.35, 0.0), (0.2, 0.4)),
                                              ((0.0, 0.0), (0.25, 0.3)), ((0.2, 0.0), (0.3, 0.0))])
def test_the_identified_drive_predicts_held_steps_it_was_not_fitted_to(identified, u_before, u_step):
    """In the odometry's frame, the wheels' own travel: the drive's business. On the floor the rolling
    radius's difference from the nominal adds about 0.07 % of the distance (the odometry calibration's
    business), a third of a millimetre over these holds."""
    fitted, _ = identified
    departure, miss = check_prediction(fitted.params, u_before, u_step, "measured")
    assert departure > 1e-3  # a step the exact model misses by millimetres
    assert miss <= 0.1 * departure


@pytest.mark.slow
def test_the_worst_figure8_hold_is_predicted_within_a_tenth_of_its_departure():
    log = simulate(RunSpec(path="figure8", T=1.0, controller="exact_point"))
    s = log.signals
    pose = np.column_stack([s["x1_true"], s["x2_true"], s["theta0_true"]])
    u = np.column_stack([s["u1"], s["u2"]])
    departures = np.hypot(*(pose[1:, :2] - step_exact(pose[:-1], u[:-1], 1.0)[:, :2]).T)
    k = int(np.argmax(departures))
    departure, miss = check_prediction(DriveParams(), tuple(u[k - 1]), tuple(u[k]))
    # replayed alone from a settled state, the hold departs from eq. 6 as it did in the run
    assert departure == pytest.approx(departures[k], rel=0.05)
    assert miss <= 0.1 * departure
