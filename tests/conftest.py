"""Shared fixtures: a synthetic RunLog with every column, for the writers and the figures."""
from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when first imported, and test modules import mujoco before dwmr
# can set it: offscreen rendering (dwmr.gym) needs EGL on a machine without a display.
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from dwmr.logs.runlog import Event, RunLog  # noqa: E402

TRACE_COLUMNS = ("t", "x1", "x2", "theta0", "phi_r", "phi_l", "v_r", "v_l")


def make_synthetic_log(samples: int = 60, T: float = 0.5, mujoco: bool = True, trace_rate: float = 1000.0) -> RunLog:
    """A plausible run: line, arc of radius 1 m, line; the law switches to w on the arc.

    Not a closed loop: the poses are made up (reference plus small offsets), which is all the
    recording and the figures need. On `mujoco=False` it looks like the kinematic plant
    (no v_r, v_l, omega_*, sat columns, no trace).
    """
    rng = np.random.default_rng(1)
    n = samples
    k = np.arange(n)
    t = k * T
    third = n // 3
    u1d = np.full(n, 0.2)
    u2d = np.where((k >= third) & (k < 2 * third), 0.2 / 1.0, 0.0)
    # Reference poses from the exact model (eq. 5), integrated sample by sample.
    xd, yd, thd = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n - 1):
        w = u2d[i]
        half = 0.5 * T * w
        psi = (T / 2) * np.sinc(half / np.pi)
        xd[i + 1] = xd[i] + 2 * psi * u1d[i] * np.cos(thd[i] + half)
        yd[i + 1] = yd[i] + 2 * psi * u1d[i] * np.sin(thd[i] + half)
        thd[i + 1] = thd[i] + T * w
    x_true = xd + 0.01 * np.sin(0.3 * t)
    y_true = yd + 0.01 * np.cos(0.2 * t) - 0.01
    th_true = thd + 0.005 * np.sin(0.5 * t)
    x1 = x_true + 0.002 * t / t[-1]
    x2 = y_true - 0.003 * t / t[-1]
    th = th_true + 0.001 * rng.standard_normal(n)
    law = np.where(u2d != 0.0, "w", "w_tilde").astype(str)
    law[5] = "w"  # one short excursion: more commutations
    w1 = u1d + 0.01 * rng.standard_normal(n)
    w2 = np.roll(u2d, -1) + 0.01 * rng.standard_normal(n)
    signals: dict[str, np.ndarray] = {
        "k": k,
        "t": t,
        "x1": x1,
        "x2": x2,
        "theta0": th,
        "xi1": np.roll(th, 1),
        "xi2": u2d.copy(),
        "x1_d": xd,
        "x2_d": yd,
        "theta0_d": thd,
        "u1_d": u1d,
        "u2_d": u2d,
        "w1": w1,
        "w2": w2,
        "law": law,
        "dist": np.abs(u2d + w2) + 0.001,
        "u1": w1,
        "u2": u2d.copy(),
        "u1_meas": w1 + 0.002 * rng.standard_normal(n),
        "u2_meas": u2d + 0.002 * rng.standard_normal(n),
        "e1": x1 - xd,
        "e2": x2 - yd,
        "e3": th - thd,
        "x1_true": x_true,
        "x2_true": y_true,
        "theta0_true": th_true,
    }
    events = [
        Event(int(i), float(t[i]), "commutation", f"law {law[i - 1]} -> {law[i]}")
        for i in range(1, n)
        if law[i] != law[i - 1]
    ]
    trace = None
    trace_columns: tuple[str, ...] = ()
    if mujoco:
        v = 3.0 + 2.0 * np.sin(0.1 * t)
        signals["v_r"] = v + 0.5 * u2d
        signals["v_l"] = v - 0.5 * u2d
        signals["omega_r"] = (u1d + 0.144 * u2d) / 0.065
        signals["omega_l"] = (u1d - 0.144 * u2d) / 0.065
        sat = np.zeros(n, dtype=bool)
        sat[third] = True
        signals["sat"] = sat
        events.append(Event(third, float(t[third]), "saturation", "v_r clipped at 12 V"))
        events.sort(key=lambda e: e.k)
        tt = np.arange(0.0, t[-1] + 0.5 / trace_rate, 1.0 / trace_rate)
        trace = np.column_stack(
            [
                tt,
                np.interp(tt, t, x_true),
                np.interp(tt, t, y_true),
                np.interp(tt, t, th_true),
                np.interp(tt, t, np.cumsum(signals["omega_r"]) * T),
                np.interp(tt, t, np.cumsum(signals["omega_l"]) * T),
                np.interp(tt, t, signals["v_r"]),
                np.interp(tt, t, signals["v_l"]),
            ]
        )
        trace_columns = TRACE_COLUMNS
    config = {  # namespaced as dwmr.runs.loop writes it
        "controller": {"controller": "exact", "eps": 0.05,
                       "poles": {"e1": [0.999, 0.99], "e2": [0.95, 0.94, 0.1], "et1": [0.989]}},
        "plant": {"plant": "mujoco" if mujoco else "kinematic"},
        "reference": {"path": "synthetic_line_arc_line", "T": T, "samples": n},
        "init_error": [0.0, 0.0, 0.0],
    }
    return RunLog(
        config=config,
        signals=signals,
        T=T,
        controller_columns=("xi1", "xi2", "w1", "w2", "law", "dist"),
        trace=trace,
        trace_columns=trace_columns,
        events=events,
        wall_s=0.01,
    )


@pytest.fixture
def synthetic_log() -> RunLog:
    """60 samples on the MuJoCo-like layout: all columns, a trace at 1 kHz, commutations, a saturation."""
    return make_synthetic_log()


@pytest.fixture
def kinematic_log() -> RunLog:
    """The same run as the kinematic plant would log it: no voltages, no trace."""
    return make_synthetic_log(mujoco=False)


@pytest.fixture
def strict_rerun():
    """Rerun raises on bad data instead of dropping it with a warning (for the recording tests)."""
    import rerun as rr

    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)
