"""The robustness study's calibrated variant: the faults odometry cannot see, with and without

    python experiments/calibrated.py --out DIR [--quick] [--workers N]

The study is dwmr.studies.calibrated.
"""
from dwmr.studies.calibrated import main

raise SystemExit(main())
