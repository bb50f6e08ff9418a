"""The designs the studies compare, defined once: each a registered controller and its options at
a bandwidth lambda (the sampling-period study's rows; the robustness and calibrated studies run
them at LAMBDA_MATCHED).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from dwmr.controllers.robust import robust_poles

LAMBDA_MATCHED = 1.0  # rad/s


def _exact_poles(T: float, lam: float) -> dict:
    """Heading modes (lam, 1.2 lam) and position modes lam / 2 as rates; extension modes in z."""
    p = robust_poles(T, "rates", lambda_e2=(lam, 1.2 * lam), lambda_e1=lam / 2, lambda_et1=lam / 2)
    return {"poles_e1": list(p.e1), "poles_e2": list(p.e2), "poles_et1": list(p.et1)}


def _robust(T: float, lam: float) -> dict:
    return {"lambda_e2": [lam, 1.2 * lam], "lambda_e1": lam / 2, "lambda_et1": lam / 2}


def _kanayama(lam: float, ff: str) -> dict:
    """Longitudinal mode lam; lateral modes (lam, 1.2 lam) at the nominal speed V_NOM (0.2 m/s)."""
    from dwmr.controllers.kanayama import V_NOM

    return {"kx": lam, "ktheta": 2.2 * lam / V_NOM, "ky": 1.2 * lam**2 / V_NOM**2, "feedforward": ff}


def _tracker(name: str, T: float, lam: float) -> dict:
    """A tracker's options at bandwidth lam: its module's `matched_options` (derivations there)."""
    import importlib

    return importlib.import_module(f"dwmr.controllers.{name}").matched_options(lam, T)


@dataclass(frozen=True)
class Design:
    """One row label of the study: a registered controller, and its options at bandwidth lambda.

    at(T, lam): the controller options whose error dynamics have the rates lam (and 1.2 lam);
    paper: the options of the `paper` gains column (None: not in that column); tuned: whether
    the design is tuned (ablations are run at matched gains only); commutes: whether it switches
    laws (only then is its `switches` count reported); faulted: whether it runs the scenarios with
    faults (noise, delay) too, or only the fault-free ones.
    """

    label: str
    controller: str
    feedforward: str
    at: Callable[[float, float], dict]
    paper: dict | None = None
    tuned: bool = True
    commutes: bool = False
    faulted: bool = True


DESIGNS: list[Design] = [
    Design("exact", "exact", "preview", _exact_poles, paper={}, commutes=True),
    Design("exact_robust", "exact_robust", "preview", _robust, paper={"pole_map": "paper"}),
    Design("exact_point", "exact_point", "preview", lambda T, lam: {"lam": lam}),
    Design("euler", "euler", "preview", lambda T, lam: {"poles": [math.exp(-lam * T), math.exp(-1.2 * lam * T)]},
           paper={}),
    # naive emulation (instantaneous feed-forward) shows its first-order error without faults; the
    # faults are measured on the held variants
    *(Design(f"dfl, {ff}", "dfl", ff, (lambda ff: lambda T, lam: {"kp": 1.2 * lam**2, "kd": 2.2 * lam,
                                                                   "feedforward": ff})(ff), paper={"feedforward": ff},
             faulted=ff == "held") for ff in ("held", "instantaneous")),
    *(Design(f"kanayama, {ff}", "kanayama", ff, (lambda ff: lambda T, lam: _kanayama(lam, ff))(ff),
             paper={"feedforward": ff}, faulted=ff == "held") for ff in ("held", "instantaneous")),
    # the trackers people use: the path followers with held feed-forward (the reference's
    # mean speed over the sample), the MPC on the exact model with the reference ahead; they have no
    # former gains (their registered defaults are the trackers study's)
    *(Design(name, name, "held", (lambda name: lambda T, lam: {**_tracker(name, T, lam), "feedforward": "held"})(name))
      for name in ("pure_pursuit", "rear_wheel", "lqr")),
    Design("mpc", "mpc", "preview", lambda T, lam: _tracker("mpc", T, lam)),
    # ablations of exact_robust: each puts one of its three changes back to the paper's
    Design("exact_robust, world origin", "exact_robust", "preview",
           lambda T, lam: {**_robust(T, lam), "origin": "world"}, tuned=False),
    Design("exact_robust, all rates", "exact_robust", "preview",
           lambda T, lam: {**_robust(T, lam), "pole_map": "all_rates"}, tuned=False),
    Design("exact_robust, switch", "exact_robust", "preview",
           lambda T, lam: {**_robust(T, lam), "combine": "switch"}, tuned=False, commutes=True),
]
