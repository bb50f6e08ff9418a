"""Reference paths: a continuous-time trajectory, and its poses at the sample times.

Each path is a continuous trajectory (a curve and a smooth speed profile along it). Its poses at
t = kT are generated with the exact model (eq. 5) from piecewise-constant inputs (u1d, u2d), one
pair per sample, so the kinematic plant can follow them exactly (docs/paper/errata.md, "Outputs and
the reference"); on lines and circular arcs those inputs are the arc length travelled over each sample
divided by T, and the poses are the continuous trajectory's own. `rates` holds the continuous
trajectory's speed, turn rate and acceleration at the sample instants: what a continuous-time
law, emulated digitally, reads from its reference. The laws need the desired outputs up to three
samples ahead, so every reference ends with PREVIEW samples at rest after its last sample.

Speed profiles are sin^2 bells, v(t) = (2 L / D) sin^2(pi t / D) over a segment of length L and
duration D: zero speed and acceleration at the start and end of each segment (as in Section 5.2).

Every path is checked against dwmr.model.bounds before anything is allocated (its samples at T
and its length), and its shape's lengths are at least a path file's waypoint spacing (1 um).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dwmr.model.kinematics import integrate_exact, psi, step_exact
from dwmr.model.paths.curve import Curve, lines_and_arcs
from dwmr.model.bounds import check_length, sample_count
from dwmr.model.paths.files import MIN_GAP_M
from dwmr.validation import positive_options

PREVIEW = 3  # eq. 14 needs y2d[k+3]


@dataclass(frozen=True)
class Reference:
    """Reference poses at t = kT for k = 0 .. last + PREVIEW; the run controls k = 0 .. last.

    inputs[k] = (u1d, u2d) held over [kT, (k+1)T); poses[k + 1] = step_exact(poses[k], inputs[k]).
    rates[k] = (v, omega, v_dot) of the continuous trajectory at t = kT.
    The robot is taken to be at rest before k = 0, so xi1d[0] = theta0d[0].
    """

    name: str
    T: float
    inputs: np.ndarray
    poses: np.ndarray
    rates: np.ndarray
    geometry: dict = field(default_factory=dict)
    curve: Curve | None = None  # the continuous path, for errors measured against the curve itself
    arc: np.ndarray | None = None  # arc length along `curve` of the continuous trajectory at each sample

    @property
    def last(self) -> int:
        """Index of the last controlled sample (the end of the path)."""
        return len(self.poses) - 1 - PREVIEW

    @property
    def duration(self) -> float:
        return self.last * self.T

    @property
    def xi1(self) -> np.ndarray:
        """xi1d[k] = theta0d[k - 1] (eq. 8), at rest before the start."""
        theta = self.poses[:, 2]
        return np.concatenate([theta[:1], theta[:-1]])

    def outputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired outputs (y1d, y~1d, y2d) of eqs. 9 and 16 at every reference sample."""
        half = 0.5 * (self.poses[:, 2] + self.xi1)
        x1, x2 = self.poses[:, 0], self.poses[:, 1]
        s, c = np.sin(half), np.cos(half)
        return x1 * s - x2 * c, x1 * c + x2 * s, self.xi1

    @classmethod
    def from_inputs(cls, name: str, T: float, inputs: np.ndarray, start: np.ndarray, geometry: dict,
                    rates: np.ndarray | None = None, step=step_exact, curve: Curve | None = None,
                    arc: np.ndarray | None = None) -> "Reference":
        """Integrate the exact model (or `step`) from `start`, then append PREVIEW samples at rest.

        rates: (v, omega, v_dot) at the samples 0 .. len(inputs); None takes the held inputs
        (a trajectory that is piecewise constant in its inputs) and zero acceleration.
        curve, arc: the continuous path and the trajectory's arc length along it at the samples
        0 .. len(inputs) (at rest at its end over the preview)."""
        inputs = np.concatenate([np.asarray(inputs, dtype=float), np.zeros((PREVIEW, 2))])
        if step is step_exact:  # the same poses, bit for bit, in a few array operations
            poses = integrate_exact(start, inputs, T)
        else:
            poses = np.empty((len(inputs) + 1, 3))
            poses[0] = start
            for k, u in enumerate(inputs):
                poses[k + 1] = step(poses[k], u, T)
        if rates is None:
            rates = np.column_stack([np.vstack([inputs, np.zeros((1, 2))]), np.zeros(len(poses))])
        else:
            rates = np.concatenate([np.asarray(rates, dtype=float), np.zeros((len(poses) - len(rates), 3))])
        if rates.shape != (len(poses), 3):
            raise ValueError(f"reference {name!r}: rates must be (v, omega, v_dot) at the {len(inputs) - PREVIEW + 1} "
                             f"samples of the path, got shape {rates.shape}")
        if arc is not None:
            arc = np.concatenate([np.asarray(arc, dtype=float), np.full(len(poses) - len(arc), arc[-1])])
        return cls(name=name, T=float(T), inputs=inputs, poses=poses, rates=rates, geometry=geometry, curve=curve,
                   arc=arc)


