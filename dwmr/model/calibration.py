"""Odometry calibration as a lab does it: UMBmark end-point errors, fitted wheel radii and axle.

Borenstein and Feng's UMBmark (1996) drives a square of side L clockwise and counter-clockwise
under the robot's own odometry and measures on the floor where the robot really stopped. Two
systematic errors leave different signatures in the two directions: unequal effective wheel
radii (their "type B", a curved straight line) and an effective axle other than the nominal
(their "type A", a wrong turn angle). Their closed-form correction is first order in the errors;
here the same measurements are fitted to an exact kinematic model of the manoeuvre, so the fit is
not limited by the linearisation:

- the odometry integrates wheel rotations with its parameters p_o = (r_R, r_L, b) (right and left
  effective radii, effective wheel separation b = 2 l);
- if the controller makes the odometry follow the reference, over sample k the wheels turn by
  d_phi = T (u1d +- (b_o / 2) u2d) / r_o, the reference's inputs seen through p_o;
- the true robot turns the same wheels with the true effective parameters p, so over the sample
  it moves on the arc u1 = (r_R w_R + r_L w_L) / 2, u2 = (r_R w_R - r_L w_L) / b (exact for
  constant wheel speeds, eq. 5);
- the end-point error e(p) = F(p) - F(p_o) (true end minus the odometry's, in the world frame)
  is what the lab measures. Gauss-Newton finds p with e(p) equal to the measured errors.

Closed squares cannot see the common scale of the two radii (every side scales alike and the
square still closes), so the procedure adds a straight run whose true length a lab measures on
the floor. Because the real closed loop does not follow the odometry perfectly, the fit is
repeated: drive again with the fitted odometry, measure, fit the remaining error (`dwmr calibrate`
does this until the update is below a tolerance). Pure maths: no MuJoCo here.
"""
from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dwmr.model.drive import DriveParams
from dwmr.model.kinematics import step_exact

FORMAT = "dwmr-odometry-calibration/1"


