"""The paper's experiment (Section 5.2), on the MuJoCo copy of the laboratory prototype.

    python experiments/paper.py --out DIR

The study is dwmr.studies.paper.
"""
from dwmr.studies.paper import main

raise SystemExit(main())
