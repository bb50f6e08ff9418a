"""The figures of a run, after Section 5.2 (Figs. 5-9): `write_figures(run_dir, log, formats)`.

    fig5_path             reference (its exact arcs), true and odometry paths, the robot every 7 s
                          with its time beside it (Fig. 5); a zoom inset on the largest error
                          where the errors are invisible at full scale
    fig6_commutation      the active law against time, as a step plot (Fig. 6); only for a
                          controller with the paper's `law` column
    fig7_inputs           w1 and w2 against time, held over each sample (Fig. 7), for a controller
                          with those columns; for any other, the held inputs u1 and u2
    fig8_voltages         V_R and V_L (Fig. 8): each sample's mean voltage held over its interval,
                          over the range of the 1 kHz voltage within it, and a zoom on the 1 kHz
                          voltage; on the kinematic plant, which has no motors, a figure that says so
    fig9_errors           e1, e2 (mm), e3 (mrad) from odometry, and the true errors dashed (Fig. 9)
    controller            one panel per numeric column the controller declares (dwmr.controllers.base)

each as .png, .pdf or .svg (FORMATS, dwmr.views.figure_options). Every title names the run (path,
plant, controller, T, eps, faults, initial error); legends sit outside the data. Each figure is a
function of the RunLog that returns a Matplotlib Figure (Agg, the object API: no pyplot, no
display, no global state), saved and dropped by `write_figures`, so many runs in one process do
not accumulate memory. The studies' figures (dwmr/studies/) share DESIGN_STYLES and
readable_log_axis.
"""
from __future__ import annotations

import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from dwmr.model import geometry as geo
from dwmr.views import drawing
from dwmr.views.figure_options import FULL, Style, parse_formats, parse_style
from dwmr.logs.runlog import RunLog

DPI = 120

LAW_LEVELS = {"w": 1, "w_tilde": 0}  # Fig. 6 draws w above w~

SUBTITLE_WIDTH = 95  # characters a subtitle line holds at the narrowest figure's width
COLORS = {"reference": "0.25", "true": "tab:blue", "odometry": "tab:orange", "robot": "0.35"}


# the studies' figures: one style per design or controller (colour, line style, marker), a family
# (the exact designs, Euler, DFL, Kanayama, the trackers) sharing a colour
DESIGN_STYLES = {
    "exact": ("black", "-", "o"), "exact_robust": ("tab:blue", "-", "s"), "exact_point": ("tab:cyan", "-", "^"),
    "exact_robust, world origin": ("tab:blue", "--", "."), "exact_robust, all rates": ("tab:blue", ":", "."),
    "exact_robust, switch": ("tab:blue", "-.", "."),
    "euler": ("tab:red", "-", "D"), "dfl": ("tab:orange", "-", "v"), "dfl, held": ("tab:orange", "-", "v"),
    "dfl, instantaneous": ("tab:orange", "--", "v"), "kanayama": ("tab:green", "-", ">"),
    "kanayama, held": ("tab:green", "-", ">"), "kanayama, instantaneous": ("tab:green", "--", ">"),
    "pure_pursuit": ("tab:brown", "-", "P"), "rear_wheel": ("tab:pink", "-", "X"), "lqr": ("tab:olive", "-", "*"),
    "mpc": ("tab:purple", "-", "h"),
}


def design_styles(names) -> dict[str, tuple[str, str, str]]:
    """DESIGN_STYLES for `names`, and a colour of the default cycle for a name it does not know."""
    unknown = [n for n in dict.fromkeys(names) if n not in DESIGN_STYLES]
    return {**{n: DESIGN_STYLES[n] for n in names if n in DESIGN_STYLES},
            **{n: (f"C{i % 10}", (0, (4, 1, 1, 1)), "o") for i, n in enumerate(unknown)}}


