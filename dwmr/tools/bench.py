"""`dwmr bench`: how much the Python inner loop costs on top of MuJoCo's own stepping.

Both figures are measured the same way, in this one process, on the same compiled model and the
same motion (the robot driving a 0.3 m/s, 0.5 rad/s arc from rest):
  raw   - a Python loop of `mujoco.mj_step(m, d)` with the two voltages held constant at the
          plant's feed-forward values;
  plant - `MujocoPlant.hold` (physics + PID + encoders + odometry + the 1 kHz trace), one
          mj_step per tick, with the Python kernel and, when numba is installed (the `fast`
          extra), with the compiled kernel (its compilation or cache load not counted); the
          runs timed below use the default kernel (DWMR_KERNEL, else Python).
Each is repeated `--repeats` times, alternating, and the best (least disturbed) run of each is
reported: other processes on a shared machine only ever slow a run down. The median of the
ratios of adjacent pairs is printed beside it, as a check less sensitive to one lucky run.

Then the whole paper run (71 s simulated on MuJoCo) is timed, best of `--paper-repeats`,
with the time to write its `run.rrd` beside it: the cost of recording, against the testbed's targets
(at least 40 times real time; recording well under 10 % on top). Then the same run streamed live
(`--connect`) to a local `rerun --serve-grpc` the benchmark starts, in alternating pairs with
the run alone: what streaming adds to the run's wall time (target at most 10 %).

Last, the trackers people use (pure pursuit, rear-wheel, LQR, MPC) are timed on MuJoCo at
T = 0.1 s on the figure-eight (30 s simulated), best of `--paper-repeats`: each controller's own
cost per sample (its `act`), and
the whole run's speed against real time (the MPC's target: at least 20 times on one core), by
the wall clock and by the process's CPU time (the fair figure on a machine shared with others).

And the cost of a run against its number of samples: the paper path on the kinematic plant at
T = 0.04 s and at T = 0.01 s (4 times the samples and trace points), from zero and from an
initial error, simulation and metrics (best of `--scaling-repeats`, in CPU time of this process,
which other processes on a shared machine disturb less than wall time): the ratio should be
about 4. Last, what a controller sample costs beyond its physics ticks: the paper run on MuJoCo at
T = 0.05 s and T = 0.005 s (ten times the samples, the same ticks), the slope of CPU time against
samples (target: at most 100 us).
"""
from __future__ import annotations

import platform
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from dwmr.validation import Parser, count, number_in
from dwmr.plants.prototype.motor import feedforward_voltage
from dwmr.plants.prototype.kernel_choice import compiled_available
from dwmr.plants.prototype.plant import MujocoPlant

U1, U2 = 0.3, 0.5


def hold_feedforward(plant: MujocoPlant) -> None:
    """Reset the plant at rest and set its voltages to the feed-forward of the (U1, U2) arc."""
    plant.reset(np.zeros(3))
    sp_r, sp_l = plant.loop.setpoints(U1, U2)
    plant.physics.set_voltages(feedforward_voltage(sp_r, plant.loop.motor), feedforward_voltage(sp_l, plant.loop.motor))


def _raw(plant: MujocoPlant, steps: int) -> float:
    hold_feedforward(plant)
    m, d = plant.model, plant.data
    step = mujoco.mj_step
    t = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    return steps / (time.perf_counter() - t)


