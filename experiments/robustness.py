"""The robustness study: which faults of a real prototype each design survives, on MuJoCo.

    python experiments/robustness.py --out DIR [--quick] [--workers N] [--backend ray [--address A]]
    python experiments/robustness.py --out DIR --report      # tables and figures again, from results.csv
    ... [--figure-format png,pdf,svg]                         # the figures in each format

The study is dwmr.studies.robustness.
"""
from dwmr.studies.robustness import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
