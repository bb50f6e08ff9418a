"""The UMBmark fit (dwmr.model.calibration) on its own model, and the calibration file."""
import json

import numpy as np
import pytest

from dwmr.model.calibration import (Manoeuvre, OdometryParams, fit, predicted_errors, read_calibration, true_end,
                              write_calibration)
from dwmr.model.references import _segment

T = 0.5
NOMINAL = OdometryParams.nominal(0.065, 0.144)


def square(T: float, side: float, turn: float) -> np.ndarray:
    """Inputs of a square driven as 4 x (a straight side, a 90 degree turn on the spot); turn = +1
    counter-clockwise, -1 clockwise."""
    line, _ = _segment(T, 20.0, side, None, "side")
    spin, _ = _segment(T, 6.0, np.pi / 2, None, "turn")
    spin = np.stack([np.zeros(len(spin)), turn * spin[:, 0]], axis=-1)
    return np.concatenate([line, spin] * 4)


def straight(T: float, length: float) -> np.ndarray:
    return _segment(T, 20.0, length, None, "line")[0]


def manoeuvres(truth: OdometryParams, odometry: OdometryParams = NOMINAL) -> list[Manoeuvre]:
    runs = [square(T, 4.0, +1), square(T, 4.0, -1), straight(T, 4.0)]
    out = []
    for u in runs:
        m = Manoeuvre(u, T, np.zeros(3), np.zeros(2))
        e = predicted_errors([m], odometry, truth)
        out.append(Manoeuvre(u, T, np.zeros(3), e))
    return out


@pytest.mark.parametrize("scales", [(1.0, 1.0, 1.0), (1.01, 1.0, 1.0), *(pytest.param(s, marks=pytest.mark.slow)
                                                                       for s in ((1.0, 0.995, 1.02), (0.9993, 0.9993, 1.0005)))])
def test_fit_recovers_the_geometry_its_model_generated(scales):
    truth = OdometryParams(*(NOMINAL.as_array() * scales))
    got = fit(manoeuvres(truth), NOMINAL)
    np.testing.assert_allclose(got.as_array(), truth.as_array(), rtol=1e-10, atol=0)


def rolled_end(inputs: np.ndarray, T: float, odometry: OdometryParams, truth: OdometryParams) -> np.ndarray:
    """End pose from the origin, by the wheels' own rolling (independent of dwmr.model.calibration): over a
    sample the wheel angles the odometry asks for are T (u1 +- (b_o / 2) u2) / r_o, each wheel rolls
    its true radius times its angle, d_R and d_L, and the robot moves on the circle those two
    distances make, turning by (d_R - d_L) / b about the centre at distance R = (d_R + d_L) / (2 turn)
    to its left. Below a turn of 1e-9 rad (the odometry's own straight sides, where the centre is
    round-off away) it moves (d_R + d_L) / 2 along the mean heading: off the arc by < 1e-18 m."""
    x, y, th = 0.0, 0.0, 0.0
    for u1, u2 in inputs:
        d_r = truth.wheel_radius_right * T * (u1 + 0.5 * odometry.wheel_separation * u2) / odometry.wheel_radius_right
        d_l = truth.wheel_radius_left * T * (u1 - 0.5 * odometry.wheel_separation * u2) / odometry.wheel_radius_left
        turn = (d_r - d_l) / truth.wheel_separation
        if abs(turn) < 1e-9:
            x, y = x + 0.5 * (d_r + d_l) * np.cos(th + 0.5 * turn), y + 0.5 * (d_r + d_l) * np.sin(th + 0.5 * turn)
            th += turn
            continue
        R = 0.5 * (d_r + d_l) / turn
        cx, cy = x - R * np.sin(th), y + R * np.cos(th)
        th += turn
        x, y = cx + R * np.sin(th), cy - R * np.cos(th)
    return np.array([x, y, th])


# both radii off the nominal and off each other (1 % and 3 %), in the odometry and in the truth
ODOMETRY_UNEQUAL = OdometryParams(*(NOMINAL.as_array() * (1.01, 1.03, 1.0)))
TRUTH_UNEQUAL = OdometryParams(*(NOMINAL.as_array() * (0.99, 1.02, 1.01)))


@pytest.mark.parametrize("which", ["ccw", "cw", "straight"])
def test_the_manoeuvre_model_is_the_wheels_exact_rolling_with_unequal_radii(which):
    """true_end (and so the fit's model) against the wheels' own rolling, the odometry's two radii
    3 % and 1 % off and the truth's 2 % and -1 %: a radius taken for the other wheel moves the end by
    centimetres. The bound is round-off on the 4 m manoeuvres."""
    u = {"ccw": square(T, 4.0, +1), "cw": square(T, 4.0, -1), "straight": straight(T, 4.0)}[which]
    for odometry in (ODOMETRY_UNEQUAL, NOMINAL):
        got = true_end(u, T, np.zeros(3), odometry, TRUTH_UNEQUAL)
        np.testing.assert_allclose(got, rolled_end(u, T, odometry, TRUTH_UNEQUAL), rtol=0, atol=1e-11)


