"""`dwmr bench`: how much the Python inner loop costs on top of MuJoCo's own stepping.

Both figures are measured the same way, in this one process, on the same compiled model and the
same motion (the robot driving a 0.3 m/s, 0.5 rad/s arc from rest):
  raw   - a Python loop of `mujoco.mj_step(m, d)` with the two voltages held constant at the
          plant's feed-forward values;
  plant - `MujocoPlant.hold` (physics + PID + encoders + odometry + the 1 kHz trace), one
          mj_step per tick.
Each is repeated `--repeats` times, alternating, and the best (least disturbed) run of each is
reported: other processes on a shared machine only ever slow a run down.
"""
from __future__ import annotations

import argparse
import platform
import time

import mujoco
import numpy as np

from dwmr.prototype.motor import feedforward_voltage
from dwmr.prototype.plant import MujocoPlant

U1, U2 = 0.3, 0.5


def _raw(plant: MujocoPlant, steps: int) -> float:
    plant.reset(np.zeros(3))
    m, d = plant.model, plant.data
    sp_r, sp_l = plant.loop.setpoints(U1, U2)
    d.ctrl[plant._cr] = feedforward_voltage(sp_r, plant.loop.motor)
    d.ctrl[plant._cl] = feedforward_voltage(sp_l, plant.loop.motor)
    step = mujoco.mj_step
    t = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    return steps / (time.perf_counter() - t)


def _plant(plant: MujocoPlant, steps: int) -> float:
    plant.reset(np.zeros(3))
    holds = max(1, steps // plant.n)
    t = time.perf_counter()
    for _ in range(holds):
        plant.hold(U1, U2)
    return holds * plant.n / (time.perf_counter() - t)


def measure(seconds: float = 5.0, repeats: int = 5, T: float = 0.5, trace_every: int = 1) -> dict:
    plant = MujocoPlant(T, trace_every=trace_every)
    steps = round(seconds / plant.dt)
    _raw(plant, 2000)  # warm-up
    _plant(plant, 2000)
    raw, full = [], []
    for _ in range(repeats):
        raw.append(_raw(plant, steps))
        full.append(_plant(plant, steps))
    return {"raw": max(raw), "plant": max(full), "ratio": max(full) / max(raw),
            "raw_all": raw, "plant_all": full, "steps": steps, "T": plant.T}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="dwmr bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per run (5)")
    ap.add_argument("--repeats", type=int, default=5, help="alternating runs of each (5)")
    ap.add_argument("--trace-every", type=int, default=1,
                    help="plant trace decimation in ticks (1: the 1 kHz trace the plant records by default)")
    args = ap.parse_args(argv)
    if not args.seconds > 0 or args.repeats < 1:
        raise ValueError("--seconds must be > 0 and --repeats >= 1")
    r = measure(args.seconds, args.repeats, trace_every=args.trace_every)
    print(f"mujoco {mujoco.__version__}, Python {platform.python_version()}, one thread; "
          f"{r['steps']} steps per run, best of {args.repeats}; plant trace every {args.trace_every} tick(s)")
    print(f"raw mj_step      {r['raw']:10.0f} steps/s   (runs: "
          + ", ".join(f"{x:.0f}" for x in r["raw_all"]) + ")")
    print(f"full plant       {r['plant']:10.0f} steps/s   (runs: "
          + ", ".join(f"{x:.0f}" for x in r["plant_all"]) + ")")
    print(f"ratio plant/raw  {r['ratio']:10.3f}        (target >= 0.75)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