def readable_log_axis(axis) -> None:
    """A log axis labelled in plain numbers (0.1, 2, 50, not 10^-1): at every digit when it spans
    at most about a decade, at 1, 2 and 5 up to three decades, at the decades beyond. Call after
    the limits are set."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    lo, hi = sorted(axis.get_view_interval())
    decades = np.log10(hi / lo) if lo > 0 else np.inf
    subs = tuple(range(1, 10)) if decades <= 1.2 else (1.0, 2.0, 5.0) if decades <= 3 else (1.0,)
    axis.set_major_locator(LogLocator(base=10, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_locator(NullLocator())


def _pt(size: float) -> float:
    """A font size written for the full style (10 pt type), scaled to the style being drawn (its
    rc font.size: 7 pt in the paper style)."""
    import matplotlib

    return size * matplotlib.rcParams["font.size"] / 10.0


def _new_figure(figsize: tuple[float, float], style: Style = FULL) -> Figure:
    """A figure designed at `figsize` (inches), scaled to the style's width."""
    # constrained layout makes room for the legends drawn above the panels (they never cover data)
    scale = 1.0 if style.width is None else style.width / figsize[0]
    fig = Figure(figsize=(figsize[0] * scale, figsize[1] * scale), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path, formats: tuple[str, ...] = ("png",)) -> Path:
    """Save `fig` as `path` with each format's suffix; returns the first file written."""
    paths = [Path(path).with_suffix(f".{f}") for f in formats]
    for p in paths:
        fig.savefig(p, dpi=DPI, metadata={"Creator": "dwmr"} if p.suffix == ".png" else None)
    fig.clear()
    return paths[0]


def _faults(log: RunLog) -> str:
    """The run's faults that differ from none: `name=value, ...`, or `no faults`."""
    given = log.part("plant", "faults")
    if not isinstance(given, dict):
        return "no faults"
    try:
        from dwmr.plants.prototype.faults import Faults

        default = Faults().as_dict()
    except Exception:  # noqa: BLE001 - a plant without the MuJoCo faults: show what is set
        default = {}
    changed = {k: v for k, v in given.items() if k not in default or default[k] != v}
    if not changed:
        return "no faults"

    def fmt(v):
        if isinstance(v, (list, tuple)):
            return "(" + ", ".join(fmt(x) for x in v) + ")"
        return f"{v:g}" if isinstance(v, float) else str(v)

    return "faults: " + ", ".join(f"{k}={fmt(v)}" for k, v in changed.items())


def _subtitle(log: RunLog) -> str:
    """Which run this is: path, plant, controller, T, eps, faults and initial error."""
    parts = [f"{v} {what}" for v, what in ((log.part("reference"), "path"), (log.part("plant"), "plant"),
                                           (log.part("controller"), "controller")) if v is not None]
    parts.append(f"T = {log.T:g} s")
    if log.part("controller", "eps") is not None:
        parts.append(f"eps = {log.part('controller', 'eps')}")
    line = ", ".join(parts)
    init = (log.config or {}).get("init_error")
    init_s = ("initial error (" + ", ".join(f"{float(v):g}" for v in init) + ") m, m, rad"
              if isinstance(init, (list, tuple)) and len(init) == 3 else "initial error not recorded")
    second = f"{_faults(log)}; {init_s}" + ("; FAILED" if log.failure else "")
    return "\n".join(w for text in (line, second) for w in textwrap.wrap(text, SUBTITLE_WIDTH, break_on_hyphens=False))


def _suptitle(fig: Figure, title: str, log: RunLog, style: Style = FULL) -> None:
    if style.titles:
        fig.suptitle(f"{title}\n{_subtitle(log)}", fontsize=9.5)


