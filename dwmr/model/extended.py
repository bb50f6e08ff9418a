"""The extended system (eq. 11): state x = (x1, x2, xi1, theta0, xi2), input w = (w1, w2).

xi1 stores the previous heading (eq. 8) and xi2 is the angular velocity being applied, one
sample behind w2 (eq. 10, Remark 3.1). Also the outputs of eqs. 9 and 16 and the change of
coordinates of Lemma 4.6.
"""
from __future__ import annotations

import numpy as np

from dwmr.model.kinematics import psi

X1, X2, XI1, THETA0, XI2 = range(5)


def f(x: np.ndarray, w: np.ndarray, T: float) -> np.ndarray:
    """x+ = f(x, w), eq. 11 (vectorised over leading axes)."""
    x = np.asarray(x, dtype=float)
    w = np.asarray(w, dtype=float)
    theta, xi2 = x[..., THETA0], x[..., XI2]
    gamma = theta + 0.5 * T * xi2
    chord = 2.0 * psi(xi2, T) * w[..., 0]
    return np.stack(
        [x[..., X1] + chord * np.cos(gamma), x[..., X2] + chord * np.sin(gamma), theta, theta + T * xi2, w[..., 1]],
        axis=-1,
    )


def outputs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y1, y~1, y2) of eqs. 9 and 16."""
    x = np.asarray(x, dtype=float)
    half = 0.5 * (x[..., THETA0] + x[..., XI1])
    s, c = np.sin(half), np.cos(half)
    return x[..., X1] * s - x[..., X2] * c, x[..., X1] * c + x[..., X2] * s, x[..., XI1]


def lemma46(x: np.ndarray, T: float) -> np.ndarray:
    """Psi(x) = (y~2, y~2+, y~2[2], y~1+, y1+) of Lemma 4.6, with gamma = theta0 + T xi2 / 2.

    The paper labels the last two y~1 and y1; evaluated at gamma they are the outputs one
    sample ahead, which is what makes Psi invertible.
    """
    x = np.asarray(x, dtype=float)
    theta = x[..., THETA0]
    gamma = theta + 0.5 * T * x[..., XI2]
    s, c = np.sin(gamma), np.cos(gamma)
    return np.stack(
        [x[..., XI1], theta, theta + T * x[..., XI2], x[..., X1] * c + x[..., X2] * s, x[..., X1] * s - x[..., X2] * c],
        axis=-1,
    )


def lemma46_inverse(xh: np.ndarray, T: float) -> np.ndarray:
    """Psi^-1 of Lemma 4.6, with gamma^ = (y~2+ + y~2[2]) / 2."""
    xh = np.asarray(xh, dtype=float)
    g = 0.5 * (xh[..., 1] + xh[..., 2])
    s, c = np.sin(g), np.cos(g)
    yt1, y1 = xh[..., 3], xh[..., 4]
    return np.stack([yt1 * c + y1 * s, yt1 * s - y1 * c, xh[..., 0], xh[..., 1], (xh[..., 2] - xh[..., 1]) / T], axis=-1)
