"""Why the paper's run is ill-conditioned: its round-off ensemble under variants that each remove one

    python experiments/conditioning.py --out DIR [--ensemble N] [--workers N]
    python experiments/conditioning.py --out DIR --report     # results.md again, from results.csv

The study is dwmr.studies.conditioning.
"""
from dwmr.studies.conditioning import main

raise SystemExit(main())
