"""Gains of the linear error dynamics (eqs. 15 and 20), specified by their closed-loop poles.

Section 5.2 prints coefficient magnitudes; used with those signs the error dynamics have roots
near -1 and the loop diverges (docs/paper/errata.md). The coefficients here are those of
prod(z - p) = z^n + c_{n-1} z^{n-1} + ... + c_0, so e[k+n] + c_{n-1} e[k+n-1] + ... = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _check_poles(name: str, poles: tuple[float, ...], n: int) -> tuple[float, ...]:
    """Assumption 4.1: n real, distinct roots in (0, 1)."""
    poles = tuple(float(p) for p in poles)
    if len(poles) != n:
        raise ValueError(f"{name} takes {n} pole(s), got {len(poles)}")
    if not all(np.isfinite(p) and 0.0 < p < 1.0 for p in poles):
        raise ValueError(f"{name} poles must be real numbers in (0, 1) (Assumption 4.1), got {poles}")
    if len(set(poles)) != n:
        raise ValueError(f"{name} poles must be distinct (Assumption 4.1), got {poles}")
    return poles


def coefficients(poles: tuple[float, ...]) -> np.ndarray:
    """(c_{n-1}, ..., c_0) of prod(z - p): np.poly without the leading 1."""
    return np.poly(poles)[1:]


@dataclass(frozen=True)
class Poles:
    """Closed-loop poles: e1 of law w (eq. 15), e2 and e~2 (eqs. 15, 20), e~1 of law w~ (eq. 20)."""

    e1: tuple[float, float] = (0.999, 0.99)
    e2: tuple[float, float, float] = (0.95, 0.94, 0.1)
    et1: tuple[float] = (0.989,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "e1", _check_poles("--poles-e1", self.e1, 2))
        object.__setattr__(self, "e2", _check_poles("--poles-e2", self.e2, 3))
        object.__setattr__(self, "et1", _check_poles("--poles-et1", self.et1, 1))

    def gains(self) -> "Gains":
        k1, k0 = coefficients(self.e1).tolist()
        m2, m1, m0 = coefficients(self.e2).tolist()
        (kt0,) = coefficients(self.et1).tolist()
        return Gains(k1=k1, k0=k0, m2=m2, m1=m1, m0=m0, kt0=kt0)


@dataclass(frozen=True)
class Gains:
    """Signed coefficients as used in eqs. 14 and 19, e.g. nabla1 = y1d[k+2] - k1 e1[k+1] - k0 e1[k].

    The same m serve e2 (law w) and e~2 (law w~): with m = m~ the two laws share w2 (eq. 21).
    """

    k1: float
    k0: float
    m2: float
    m1: float
    m0: float
    kt0: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


PAPER_POLES = Poles()
# Section 5.2 as printed (all positive): kept to document the erratum; it violates Assumption 4.1.
PRINTED_GAINS = Gains(k1=1.989, k0=0.989, m2=1.99, m1=1.082, m0=0.0893, kt0=0.989)