@pytest.mark.parametrize("odometry", [NOMINAL, ODOMETRY_UNEQUAL])
def test_fit_recovers_each_radius_from_errors_measured_by_the_wheels_rolling(odometry):
    """The end errors come from the wheels' own rolling (rolled_end), not from the fit's model: the
    fit finds the right radius and the left one, each, and the separation, from the nominal odometry
    and from odometry whose radii differ by 2 %."""
    runs = [square(T, 4.0, +1), square(T, 4.0, -1), straight(T, 4.0)]
    measured = [Manoeuvre(u, T, np.zeros(3), (rolled_end(u, T, odometry, TRUTH_UNEQUAL)
                                               - rolled_end(u, T, odometry, odometry))[:2]) for u in runs]
    got = fit(measured, odometry)
    for name in OdometryParams.fields():
        assert getattr(got, name) == pytest.approx(getattr(TRUTH_UNEQUAL, name), rel=1e-10, abs=0), name


def test_a_square_one_way_cannot_separate_the_parameters():
    ms = manoeuvres(NOMINAL)[:1]
    with pytest.raises(ValueError, match="both ways"):
        fit(ms, NOMINAL)


def test_the_squares_alone_do_not_see_the_common_scale():
    """Scaling both radii and the axle alike scales every side and keeps every turn: the squares
    still close, and only a straight run of measured length sees it."""
    truth = OdometryParams(*(NOMINAL.as_array() * 1.01))
    e = predicted_errors(manoeuvres(truth)[:2], NOMINAL, truth)
    assert np.max(np.abs(e)) < 1e-12
    assert abs(predicted_errors(manoeuvres(truth)[2:], NOMINAL, truth)[0] - 0.04) < 1e-12  # 1 % of 4 m


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_calibration_file_round_trips_exactly(tmp_path, suffix):
    p = OdometryParams(0.06495123456789, 0.0650087654321, 0.28812345)
    f = tmp_path / f"cal{suffix}"
    write_calibration(f, p)
    assert read_calibration(f) == p


@pytest.mark.parametrize("text, why", [
    ("", "not valid JSON"),
    ("[]", "not a dwmr odometry calibration"),
    ('{"format": "dwmr-odometry-calibration/1", "wheel_radius_right": 0.065}', "missing wheel_radius_left"),
    ('{"format": "dwmr-odometry-calibration/1", "wheel_radius_right": 0.065, "wheel_radius_left": -1,'
     ' "wheel_separation": 0.288}', r"wheel_radius_left must be a number in \(0, 0.5\] m"),
    ('{"format": "dwmr-odometry-calibration/1", "wheel_radius_right": 0.065, "wheel_radius_left": 0.065,'
     ' "wheel_separation": NaN}', "wheel_separation must be"),
])
def test_bad_calibration_files_get_one_line(tmp_path, text, why):
    f = tmp_path / "cal.json"
    f.write_text(text)
    with pytest.raises(ValueError, match=why) as exc:
        read_calibration(f)
    assert "\n" not in str(exc.value) and str(f) in str(exc.value)


# -- the calibration in a run ---------------------------------------------------------------------
from dwmr.cli import main as dwmr_main  # noqa: E402
from dwmr.runs.spec import RunSpec, simulate  # noqa: E402

CAL = {"wheel_radius_right": 0.06505, "wheel_radius_left": 0.06490, "wheel_separation": 0.2885}


def _signals(spec):
    log = simulate(spec)
    return {k: v for k, v in log.signals.items() if v.dtype.kind == "f"}


@pytest.mark.slow
def test_calibration_applied_then_removed_reproduces_the_uncalibrated_run_bit_for_bit():
    base = RunSpec(path="circle", T=0.5)
    before = _signals(base)
    calibrated = _signals(RunSpec(path="circle", T=0.5, calibration=CAL))
    after = _signals(base)
    nominal = _signals(RunSpec(path="circle", T=0.5, calibration=dict(
        wheel_radius_right=0.065, wheel_radius_left=0.065, wheel_separation=0.288)))
    assert any(not np.array_equal(before[k], calibrated[k]) for k in before)  # it acts
    for k in before:
        np.testing.assert_array_equal(after[k], before[k])
        np.testing.assert_array_equal(nominal[k], before[k])  # the nominal geometry is the same arithmetic


@pytest.mark.slow
def test_a_calibrated_radius_scales_the_distance_driven():
    """The controller tracks the odometry: odometry that believes the wheels 0.04 % smaller drives
    the robot 0.04 % further for the same believed 2 m (the first line of the paper path, at rest at
    t = 20 s). The bound is a count of both wheels' encoders over 2 m (2e-4 m of wheel rim each,
    1e-4 relative), far below the 4e-4 effect."""
    scale = 0.9996
    cal = {"wheel_radius_right": 0.065 * scale, "wheel_radius_left": 0.065 * scale, "wheel_separation": 0.288 * scale}
    log = simulate(RunSpec(path="paper", T=0.5, calibration=cal))
    plain = simulate(RunSpec(path="paper", T=0.5))
    k = 40
    moved, moved_plain = (np.hypot(g.signals["x1_true"][k], g.signals["x2_true"][k]) for g in (log, plain))
    assert abs(moved / moved_plain - 1 / scale) < 1e-4


def test_calibration_is_refused_on_the_kinematic_plant():
    with pytest.raises(ValueError, match="calibration: applies to the MuJoCo plant"):
        RunSpec(plant="kinematic", calibration=CAL)


def test_bad_calibration_file_on_the_command_line_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "cal.toml"
    f.write_text('format = "dwmr-odometry-calibration/1"\nwheel_radius_right = 0.065\n')
    assert dwmr_main(["run", "circle", "--calibration", str(f), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--calibration" in err and "missing wheel_radius_left" in err
    assert not (tmp_path / "run").exists()
