"""The paper's controller: law w (eqs. 13-14), law w~ (eqs. 18-19) and their commutation (eq. 21).

Both laws act on the extended system (11); the controller keeps its dynamic extension
(xi1 = previous heading, xi2 = the angular velocity applied this sample) and holds
u1 = w1, u2 = xi2 over the sample. Equation 21 is read as in docs/paper/errata.md: w2 is the same formula in
both laws (equal m gains), so compute it first, then use w~ when xi2 + w2 is within eps of a
multiple of 2 pi / T (the manifold S-bar of eq. 12) and w otherwise.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers.base import Action, ControlFailure
from dwmr.model.gains import PAPER_POLES, PRINTED_GAINS, Gains, Poles
from dwmr.model.kinematics import check_period, psi
from dwmr.validation import finite_number
from dwmr.model.references import Reference

MODES = ("commuted", "w", "w_tilde")


def distance_to_multiple(d: float, T: float) -> tuple[float, int]:
    """Distance of d to the nearest n 2 pi / T, and that n."""
    n = round(d * T / (2 * math.pi))
    return abs(d - 2 * math.pi * n / T), n


class CommutedController:
    """The commutation scheme (21) between laws w and w~ (mode 'commuted'), or one law alone.

    The gains come from `poles`; `gains` overrides them with coefficients used as given (only to
    show what the printed, unsigned gains of Section 5.2 do).
    """

    name = "exact"
    columns = ("xi1", "xi2", "w1", "w2", "law", "dist")
    units = {"xi1": "rad", "xi2": "rad/s", "w1": "m/s", "w2": "rad/s", "law": "", "dist": "rad/s"}

    def __init__(self, T: float, poles: Poles = PAPER_POLES, eps: float = 0.05, mode: str = "commuted",
                 gains: Gains | None = None):
        T = check_period(T)
        eps = finite_number("eps", eps, " > 0 rad/s")
        if not eps > 0:
            raise ValueError(f"eps must be a finite number > 0 rad/s, got {eps!r}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if not isinstance(poles, Poles):
            raise ValueError(f"poles must be a dwmr.model.gains.Poles, got {type(poles).__name__} {poles!r}")
        self.T, self.eps, self.mode, self.poles = float(T), float(eps), mode, poles
        self.gains = poles.gains() if gains is None else gains
        self.printed_gains = gains is PRINTED_GAINS

    def describe(self) -> dict:
        return {
            "controller": self.name,
            "mode": self.mode,
            "eps": self.eps,
            "printed_gains": self.printed_gains,
            "poles": {"e1": list(self.poles.e1), "e2": list(self.poles.e2), "et1": list(self.poles.et1)},
            "gains": self.gains.as_dict(),
        }

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        if not math.isclose(reference.T, self.T, rel_tol=1e-12):
            raise ValueError(f"reference sampled at T = {reference.T} s, controller at T = {self.T} s")
        self._y1d, self._yt1d, self._y2d = (a.tolist() for a in reference.outputs())
        self._last = reference.last
        # at rest before k = 0: the previous heading is the current one, nothing being applied
        self._xi1, self._xi2 = float(pose[2]), 0.0

    def act(self, k: int, pose: np.ndarray) -> Action:
        if not 0 <= k <= self._last:
            raise ValueError(f"sample k must be in [0, {self._last}] (the reference's preview), got {k}")
        x1, x2, th = (float(v) for v in pose)
        if not all(map(math.isfinite, (x1, x2, th))):
            raise ControlFailure(k, f"non-finite measured pose ({x1}, {x2}, {th})")
        T, g, xi1, xi2 = self.T, self.gains, self._xi1, self._xi2
        near, m = distance_to_multiple(xi2, T)
        if m != 0 and near < self.eps:
            raise ControlFailure(
                k, f"xi2 = {xi2:.6g} rad/s is within eps of the singular manifold S~ (eq. 17: xi2 = {m} 2 pi / T)"
            )
        y1d, yt1d, y2d = self._y1d, self._yt1d, self._y2d
        gamma = th + 0.5 * T * xi2
        half = 0.5 * (th + xi1)
        sg, cg, sh, ch = math.sin(gamma), math.cos(gamma), math.sin(half), math.cos(half)

        # e2 is the same output error for both laws (y2 = y~2 = xi1): eq. 14 / 19, second line
        e2 = xi1 - y2d[k]
        e2p = th - y2d[k + 1]
        e2pp = th + T * xi2 - y2d[k + 2]
        nabla2 = y2d[k + 3] - g.m2 * e2pp - g.m1 * e2p - g.m0 * e2
        w2 = (nabla2 - th - T * xi2) / T
        dist, _ = distance_to_multiple(xi2 + w2, T)

        law = self.mode if self.mode != "commuted" else ("w_tilde" if dist < self.eps else "w")
        two_psi = 2.0 * float(psi(xi2, T))
        if law == "w":  # eqs. 13-14
            e1 = x1 * sh - x2 * ch - y1d[k]
            e1p = x1 * sg - x2 * cg - y1d[k + 1]
            nabla1 = y1d[k + 2] - g.k1 * e1p - g.k0 * e1
            phi = 0.5 * (nabla2 + th + T * xi2)
            den = two_psi * math.sin(0.5 * (th - nabla2))
            if den == 0.0:
                raise ControlFailure(k, f"law w is singular: xi2 + w2 = {xi2 + w2:.6g} rad/s lies on S-bar (eq. 12)")
            w1 = (x1 * math.sin(phi) - x2 * math.cos(phi) - nabla1) / den
        else:  # eqs. 18-19
            et1 = x1 * ch + x2 * sh - yt1d[k]
            v1 = yt1d[k + 1] - g.kt0 * et1
            if two_psi == 0.0:
                raise ControlFailure(k, f"law w~ is singular: psi(xi2) = 0 at xi2 = {xi2:.6g} rad/s (eq. 17)")
            w1 = (v1 - x1 * cg - x2 * sg) / two_psi
        if not (math.isfinite(w1) and math.isfinite(w2)):
            raise ControlFailure(k, f"law {law} gave non-finite w = ({w1}, {w2}) at xi2 + w2 = {xi2 + w2:.6g} rad/s")

        self._xi1, self._xi2 = th, w2
        return Action(u1=w1, u2=xi2, columns={"xi1": xi1, "xi2": xi2, "w1": w1, "w2": w2, "law": law, "dist": dist})


def exact_design(
    T: float,
    eps: float = 0.05,
    poles_e1: tuple[float, float] = PAPER_POLES.e1,
    poles_e2: tuple[float, float, float] = PAPER_POLES.e2,
    poles_et1: tuple[float] | float = PAPER_POLES.et1,
    printed_gains: bool = False,
    mode: str = "commuted",
) -> CommutedController:
    """The registered `exact` controller: the commuted design from its options.

    eps: commutation threshold, rad/s (eq. 21); poles_e1, poles_e2, poles_et1: the closed-loop
    poles of e1 (eq. 15), e2 / e~2 (eqs. 15, 20) and e~1 (eq. 20), real, distinct, in (0, 1)
    (Assumption 4.1); printed_gains: use Section 5.2's gains as printed (the erratum, on purpose:
    they override the poles); mode: 'commuted' (eq. 21), or 'w' / 'w_tilde' for one law alone.
    """
    if not isinstance(printed_gains, (bool, np.bool_)):
        raise ValueError(f"printed_gains must be true or false, got {printed_gains!r}")
    poles = Poles(e1=_poles("poles_e1", poles_e1), e2=_poles("poles_e2", poles_e2),
                  et1=_poles("poles_et1", poles_et1))
    return CommutedController(T, poles=poles, eps=eps, mode=mode, gains=PRINTED_GAINS if printed_gains else None)


def _poles(name: str, value) -> tuple[float, ...]:
    if isinstance(value, (int, float, np.generic)) and not isinstance(value, bool):
        value = (value,)
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise ValueError(f"{name} must be a list of poles in (0, 1), got {value!r}")
    return tuple(finite_number(name, v, " in (0, 1)") for v in value)
