"""`dwmr throughput`: paper runs per minute through the sweep runner, serial and parallel.

Each run is the paper's experiment on the MuJoCo plant, written as a study writes it (metrics.json
and signals.csv; add --rrd for the recording and figures too), into a fresh temporary folder so
that nothing is skipped as already finished. Serial and parallel figures come from one process.

Then stepping alone, in robot-steps/s, so that like is compared with like: the plant (`dwmr
bench`'s motion) in one process per worker at once, and the batched alternative, `mujoco.batch`
stepping many copies of the robot per call on all cores' threads:
  physics alone - voltages held: an upper bound on any batched plant;
  with a vectorised inner loop - each tick the numpy operations a batched plant would add (PID
      with anti-windup and saturation, encoder counts, speed window, odometry, the 1 kHz trace).
      A cost model for this benchmark only, not a plant: it carries no faults and feeds no
      controller, and the runs it would make are not written (its odometry matches the plant's
      to 1e-6 m, tested). Its gearboxes are Coulomb only: the batch shares one MjModel, so the
      plant's per-robot, per-tick friction levels (the Stribeck hook) have no batched form here.
Batching is faster when its stepping with the inner loop beats the plant's in processes.
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
import tempfile
import time
from pathlib import Path

import numpy as np
from mujoco.batch import Batch

from dwmr.validation import Parser, count, number_in
from dwmr.tools.bench import U1, U2, hold_feedforward, plant_steps_per_s
from dwmr.plants.prototype.faults import Faults
from dwmr.plants.prototype.plant import MujocoPlant
from dwmr.runs.spec import RunSpec, simulate
from dwmr.runs.sweep import sweep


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


def _plant_alone(seconds: float) -> float:
    plant = MujocoPlant(0.5)
    plant_steps_per_s(plant, 2000)  # warm-up
    return plant_steps_per_s(plant, round(seconds / plant.dt))


def plant_in_processes(workers: int, seconds: float = 1.0) -> float:
    """Robot-steps/s of `workers` plants stepping at once, one per process (the sum of their rates)."""
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        pool.submit(int).result()  # the workers exist and have imported before the clock starts
        return sum(pool.map(_plant_alone, [seconds] * workers))


class BatchedInnerLoop:
    """One 1 kHz tick for every robot of a batch, in numpy: what a batched inner loop would cost.

    The plant's PID with feed-forward, anti-windup and saturation, encoder counts, speed window,
    odometry arc update and trace, as array operations on (nsim, 2); calling it steps the batch.
    """

    def __init__(self, plant: MujocoPlant, batch: Batch, trace_rows: int):
        lp, n, c = plant.loop, batch.nsim, plant.constants
        self.batch, self.qpos, self.ctrl = batch, batch.bind("qpos"), batch.bind("ctrl")
        self.wheels, self.motors = list(plant.physics.wheel_qpos), list(plant.physics.motor_ctrl)
        self.kc, self.W, self.vmax, self.band = c.counts_per_rad, c.window, c.vmax, c.band
        self.kp, self.kidt, self.kd_dt, self.k_speed = c.kp, c.kidt, c.kd_dt, c.k_speed
        self.ks, self.kth = c.ks, c.kth
        self.sp = np.tile(lp.setpoints(U1, U2), (n, 1))
        self.ff = self.ctrl[:, self.motors].copy()
        self.prev = np.floor(self.qpos[:, self.wheels] * self.kc)
        self.ring = np.repeat(self.prev[None], self.W, axis=0)
        self.w, self.pw, self.integral = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        self.odo = np.zeros((n, 3))
        self.trace = np.empty((trace_rows, n, self.qpos.shape[1]))
        self.i = 0

    def __call__(self) -> None:
        e = self.sp - self.w
        integral = np.where(np.abs(e) < self.band, self.integral + self.kidt * e, self.integral)
        v = self.ff + self.kp * e + integral - self.kd_dt * (self.w - self.pw)
        winding = (np.abs(v) > self.vmax) & (np.sign(e) == np.sign(v))
        self.integral = np.where(winding, self.integral, integral)
        self.ctrl[:, self.motors] = np.clip(v, -self.vmax, self.vmax)
        self.batch.step()
        c = np.floor(self.qpos[:, self.wheels] * self.kc)
        j = self.i % self.W
        self.pw, self.w = self.w, (c - self.ring[j]) * self.k_speed
        self.ring[j] = c
        dc, self.prev = c - self.prev, c
        ds, dth = self.ks * (dc[:, 0] + dc[:, 1]), self.kth * (dc[:, 0] - dc[:, 1])
        mid = self.odo[:, 2] + 0.5 * dth
        self.odo[:, 0] += ds * np.cos(mid)
        self.odo[:, 1] += ds * np.sin(mid)
        self.odo[:, 2] += dth
        self.trace[self.i % len(self.trace)] = self.qpos
        self.i += 1


def batch_at_rest(nsim: int, nthread: int) -> tuple[MujocoPlant, Batch]:
    """nsim copies of the robot at rest with `dwmr bench`'s feed-forward voltages, and their plant
    (Coulomb-only gearboxes: see the module docstring)."""
    plant = MujocoPlant(0.5, faults=Faults(stiction_ratio=1.0))
    hold_feedforward(plant)
    batch = Batch(plant.model, nsim=nsim, nthread=nthread)
    for field in ("qpos", "qvel", "ctrl"):
        setattr(batch, field, np.tile(getattr(plant.data, field), (nsim, 1)))
    return plant, batch


def batched(nsim: int, nthread: int, inner_loop: bool, seconds: float = 1.0) -> float:
    """Robot-steps/s of `mujoco.batch` on nsim robots driving the bench arc from rest."""
    plant, batch = batch_at_rest(nsim, nthread)
    calls = max(1, round(seconds / plant.dt))
    tick = BatchedInnerLoop(plant, batch, calls) if inner_loop else batch.step
    tick()  # warm-up
    t0 = time.perf_counter()
    for _ in range(calls):
        tick()
    return nsim * calls / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="dwmr throughput", description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=count(1, "runs", maximum=10000), default=16, help="runs per measurement (16)")
    p.add_argument("--workers", type=count(1, "processes", maximum=256), default=os.cpu_count() or 1,
                   help="parallel workers (all cores)")
    p.add_argument("--rounds", type=count(1, "rounds", maximum=100), default=3,
                   help="alternating rounds of every measurement, best reported (3)")
    p.add_argument("--seconds", type=number_in(0.01, 600.0, "simulated seconds"), default=1.0,
                   help="simulated seconds per stepping measurement (1)")
    p.add_argument("--rrd", action="store_true", help="also write run.rrd and the figures")
    args = p.parse_args(argv)
    nthread = os.cpu_count() or 1
    samples = simulate(RunSpec(plant="kinematic")).samples  # the paper run's length, the same on both plants
    steps_per_run = round(samples * RunSpec().T / MujocoPlant(RunSpec().T).dt)
    serial, parallel, stepping = [], [], []
    physics: dict[int, list[float]] = {n: [] for n in BATCH_SIZES}
    looped: dict[int, list[float]] = {n: [] for n in BATCH_SIZES}
    for _ in range(args.rounds):  # alternating, so that a disturbed stretch of time hits every figure alike
        serial.append(runs_per_minute(args.runs, 1, args.rrd))
        parallel.append(runs_per_minute(args.runs, args.workers, args.rrd))
        stepping.append(plant_in_processes(args.workers, args.seconds))
        for n in BATCH_SIZES:
            physics[n].append(batched(n, nthread, False, args.seconds))
            looped[n].append(batched(n, nthread, True, args.seconds))
    to_runs = 60.0 / steps_per_run
    s_best, p_best = max(serial), max(parallel)
    print(f"paper run on MuJoCo ({steps_per_run / 1000:g} s simulated, {steps_per_run} physics steps)"
          f"{' with run.rrd and figures' if args.rrd else ''}; {args.runs} runs per figure, best of {args.rounds} rounds")
    print(f"serial:   {s_best:7.1f} runs/min  (rounds: {', '.join(f'{x:.1f}' for x in serial)})")
    print(f"parallel: {p_best:7.1f} runs/min  on {args.workers} worker processes, x{p_best / s_best:.2f} "
          f"({nthread} cores; rounds: {', '.join(f'{x:.1f}' for x in parallel)})")
    print(f"stepping alone, robot-steps/s (as paper runs/min, no per-run work):")
    print(f"  the plant in {args.workers} processes  {max(stepping):8.0f} ({to_runs * max(stepping):6.1f})")
    print(f"  mujoco.batch on {nthread} threads:")
    for n in BATCH_SIZES:
        print(f"  {n:6d} robots: physics alone {max(physics[n]):8.0f} ({to_runs * max(physics[n]):6.1f}), "
              f"with a vectorised inner loop {max(looped[n]):8.0f} ({to_runs * max(looped[n]):6.1f})")
    best = max(max(v) for v in looped.values())
    ratio = best / max(stepping)
    noise = max(stepping) / min(stepping) - 1.0  # how far apart one figure's own rounds came out
    if ratio > 1.0 + noise:
        verdict = "batching is faster here"
    elif ratio < 1.0 / (1.0 + noise):
        verdict = "batching is slower here"
    else:
        verdict = "no difference that this machine's noise can show"
    print(f"batched stepping with its inner loop is x{ratio:.2f} the plant's in {args.workers} processes, "
          f"whose own rounds differ by {100 * noise:.0f} %: {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