def plant_steps_per_s(plant: MujocoPlant, steps: int) -> float:
    plant.reset(np.zeros(3))
    holds = max(1, steps // plant.n)
    t = time.perf_counter()
    for _ in range(holds):
        plant.hold(U1, U2)
    return holds * plant.n / (time.perf_counter() - t)


def measure(seconds: float = 5.0, repeats: int = 31, T: float = 0.5, trace_every: int = 1,
            kernels: tuple[str, ...] = ("python",)) -> dict:
    """Steps per second of raw mj_step and of the plant with each of `kernels`, alternating:
    {"raw": best, "raw_all": every run, KERNEL: {"plant", "ratio", "pair_ratio", "plant_all"}}."""
    plants = {k: MujocoPlant(T, trace_every=trace_every, kernel=k) for k in kernels}
    first = plants[kernels[0]]
    steps = round(seconds / first.dt)
    _raw(first, 2000)  # warm-up (and the compiled kernel's compilation)
    for plant in plants.values():
        plant_steps_per_s(plant, 2000)
    raw, full = [], {k: [] for k in kernels}
    for _ in range(repeats):
        raw.append(_raw(first, steps))
        for k, plant in plants.items():
            full[k].append(plant_steps_per_s(plant, steps))
    out: dict = {"raw": max(raw), "raw_all": raw, "steps": steps, "T": first.T}
    for k, runs in full.items():
        out[k] = {"plant": max(runs), "ratio": max(runs) / max(raw),
                  "pair_ratio": float(np.median(np.divide(runs, raw))), "plant_all": runs}
    return out


def recording_cost(repeats: int = 5) -> dict:
    """Best-of-`repeats` wall time of the paper run and of writing its run.rrd."""
    from dwmr.logs.metrics import compute_metrics
    from dwmr.views.recording import write_rrd
    from dwmr.runs.spec import RunSpec, simulate

    sim, rec = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats + 1):  # the first pair warms up (imports, caches) and is not counted
            t = time.perf_counter()
            log = simulate(RunSpec())
            t_sim = time.perf_counter() - t
            metrics = compute_metrics(log)  # as dwmr.runs.rundir does, before the recording
            t = time.perf_counter()
            write_rrd(Path(tmp) / f"run{i}.rrd", log, metrics)
            if i:
                sim.append(t_sim)
                rec.append(time.perf_counter() - t)
    simulated = log.samples * log.T
    return {"simulated_s": simulated, "simulate_s": min(sim), "rrd_s": min(rec),
            "realtime": simulated / min(sim), "rrd_share": min(rec) / min(sim)}


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def streaming_cost(repeats: int = 5) -> dict:
    """The paper run's wall time streamed live (dwmr.views.recording.LiveStream: batches during the run,
    the rest, the config, the flush) to a local `rerun --serve-grpc` this benchmark starts, against
    the same run without, in alternating pairs: best of each and the median of the pairs' ratios.
    None when no rerun server could be started."""
    import os
    import signal
    import subprocess
    import sys

    from dwmr.logs.metrics import compute_metrics
    from dwmr.views.recording import LiveStream, _listening
    from dwmr.runs.spec import RunSpec, simulate

    port = _free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    server = subprocess.Popen([sys.executable, "-m", "rerun_cli", "--serve-grpc", "--port", str(port), "--bind",
                               "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        deadline = time.perf_counter() + 30.0
        while not _listening(url, timeout=0.5):
            if server.poll() is not None or time.perf_counter() > deadline:
                return None
            time.sleep(0.1)
        plain, live, batches = [], [], []
        for i in range(repeats + 1):  # the first pair warms up and is not counted
            t = time.perf_counter()
            simulate(RunSpec())
            t_plain = time.perf_counter() - t
            t = time.perf_counter()
            stream = LiveStream.open(connect=url)
            try:
                log = simulate(RunSpec(), observe=stream)
                stream.catch_up(log)
                t_live = time.perf_counter() - t
                metrics = compute_metrics(log)  # a run computes them anyway (for metrics.json): not counted
                t = time.perf_counter()
                stream.finish(log, metrics)
            finally:
                stream.close()
            t_live += time.perf_counter() - t
            if i:
                plain.append(t_plain)
                live.append(t_live)
                batches.append(stream.recorder.batches)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    return {"plain_s": min(plain), "live_s": min(live), "share": min(live) / min(plain) - 1.0,
            "pair_share": float(np.median(np.divide(live, plain))) - 1.0, "batches": int(np.median(batches))}


class _TimedController:
    """A controller whose `act` calls are timed (wall and this process's CPU time); everything
    else is the wrapped controller's."""

    def __init__(self, inner):
        self.inner, self.wall, self.cpu, self.calls = inner, 0.0, 0.0, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def act(self, k, pose):
        t, c = time.perf_counter(), time.process_time()
        action = self.inner.act(k, pose)
        self.wall += time.perf_counter() - t
        self.cpu += time.process_time() - c
        self.calls += 1
        return action


def controller_cost(names: tuple[str, ...], repeats: int = 5, T: float = 0.1, path: str = "figure8") -> dict:
    """Per controller, best of `repeats`: the time per sample in `act` and the run's speed against
    real time, by the wall clock and by this process's CPU time (what one core spends on it: on a
    shared machine the wall clock also counts the other processes' turns)."""
    from dwmr.runs.loop import run
    from dwmr.runs.spec import RunSpec, build

    out = {}
    for name in names:
        act, act_cpu, realtime, realtime_cpu = [], [], [], []
        for i in range(repeats + 1):  # the first run warms up and is not counted
            controller, plant, reference = build(RunSpec(path=path, controller=name, T=T))
            timed = _TimedController(controller)
            t, c = time.perf_counter(), time.process_time()
            log = run(timed, plant, reference)
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            if log.failure:
                raise RuntimeError(f"{name} failed in the benchmark run: {log.failure}")
            if i:
                act.append(timed.wall / timed.calls)
                act_cpu.append(timed.cpu / timed.calls)
                realtime.append(log.samples * T / wall)
                realtime_cpu.append(log.samples * T / cpu)
        out[name] = {"act_ms": 1e3 * min(act), "act_cpu_ms": 1e3 * min(act_cpu), "realtime": max(realtime),
                     "realtime_cpu": max(realtime_cpu)}
    return out


SCALING_T = (0.04, 0.01)
SCALING_ERRORS = ((0.0, 0.0, 0.0), (0.05, -0.05, 0.1))


def samples_scaling(repeats: int = 3) -> list[dict]:
    """CPU time of a whole run (loop + metrics, no files) at each T of SCALING_T, best of repeats."""
    from dwmr.logs.metrics import compute_metrics
    from dwmr.runs.spec import RunSpec, simulate

    out = []
    for error in SCALING_ERRORS:
        walls = {}
        for T in SCALING_T:
            best = np.inf
            for _ in range(repeats):
                t = time.process_time()
                log = simulate(RunSpec(path="paper", plant="kinematic", T=T, init_error=error))
                compute_metrics(log)
                best = min(best, time.process_time() - t)
            walls[T] = (best, log.samples)
        out.append({"init_error": error, "walls": walls})
    return out


OVERHEAD_T = (0.05, 0.005)  # s: the paper run on MuJoCo at 1,401 and 14,001 samples, the same ~70,000 ticks


def sample_overhead(repeats: int = 3) -> dict:
    """The cost of a controller sample beyond its physics ticks: the paper run on MuJoCo (loop and
    metrics, no files, best of repeats in CPU time) at the two periods of OVERHEAD_T, which
    differ in their samples and not in their ticks; the slope of cost against samples."""
    from dwmr.logs.metrics import compute_metrics
    from dwmr.runs.spec import RunSpec, simulate

    cost = {}
    for T in OVERHEAD_T:
        best = np.inf
        for _ in range(repeats):
            t = time.process_time()
            log = simulate(RunSpec(path="paper", T=T))
            compute_metrics(log)
            best = min(best, time.process_time() - t)
        cost[T] = (best, log.samples)
    (c0, n0), (c1, n1) = (cost[T] for T in OVERHEAD_T)
    return {"cost": cost, "per_sample_us": 1e6 * (c1 - c0) / (n1 - n0)}


def main(argv: list[str] | None = None) -> int:
    ap = Parser(prog="dwmr bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=number_in(0.01, 600.0, "simulated seconds"), default=5.0,
                    help="simulated seconds per run (5)")
    ap.add_argument("--repeats", type=count(1, "runs", maximum=1000), default=31, help="alternating runs of each (31)")
    ap.add_argument("--paper-repeats", type=count(1, "runs", maximum=100), default=5, help="timed paper runs (5)")
    ap.add_argument("--scaling-repeats", type=count(1, "runs", maximum=100), default=3,
                    help="timed runs of the samples-scaling measurement (3)")
    ap.add_argument("--trace-every", type=count(1, "ticks of a 0.5 s sample", divides=500), default=1,
                    help="plant trace decimation in ticks (1: the 1 kHz trace the plant records by default)")
    args = ap.parse_args(argv)
    kernels = ("python", "compiled") if compiled_available() else ("python",)
    r = measure(args.seconds, args.repeats, trace_every=args.trace_every, kernels=kernels)
    print(f"mujoco {mujoco.__version__}, Python {platform.python_version()}, one thread; "
          f"{r['steps']} steps per run, best of {args.repeats}; plant trace every {args.trace_every} tick(s)")
    print(f"raw mj_step      {r['raw']:10.0f} steps/s   (median {np.median(r['raw_all']):.0f})")
    for k, label, ratio, target in zip(kernels, ("full plant", "compiled plant"),
                                       ("ratio plant/raw", "ratio compiled/raw"), (0.77, 0.92)):
        p = r[k]
        print(f"{label:<16} {p['plant']:10.0f} steps/s   (median {np.median(p['plant_all']):.0f}; {k} kernel)")
        print(f"{ratio:<18} {p['ratio']:8.3f}        (target >= {target}; median of adjacent pairs "
              f"{p['pair_ratio']:.3f})")
    if len(kernels) == 1:
        print("compiled plant   not measured: numba is not installed (pip install 'dwmr[fast]')")
    c = recording_cost(args.paper_repeats)
    print(f"paper run        {c['simulate_s']:10.3f} s        ({c['simulated_s']:.1f} s simulated: "
          f"{c['realtime']:.0f} x real time; target >= 40)")
    print(f"writing run.rrd  {c['rrd_s']:10.3f} s        (+{100 * c['rrd_share']:.1f} % of the run; target < 10 %)")
    live = streaming_cost(args.paper_repeats)
    if live is None:
        print("streaming live     not measured: no `rerun --serve-grpc` server could be started here")
    else:
        print(f"streaming live   {live['live_s']:10.3f} s        (+{100 * live['share']:.1f} % of the run "
              f"{live['plain_s']:.3f} s, median of pairs +{100 * live['pair_share']:.1f} %; {live['batches']} batches "
              f"to a local rerun --serve-grpc; target <= 10 %)")
    from dwmr.controllers import TRACKERS

    print("trackers: figure-eight on MuJoCo at T = 0.1 s (302 samples), per sample in the controller and the "
          "whole run against real time, wall clock / CPU time")
    for name, t in controller_cost(TRACKERS, args.paper_repeats).items():
        target = " (target >= 20)" if name == "mpc" else ""
        print(f"{name:<16} {t['act_ms']:6.3f} / {t['act_cpu_ms']:.3f} ms/sample   run {t['realtime']:.0f} / "
              f"{t['realtime_cpu']:.0f} x real time{target}")
    for r in samples_scaling(args.scaling_repeats):
        (w0, n0), (w1, n1) = (r["walls"][T] for T in SCALING_T)
        print(f"run cost vs samples: paper, kinematic, initial error {','.join(f'{e:g}' for e in r['init_error'])}: "
              f"{n0} samples {w0:.2f} s, {n1} samples {w1:.2f} s (CPU): x{w1 / w0:.2f} for x{n1 / n0:.2f} the samples")
    o = sample_overhead(args.scaling_repeats)
    (c0, n0), (c1, n1) = (o["cost"][T] for T in OVERHEAD_T)
    print(f"per-sample cost: paper on MuJoCo, {n0} samples {c0:.2f} s, {n1} samples {c1:.2f} s (CPU, the same "
          f"ticks): {o['per_sample_us']:.0f} us a sample beyond its ticks (target <= 100)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
