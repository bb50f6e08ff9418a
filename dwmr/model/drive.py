"""The drive: how the wheels follow a held wheel-speed setpoint, and the pose a hold gives with it.

The exact discrete model (eqs. 5-6) assumes that the wheels take each sample's setpoint at once.
The prototype's inner loop (a per-wheel PI on wheel speed with back-EMF and friction feed-forward,
12 V battery) gets there as follows, as its step tests show (`dwmr calibrate`,
dwmr.studies.drive_steps): a setpoint step of more than a few hundredths of a m/s saturates the
voltage, and the wheel accelerates at what the full battery voltage gives, against back-EMF and
friction, until it is close to the setpoint; then the PI closes the rest in a few ms, and its
integrator repays the angle lost in that unsaturated part: it drives the integral of the error of
the speed *estimate* to zero, and the estimate (a count difference over 5 ms) lags the wheel, so an
unsaturated step even ends with the wheel a few ms of the step ahead. The angle lost while the
voltage was saturated is never repaid: the anti-windup (conditional integration) stops the
integrator there.

The model is that: each wheel's rim speed v_i (r omega_i, m/s) moves towards its setpoint v*_i at
the rate of the full voltage until it reaches it, then stays on it. With the voltage at
s_i = sign(v*_i - v_i) of its limit, the drive left over for acceleration, as a fraction of the
limit, is

    d_i = s_i - v_i / v_0 - f sign(v_i)             (sign(0) := s_i: friction opposes the start)

(v_0: the no-load rim speed at the full voltage, where the back-EMF takes all of it; f: the
voltage fraction friction takes). The wheels share one chassis: its mass loads both wheels alike
(the common mode, u1) and its inertia about the vertical the difference (the differential mode,
u2), so the rim accelerations are, with a_c, a_d the full-voltage accelerations of the two modes,

    both wheels moving:        dv_r/dt = (a_c + a_d)/2 d_r + (a_c - a_d)/2 d_l   (and r <-> l)
    one moving, other held:    dv_i/dt = 2 a_c a_d / (a_c + a_d) d_i

(the PI holds the wheel that has arrived, so the moving one drives the chassis through the
diagonal of the inverse of the two-wheel inertia: the harmonic mean of the modes). On top of the
ramp each wheel leads by lead band tanh(D / band) on its step D (counted at the step's start): the
unsaturated steps' lead, lead D, which a saturated one keeps only up to lead band. A plain first-order lag
overstates a small step (it lags by its time constant whatever the step, while the PI repays
unsaturated steps); here the net lag of a step of size D is about D^2 / (2 a) - lead band
tanh(D / band): quadratic at the voltage limit, a small lead below it.


The rate is evaluated every SEGMENT (the inner loop's 1 ms tick) and held over it: the rim speed
ramps exactly within a segment, the rate changes by segment / (v_0 / a), about 0.2 % of itself, a
segment. The pose follows the wheels' travel segment by segment as arcs (the odometry's formula),
then, once both wheels are on their setpoints, the exact arc of eq. 6 for the rest of the hold. With
infinite accelerations (`DriveParams.instantaneous()`, no lead) the wheels are on their setpoints
from the start and `hold_pose` is eq. 6 itself. The pose is continuous and piecewise smooth in the
setpoint (a wheel's arrival within a tick is a smooth function of it; the lead is smooth).

Pure maths: no MuJoCo here; the step tests that identify the parameters are dwmr.studies.drive_steps.
"""
from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from dwmr.model.kinematics import check_period, psi

SEGMENT = 1e-3  # s: the rate is re-evaluated this often (the inner loop's tick)