def _legend_above(ax, fontsize: float = 7.5) -> None:
    """The panel's legend in one row above its top right corner, outside the data."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(handles),
                  fontsize=_pt(fontsize), frameon=False, borderaxespad=0.1, handlelength=1.8, columnspacing=1.2)


def _time(log: RunLog) -> np.ndarray:
    return np.asarray(log.signals["t"], dtype=float)


def _mark_failure(ax, log: RunLog) -> None:
    for ev in log.events:
        if ev.kind == "failure":
            ax.axvline(ev.t, color="tab:red", lw=0.8, ls=":")


def reference_arcs(log: RunLog, m: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """The reference path as the exact model draws it between samples (eq. 5 under the held
    reference inputs u1_d, u2_d, m points an arc), not the polygon through the samples; the
    samples themselves when the run did not log the reference inputs."""
    s = log.signals
    if not {"theta0_d", "u1_d", "u2_d"} <= set(s) or log.samples < 2:
        return np.asarray(s["x1_d"], dtype=float), np.asarray(s["x2_d"], dtype=float)
    from dwmr.logs.evaluation import _arcs

    pose = np.column_stack([np.asarray(s[c], dtype=float) for c in ("x1_d", "x2_d", "theta0_d")])
    u = np.column_stack([np.asarray(s[c], dtype=float) for c in ("u1_d", "u2_d")])
    xy = np.vstack([_arcs(pose[:-1], u[:-1], log.T, m), pose[-1:, :2]])
    return xy[:, 0], xy[:, 1]


def _true_path(log: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """The true path between samples too: the 1 kHz trace, or the exact arcs of the kinematic plant."""
    s = log.signals
    if log.trace is None and {"u1", "u2"} <= set(s) and log.samples >= 2:
        from dwmr.logs.evaluation import motion

        _, xy = motion(log)
        return xy[:, 0], xy[:, 1]
    _, xt, yt, _ = drawing.true_motion(log)
    return xt, yt


def _draw_paths(ax, log: RunLog, paths: dict, samples: bool = False) -> None:
    """Reference, true and odometry paths on `ax` (the main view and the zoom draw the same)."""
    s = log.signals
    ax.plot(*paths["reference"], color=COLORS["reference"], lw=1.2, ls="--", label="reference (exact arcs)")
    ax.plot(*paths["true"], color=COLORS["true"], lw=1.4, label="true")
    ax.plot(*paths["odometry"], color=COLORS["odometry"], lw=0.7, marker=".", ms=3,
            label="odometry (at the samples)")
    if samples:  # the poses at the sampling instants
        ax.plot(s["x1_d"], s["x2_d"], "o", color=COLORS["reference"], ms=3.5, label="samples")
        ax.plot(s["x1_true"], s["x2_true"], "o", color=COLORS["true"], ms=3.5)


VISIBLE = 0.01  # an error below this fraction of the plot's span is invisible at full scale: zoom
ROUND_OFF = 1e-6  # m: below this the paths coincide at any zoom (the exact design on the exact model)
CORNERS = {"upper left": (0.0, 1.0), "upper right": (1.0, 1.0), "lower left": (0.0, 0.0), "lower right": (1.0, 0.0)}
INSET = 0.36  # the zoom's side, a fraction of the axes


def zoom_window(log: RunLog) -> tuple[int, float, float, float] | None:
    """(k, x, y, half side) of a square about the largest true position error at a sample, when it
    is invisible at full scale (below VISIBLE of the reference's span) but not round-off (above
    ROUND_OFF); None otherwise."""
    s = log.signals
    need = {"x1_true", "x2_true", "x1_d", "x2_d", "x1", "x2"}
    if not need <= set(s) or log.samples < 2:
        return None
    pts = np.stack([np.column_stack([np.asarray(s[a], dtype=float), np.asarray(s[b], dtype=float)])
                    for a, b in (("x1_d", "x2_d"), ("x1_true", "x2_true"), ("x1", "x2"))])  # (3, n, 2)
    err = np.hypot(*(pts[1] - pts[0]).T)
    if not np.isfinite(err).any():
        return None
    k = int(np.nanargmax(err))
    ref = pts[0][np.isfinite(pts[0]).all(axis=1)]
    span = float(np.max(np.ptp(ref, axis=0))) if len(ref) else 0.0
    if not span or err[k] >= VISIBLE * span or err[k] < ROUND_OFF:
        return None
    here = pts[:, k][np.isfinite(pts[:, k]).all(axis=1)]
    lo, hi = here.min(axis=0), here.max(axis=0)
    half = max(float(np.max(hi - lo)), 1e-3 * span, 2e-3)  # the three poses and as much around them
    return k, float((lo[0] + hi[0]) / 2), float((lo[1] + hi[1]) / 2), half


def _corner_counts(ax, xy: np.ndarray, w: float, h: float) -> dict[str, int]:
    """How many of the points xy (data) fall in each corner's w x h box (axes fractions)."""
    f = ax.transAxes.inverted().transform(ax.transData.transform(xy))
    out = {}
    for name, (cx, cy) in CORNERS.items():
        x0, y0 = (cx - w if cx else 0.0), (cy - h if cy else 0.0)
        out[name] = int(np.count_nonzero((f[:, 0] >= x0) & (f[:, 0] <= x0 + w) & (f[:, 1] >= y0) & (f[:, 1] <= y0 + h)))
    return out


