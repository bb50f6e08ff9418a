"""Why the paper's run is ill-conditioned: its round-off ensemble under variants that each remove one
suspect (friction, the feed-forward, encoder quantisation, the commutation, the physics).

    python experiments/conditioning.py --out DIR [--ensemble N] [--workers N]
    python experiments/conditioning.py --out DIR --report     # results.md again, from results.csv

The study is dwmr.studies.conditioning.
"""
from dwmr.studies.conditioning import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
