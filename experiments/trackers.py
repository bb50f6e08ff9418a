"""The trackers people use (pure pursuit, rear-wheel feedback, LQR steering, linear MPC) over the

    python experiments/trackers.py --out DIR [--quick] [--workers N]

The study is dwmr.studies.trackers.
"""
from dwmr.studies.trackers import main

raise SystemExit(main())
