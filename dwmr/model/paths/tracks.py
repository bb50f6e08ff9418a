"""The standard test tracks and path files, as path factories `factory(T, **options) -> Reference`.

The tracks are registered by name and path files are recognised by their suffix in
dwmr.runs.registry.PATHS (beside the built-ins `paper`, `circle`, `figure8`, dwmr.model.references). Both are
curves (`dwmr.model.paths.curve`) driven by the fastest speed profile within the limits
(`dwmr.model.paths.profile`), sampled for the exact model (`dwmr.model.paths.sampled`). A factory's
signature lists its options (the registry refuses others by name); values arrive as numbers or
as text (a TOML or JSON file's), and one out of range raises a ValueError naming it.
"""
from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import numpy as np

from dwmr.model.paths import files
from dwmr.model.paths.curve import Curve, smooth_turns, spline
from dwmr.model.paths.profile import Limits, fastest
from dwmr.model.paths.sampled import on_curve
from dwmr.model.references import Reference
from dwmr.validation import parse_number, positive_options, shown

NULLABLE = ("d_max", "wheel_max", "j_max", "duration", "closed")  # `none`: no such limit (or: decide)


def _value(name: str, value, default):
    """An option's value with the type of its default: bool, int, or float (finite)."""
    if name in NULLABLE and (value is None or str(value).strip().lower() == "none"):
        return None
    if isinstance(default, bool) or name == "closed":
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in ("true", "1", "yes"):
            return True
        if text in ("false", "0", "no"):
            return False
        raise ValueError(f"path option {name} must be true or false, got {value!r}")
    try:  # text as the command line reads numbers (ASCII digits, no 0_5); 10**400 overflows
        number = parse_number(value) if isinstance(value, str) else float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError, OverflowError):
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"path option {name} must be a finite number, got {shown(value)}")
    if name == "laps":
        if number != int(number) or number < 1:
            raise ValueError(f"path option laps must be an integer >= 1, got {value!r}")
        return int(number)
    return number


def resolve(path: str, options: dict, accepted: dict) -> dict:
    """`accepted`'s defaults updated with `options`, each checked and typed."""
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise ValueError(f"path {path!r} takes no option {unknown[0]!r}; its options: {', '.join(accepted) or 'none'}")
    return {**accepted, **{k: _value(k, v, accepted[k]) for k, v in options.items()}}


def curve_reference(name: str, T: float, curve: Curve, opts: dict, geometry: dict,
                    caps: tuple[np.ndarray, np.ndarray] | None = None) -> Reference:
    """A curve under the fastest profile within the options' limits (stretched to `duration`),
    over `laps` laps when closed."""
    limits = Limits(**{f.name: opts[f.name] for f in fields(Limits)})
    laps = opts.get("laps", 1)
    if laps > 1 and not curve.closed:
        raise ValueError(f"path option laps = {laps} needs a closed path ({name!r} is open)")
    profile = fastest(curve, laps * curve.length, limits, caps)
    if opts.get("duration") is not None:
        profile = profile.stretched(opts["duration"])
    geometry = {**geometry, "closed": curve.closed, "laps": laps,
                "limits": {f.name: getattr(limits, f.name) for f in fields(Limits)}}
    return on_curve(name, T, curve, profile, geometry)


PROFILE_DEFAULTS = {**{f.name: f.default for f in fields(Limits)}, "duration": None}


def _with_options(factory: Callable[..., Reference], options: dict) -> Callable[..., Reference]:
    """`factory` with the signature (T, **options) that the registry reads its options from."""
    params = [inspect.Parameter("T", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=float)]
    params += [inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=v) for k, v in options.items()]
    factory.__signature__ = inspect.Signature(params, return_annotation=Reference)
    return factory


def _track(name: str, build: Callable[[dict], Curve], options: dict, closed: bool = False) -> Callable[..., Reference]:
    """A track's factory: its shape options, then the profile's (and laps when it is closed)."""
    accepted = {**options, **PROFILE_DEFAULTS, **({"laps": 1} if closed else {})}

    def factory(T: float, **given) -> Reference:
        opts = resolve(name, given, accepted)
        positive_options(name, **{k: opts[k] for k in options})
        geometry = {"track": name, **{k: opts[k] for k in options}}
        return curve_reference(name, T, build(opts), opts, geometry)

    factory.__name__ = factory.__qualname__ = name
    return _with_options(factory, accepted)


def _sine(o: dict) -> Curve:
    k, A = 2 * np.pi / o["wavelength"], o["amplitude"]

    def point(u: np.ndarray, nu: int) -> np.ndarray:
        if nu == 0:
            return np.column_stack([u, A * np.sin(k * u)])
        if nu == 1:
            return np.column_stack([np.ones_like(u), A * k * np.cos(k * u)])
        return np.column_stack([np.zeros_like(u), -A * k**2 * np.sin(k * u)])

    return Curve(point, np.linspace(0.0, o["periods"] * o["wavelength"], int(math.ceil(4 * o["periods"])) + 1))


CORNER_CUT = smooth_turns([(1.0, np.pi / 2)]).position(np.array([1.0]))[0, 0]  # per metre of a 90 deg turn