def _segment(T: float, duration: float, length: float, radius: float | None, what: str):
    """Inputs and rates driving `length` metres in `duration` seconds on a sin^2 bell, straight or on
    a left arc: u1d = (s((j + 1) T) - s(j T)) / T with s(t) = L (t / D - sin(2 pi t / D) / (2 pi)),
    the arc length of the bell, so that each held arc ends exactly where the trajectory is."""
    n = int(round(sample_count(duration, T, f"the {what}")))
    if n < 2:
        raise ValueError(f"--T = {T} s is too long for the {duration} s {what}: allowed T <= {duration / 2} s")
    tau = np.arange(n + 1) / n
    s = length * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
    u1 = np.diff(s) / T
    D = n * T
    v = 2 * length / D * np.sin(np.pi * tau[:-1]) ** 2
    v_dot = 2 * np.pi * length / D**2 * np.sin(2 * np.pi * tau[:-1])
    curvature = 0.0 if radius is None else 1.0 / radius
    return np.stack([u1, u1 * curvature], axis=-1), np.stack([v, v * curvature, v_dot], axis=-1)


def _from_rest(*segments) -> tuple[np.ndarray, np.ndarray]:
    """One sample at rest, then the segments' inputs and rates one after the other.

    The trajectory starts at t = T, after a sample at rest: its first held input is already > 0,
    and a law with an integrator on the speed (the Euler design, DFL) starts from rest at k = 0.
    """
    rest = (np.zeros((1, 2)), np.zeros((1, 3)))
    segments = (rest, *segments)
    return np.concatenate([u for u, _ in segments]), np.concatenate([r for _, r in segments])


def _travelled(inputs: np.ndarray, T: float) -> np.ndarray:
    """Arc length at each sample of a line-and-arc reference, whose u1d T is the arc of each sample."""
    return np.concatenate([[0.0], np.cumsum(inputs[:, 0] * T)])


def paper_path(T: float, line1: float = 2.0, radius: float = 1.5, line2: float = 2.0) -> Reference:
    """Section 5.2: 20 s on a horizontal line, 30 s on a circular arc, 20 s on a vertical line.

    The paper gives no lengths. Chosen: a 2 m line along +X1 from the origin, a left quarter
    circle of radius 1.5 m (tangent-continuous) and a 2 m line along +X2. Peak speeds are then
    0.2 m/s on the lines and 0.157 m/s / 0.105 rad/s on the arc, well within the motors. On the
    arc xi2 + w2 ~ 2 u2d reaches 0.21 rad/s, four times eps = 0.05, so law w acts mid-arc while
    w~ takes the lines and the slow ends of the arc, the alternation of the paper's Fig. 6.
    """
    positive_options("paper", MIN_GAP_M, line1=line1, radius=radius, line2=line2)
    check_length(line1 + radius * np.pi / 2 + line2, "the paper path")
    inputs, rates = _from_rest(
        _segment(T, 20.0, line1, None, "first line"),
        _segment(T, 30.0, radius * np.pi / 2, radius, "arc"),
        _segment(T, 20.0, line2, None, "second line"),
    )
    geometry = {"line1_m": line1, "arc_radius_m": radius, "arc_angle_rad": np.pi / 2, "line2_m": line2,
                "segment_durations_s": [20.0, 30.0, 20.0]}
    curve = lines_and_arcs([(line1, 0.0), (radius * np.pi / 2, 1 / radius), (line2, 0.0)])
    return Reference.from_inputs("paper", T, inputs, np.zeros(3), geometry, rates, curve=curve, arc=_travelled(inputs, T))


