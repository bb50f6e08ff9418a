"""Section 5.2's observations of the prototype (Figs. 7-9), checked on the default paper run.

What the paper saw and what the model shows (numbers in README.md, "The paper's observations"):
- Fig. 8, voltage peaks at the joints: reproduced. Where a segment ends at rest the wheels stop
  and stick; to start the next segment the PI must raise each voltage until the gearbox's
  breakaway torque tau_s is reached, V = tau_s / (N Kt / R) = 0.9 V, well above the 0.6 V that
  the Coulomb level needs once sliding. With the friction idealised the voltages dip to ~0.1 V
  there instead (the feed-forward cancels the friction exactly).
- Fig. 7, w1 and w2 unaffected by the commutation: reproduced.
- Fig. 9, e3 near zero: reproduced. Its small peaks at the joints, and Fig. 7's peaks in w1, are
  NOT (so not asserted): the 1 kHz PI (ki = 400 V/rad) repays the breakaway within
  (tau_s - tau_c') / (N Kt/R ki) = 1e-3 rad of wheel (0.07 mm of travel, 5 encoder counts), and
  what that leaves in w1 and e3 is within their count-by-count dither (w1 moves by ~1.8e-4 m/s,
  e3 by 47 urad per count, in both the default and the idealised run).
"""
from __future__ import annotations

import numpy as np
import pytest

from dwmr.runs.observations import paper_observations
from dwmr.plants.prototype.faults import IDEALISED_FRICTION, Faults
from dwmr.plants.prototype.motor import MotorParams
from dwmr.plants.prototype.plant import MujocoPlant
from test_friction import paper_run

MOTOR = MotorParams()


@pytest.fixture(scope="module")
def runs():
    default = paper_run(MujocoPlant(0.5))
    ideal = paper_run(MujocoPlant(0.5, faults=Faults(**IDEALISED_FRICTION)))
    return paper_observations(default), paper_observations(ideal), default


@pytest.mark.slow
def test_the_joints_are_where_the_path_stops(runs):
    """20 s and 50 s of path time; the run starts with one sample at rest (T = 0.5 s). (On the
    idealised run of the fixture, the run this test made for itself before.)"""
    _, obs, _ = runs
    assert obs["joints_s"] == [20.5, 50.5]


@pytest.mark.slow
def test_voltages_peak_at_the_joints(runs):
    """Fig. 8: at each joint, each motor's voltage has a local maximum within 1.5 s, and it climbs
    more than half way from the Coulomb running voltage tau_c / k to the breakaway voltage
    tau_s / k (k = N Kt / R): >= (tau_c + tau_s) / 2k = 0.75 V, a margin of (tau_s - tau_c) / 2k =
    0.15 V over the Coulomb level, which a sample at rest and a sliding sample both stay below
    (a sample's mean voltage reaches it only while the PI holds a stuck wheel near tau_s / k).
    The idealised friction has no such peak: its voltages dip into each joint."""
    obs, ideal, _ = runs
    k = MOTOR.torque_gain
    level = 0.5 * (MOTOR.coulomb + MOTOR.static) / k
    for wheel in ("v_r", "v_l"):
        for joint, p in zip(obs["joints_s"], obs["peaks"][wheel]):
            assert p is not None, f"{wheel}: no voltage peak at the joint at {joint} s"
            assert p["value"] >= level, (wheel, joint, p)
            assert p["height"] > 0
        assert ideal["peaks"][wheel] == [None, None]


@pytest.mark.slow
def test_the_commutation_does_not_move_w1_w2(runs):
    """Fig. 7: at every commutation between w and w~, the step of w1 and of w2 is no larger than
    the largest sample-to-sample step within 6 samples around it."""
    obs, _, log = runs
    assert len(obs["commutation"]["w1"]) >= 2  # the run does commute (eq. 21 on the arc)
    for name in ("w1", "w2"):
        for c in obs["commutation"][name]:
            assert c["step"] <= c["largest_other_step"], (name, c)


@pytest.mark.slow
def test_e3_stays_near_zero(runs):
    """Fig. 9: |e3| within 0.01 rad (the testbed's target) over the whole run, with stiction."""
    obs, _, _ = runs
    assert obs["max_abs_e3"] <= 0.01


def test_fig8s_1_khz_chatter_is_one_encoder_count_through_kp(runs):
    """Fig. 8 explains its 1 kHz chatter as the PID's answer to one encoder count in its speed
    window (views.figures.encoder_chatter). On the paper run the voltage's tick-to-tick jumps of that
    order are that step: within the integrator's own change over one tick at that error
    (ki dt x one count's speed), and on both motors."""
    from dwmr.views.figures import encoder_chatter

    _, _, log = runs
    chatter = encoder_chatter(log)
    loop = log.part("plant", "inner_loop")
    count = 2 * np.pi / (loop["counts_per_rev"] * loop["motor"]["gear"])  # rad of wheel per count
    speed = count / (loop["speed_window"] * log.part("plant", "timestep"))
    assert chatter["volts"] == pytest.approx(loop["kp"] * speed, rel=1e-12, abs=0)
    trace = np.asarray(log.trace)
    for col in ("v_r", "v_l"):
        jumps = np.abs(np.diff(trace[:, log.trace_columns.index(col)]))
        near = jumps[(jumps > 0.5 * chatter["volts"]) & (jumps < 2 * chatter["volts"])]
        assert len(near) > 1000  # the chatter is everywhere, not a few events
        bound = loop["ki"] * log.part("plant", "timestep") * speed
        assert abs(np.median(near) - chatter["volts"]) <= bound, (col, np.median(near), chatter["volts"], bound)