def _umbmark(turn: float) -> Callable[[dict], Curve]:
    """The UMBmark square (Borenstein & Feng): four sides, corners rounded by smooth 90 deg turns whose
    curvature peaks at 1 / corner_radius; the square's sides (the lines the straights lie on) are
    `side` long. It starts at the start of a straight, at the origin along +x, and closes on itself."""
    def build(o: dict) -> Curve:
        side, R = o["side"], o["corner_radius"]
        corner = np.pi * R  # a turn of pi/2 peaks at curvature pi / length
        straight = side - 2 * CORNER_CUT * corner
        if not straight > 0:
            raise ValueError(f"path option corner_radius must be < {side / (2 * CORNER_CUT * np.pi):.4g} m "
                             f"for a {side} m side, got {R}")
        return smooth_turns([(straight, 0.0), (corner, turn * np.pi / 2)] * 4, closed=True)

    return build


def _lane_change(o: dict) -> Curve:
    lead, L, w = o["lead"], o["length"], o["width"]

    def point(u: np.ndarray, nu: int) -> np.ndarray:
        xi = np.clip((u - lead) / L, 0.0, 1.0)  # y = w (xi - sin(2 pi xi) / (2 pi)): kappa = 0 at both ends
        c, s = np.cos(2 * np.pi * xi), np.sin(2 * np.pi * xi)
        if nu == 0:
            return np.column_stack([u, w * (xi - s / (2 * np.pi))])
        if nu == 1:
            return np.column_stack([np.ones_like(u), w * (1 - c) / L])
        return np.column_stack([np.zeros_like(u), w * 2 * np.pi * s / L**2])

    return Curve(point, [0.0, lead, lead + L / 2, lead + L, 2 * lead + L])


def _s_curve(o: dict) -> Curve:
    R, a, lead = o["radius"], np.radians(o["angle_deg"]), o["lead"]
    if not a <= np.pi:
        raise ValueError(f"path option angle_deg must be in (0, 180], got {o['angle_deg']}")
    # each turn peaks at curvature 1 / R: a turn of angle a over length 2 a R
    return smooth_turns([(lead, 0.0), (2 * a * R, a), (2 * a * R, -a), (lead, 0.0)])


# Registered in dwmr.runs.registry.PATHS, where their one-line descriptions are.
sine = _track("sine", _sine, {"amplitude": 0.5, "wavelength": 4.0, "periods": 2.0})
umbmark_ccw = _track("umbmark_ccw", _umbmark(1.0), {"side": 4.0, "corner_radius": 0.5}, closed=True)
umbmark_cw = _track("umbmark_cw", _umbmark(-1.0), {"side": 4.0, "corner_radius": 0.5}, closed=True)
lane_change = _track("lane_change", _lane_change, {"lead": 2.0, "length": 4.0, "width": 1.0})
s_curve = _track("s_curve", _s_curve, {"radius": 1.0, "angle_deg": 90.0, "lead": 1.0})
line = _track("line", lambda o: smooth_turns([(o["length"], 0.0)]), {"length": 4.0})  # UMBmark's scale run
TRACKS = {f.__name__: f for f in (sine, umbmark_ccw, umbmark_cw, lane_change, s_curve, line)}

FILE_OPTIONS = {**PROFILE_DEFAULTS, "closed": None, "laps": 1}


def from_file(path: str | Path, T: float, **given) -> Reference:
    """A path file: a spline through its waypoints under the fastest profile within the limits;
    `given` options override the file's."""
    raw = files.load(path)
    try:
        opts = resolve(str(path), {**raw.options, **given}, FILE_OPTIONS)
        points = files.check(raw, closed=opts["closed"])
        return _through(Path(path).stem, T, points, opts, {"file": str(path)})
    except files.PathFileError:
        raise
    except ValueError as exc:  # an option of the file or of the command line, or a curve it cannot make
        raise files.PathFileError(f"{raw.where}: {exc}") from None


def from_points(xy: np.ndarray, T: float, v: np.ndarray | None = None, closed: bool = False, name: str = "waypoints",
                **given) -> Reference:
    """A spline through waypoints xy (n, 2) (speeds v at them, if given) under the fastest profile."""
    opts = resolve(name, {"closed": closed, **given}, FILE_OPTIONS)
    points = files.check(files.RawFile(list(range(1, len(xy) + 1)),
                                       [dict(zip(files.COLUMNS, row)) for row in
                                        (np.column_stack([xy, v]) if v is not None else np.asarray(xy, dtype=float))],
                                       {}, f"waypoints {name!r}"), closed=opts["closed"])
    return _through(name, T, points, opts, {})


def _through(name: str, T: float, points: files.Waypoints, opts: dict, geometry: dict) -> Reference:
    curve = spline(points.xy, closed=points.closed)
    caps = None
    if points.v is not None:
        u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points.xy, axis=0).T))])
        caps = (curve.s_of_u(u), points.v)
    return curve_reference(name, T, curve, opts, {**geometry, "waypoints": len(points.xy)}, caps)


def file_factory(name: str) -> Callable[..., Reference] | None:
    """The factory of a path file (None when `name` is not a path file's name): registry fallback."""
    if not files.is_path_file(name):
        return None
    if not Path(name).is_file():
        raise files.PathFileError(f"path file {name}: no such file")
    return _with_options(lambda T, **given: from_file(name, T, **given), FILE_OPTIONS)
