"""Performance figures against closed-form geometry."""
import numpy as np
import pytest

from dwmr.evaluation import path_deviation, performance
from dwmr.runlog import RunLog


def two_sample_log(true_theta0, u1, u2, T=1.0):
    """Reference: a straight unit chord along +x1; robot: same end points, its own held arc."""
    sig = {
        "k": np.array([0, 1]), "t": np.array([0.0, T]),
        "x1_d": np.array([0.0, 1.0]), "x2_d": np.zeros(2), "theta0_d": np.zeros(2),
        "u1_d": np.array([1.0 / T, 0.0]), "u2_d": np.zeros(2),
        "x1_true": np.array([0.0, 1.0]), "x2_true": np.zeros(2), "theta0_true": np.array([true_theta0, 0.0]),
        "u1": np.array([u1, 0.0]), "u2": np.array([u2, 0.0]), "law": np.array(["w", "w"]),
    }
    return RunLog(config={"T": T}, signals=sig)


@pytest.mark.parametrize("phi", [0.1, 0.3, 0.6])
def test_path_deviation_between_samples_is_the_sagitta_of_the_robots_arc(phi):
    """An arc through both chord ends, turning by 2 phi: radius c / (2 sin phi), sagitta R (1 - cos phi)."""
    T, c = 1.0, 1.0
    R = c / (2 * np.sin(phi))
    log = two_sample_log(true_theta0=-phi, u1=R * 2 * phi / T, u2=2 * phi / T, T=T)
    sagitta = R * (1 - np.cos(phi))
    # sampled at T / 20 the arc's extreme is missed by at most R (1 - cos(phi / 20)) < 1e-3 sagitta
    assert path_deviation(log) == pytest.approx(sagitta, rel=2e-3)
    perf = performance(log)
    assert perf["max_position_error_true"] == 0.0  # at the samples the robot is exactly on the path


def test_a_parallel_offset_is_measured_as_such():
    log = two_sample_log(true_theta0=0.0, u1=1.0, u2=0.0)
    log.signals["x2_true"] = log.signals["x2_true"] + 0.03
    assert path_deviation(log) == pytest.approx(0.03, abs=1e-12)
    assert performance(log)["iae"] == pytest.approx(2 * 0.03, abs=1e-12)
