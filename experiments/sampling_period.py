"""The sampling-period study: what does the exact discrete model buy, at matched or tuned bandwidth?

    python experiments/sampling_period.py --out DIR [--quick] [--workers N] [--force] [--check DESIGN] [--ensemble N]
    python experiments/sampling_period.py --out DIR --report      # tables and figures again, from results.csv
    ... [--figure-format png,pdf,svg]                                # the figures in each format

The study is dwmr.studies.sampling_period.
"""
from dwmr.studies.sampling_period import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
