"""The robustness study's calibrated variant: the faults odometry cannot see, with and without
a UMBmark calibration of each faulted robot (`dwmr calibrate`'s procedure).

    python experiments/calibrated.py --out DIR [--quick] [--workers N]

The study is dwmr.studies.calibrated.
"""
from dwmr.studies.calibrated import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
