"""A robust exact-discrete design (`exact_robust`): the paper's laws w and w~ with three changes.

It keeps the extended system (eq. 11), the outputs (9) and (16), law w2 and the dynamic extension
of `dwmr.controllers.paper` (the paper's controller, `exact`, unchanged). Each change is an option, so that an
ablation shows what it does:

origin="moving" (default) or "world"
    The outputs are evaluated about o_k = the reference position at sample k instead of the world
    origin. Law w's position equation is y1[k+2] = (p - o).n(phi) + 2 psi(xi2) s w1 with
    n(a) = (sin a, -cos a): heading errors enter multiplied by |p - o| (r_k of Assumption 4.2),
    and its gain from heading to w1 is about |p - o| / (T^2 (xi2 + w2)) (1.5e4 m/s per rad at
    T = 0.05 s, 2.1 m from the origin). About o_k, |p - o_k| is the position error alone.
pole_map="rates" (default), "all_rates" or "paper"
    "rates": the physical modes are continuous rates lambda [rad/s], z = exp(-lambda T)
    (e2: 1.0 and 1.2, e1: 0.5, e~1: 0.5), and the mode the dynamic extension adds stays fixed in
    z (0.1 for e2, 0.3 for e1). "all_rates" maps those two to rates too, through the paper's
    T = 0.5 s (4.61 and 2.41 rad/s); "paper" keeps the printed poles (0.999, 0.99),
    (0.95, 0.94, 0.1), (0.989) in z at every T (time constants that grow as T shrinks).
combine="blend" (default) or "switch"
    "blend": w1 = lam w1_w + (1 - lam) w1_w~ with lam = s^2 / (s^2 + rho^2),
    s = sin(T (xi2 + w2) / 2), computed without dividing by s. "switch": law w~ where |s| < delta,
    law w elsewhere (the paper's commutation, eq. 21, with the threshold in heading change per
    sample: delta = 0.0125 is the paper's eps = 0.05 rad/s at T = 0.5 s). In both, a state within
    delta (in T xi2 / 2) of S~ (eq. 17, psi(xi2) = 0) is a ControlFailure.

Why the blend is a least-squares solution. Law w sets y1[k+2] = nabla1 (eq. 14) and law w~ sets
y~1[k+1] = v1 (eq. 19); both are linear in w1 (derivation below):
    2 psi(xi2) s w1 = b_w = nabla1 - (p - o).n(phi),     2 psi(xi2) w1 = b_t = v1 - (p - o).e(gamma),
with gamma = theta0 + T xi2 / 2, phi = gamma + T (xi2 + w2) / 2, e(a) = (cos a, sin a). Law w is
b_w / (2 psi s), law w~ is b_t / (2 psi). Minimising (2 psi s w1 - b_w)^2 + rho^2 (2 psi w1 - b_t)^2
gives w1 = (s b_w + rho^2 b_t) / (2 psi (s^2 + rho^2)) = lam w1_w + (1 - lam) w1_w~. It is law w
to within rho^2 / s^2 far from the manifold S-bar (s = 0, eq. 12) and law w~ on it; it needs only
psi(xi2) != 0, law w~'s own condition (the manifold S~ of eq. 17 is an error, as in `exact`).
Theorem 4.10 (stability of the commuted scheme) does not cover the blend: between the two laws
neither error recursion holds exactly; what it gives is measured (tests, sampling study).

Derivation of the two equations. Over sample k the robot moves by 2 psi(xi2) w1 e(gamma); over
k+1 along e(phi), since theta0[k+1] + T w2 / 2 = phi. y1[k+2] uses the half-angle
(theta0[k+2] + theta0[k+1]) / 2 = phi, so the second move is normal to n(phi) and
y1[k+2] = (p[k+1] - o).n(phi), with e(gamma).n(phi) = sin(phi - gamma) = s. y~1[k+1] uses
(theta0[k+1] + theta0[k]) / 2 = gamma and e(gamma).e(gamma) = 1.

Exactness with the moving origin (the paper's property, kept). (i) The laws are exact about any
fixed origin: the paper's derivation never uses where the origin is. At sample k the law solves,
for the origin o_k held fixed, the equations above, whose unique solution at zero error is the
reference input (the reference is a trajectory of eq. 11, and the equations are those of the
plant one and two samples ahead). So from zero error the command is the reference input and the
error stays zero, on every path and at every T: round-off only (tested). (ii) About an origin o,
e1 = (p - o).n(h) - (p_d - o).n(h_d) = (p - p_d).n(h) + (p_d - o).(n(h) - n(h_d)), with h, h_d the
half-angles of eq. 9, so e1 does not depend on o when the heading outputs are on their reference
(e2 = 0 at that sample: h = h_d); the same holds for e~1. (iii) w2 and the e2 recursion (eq. 15)
do not involve positions at all, so they hold exactly from any error. Hence, when e2 = 0 (zero
initial heading error, robot at rest as the reference at k = 0), e1 about o_k equals e1 about the
world origin at every sample, and the designed recursions e1[k+2] + k1 e1[k+1] + k0 e1[k] = 0
(law w) and e~1[k+1] + k~0 e~1[k] = 0 (law w~) hold exactly (tested). With a heading error the
change of origin from o_k to o_{k+1} perturbs e1 by (o_{k+1} - o_k).(n(h) - n(h_d)), about
|u1d| T |e2|, which vanishes as e2 converges. (iv) The design depends only on p - o_k, p_d - o_k
and headings, so it is invariant under translations of the path and the robot together (tested to
1e-9 m; about the world origin it is not).

Why the extension modes stay fixed in z: a linear analysis of the heading loop (eqs. 14-15, the
chain xi1+ = theta0, theta0+ = theta0 + T xi2, xi2+ = w2) with the applied u2 delayed by d <= T
inside each sample (theta0+ = theta0 + d xi2[k-1] + (T - d) xi2). Spectral radius at d = T:
    T [s]                   0.05   0.1    0.2    0.5    1.0
    pole_map="rates"        0.956  0.898  0.812  0.765  0.793   (stable for every d in [0, T])
    pole_map="all_rates"    1.135  1.019  0.870  0.765  0.794   (unstable from d = 0.37 T at
                                                                 T = 0.05 s, 0.89 T at 0.1 s)
A first-order lag with time constant T gives the same picture (0.957 against 1.116 at T = 0.05 s).
The inner loop's effective lag is 6-30 ms, so at small T a fast extension mode mapped to a rate is
what destabilises the heading. tests/test_laws_robust.py recomputes this table.
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.controllers._common import check_k, check_reference, read_pose
from dwmr.validation import check_positive
from dwmr.controllers.base import Action, ControlFailure
from dwmr.model.gains import PAPER_POLES, Poles
from dwmr.model.kinematics import check_period, psi
from dwmr.controllers.paper import distance_to_multiple
from dwmr.model.references import Reference

ORIGINS = ("moving", "world")
POLE_MAPS = ("rates", "all_rates", "paper")
COMBINES = ("blend", "switch")
T_PAPER = 0.5  # s: where "all_rates" maps the extension modes to rates


def _choice(name: str, value, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
    return value


def robust_poles(T: float, pole_map: str = "rates", lambda_e2: tuple[float, float] = (1.0, 1.2),
                 lambda_e1: float = 0.5, lambda_et1: float = 0.5, z_e2: float = 0.1, z_e1: float = 0.3) -> Poles:
    """The closed-loop poles at period T for a pole map (module docstring); Poles checks Assumption 4.1."""
    _choice("pole_map", pole_map, POLE_MAPS)
    if pole_map == "paper":
        return PAPER_POLES
    if not (0.0 < z_e2 < 1.0 and 0.0 < z_e1 < 1.0):
        raise ValueError(f"z_e2 and z_e1 must be poles in (0, 1), got {z_e2!r}, {z_e1!r}")
    l2 = tuple(check_positive("lambda_e2", v, "rad/s") for v in lambda_e2)
    if len(l2) != 2:
        raise ValueError(f"lambda_e2 takes two rates, got {lambda_e2!r}")
    l1, lt1 = check_positive("lambda_e1", lambda_e1, "rad/s"), check_positive("lambda_et1", lambda_et1, "rad/s")
    if pole_map == "rates":
        fast_e2, fast_e1 = z_e2, z_e1
    else:  # the extension modes as the rates they have at the paper's T
        fast_e2, fast_e1 = (math.exp(math.log(z) * T / T_PAPER) for z in (z_e2, z_e1))
    return Poles(e1=(math.exp(-l1 * T), fast_e1), e2=(math.exp(-l2[0] * T), math.exp(-l2[1] * T), fast_e2),
                 et1=(math.exp(-lt1 * T),))


UNITS = {"xi1": "rad", "xi2": "rad/s", "w1": "m/s", "w2": "rad/s", "law": "", "dist": "rad/s", "lam": ""}


class ExactRobust:
    """Laws w and w~ about a moving origin, poles from continuous rates, blended (module docstring)."""

    name = "exact_robust"

    def __init__(self, T: float, origin: str = "moving", pole_map: str = "rates", combine: str = "blend",
                 rho: float = 0.0125, delta: float = 0.0125, lambda_e2: tuple[float, float] = (1.0, 1.2),
                 lambda_e1: float = 0.5, lambda_et1: float = 0.5, z_e2: float = 0.1, z_e1: float = 0.3):
        self.T = check_period(T)
        self.origin = _choice("origin", origin, ORIGINS)
        self.combine = _choice("combine", combine, COMBINES)
        # the blend never commutes: it has no `law` (no law counts, switches or Fig. 6), only lam
        self.columns = ("xi1", "xi2", "w1", "w2", "dist", "lam") if combine == "blend" else \
            ("xi1", "xi2", "w1", "w2", "law", "dist", "lam")
        self.units = {c: UNITS[c] for c in self.columns}
        self.rho = check_positive("rho", rho, "(per sample)")
        self.delta = check_positive("delta", delta, "(per sample)")
        self.pole_map = pole_map
        self.poles = robust_poles(self.T, pole_map, lambda_e2, lambda_e1, lambda_et1, z_e2, z_e1)
        self.gains = self.poles.gains()

    def describe(self) -> dict:
        p = self.poles
        return {
            "controller": self.name,
            "origin": self.origin,
            "pole_map": self.pole_map,
            "combine": self.combine,
            "rho": self.rho if self.combine == "blend" else None,
            "delta": self.delta if self.combine == "switch" else None,
            "poles": {"e1": list(p.e1), "e2": list(p.e2), "et1": list(p.et1)},
            "gains": self.gains.as_dict(),
        }

    def reset(self, reference: Reference, pose: np.ndarray) -> None:
        check_reference(reference, self.T)
        self._p = reference.poses[:, :2].tolist()
        self._y2d = reference.xi1.tolist()  # y2d = xi1d (eq. 9)
        self._last = reference.last
        self._xi1, self._xi2 = float(pose[2]), 0.0  # at rest before k = 0

    def _origin(self, k: int) -> tuple[float, float]:
        return tuple(self._p[k]) if self.origin == "moving" else (0.0, 0.0)

    def act(self, k: int, pose: np.ndarray) -> Action:
        check_k(k, self._last)
        x1, x2, th = read_pose(k, pose)
        T, g, xi1, xi2, y2d = self.T, self.gains, self._xi1, self._xi2, self._y2d
        near, m = distance_to_multiple(xi2, T)
        if m != 0 and 0.5 * T * near < self.delta:  # psi(xi2) = 0 there: no law defines w1
            raise ControlFailure(
                k, f"xi2 = {xi2:.6g} rad/s is within delta of the singular manifold S~ (eq. 17: xi2 = {m} 2 pi / T)")
        ox, oy = self._origin(k)
        x1, x2 = x1 - ox, x2 - oy
        # the reference outputs (eqs. 9, 16) about the same origin, at k, k + 1, k + 2
        y1d, yt1d = [], []
        for j in range(k, k + 3):
            h = 0.5 * (y2d[j + 1] + y2d[j])  # (theta0d[j] + xi1d[j]) / 2
            px, py = self._p[j][0] - ox, self._p[j][1] - oy
            y1d.append(px * math.sin(h) - py * math.cos(h))
            yt1d.append(px * math.cos(h) + py * math.sin(h))

        # w2: eqs. 14 / 19, second line (the same for both laws)
        e2, e2p, e2pp = xi1 - y2d[k], th - y2d[k + 1], th + T * xi2 - y2d[k + 2]
        nabla2 = y2d[k + 3] - g.m2 * e2pp - g.m1 * e2p - g.m0 * e2
        w2 = (nabla2 - th - T * xi2) / T
        gamma, half = th + 0.5 * T * xi2, 0.5 * (th + xi1)
        phi = gamma + 0.5 * T * (xi2 + w2)
        s = math.sin(0.5 * T * (xi2 + w2))
        two_psi = 2.0 * float(psi(xi2, T))
        sh, ch = math.sin(half), math.cos(half)

        e1 = x1 * sh - x2 * ch - y1d[0]
        e1p = x1 * math.sin(gamma) - x2 * math.cos(gamma) - y1d[1]
        b_w = y1d[2] - g.k1 * e1p - g.k0 * e1 - (x1 * math.sin(phi) - x2 * math.cos(phi))  # law w: 2 psi s w1 = b_w
        et1 = x1 * ch + x2 * sh - yt1d[0]
        b_t = yt1d[1] - g.kt0 * et1 - (x1 * math.cos(gamma) + x2 * math.sin(gamma))  # law w~: 2 psi w1 = b_t
        if self.combine == "blend":
            lam = s * s / (s * s + self.rho**2)
            w1 = (s * b_w + self.rho**2 * b_t) / (two_psi * (s * s + self.rho**2))
            law = "blend"
        elif abs(s) < self.delta:
            lam, w1, law = 0.0, b_t / two_psi, "w_tilde"
        else:
            lam, w1, law = 1.0, b_w / (two_psi * s), "w"
        if not (math.isfinite(w1) and math.isfinite(w2)):
            raise ControlFailure(k, f"law {law} gave non-finite w = ({w1}, {w2}) at xi2 + w2 = {xi2 + w2:.6g} rad/s")
        dist, _ = distance_to_multiple(xi2 + w2, T)
        self._xi1, self._xi2 = th, w2
        columns = {"xi1": xi1, "xi2": xi2, "w1": w1, "w2": w2, "dist": dist, "lam": lam}
        if law != "blend":
            columns["law"] = law
        return Action(u1=w1, u2=xi2, columns=columns)
