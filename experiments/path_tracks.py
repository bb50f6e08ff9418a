"""Figures of the standard test tracks: each track's plan (coloured by speed) and its speed profile.

    python experiments/path_tracks.py --out docs/tracks

The study is dwmr.studies.path_tracks.
"""
from dwmr.studies.path_tracks import main

raise SystemExit(main())
