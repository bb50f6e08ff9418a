"""Figures of the standard test tracks: each track's plan (coloured by speed) and its speed profile.

    python experiments/path_tracks.py --out docs/tracks

The study is dwmr.studies.path_tracks.
"""
from dwmr.studies.path_tracks import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
