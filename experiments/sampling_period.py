"""The sampling-period study: what does the exact discrete model buy, at matched or tuned bandwidth?

    python experiments/sampling_period.py --out DIR [--quick] [--workers N] [--force] [--check DESIGN] [--ensemble N]
    python experiments/sampling_period.py --out DIR --report      # tables and figures again, from results.csv
    ... [--figure-format png,pdf,svg]                                # the figures in each format

The study is dwmr.studies.sampling_period.
"""
from dwmr.studies.sampling_period import main

raise SystemExit(main())
