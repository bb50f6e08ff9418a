"""The exact-model reference of any curve under a speed profile (eqs. 5-6, docs/paper/errata.md, "Outputs and
the reference"), generalising the chord/heading construction of the figure-eight.

The continuous trajectory is the curve traversed at the profile's speed. Its positions at the
sample instants, p_k = p(s(kT)), are kept exactly: over sample k the exact model moves on a chord
of length 2 u1 psi(u2) in the direction theta_k + T u2 / 2 (eq. 6), so choosing that direction
to be the chord's, alpha_k = angle(p_{k+1} - p_k), gives

    theta_{k+1} = 2 alpha_k - theta_k,   u2 = (theta_{k+1} - theta_k) / T,   u1 = |p_{k+1} - p_k| / (2 psi(u2)).

Two inputs a sample fix the position; the heading then follows the recursion. On a line or an arc
the chord bisects the tangents, so theta_k stays on the tangent; where the curvature changes, the
heading differs from the tangent by an amount of order T^2 v^2 kappa' (or T v Delta-kappa at a
curvature step) that alternates in sign rather than growing. Its maximum is reported as
`max_heading_offset_rad` in the reference's geometry (and so in metrics.json).
"""
from __future__ import annotations

import math

import numpy as np

from dwmr.model.kinematics import psi
from dwmr.model.paths.curve import Curve, _wrap
from dwmr.model.paths.profile import SpeedProfile
from dwmr.model.bounds import sample_count
from dwmr.model.references import Reference


def on_curve(name: str, T: float, curve: Curve, profile: SpeedProfile, geometry: dict) -> Reference:
    """The reference: one sample at rest, then the trajectory sampled at t = jT until it is at rest at
    the end; `rates` are the continuous trajectory's (v, kappa v, v_dot) at the sample instants."""
    m = math.ceil(sample_count(profile.duration, T, f"path {name!r}") - 1e-9)
    if m < 2:
        raise ValueError(f"--T = {T} s is too long for the {profile.duration:.3g} s path {name!r}: "
                         f"allowed T <= {profile.duration / 2:.3g} s")
    s, v, v_dot = profile.at(np.arange(m + 1) * T)
    s[-1], v[-1], v_dot[-1] = profile.s[-1], 0.0, 0.0
    s = np.concatenate([[0.0], s])  # the sample at rest
    u = curve.u_of_s(s)
    p = curve.point(u)
    tangent = curve.heading_u(u)
    kappa = curve.curvature_u(u)
    theta = np.empty(len(s))
    theta[0] = tangent[0]
    chord = curve.chord(u[:-1], u[1:])
    length = np.hypot(*chord.T)
    half_turn = np.zeros(len(chord))  # alpha_k - theta_k
    for k in range(len(chord)):
        if length[k] > 0:
            half_turn[k] = _wrap(math.atan2(chord[k, 1], chord[k, 0]) - theta[k])
            if abs(half_turn[k]) >= 0.5 * math.pi:
                raise ValueError(f"--T = {T} s is too long for path {name!r}: at sample {k} the chord turns "
                                 f"{abs(half_turn[k]):.3g} rad from the heading (allowed < pi/2); use a smaller T")
        theta[k + 1] = theta[k] + 2 * half_turn[k]
    u2 = 2 * half_turn / T
    u1 = length / (2 * psi(u2, T))
    rates = np.column_stack([np.concatenate([[0.0], v]), kappa * np.concatenate([[0.0], v]),
                             np.concatenate([[0.0], v_dot])])
    offset = float(np.max(np.abs(theta - tangent)))
    geometry = {**geometry, "length_m": float(profile.s[-1]), "path_duration_s": profile.duration,
                "max_heading_offset_rad": offset}
    start = np.array([p[0, 0], p[0, 1], theta[0]])
    return Reference.from_inputs(name, T, np.column_stack([u1, u2]), start, geometry, rates, curve=curve, arc=s)
