"""The compiled inner-loop kernel (numba, the `fast` extra) against the Python kernel, its oracle:
the same runs give the same signals and traces bit for bit (np.array_equal, not a tolerance: the
compiled copy does the same float64 operations in the same order and calls the same mj_step)."""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from dwmr.plants.prototype import injection
from dwmr.plants.prototype.faults import IDEALISED_FRICTION
from dwmr.plants.prototype.kernel_choice import compiled_available, prefer_compiled
from dwmr.plants.prototype.plant import MujocoPlant
from dwmr.runs.spec import RunSpec, build, simulate

# every fault the plant handles, inside a hold (encoders, delay, battery) and before (the rest)
EVERY_FAULT = {"encoder_noise_counts": 1.5, "missed_count_prob": 0.05, "radius_right_scale": 1.02,
               "radius_left_scale": 0.99, "axle_scale": 1.01, "floor_friction": 0.8,
               "slip_patch": (0.6, 0.2, 0.3, 0.3, 0.3), "castor_friction": 0.05, "stiction_ratio": 2.0,
               "compensation_ratio": 0.6, "gearbox_spread": 0.2, "payload_mass": 2.0, "delay_s": 0.02,
               "battery_start_v": 12.5, "battery_end_v": 10.0, "battery_sag_s": 5.0, "seed": 7}
SHORT = {"path": "figure8", "path_options": {"duration": 8.0}}
CASES = {
    "paper": pytest.param(RunSpec(), marks=pytest.mark.slow),
    "paper-T0.005": pytest.param(RunSpec(T=0.005), marks=pytest.mark.slow),
    "every-fault": RunSpec(T=0.1, plant_options={"faults": EVERY_FAULT}, **SHORT),
    "mpc": RunSpec(T=0.1, controller="mpc", **SHORT),
    "idealised-friction": RunSpec(T=0.1, plant_options={"faults": IDEALISED_FRICTION}, **SHORT),
}


def _run(spec: RunSpec, kernel: str, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("DWMR_KERNEL", kernel)
    parts = build(spec)
    assert parts[1].kernel == kernel
    return simulate(spec, parts=parts)


def _assert_identical(a, b) -> None:
    assert a.failure == b.failure
    assert a.signals.keys() == b.signals.keys()
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name]), name
    assert a.trace_columns == b.trace_columns
    assert np.array_equal(a.trace, b.trace)


@pytest.mark.parametrize("spec", CASES.values(), ids=CASES.keys())
def test_compiled_kernel_is_bit_identical(spec, monkeypatch):
    pytest.importorskip("numba", reason="the compiled kernel needs numba (pip install 'dwmr[fast]')")
    python = _run(spec, "python", monkeypatch)
    compiled = _run(spec, "compiled", monkeypatch)
    assert python.failure is None
    _assert_identical(python, compiled)


def test_missed_counts_resume_across_gap_chunks(monkeypatch):
    """With chunks of 3 gaps the compiled kernel stops at a read that could need more gaps than
    it holds many times a sample and resumes once the next chunk is drawn: still bit-identical
    (the Python kernel draws the same chunks of the same stream, only when it runs out)."""
    pytest.importorskip("numba", reason="the compiled kernel needs numba (pip install 'dwmr[fast]')")
    monkeypatch.setattr(injection, "MISS_CHUNK", 3)
    spec = RunSpec(T=0.1, plant_options={"faults": {"missed_count_prob": 0.3, "seed": 3}}, **SHORT)
    python = _run(spec, "python", monkeypatch)
    monkeypatch.setenv("DWMR_KERNEL", "compiled")
    parts = build(spec)
    compiled = simulate(spec, parts=parts)
    _assert_identical(python, compiled)
    lost = np.abs(parts[1]._compiled.lost)
    assert lost.min() > 10 * injection.MISS_CHUNK  # many chunks were drawn


def test_kernel_choice_is_checked(monkeypatch):
    with pytest.raises(ValueError, match="kernel must be one of python, compiled, got 'c'"):
        MujocoPlant(0.1, kernel="c")
    monkeypatch.setenv("DWMR_KERNEL", "fast")
    with pytest.raises(ValueError, match="DWMR_KERNEL must be one of python, compiled, got 'fast'"):
        MujocoPlant(0.1)


def test_compiled_kernel_without_numba_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # an import of numba fails
    monkeypatch.delitem(sys.modules, "dwmr.plants.prototype.compiled", raising=False)
    with pytest.raises(ValueError, match=r"kernel 'compiled' needs numba .*pip install 'dwmr\[fast\]'"):
        MujocoPlant(0.1, kernel="compiled")


def test_sweep_workers_prefer_the_compiled_kernel_unless_told(monkeypatch):
    """A sweep worker (`prefer_compiled`) takes the compiled kernel when numba is installed and
    keeps an explicit DWMR_KERNEL."""
    monkeypatch.setenv("DWMR_KERNEL", "python")
    prefer_compiled()
    assert os.environ["DWMR_KERNEL"] == "python"
    monkeypatch.delenv("DWMR_KERNEL")
    prefer_compiled()
    assert os.environ.get("DWMR_KERNEL") == ("compiled" if compiled_available() else None)