@dataclass(frozen=True)
class DriveParams:
    """The identified drive (module docstring). The defaults are what `dwmr calibrate`'s step tests
    identify on the nominal simulated robot (tests/test_drive.py re-identifies them).

    accel_common: full-voltage rim acceleration of the common mode (both wheels alike), m/s^2;
    accel_differential: of the differential mode, m/s^2. Both inf: an instantaneous drive.
    no_load_speed: rim speed at which the back-EMF takes the full voltage, m/s.
    friction: the fraction of the full voltage that friction takes, [0, 1).
    lead, band: the PI's lead on a step D of a wheel, lead band tanh(D / band), m: how far the
        wheel ends ahead of its setpoint's travel, lead D after a step the voltage limit does not
        cut short (its integrator acts on a speed estimate that lags the wheel, module docstring),
        at most lead band after one it does. s and m/s.
    """

    accel_common: float = 3.702
    accel_differential: float = 2.423
    no_load_speed: float = 1.463
    friction: float = 0.03591
    lead: float = 0.004972
    band: float = 0.02028

    def __post_init__(self) -> None:
        for name in ("accel_common", "accel_differential", "no_load_speed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not v > 0 or math.isnan(v):
                raise ValueError(f"drive {name} must be a number > 0 (inf: instantaneous), got {v!r}")
            object.__setattr__(self, name, float(v))
        if math.isinf(self.accel_common) != math.isinf(self.accel_differential):
            raise ValueError("drive accel_common and accel_differential must be both finite or both inf "
                             f"(instantaneous), got {self.accel_common!r}, {self.accel_differential!r}")
        f = self.friction
        if isinstance(f, bool) or not isinstance(f, (int, float, np.floating)) or not 0 <= f < 1:
            raise ValueError(f"drive friction must be a number in [0, 1) (of the full voltage), got {f!r}")
        object.__setattr__(self, "friction", float(f))
        for name, lo, hi, unit in (("lead", -0.1, 0.1, "s"), ("band", 0.0, 1.0, "m/s")):
            w = getattr(self, name)
            if isinstance(w, bool) or not isinstance(w, (int, float, np.floating)) or not lo <= w <= hi:
                raise ValueError(f"drive {name} must be a number in [{lo:g}, {hi:g}] {unit}, got {w!r}")
            object.__setattr__(self, name, float(w))

    @classmethod
    def instantaneous(cls) -> DriveParams:
        """Wheels that take their setpoint at once: the exact model's assumption."""
        return cls(math.inf, math.inf, lead=0.0, band=0.0)

    @property
    def is_instantaneous(self) -> bool:
        return math.isinf(self.accel_common)

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, data, where: str = "drive") -> DriveParams:
        """From a table of some of the fields (the others at their defaults); ValueError naming
        an unknown field or a bad value."""
        if isinstance(data, DriveParams):
            return data
        if not isinstance(data, dict):
            raise ValueError(f"{where} must be a table of {', '.join(cls.fields())}, got {data!r}")
        unknown = [k for k in data if k not in cls.fields()]
        if unknown:
            raise ValueError(f"{where} has no field {unknown[0]!r} (its fields: {', '.join(cls.fields())})")
        try:
            return cls(**data)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    def as_dict(self) -> dict:
        return asdict(self)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f) for f in self.fields()])


def _rates(p: DriveParams, v: Sequence[float], target: Sequence[float], moving: Sequence[bool]) -> list[float]:
    """The rim accelerations dv/dt of the module docstring (0 for a wheel on its setpoint)."""
    d = []
    for vi, ti in zip(v, target):
        s = 1.0 if ti > vi else -1.0
        d.append(s - vi / p.no_load_speed - p.friction * (math.copysign(1.0, vi) if vi != 0.0 else s))
    ac, ad = p.accel_common, p.accel_differential
    if moving[0] and moving[1]:
        a, b = 0.5 * (ac + ad), 0.5 * (ac - ad)
        return [a * d[0] + b * d[1], b * d[0] + a * d[1]]
    single = 2.0 * ac * ad / (ac + ad)
    return [single * d[i] if moving[i] else 0.0 for i in range(2)]