def _zoom_inset(ax, log: RunLog, paths: dict, window, corner: str):
    k, x, y, half = window
    cx, cy = CORNERS[corner]
    pad = 0.02
    inset = ax.inset_axes([cx - INSET - pad if cx else pad, cy - INSET - pad if cy else pad, INSET, INSET])
    _draw_paths(inset, log, paths, samples=True)
    inset.set_xlim(x - half, x + half)
    inset.set_ylim(y - half, y + half)
    inset.set_aspect("equal", adjustable="box")
    # ticks in mm (or m) from the window's centre, so that the offsets between the paths read off
    unit, k_unit = ("mm", 1000.0) if half < 0.5 else ("m", 1.0)
    step = _nice_step(half * k_unit / 1.5)
    ticks = np.arange(-np.floor(half * k_unit / step), np.floor(half * k_unit / step) + 1) * step
    inset.set_xticks(x + ticks / k_unit, [f"{v:+g}" if v else "0" for v in ticks], fontsize=_pt(6))
    inset.set_yticks(y + ticks / k_unit, [f"{v:+g}" if v else "0" for v in ticks], fontsize=_pt(6))
    inset.tick_params(length=2, pad=1)
    inset.grid(True, lw=0.3)
    span = np.diff(ax.get_xlim())[0]
    inset.text(0.5, 0.98, rf"zoom $\times${span / (2 * half):.0f} at t = {log.signals['t'][k]:g} s"
               f"\n{unit} from ({x:.3f}, {y:.3f}) m", transform=inset.transAxes, ha="center", va="top", fontsize=_pt(7),
               bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5))
    ax.indicate_inset_zoom(inset, edgecolor="0.3", lw=0.8)
    return inset


def _nice_step(x: float) -> float:
    """The largest 1, 2 or 5 times a power of ten that is at most x."""
    e = 10.0 ** np.floor(np.log10(x))
    return float(max(m * e for m in (1, 2, 5) if m * e <= x))


def _label_snapshots(ax, snaps: np.ndarray, outlines: list[np.ndarray], avoid: list = ()) -> None:
    """Each snapshot's time beside its outline, at the first place of a ring around it (right of the
    heading first, then left, the diagonals, ahead, behind; then a wider ring) where the label
    overlaps no other label, outline or `avoid` box (display coordinates) and stays inside the axes.
    A thin leader line joins a label beyond the first ring to its robot."""
    from matplotlib.transforms import Bbox

    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    inside = ax.get_window_extent(renderer)
    px = ax.transData.transform
    boxes = [Bbox(px(np.vstack([o.min(axis=0), o.max(axis=0)]))) for o in outlines]
    placed = list(avoid)
    for (t, x, y, th), box, outline in zip(snaps, boxes, outlines):
        centre = px([[x, y]])[0]
        corners = px(outline) - centre
        ahead = px([[x + np.cos(th), y + np.sin(th)]])[0] - centre
        ahead /= np.hypot(*ahead)
        right = np.array([ahead[1], -ahead[0]])
        dirs = [right, -right, *((a * right + b * ahead) / np.sqrt(2) for a in (1, -1) for b in (1, -1)), ahead, -ahead]
        best = None
        for ring, gap in enumerate((4.0, 22.0, 44.0)):
            for d in dirs:
                text = ax.annotate(f"{t:g} s", (x, y), xytext=(0, 0), textcoords="offset points", ha="center",
                                   va="center", fontsize=_pt(7), color="0.25",
                                   arrowprops=dict(arrowstyle="-", lw=0.5, color="0.55", shrinkA=1, shrinkB=0)
                                   if ring else None)
                tb = text.get_window_extent(renderer)
                reach = float(np.max(corners @ d)) + gap + abs(d[0]) * tb.width / 2 + abs(d[1]) * tb.height / 2
                text.xyann = tuple(d * reach * 72.0 / fig.dpi)
                bb = Bbox.from_bounds(centre[0] + d[0] * reach - tb.width / 2, centre[1] + d[1] * reach - tb.height / 2,
                                      tb.width, tb.height)
                clashes = sum(bb.overlaps(o) for o in placed + boxes) + 10 * (not (
                    inside.contains(bb.x0, bb.y0) and inside.contains(bb.x1, bb.y1)))
                if best is None or clashes < best[0]:
                    if best is not None:
                        best[1].remove()
                    best = (clashes, text, bb)
                else:
                    text.remove()
                if clashes == 0:
                    break
            if best[0] == 0:
                break
        placed.append(best[2])


