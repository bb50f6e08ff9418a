"""`dwmr throughput`: paper runs per minute through the sweep runner, serial and parallel.

Each run is the paper's experiment on the MuJoCo plant, written as a study writes it (metrics.json
and signals.csv; add --rrd for the recording and figures too), into a fresh temporary folder so
that nothing is skipped as already finished. Serial and parallel figures come from one process.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from dwmr.arguments import Parser, count
from dwmr.spec import RunSpec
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


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="dwmr throughput", description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=count(1, "runs"), default=8, help="runs per measurement (8)")
    p.add_argument("--workers", type=count(1, "processes"), default=os.cpu_count() or 1,
                   help="parallel workers (all cores)")
    p.add_argument("--rrd", action="store_true", help="also write run.rrd and the figures")
    args = p.parse_args(argv)
    serial = runs_per_minute(args.runs, 1, args.rrd)
    parallel = runs_per_minute(args.runs, args.workers, args.rrd)
    print(f"paper run on MuJoCo (70.5 s simulated){' with run.rrd and figures' if args.rrd else ''}, "
          f"{args.runs} runs per figure")
    print(f"serial:   {serial:7.1f} runs/min")
    print(f"parallel: {parallel:7.1f} runs/min on {args.workers} worker processes "
          f"(x{parallel / serial:.2f}; {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