def ramps(p: DriveParams, v0: Sequence[float], target: Sequence[float],
          horizon: float) -> Iterator[tuple[float, tuple[float, float], tuple[float, float]]]:
    """The wheels' motion from rim speeds v0 (right, left) towards `target` over [0, horizon], as
    pieces (duration h, speeds at its start, accelerations) of at most SEGMENT each, until both
    wheels are on their setpoints (the rest of the horizon: constant `target`, not yielded) or the
    horizon ends."""
    if p.is_instantaneous:
        return
    v = [float(v0[0]), float(v0[1])]
    moving = [v[i] != target[i] for i in range(2)]
    t = 0.0
    while t < horizon and (moving[0] or moving[1]):
        acc = _rates(p, v, target, moving)
        h = min(SEGMENT, horizon - t)
        arrive = [None, None]
        for i in range(2):
            if moving[i] and acc[i] * (target[i] - v[i]) > 0.0:
                ti = (target[i] - v[i]) / acc[i]
                if ti <= h:
                    arrive[i] = ti
        first = min((a for a in arrive if a is not None), default=None)
        if first is not None:
            h = first
        yield h, (v[0], v[1]), (acc[0], acc[1])
        for i in range(2):
            if moving[i]:
                if arrive[i] is not None and arrive[i] <= h:
                    v[i] = float(target[i])
                    moving[i] = False
                else:
                    v[i] += acc[i] * h
        t += h


def piece_travel(v: Sequence[float], a: Sequence[float], h: float) -> np.ndarray:
    """The rim travel (right, left) of a piece of `ramps` after h of it."""
    return np.array([v[0] * h + 0.5 * a[0] * h * h, v[1] * h + 0.5 * a[1] * h * h])


def lead_travel(p: DriveParams, v0: Sequence[float], target: Sequence[float]) -> tuple[float, float]:
    """Each wheel's lead (m) on its step D from v0 to target: lead band tanh(D / band), lead D for a
    step well within the band, lead band for one well beyond it (none for an instantaneous drive or
    a band of 0). Counted at the step's start."""
    if p.is_instantaneous or p.band == 0.0:
        return 0.0, 0.0
    return tuple(p.lead * p.band * math.tanh((float(target[i]) - float(v0[i])) / p.band) for i in range(2))


def travel(p: DriveParams, v0: Sequence[float], target: Sequence[float], times: np.ndarray) -> np.ndarray:
    """Each wheel's rim travel (m) from time 0 to each of `times` (ascending, >= 0): (n, 2)."""
    times = np.asarray(times, dtype=float)
    out = np.empty((len(times), 2))
    t0, s = 0.0, np.array(lead_travel(p, v0, target))
    j = 0
    for h, v, a in ramps(p, v0, target, float(times[-1]) if len(times) else 0.0):
        while j < len(times) and times[j] <= t0 + h:
            out[j] = s + piece_travel(v, a, times[j] - t0)
            j += 1
        s = s + piece_travel(v, a, h)
        t0 += h
    out[j:] = s + np.asarray(target, dtype=float) * (times[j:, None] - t0)
    return out


def setpoints(u1: float, u2: float, half_axle: float) -> tuple[float, float]:
    """The rim speeds (right, left) of body velocities (u1, u2): u1 +- l u2."""
    return u1 + half_axle * u2, u1 - half_axle * u2


def hold_pose(pose: Sequence[float], v0: Sequence[float], u: Sequence[float], T: float, p: DriveParams,
              half_axle: float) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """The pose after holding the setpoint u = (u1, u2) for T from `pose` with the wheels at rim
    speeds v0 (right, left), and the rim speeds at the end: the wheels ramp (`ramps`), the pose
    follows each piece's travel as an arc, then the exact arc of eq. 6 for the rest of the hold."""
    T = check_period(T)
    l = half_axle
    target = setpoints(float(u[0]), float(u[1]), l)
    x, y, th = (float(c) for c in pose)
    t = 0.0
    v = (float(v0[0]), float(v0[1]))
    end = target

    def arc(sr: float, sl: float) -> None:
        nonlocal x, y, th
        ds, dth = 0.5 * (sr + sl), (sr - sl) / (2.0 * l)
        half = 0.5 * dth
        chord = ds * (math.sin(half) / half if half else 1.0)
        x += chord * math.cos(th + half)
        y += chord * math.sin(th + half)
        th += dth

    lead = lead_travel(p, v, target)
    if lead != (0.0, 0.0):
        arc(*lead)
    for h, (vr, vl), (ar, al) in ramps(p, v, target, T):
        arc(*piece_travel((vr, vl), (ar, al), h).tolist())
        t += h
        end = (vr + ar * h, vl + al * h)
    rest = T - t
    if rest > 0.0:  # eq. 6 over the rest (all of T with no ramp: term for term as exact_point inverts it)
        u1, u2 = float(u[0]), float(u[1])
        two = 2.0 * float(psi(u2, rest))
        x += two * u1 * math.cos(th + 0.5 * rest * u2)
        y += two * u1 * math.sin(th + 0.5 * rest * u2)
        th += rest * u2
        end = target
    return (x, y, th), end