def circle(T: float, radius: float = 0.5, duration: float = 14.0) -> Reference:
    """One full left circle from rest to rest, centred at (0, radius).

    Defaults give peaks of 0.45 m/s and 0.90 rad/s (T u2 = 0.45 rad at T = 0.5 s): a path on
    which the sampling period matters.
    """
    positive_options("circle", MIN_GAP_M, radius=radius)
    positive_options("circle", duration=duration)
    check_length(2 * np.pi * radius, "the circle")
    inputs, rates = _from_rest(_segment(T, duration, 2 * np.pi * radius, radius, "circle"))
    geometry = {"radius_m": radius, "duration_s": duration}
    curve = lines_and_arcs([(2 * np.pi * radius, 1 / radius)], closed=True)
    return Reference.from_inputs("circle", T, inputs, np.zeros(3), geometry, rates, curve=curve, arc=_travelled(inputs, T))


def figure8(T: float, a: float = 1.0, b: float = 0.63, duration: float = 30.0) -> Reference:
    """A figure-eight on a lemniscate of Gerono, x1 = a sin s, x2 = (b / 2) sin 2s, s in [0, 2 pi].

    b = 0.63 a balances the curvature of the lobe tops (4 b / a^2) and tips (a / b^2), which
    keeps the turn rate moderate. The phase s(t) = 2 pi (tau - sin(2 pi tau) / (2 pi)),
    tau = t / duration, starts and ends at rest. Per sample, u2d turns the heading to the curve's
    tangent at the next sample and u1d makes the chord as long as the curve's chord: the exact
    model then stays on the curve to O(T^2) (the chord directions differ by that much) and the
    reference is exactly feasible. The first sample is held at rest, as the controller's dynamic
    extension starts there (xi2 = 0). Defaults: a 2 m x 0.63 m figure with peaks of 0.50 m/s (at
    the crossing) and 0.92 rad/s. Rates are the curve's own: v = |p'| s', omega = theta' s',
    v_dot = (p' . p'') / |p'| s'^2 + |p'| s'', with p' = dp/ds, theta the tangent's angle.
    """
    positive_options("figure8", MIN_GAP_M, a=a, b=b)
    positive_options("figure8", duration=duration)
    check_length(4 * (a + b), "the figure-eight")  # more than its perimeter
    n = int(round(sample_count(duration, T, "the figure-eight")))
    if n < 8:
        raise ValueError(f"--T = {T} s is too long for the {duration} s figure-eight: allowed T <= {duration / 8} s")
    tau = np.arange(n + 1) / n
    s = 2 * np.pi * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
    pts = np.stack([a * np.sin(s), 0.5 * b * np.sin(2 * s)], axis=-1)
    # the tangent (a cos s, b cos 2s) never vanishes, so the heading is defined everywhere
    heading = np.unwrap(np.arctan2(b * np.cos(2 * s), a * np.cos(s)))
    u2 = np.diff(heading) / T
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    u1 = chord / (2 * psi(u2, T))
    inputs = np.concatenate([np.zeros((1, 2)), np.stack([u1, u2], axis=-1)])
    start = np.array([0.0, 0.0, heading[0]])
    D = n * T
    s_dot = 2 * np.pi * (1 - np.cos(2 * np.pi * tau)) / D
    s_ddot = 4 * np.pi**2 * np.sin(2 * np.pi * tau) / D**2
    d1 = np.stack([a * np.cos(s), b * np.cos(2 * s)], axis=-1)
    d2 = np.stack([-a * np.sin(s), -2 * b * np.sin(2 * s)], axis=-1)
    norm = np.linalg.norm(d1, axis=-1)
    turn = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / norm**2  # d theta / ds
    rates = np.stack([norm * s_dot, turn * s_dot, np.sum(d1 * d2, axis=-1) / norm * s_dot**2 + norm * s_ddot], axis=-1)
    rates = np.concatenate([np.zeros((1, 3)), rates])  # the sample at rest, then the curve from its start
    geometry = {"curve": "lemniscate of Gerono", "a_m": a, "b_m": b, "duration_s": duration}
    curve = Curve(lambda u, nu: np.column_stack([a * np.sin(u + nu * np.pi / 2),
                                                 0.5 * b * 2**nu * np.sin(2 * u + nu * np.pi / 2)]),
                  np.linspace(0, 2 * np.pi, 9), closed=True)
    arc = curve.s_of_u(np.concatenate([[0.0], s]))
    return Reference.from_inputs("figure8", T, inputs, start, geometry, rates, curve=curve, arc=arc)
