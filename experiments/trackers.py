"""The trackers people use (pure pursuit, rear-wheel feedback, LQR steering, linear MPC) over the
sampling period: where each one wins, and why.

    python experiments/trackers.py --out DIR [--quick] [--workers N]

The study is dwmr.studies.trackers.
"""
from dwmr.studies.trackers import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
