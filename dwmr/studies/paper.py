"""The paper's experiment (Section 5.2), on the MuJoCo copy of the laboratory prototype.

    python experiments/paper.py --out DIR

does what `dwmr run paper` does; it spells the setup out so that it reads as the paper's.
"""
from __future__ import annotations

import sys
from pathlib import Path

from dwmr.studies import arguments
from dwmr.validation import Parser
from dwmr.runs.ensemble import DEFAULT_MEMBERS
from dwmr.model.gains import Poles
from dwmr.runs.spec import RunSpec, execute, summary

# Section 5.2, with the pole signs of docs/paper/errata.md: the printed gains are these polynomials' coefficients
SECTION_5_2 = RunSpec(
    path="paper",  # 20 s on a horizontal line, 30 s on a circular arc, 20 s on a vertical line
    plant="mujoco",  # the prototype of Section 5.1: 6.5 cm wheels, 28.8 cm axle, PID + friction compensation
    T=0.5,  # sampling period, s
    eps=0.05,  # commutation threshold of eq. 21
    poles=Poles(e1=(0.999, 0.99), e2=(0.95, 0.94, 0.1), et1=(0.989,)),
    init_error=(0.0, 0.0, 0.0),  # "the initial values for the state errors ... were set to zero"
)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="paper.py", description=__doc__.splitlines()[0])
    arguments.out(p, Path("runs/paper"), help="run directory (runs/paper)")
    arguments.ensemble(p, DEFAULT_MEMBERS,
                       help=f"members of the run's round-off ensemble, as dwmr run (default {DEFAULT_MEMBERS})")
    args = p.parse_args(argv)
    try:
        metrics = execute(SECTION_5_2, args.out, progress=sys.stderr.isatty(), ensemble=args.ensemble)
    except ValueError as exc:
        print(f"paper.py: error: {exc}", file=sys.stderr)
        return 2
    print(summary(metrics, args.out))
    return 1 if metrics.get("failure") else 0


if __name__ == "__main__":
    sys.exit(main())