@dataclass(frozen=True)
class OdometryParams:
    """The effective geometry odometry integrates with: right and left wheel radii, separation [m]."""

    wheel_radius_right: float
    wheel_radius_left: float
    wheel_separation: float

    def __post_init__(self) -> None:
        for name, hi in (("wheel_radius_right", 0.5), ("wheel_radius_left", 0.5), ("wheel_separation", 2.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (0 < v <= hi):
                raise ValueError(f"{name} must be a number in (0, {hi}] m, got {v!r}")
            object.__setattr__(self, name, float(v))

    @classmethod
    def nominal(cls, wheel_radius: float, half_axle: float) -> OdometryParams:
        return cls(wheel_radius, wheel_radius, 2.0 * half_axle)

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return ("wheel_radius_right", "wheel_radius_left", "wheel_separation")

    @classmethod
    def from_mapping(cls, data, where: str = "calibration") -> OdometryParams:
        """From a table with exactly the three fields; ValueError naming what is wrong."""
        missing = [f for f in cls.fields() if f not in data]
        unknown = [k for k in data if k not in cls.fields()]
        if missing or unknown:
            raise ValueError(f"{where}: {'missing ' + ', '.join(missing) if missing else 'unknown ' + unknown[0]} "
                             f"(fields: {', '.join(cls.fields())})")
        try:
            return cls(*(data[f] for f in cls.fields()))
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    def as_array(self) -> np.ndarray:
        return np.array([self.wheel_radius_right, self.wheel_radius_left, self.wheel_separation])

    def as_dict(self) -> dict:
        return asdict(self)

    def inner_loop_options(self) -> dict:
        """The InnerLoopParams fields that make the MuJoCo plant's odometry use this geometry."""
        return {"calibrated_radius_right": self.wheel_radius_right, "calibrated_radius_left": self.wheel_radius_left,
                "calibrated_separation": self.wheel_separation}


def true_end(reference_inputs: np.ndarray, T: float, start: np.ndarray, odometry: OdometryParams,
             truth: OdometryParams) -> np.ndarray:
    """End pose of a robot with effective geometry `truth` whose odometry (geometry `odometry`)
    follows the per-sample inputs exactly (see the module docstring)."""
    u = np.asarray(reference_inputs, dtype=float)
    ro_r, ro_l, bo = odometry.as_array()
    r_r, r_l, b = truth.as_array()
    w_r = (u[:, 0] + 0.5 * bo * u[:, 1]) / ro_r  # wheel speeds the odometry asks for
    w_l = (u[:, 0] - 0.5 * bo * u[:, 1]) / ro_l
    true_u = np.stack([0.5 * (r_r * w_r + r_l * w_l), (r_r * w_r - r_l * w_l) / b], axis=-1)
    pose = np.asarray(start, dtype=float)
    for uk in true_u:
        pose = step_exact(pose, uk, T)
    return pose


@dataclass(frozen=True)
class Manoeuvre:
    """A calibration run: its reference inputs, period and start, and the measured end error
    (true minus odometry end position, world frame, m)."""

    inputs: np.ndarray
    T: float
    start: np.ndarray
    error: np.ndarray  # (dx, dy)


def predicted_errors(manoeuvres: list[Manoeuvre], odometry: OdometryParams, truth: OdometryParams) -> np.ndarray:
    """The end-point errors (dx, dy of every manoeuvre, stacked) the model predicts for `truth`."""
    out = []
    for m in manoeuvres:
        e = true_end(m.inputs, m.T, m.start, odometry, truth) - true_end(m.inputs, m.T, m.start, odometry, odometry)
        out.append(e[:2])
    return np.concatenate(out)


def fit(manoeuvres: list[Manoeuvre], odometry: OdometryParams, iterations: int = 8,
        tol: float = 1e-12) -> OdometryParams:
    """The effective geometry that explains the measured end-point errors (Gauss-Newton).

    Parameters are fitted as relative corrections to `odometry`; the Jacobian is taken by central
    differences of the exact model (the problem has three unknowns and is smooth). Raises
    ValueError if the manoeuvres cannot separate the three parameters (rank < 3)."""
    if not manoeuvres:
        raise ValueError("calibration needs at least one manoeuvre")
    measured = np.concatenate([np.asarray(m.error, dtype=float) for m in manoeuvres])
    base = odometry.as_array()
    x = np.zeros(3)  # relative corrections

    def model(xr):
        return predicted_errors(manoeuvres, odometry, OdometryParams(*(base * (1 + xr))))

    h = 1e-6
    for _ in range(iterations):
        r = model(x) - measured
        J = np.column_stack([(model(x + h * e) - model(x - h * e)) / (2 * h) for e in np.eye(3)])
        if np.linalg.matrix_rank(J, tol=1e-9 * np.abs(J).max()) < 3:
            raise ValueError("the manoeuvres do not determine both radii and the axle: "
                             "drive the square both ways and a straight run")
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        x = x + dx
        if np.max(np.abs(dx)) < tol:
            break
    return OdometryParams(*(base * (1 + x)))


def write_calibration(path: Path, params: OdometryParams, report: dict | None = None,
                      drive: DriveParams | None = None) -> None:
    """A calibration file: TOML (`.toml`) or JSON (any other suffix); floats round-trip exactly.
    With `drive`, the identified drive (dwmr.model.drive) is its `drive` table."""
    path = Path(path)
    data = {"format": FORMAT, **asdict(params)}
    if path.suffix == ".toml":
        lines = [f'format = "{FORMAT}"'] + [f"{k} = {v!r}" for k, v in asdict(params).items()]
        if drive is not None:
            lines += ["", "# the drive identified from setpoint step tests (dwmr.model.drive)", "[drive]"]
            lines += [f"{k} = {v!r}" for k, v in drive.as_dict().items()]
        path.write_text("# odometry calibration written by dwmr calibrate (UMBmark fit)\n" + "\n".join(lines) + "\n")
    else:
        extra = {} if drive is None else {"drive": drive.as_dict()}
        path.write_text(json.dumps({**data, **extra, "report": report or {}}, indent=2, allow_nan=False) + "\n")


def read_calibration(path: Path) -> OdometryParams:
    """Read a calibration file's odometry; ValueError with one line naming the file and what is wrong."""
    data, where = _load(path)
    return OdometryParams.from_mapping({k: v for k, v in data.items() if k not in ("format", "report", "drive")},
                                       where)


def read_drive(path: Path) -> DriveParams | None:
    """A calibration file's identified drive, or None for a file without a `drive` table (one written
    before drives were identified); ValueError naming the file and what is wrong."""
    data, where = _load(path)
    if "drive" not in data:
        return None
    read_calibration(path)  # the rest of the file is checked as well
    return DriveParams.from_mapping(data["drive"], f"{where}: drive")


def _load(path: Path) -> tuple[dict, str]:
    """The parsed calibration file, and how errors name it."""
    path = Path(path)
    where = f"--calibration {path}"
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
    kind = "TOML" if path.suffix == ".toml" else "JSON"
    try:
        text = raw.decode()
        data = tomllib.loads(text) if kind == "TOML" else json.loads(text)
    except UnicodeDecodeError as exc:  # a binary file
        raise ValueError(f"{where}: not a text file ({kind}); byte {exc.start} is not UTF-8") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{where}: not valid {kind} ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise ValueError(f"{where}: nested too deeply to be a calibration file") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{where}: not a dwmr odometry calibration (format must be {FORMAT!r})")
    return data, where