def fig5_path(log: RunLog, style: Style = FULL) -> Figure:
    """Fig. 5, with a zoom on the largest error where the errors are invisible at full scale."""
    s = log.signals
    fig = _new_figure((7.0, 6.6), style)
    ax = fig.add_subplot()
    paths = {"reference": reference_arcs(log), "true": _true_path(log),
             "odometry": (np.asarray(s["x1"], dtype=float), np.asarray(s["x2"], dtype=float))}
    _draw_paths(ax, log, paths)
    snaps = drawing.snapshot_poses(log)
    robot = geo.of_run(log.config)
    outlines = []
    for i, (t, x, y, th) in enumerate(snaps):
        polys = robot.outline_at(x, y, th)
        for j, poly in enumerate(polys):
            ax.plot(poly[:, 0], poly[:, 1], color=COLORS["robot"], lw=0.8,
                    label=f"robot every {drawing.SNAPSHOT_PERIOD:g} s" if i == 0 and j == 0 else None)
        outlines.append(np.vstack(polys))
    patch = drawing.slip_patch(log)
    if patch is not None:
        x, y, hx, hy, mu = patch
        ax.add_patch(Rectangle((x - hx, y - hy), 2 * hx, 2 * hy, color="gold", alpha=0.4,
                               label=f"slip patch (friction {mu:g})"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(r"$x_1$ [m]")
    ax.set_ylabel(r"$x_2$ [m]")
    ax.grid(True, lw=0.3)
    err = np.hypot(np.asarray(s["x1_true"], dtype=float) - s["x1_d"], np.asarray(s["x2_true"], dtype=float) - s["x2_d"])
    worst = f" (max true position error {1000 * np.nanmax(err):.3g} mm)" if np.isfinite(err).any() else ""
    _suptitle(fig, f"Fig. 5: robot following the prescribed trajectory{worst}", log, style)
    fig.canvas.draw()  # fixes the layout and limits that the zoom and labels are placed in
    drawn = np.vstack([np.column_stack(xy)[np.isfinite(np.column_stack(xy)).all(axis=1)] for xy in paths.values()]
                      + outlines)
    window, avoid = zoom_window(log), []
    if window is not None:  # the emptiest corner that does not cover the place it magnifies
        counts = _corner_counts(ax, drawn, INSET + 0.04, INSET + 0.04)
        here = _corner_counts(ax, np.array([window[1:3]]), INSET + 0.04, INSET + 0.04)
        inset = _zoom_inset(ax, log, paths, window, min(counts, key=lambda c: (here[c], counts[c])))
        avoid = [inset.get_window_extent(fig.canvas.get_renderer())]
    _label_snapshots(ax, snaps, outlines, avoid)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3 if style.titles else 2,
               fontsize=_pt(8), frameon=False)
    return fig


def fig6_commutation(log: RunLog, style: Style = FULL) -> Figure:
    t = _time(log)
    law = np.asarray(log.signals["law"]).astype(str)
    level = np.array([LAW_LEVELS.get(v, np.nan) for v in law], dtype=float)
    fig = _new_figure((8.0, 3.2), style)
    ax = fig.add_subplot()
    # The law chosen at sample k acts over [t_k, t_k + T): a step held after each sample.
    ax.step(*_held(t, level, log.T), where="post", color="tab:purple", lw=1.3)
    ax.set_yticks([0, 1], [r"$\tilde w$ (eq. 18)", r"$w$ (eq. 13)"])
    ax.set_ylim(-0.3, 1.3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("active law")
    ax.grid(True, axis="x", lw=0.3)
    _mark_failure(ax, log)
    n_comm = int(np.count_nonzero(law[1:] != law[:-1])) if len(law) else 0
    _suptitle(fig, rf"Fig. 6: commutation between $w$ and $\tilde w$ ({n_comm} commutations)", log, style)
    return fig


def _held(t: np.ndarray, y: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """A held signal's (t, y) for `step(where="post")`: the last value held to t_end + T."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) == 0:
        return t, y
    return np.append(t, t[-1] + T), np.append(y, y[-1])


class Row(NamedTuple):
    """One panel of a time-series figure."""

    column: str
    label: str  # the y axis, with its unit
    color: str
    held: bool  # drawn as steps over each sample interval, else a line through the samples
    name: str | None = None  # the legend's name of the column's curve
    scale: float = 1.0  # the column's unit to the axis' (1000: m to mm)
    extra: Callable | None = None  # extra(ax) draws what goes beneath the column's curve, labelled


# the controllers' own columns that have a name in the paper (others keep their column name)
COLUMN_LABELS = {
    "xi1": (r"$\xi_1$ [rad]", False), "xi2": (r"$\xi_2$ [rad/s]", True),
    "w1": (r"$w_1$ [m/s]", True), "w2": (r"$w_2$ [rad/s]", True),
    "dist": (r"$\xi_2 + w_2$ to $\bar S$ [rad/s]", False),
    "e_x": (r"$e_x$ [m]", False), "e_y": (r"$e_y$ [m]", False), "e_theta": (r"$e_\theta$ [rad]", False),
    "u1_next": (r"next $u_1$ [m/s]", True), "accel": (r"$a$ [m/s$^2$]", True),
    "eP1": (r"$e_{P1}$ [m]", False), "eP2": (r"$e_{P2}$ [m]", False),
}


def _draw_row(ax, log: RunLog, row: Row, sat: np.ndarray) -> None:
    t = _time(log)
    y = np.asarray(log.signals[row.column], dtype=float) * row.scale
    if row.extra is not None:
        row.extra(ax)
    if row.held:
        ax.step(*_held(t, y, log.T), where="post", color=row.color, lw=1.2, label=row.name)
    else:
        ax.plot(t, y, color=row.color, lw=1.2, label=row.name)
    if sat.any():
        # a tick under the panel's data for each sample with a saturated tick: never over the curve
        ax.plot(t[sat] + 0.5 * log.T, np.full(int(sat.sum()), 0.03), "|", color="tab:red", ms=6, mew=1.0,
                transform=ax.get_xaxis_transform(), label="saturated within the sample")
    _legend_above(ax)
    ax.set_ylabel(row.label)
    ax.grid(True, lw=0.3)
    _mark_failure(ax, log)


def _saturated(log: RunLog, saturation: bool) -> np.ndarray:
    s = log.signals
    return np.asarray(s["sat"]) > 0 if saturation and "sat" in s else np.zeros(log.samples, dtype=bool)


def _panels(log: RunLog, title: str, rows: list[Row], saturation: bool = False, style: Style = FULL) -> Figure:
    """One panel per row against time; optionally the saturated samples."""
    fig = _new_figure((8.0, 2.3 * len(rows) + 1.0), style)
    axes = fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0]
    sat = _saturated(log, saturation)
    for ax, row in zip(axes, rows):
        _draw_row(ax, log, row, sat)
    axes[-1].set_xlabel("time [s]")
    _suptitle(fig, title, log, style)
    return fig


def fig7_inputs(log: RunLog, style: Style = FULL) -> Figure:
    if {"w1", "w2"} <= set(log.controller_columns):
        return _panels(log, r"Fig. 7: evolution of the input signals $w_1$ and $w_2$ (held over each sample)",
                       [Row("w1", r"$w_1$ [m/s]", "tab:blue", True), Row("w2", r"$w_2$ [rad/s]", "tab:red", True)],
                       style=style)
    return _panels(log, r"Inputs held over each sample: $u_1$ and $u_2$",
                   [Row("u1", r"$u_1$ [m/s]", "tab:blue", True), Row("u2", r"$u_2$ [rad/s]", "tab:red", True)],
                   style=style)


def _trace_column(log: RunLog, name: str):
    if log.trace is None or name not in log.trace_columns or len(log.trace) == 0:
        return None
    tr = np.asarray(log.trace, dtype=float)
    return tr[:, log.trace_columns.index("t")], tr[:, log.trace_columns.index(name)]


VOLTAGES = (("v_r", r"$V_R$", "tab:green"), ("v_l", r"$V_L$", "tab:purple"))
ZOOM_SAMPLES = 6  # Fig. 8's zoom: this many sample intervals about the largest 1 kHz voltage


def sample_range(log: RunLog, t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least and largest value of a 1 kHz signal (t, y) within each sample interval
    (kT, (k+1)T] (a tick's value is the one it held over the step before it); NaN without ticks."""
    edges = np.searchsorted(t, (np.arange(log.samples + 1) * log.T) + 1e-9 * log.T)
    lo, hi = np.full(log.samples, np.nan), np.full(log.samples, np.nan)
    for k in range(log.samples):
        seg = y[edges[k]:edges[k + 1]]
        if len(seg):
            lo[k], hi[k] = np.nanmin(seg), np.nanmax(seg)
    return lo, hi


def fig8_voltages(log: RunLog, style: Style = FULL) -> Figure:
    """Fig. 8: each sample's mean voltage held over its interval, over the range the 1 kHz voltage
    of the physics ticks spans within it; the panels are scaled to the bulk of that range (clipped
    peaks are named), and two last panels show the 1 kHz voltage itself over a few samples about
    its largest value."""
    s = log.signals
    title = r"Fig. 8: voltage applied to the right ($V_R$) and left ($V_L$) motors"
    if "v_r" not in s or "v_l" not in s:
        fig = _new_figure((8.0, 3.0), style)
        ax = fig.add_subplot()
        ax.set_axis_off()
        plant = log.part("plant") or "this"
        ax.text(0.5, 0.5, f"No motor voltages: the {plant} plant has no motors\n"
                "(v_r, v_l are logged on the MuJoCo plant only).",
                ha="center", va="center", fontsize=_pt(12), transform=ax.transAxes)
        _suptitle(fig, title, log, style)
        return fig
    fine = {col: _trace_column(log, col) for col, _, _ in VOLTAGES}
    traced = all(f is not None for f in fine.values())
    zoomed = traced and style.titles  # the 1 kHz zoom is for a notebook; a column has room for the trace
    t = _time(log)
    sat = _saturated(log, True)
    fig = _new_figure((8.0, 8.2 if zoomed else 5.6), style)
    grid = fig.add_gridspec(3 if zoomed else 2, 2, height_ratios=(1, 1, 1.1) if zoomed else (1, 1))
    axes = [fig.add_subplot(grid[0, :])]
    axes.append(fig.add_subplot(grid[1, :], sharex=axes[0]))
    for ax, (col, name, color) in zip(axes, VOLTAGES):
        band = None
        if traced:
            lo, hi = sample_range(log, *fine[col])
            band = (lambda ax, lo=lo, hi=hi: ax.fill_between(*_held(t, lo, log.T), _held(t, hi, log.T)[1], step="post",
                                                              color="0.91", lw=0, label="1 kHz range within the sample"))
        _draw_row(ax, log, Row(col, f"{name} [V]", color, True, "mean over the sample (held)", extra=band), sat)
        if traced:
            _clip_to_bulk(ax, np.asarray(s[col], dtype=float), fine[col][1], note=zoomed)
    axes[0].tick_params(labelbottom=False)
    axes[1].set_xlabel("time [s]")
    if zoomed:
        tf = fine["v_r"][0]
        peak = tf[np.nanargmax(np.maximum(np.abs(fine["v_r"][1]), np.abs(fine["v_l"][1])))]
        k0 = max(0, min(int(np.floor(peak / log.T)) - ZOOM_SAMPLES // 3, log.samples - ZOOM_SAMPLES))
        lo, hi = k0 * log.T, (k0 + ZOOM_SAMPLES) * log.T
        window = (tf >= lo) & (tf <= hi)
        held = (t >= lo - 1e-9 * log.T) & (t < hi - 1e-9 * log.T)
        for i, (col, name, color) in enumerate(VOLTAGES):
            zoom = fig.add_subplot(grid[2, i], sharey=None)
            zoom.plot(fine[col][0][window], fine[col][1][window], color="0.45", lw=0.6, label="1 kHz")
            zoom.step(*_held(t[held], np.asarray(s[col], dtype=float)[held], log.T), where="post", color=color,
                      lw=1.6, label="mean (held)")
            for k in range(k0, k0 + ZOOM_SAMPLES + 1):
                zoom.axvline(k * log.T, color="0.75", lw=0.6, zorder=0)
            zoom.set_xlim(lo, hi)
            zoom.set_ylabel(f"{name} [V]")
            zoom.set_xlabel(f"time [s], samples {k0}-{k0 + ZOOM_SAMPLES - 1}")
            zoom.grid(True, axis="y", lw=0.3)
            _legend_above(zoom, fontsize=7)
        for ax in axes:
            ax.axvspan(lo, hi, facecolor="tab:blue", alpha=0.15, zorder=3, edgecolor="tab:blue", lw=0.8)
        note = "zoom: the shaded interval above; vertical lines at the sampling instants"
        chatter = encoder_chatter(log)
        if chatter is not None:
            note += (f"; the 1 kHz chatter is the PID's answer to one encoder count: {chatter['count_rad']:.3g} rad "
                     f"of wheel over the {chatter['window_ms']:g} ms speed window is {chatter['speed']:.2g} rad/s, "
                     f"times kp = {chatter['kp']:g} V s/rad: {chatter['volts']:.2g} V")
        # a figure-level label, which constrained layout makes room for (a long axes text would not get it)
        fig.supxlabel("\n".join(textwrap.wrap(note, 120)), fontsize=_pt(6.5), color="0.3", x=0.99, ha="right")
    _suptitle(fig, title, log, style)
    return fig


def encoder_chatter(log: RunLog) -> dict | None:
    """The step of the inner loop's voltage when its speed estimate moves by one encoder count:
    one count of wheel angle (2 pi / (counts_per_rev gear)) over the speed window, times kp. It is
    the 1 kHz chatter of Fig. 8 (the P term's answer to the quantised speed); None when the run's
    plant has no such inner loop."""
    loop = log.part("plant", "inner_loop")
    dt = log.part("plant", "timestep")
    try:
        gear = loop["motor"]["gear"]
        count = 2 * np.pi / (loop["counts_per_rev"] * gear)
        window = loop["speed_window"] * dt
        speed = count / window
        return {"count_rad": count, "window_ms": 1000 * window, "speed": speed, "kp": loop["kp"],
                "volts": loop["kp"] * speed}
    except (TypeError, KeyError, ZeroDivisionError):
        return None


def _clip_to_bulk(ax, per_sample: np.ndarray, fine: np.ndarray, note: bool = True) -> None:
    """Scale a voltage panel to the per-sample values and the 1 kHz 0.5-99.5 % range; when the 1 kHz
    peaks lie beyond, say how far in the panel (with `note`: where the zoom shows them)."""
    vals = np.concatenate([per_sample[np.isfinite(per_sample)],
                           np.nanpercentile(fine, [0.5, 99.5]) if np.isfinite(fine).any() else []])
    if not len(vals):
        return
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.08 * max(hi - lo, 0.1)
    ax.set_ylim(lo - pad, hi + pad)
    fmin, fmax = float(np.nanmin(fine)), float(np.nanmax(fine))
    if note and (fmin < lo - pad or fmax > hi + pad):
        ax.text(0.005, 0.97, f"1 kHz peaks {fmin:.3g} V to {fmax:.3g} V clipped: see the zoom", fontsize=_pt(7),
                color="0.3", transform=ax.transAxes, va="top", ha="left",
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))


def fig9_errors(log: RunLog, style: Style = FULL) -> Figure:
    """The controller's errors (from odometry, what it sees), solid, and the true errors, dashed;
    positions in mm, heading in mrad."""
    s = log.signals
    t = _time(log)
    true = {}
    for e, (a, b) in {"e1": ("x1_true", "x1_d"), "e2": ("x2_true", "x2_d"), "e3": ("theta0_true", "theta0_d")}.items():
        if a in s and b in s:
            y = 1000.0 * (np.asarray(s[a], dtype=float) - np.asarray(s[b], dtype=float))
            true[e] = lambda ax, y=y: ax.plot(t, y, color="0.2", lw=0.9, ls="--", label="true")
    rows = [Row("e1", r"$e_1 = x_1 - x_{1d}$ [mm]", "tab:blue", False, "odometry", 1000.0, true.get("e1")),
            Row("e2", r"$e_2 = x_2 - x_{2d}$ [mm]", "tab:orange", False, "odometry", 1000.0, true.get("e2")),
            Row("e3", r"$e_3 = \theta_0 - \theta_{0d}$ [mrad]", "tab:green", False, "odometry", 1000.0, true.get("e3"))]
    return _panels(log, "Fig. 9: state errors from odometry (what the controller sees), "
                              "true errors dashed", rows, style=style)


def controller_signals(log: RunLog, style: Style = FULL) -> Figure:
    rows = []
    units = log.part("controller", "units") or {}
    for i, c in enumerate(log.numeric_columns()):
        unit = units.get(c)
        label, held = COLUMN_LABELS.get(c, (f"{c} [{unit}]" if unit else c if unit == "" else
                                            f"{c} (no unit declared)", False))
        rows.append(Row(c, label, f"C{i % 10}", held))
    return _panels(log, f"Signals of the {log.part('controller')} controller", rows, style=style)


# (file, figure, whether the run has what it draws)
FIGURES = (
    ("fig5_path.png", fig5_path, lambda log: True),
    ("fig6_commutation.png", fig6_commutation, lambda log: "law" in log.controller_columns),
    ("fig7_inputs.png", fig7_inputs, lambda log: True),
    ("fig8_voltages.png", fig8_voltages, lambda log: True),
    ("fig9_errors.png", fig9_errors, lambda log: True),
    ("controller.png", controller_signals, lambda log: bool(log.numeric_columns())),
)


def write_figures(run_dir: Path, log: RunLog, formats: tuple[str, ...] | str = ("png",),
                  style: Style | str = FULL) -> list[Path]:
    """Write the run's figures into run_dir, each in every format of `formats` (a subset of
    FORMATS, or a `png,pdf` string) and in `style` (STYLES; both dwmr.views.figure_options); return the
    paths of the first format's files in figure order."""
    import matplotlib

    formats = parse_formats(formats) if isinstance(formats, str) else parse_formats(",".join(formats))
    style = parse_style(style) if isinstance(style, str) else style
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context(style.rc):
        return [_save(draw(log, style), run_dir / name, formats) for name, draw, applies in FIGURES if applies(log)]
