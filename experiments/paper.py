"""The paper's experiment (Section 5.2), on the MuJoCo copy of the laboratory prototype.

    python experiments/paper.py --out DIR

The study is dwmr.studies.paper.
"""
from dwmr.studies.paper import main

if __name__ == "__main__":  # not in a worker process, which imports this file as __mp_main__
    raise SystemExit(main())
