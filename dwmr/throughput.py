"""`dwmr throughput`: paper runs per minute through the sweep runner, serial and parallel.

Each run is the paper's experiment on the MuJoCo plant, written as a study writes it (metrics.json
and signals.csv; add --rrd for the recording and figures too), into a fresh temporary folder so
that nothing is skipped as already finished. Serial and parallel figures come from one process.

Then the batched alternative: `mujoco.batch` stepping many copies of the robot per call on all
cores' threads, with the voltages held (physics alone, no PID, encoders or odometry). That is an
upper bound on any batched plant, which would add a vectorised 1 kHz inner loop to each call;
converted to paper runs (70,500 physics steps each) it says whether batching could beat the
processes, and by at most how much.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from mujoco.batch import Batch

from dwmr.arguments import Parser, count
from dwmr.bench import hold_feedforward
from dwmr.prototype.plant import MujocoPlant
from dwmr.spec import RunSpec, simulate
from dwmr.sweep import sweep


def runs_per_minute(n: int, workers: int, rrd: bool) -> float:
    # distinct specs (the initial error differs by a nanometre) so that each is a separate run
    specs = [RunSpec(init_error=(1e-9 * i, 0.0, 0.0)) for i in range(n)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rows = sweep(specs, Path(tmp), workers=workers, rrd=rrd, figures=rrd, progress=False)
        wall = time.perf_counter() - t0
    failed = [r["failure"] for r in rows if r["failure"]]
    if failed:
        raise RuntimeError(f"{len(failed)} benchmark runs failed: {failed[0]}")
    return 60.0 * n / wall


BATCH_SIZES = (16, 64, 256)


def batched_physics(nsim: int, nthread: int, seconds: float = 1.0, repeats: int = 5) -> float:
    """Robot-steps/s of `mujoco.batch` on nsim robots driving the bench arc, voltages held; best of repeats."""
    plant = MujocoPlant(0.5)
    hold_feedforward(plant)
    batch = Batch(plant.model, nsim=nsim, nthread=nthread)
    for field in ("qpos", "qvel", "ctrl"):
        setattr(batch, field, np.tile(getattr(plant.data, field), (nsim, 1)))
    batch.step()  # warm-up
    calls = max(1, round(seconds / plant.dt))
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            batch.step()
        best = max(best, nsim * calls / (time.perf_counter() - t0))
    return best


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="dwmr throughput", description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=count(1, "runs"), default=8, help="runs per measurement (8)")
    p.add_argument("--workers", type=count(1, "processes"), default=os.cpu_count() or 1,
                   help="parallel workers (all cores)")
    p.add_argument("--rounds", type=count(1, "rounds"), default=3,
                   help="alternating rounds of every measurement, best reported (3)")
    p.add_argument("--rrd", action="store_true", help="also write run.rrd and the figures")
    args = p.parse_args(argv)
    nthread = os.cpu_count() or 1
    samples = simulate(RunSpec(plant="kinematic")).samples  # the paper run's length, the same on both plants
    steps_per_run = round(samples * RunSpec().T / MujocoPlant(RunSpec().T).dt)
    serial, parallel, one_thread = [], [], []
    batched: dict[int, list[float]] = {n: [] for n in BATCH_SIZES}
    for _ in range(args.rounds):  # alternating, so that a disturbed stretch of time hits every figure alike
        serial.append(runs_per_minute(args.runs, 1, args.rrd))
        parallel.append(runs_per_minute(args.runs, args.workers, args.rrd))
        one_thread.append(batched_physics(BATCH_SIZES[1], 1, repeats=1))
        for n in BATCH_SIZES:
            batched[n].append(batched_physics(n, nthread, repeats=1))
    serial_best, parallel_best = max(serial), max(parallel)
    best_n = max(BATCH_SIZES, key=lambda n: max(batched[n]))
    bound = 60.0 * max(batched[best_n]) / steps_per_run
    print(f"paper run on MuJoCo (70.5 s simulated, {steps_per_run} physics steps)"
          f"{' with run.rrd and figures' if args.rrd else ''}; {args.runs} runs per figure, best of {args.rounds} rounds")
    print(f"serial:   {serial_best:7.1f} runs/min  (rounds: {', '.join(f'{x:.1f}' for x in serial)})")
    print(f"parallel: {parallel_best:7.1f} runs/min  on {args.workers} worker processes, x{parallel_best / serial_best:.2f} "
          f"({nthread} cores; rounds: {', '.join(f'{x:.1f}' for x in parallel)})")
    print(f"batched:  {bound:7.1f} runs/min at most: mujoco.batch, physics alone, voltages held, "
          f"{best_n} robots per call on {nthread} threads ({max(batched[best_n]):.0f} robot-steps/s; "
          f"{max(one_thread):.0f} on 1 thread)")
    if bound <= parallel_best:
        print("          batching is not faster here: batched physics alone is slower than the whole plant in processes")
    else:
        print(f"          a batched plant could be faster than the processes by at most x{bound / parallel_best:.2f}, "
              "less the vectorised inner loop it would add")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