@dataclass(frozen=True)
class StepTest:
    """A measured setpoint step: from rim speeds `start` (settled) to `target` (right, left, m/s);
    the wheels' measured rim travel (n, 2), m, at `times` (n,), s after the step."""

    start: tuple[float, float]
    target: tuple[float, float]
    times: np.ndarray
    measured: np.ndarray


# steps smaller than this weigh as this in the fit: one encoder count (14 um of rim) is 0.7 ms of it
LAG_FLOOR = 0.02  # m/s


def residuals(p: DriveParams, tests: Sequence[StepTest]) -> np.ndarray:
    """Predicted minus measured rim travel of every test and sample over the test's largest wheel
    step (at least LAG_FLOOR), stacked: lags in s, so that small steps weigh as much as large ones."""
    return np.concatenate([((travel(p, t.start, t.target, t.times) - t.measured)
                            / max(LAG_FLOOR, float(np.max(np.abs(np.subtract(t.target, t.start)))))).ravel()
                           for t in tests])


@dataclass(frozen=True)
class DriveFit:
    """An identified drive, the 1-sigma standard error of each field (from the residuals and the
    Jacobian at the optimum), and the rms residual of the fit as a lag, s (`residuals`)."""

    params: DriveParams
    sigma: dict
    rms: float


# where the fit starts: a lab's first guess, not the defaults (a test checks that the fit from here
# gives them): equal modes of 3 m/s^2, a 1.5 m/s no-load speed, 5 % friction, a 3 ms lead on 0.02 m/s
# (a band of 0 would be a stationary point: the band acts through its square)
FIT_START = DriveParams(3.0, 3.0, 1.5, 0.05, 0.003, 0.02)


def fit(tests: Sequence[StepTest], start: DriveParams = FIT_START) -> DriveFit:
    """The drive that best predicts the step tests' travel (least squares on the six fields; the
    accelerations and the no-load speed in logarithms, so they stay > 0). ValueError when the fit
    does not converge."""
    from scipy.optimize import least_squares

    if not tests:
        raise ValueError("drive identification needs at least one step test")
    if start.is_instantaneous:
        start = FIT_START

    def unpack(x: np.ndarray) -> DriveParams:
        return DriveParams(math.exp(x[0]), math.exp(x[1]), math.exp(x[2]), min(max(x[3], 0.0), 0.999),
                           min(max(x[4], -0.1), 0.1), min(max(x[5], 0.0), 1.0))

    x0 = np.array([math.log(start.accel_common), math.log(start.accel_differential),
                   math.log(start.no_load_speed), start.friction, start.lead, start.band])
    sol = least_squares(lambda x: residuals(unpack(x), tests), x0, x_scale=np.array([0.1, 0.1, 0.1, 0.01, 0.001, 0.01]),
                        bounds=([-np.inf] * 3 + [0.0, -0.1, 0.0], [np.inf] * 3 + [0.999, 0.1, 1.0]), xtol=1e-12, ftol=1e-12,
                        max_nfev=2000)
    if not sol.success:
        raise ValueError(f"drive identification did not converge: {sol.message}")
    params = unpack(sol.x)
    dof = max(1, sol.fun.size - len(x0))
    s2 = float(sol.fun @ sol.fun) / dof
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * s2
    sx = np.sqrt(np.diag(cov))
    # back from logarithms: d exp(x) = exp(x) dx
    values = params.as_array()
    sigma = {name: float(sx[i] * (values[i] if i < 3 else 1.0)) for i, name in enumerate(DriveParams.fields())}
    return DriveFit(params, sigma, math.sqrt(float(sol.fun @ sol.fun) / sol.fun.size))
