"""The PNG figures of a run (dwmr.views.figures): written, plausible, not blank."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib import image

from dwmr.views.figures import write_figures

NAMES = ["fig5_path.png", "fig6_commutation.png", "fig7_inputs.png", "fig8_voltages.png", "fig9_errors.png",
         "controller.png"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _check_png(path, min_colours: int = 8) -> np.ndarray:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path.name} is not a PNG"
    assert 5_000 < len(data) < 5_000_000, f"{path.name}: implausible size {len(data)} B"
    pixels = image.imread(path)
    h, w = pixels.shape[:2]
    assert 300 <= w <= 2000 and 200 <= h <= 2000, f"{path.name}: {w}x{h}"
    rgba = np.ascontiguousarray((np.clip(pixels, 0, 1) * 255).round().astype(np.uint8))
    if rgba.shape[-1] == 3:
        rgba = np.ascontiguousarray(np.concatenate([rgba, np.full((h, w, 1), 255, np.uint8)], axis=-1))
    distinct = np.unique(rgba.view(np.uint32))
    assert len(distinct) > min_colours, f"{path.name} looks blank ({len(distinct)} distinct pixels)"
    return pixels


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    from conftest import make_synthetic_log  # the synthetic_log fixture's builder, drawn once here

    run_dir = tmp_path_factory.mktemp("figures")
    return run_dir, write_figures(run_dir, make_synthetic_log())


def test_writes_the_figures_in_order(written):
    run_dir, paths = written
    assert [p.name for p in paths] == NAMES
    assert all(p.parent == run_dir for p in paths)


@pytest.mark.parametrize("name", NAMES)
def test_figure_is_a_plausible_non_blank_png(written, name):
    run_dir, _ = written
    _check_png(run_dir / name)


def test_fig5_has_equal_axes_shape(written):
    # Equal axes on a path about as wide as high: the figure is near-square, not a strip.
    run_dir, _ = written
    h, w = image.imread(run_dir / "fig5_path.png").shape[:2]
    assert 0.6 < h / w < 1.4


@pytest.mark.slow
def test_kinematic_plant_without_voltages(tmp_path, kinematic_log):
    paths = write_figures(tmp_path, kinematic_log)
    assert [p.name for p in paths] == NAMES
    for p in paths:
        _check_png(p, min_colours=4)


@pytest.mark.slow
def test_failed_run_still_draws(tmp_path, synthetic_log):
    from dwmr.logs.runlog import Event

    synthetic_log.failure = "w~ singular at sample 30"
    synthetic_log.events.append(Event(30, 15.0, "failure", "w~ singular"))
    synthetic_log.signals["e1"][31:] = np.nan  # a run cut short may leave NaN tails
    for p in write_figures(tmp_path, synthetic_log):
        _check_png(p)


@pytest.mark.slow
def test_many_runs_do_not_leave_figures_open(tmp_path, synthetic_log):
    import gc

    import matplotlib.figure

    write_figures(tmp_path, synthetic_log)
    gc.collect()
    before = sum(isinstance(o, matplotlib.figure.Figure) for o in gc.get_objects())
    for _ in range(2):
        write_figures(tmp_path, synthetic_log)
    gc.collect()
    after = sum(isinstance(o, matplotlib.figure.Figure) for o in gc.get_objects())
    assert after <= before


@pytest.mark.slow
def test_a_controller_without_the_papers_columns_gets_no_paper_panels(tmp_path, kinematic_log):
    """Fig. 6 needs the `law` column; without w1, w2 the inputs figure shows the held u1, u2; the
    controller's own numeric columns get their panel."""
    s = kinematic_log.signals
    for c in ("xi1", "xi2", "w1", "w2", "law", "dist"):
        del s[c]
    s["gain"] = np.linspace(0.0, 1.0, kinematic_log.samples)
    kinematic_log.controller_columns = ("gain",)
    paths = write_figures(tmp_path, kinematic_log)
    assert [p.name for p in paths] == [n for n in NAMES if n != "fig6_commutation.png"]
    for p in paths:
        _check_png(p, min_colours=4)


# -- figures fit for a paper: the zoom of Fig. 5, the voltages of Fig. 8, nothing colliding ----------

from matplotlib.transforms import Bbox  # noqa: E402

from dwmr.views import figures  # noqa: E402


def _layout(fig):
    """The figure drawn: (renderer, its main axes' boxes, every legend's box, the title's box)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]  # insets are child axes, not in fig.axes
    legends = [lg for lg in [*fig.legends, *(ax.get_legend() for ax in fig.axes)] if lg is not None]
    return r, [ax.get_window_extent(r) for ax in axes], [lg.get_window_extent(r) for lg in legends], \
        fig._suptitle.get_window_extent(r) if fig._suptitle else None


def assert_nothing_collides(fig):
    """No legend covers a panel or another legend, the title covers no panel or legend, and the
    title and legends lie inside the figure."""
    r, panels, legends, title = _layout(fig)
    page = Bbox.from_bounds(0, 0, *fig.canvas.get_width_height())
    for i, lg in enumerate(legends):
        assert not any(lg.overlaps(p) for p in panels), "a legend covers a panel"
        assert not any(lg.overlaps(o) for o in legends[i + 1:]), "two legends overlap"
        assert page.contains(lg.x0, lg.y0) and page.contains(lg.x1, lg.y1), "a legend leaves the figure"
    if title is not None:
        assert not any(title.overlaps(b) for b in panels + legends), "the title covers a panel or legend"
        assert title.x0 >= -1 and title.x1 <= page.x1 + 1, "the title is wider than the figure"


def _logs(kinematic_log):
    from conftest import make_synthetic_log

    long = make_synthetic_log()
    long.config["plant"]["faults"] = {"encoder_noise_counts": 2.0, "seed": 3, "delay_s": 0.02,
                                      "slip_patch": [1.0, 0.5, 0.25, 0.2, 0.1], "payload_mass": 5.0}
    long.config["init_error"] = [0.05, -0.05, 0.1]
    return {"synthetic": make_synthetic_log(), "kinematic": kinematic_log, "long subtitle": long}


@pytest.mark.parametrize("which", ["synthetic", pytest.param("kinematic", marks=pytest.mark.slow),
                                   pytest.param("long subtitle", marks=pytest.mark.slow)])
def test_no_figure_has_colliding_legends_or_titles(which, kinematic_log):
    log = _logs(kinematic_log)[which]
    for name, draw, applies in figures.FIGURES:
        if applies(log):
            assert_nothing_collides(draw(log)), name


def test_fig5_snapshot_labels_overlap_nothing(synthetic_log):
    """Each time label of Fig. 5 lies clear of every outline and of the other labels, in the axes."""
    fig = figures.fig5_path(synthetic_log)
    r, _, _, _ = _layout(fig)
    ax = fig.axes[0]
    labels = [t for t in ax.texts if t.get_text().endswith(" s")]
    snaps = figures.drawing.snapshot_poses(synthetic_log)
    assert [t.get_text() for t in labels] == [f"{t:g} s" for t in snaps[:, 0]]
    robot = figures.geo.of_run(synthetic_log.config)
    outlines = [np.vstack(robot.outline_at(x, y, th)) for _, x, y, th in snaps]
    boxes = [Bbox(ax.transData.transform(np.vstack([o.min(axis=0), o.max(axis=0)]))) for o in outlines]
    text_boxes = [t.get_window_extent(r) for t in labels]
    inside = ax.get_window_extent(r)
    for i, b in enumerate(text_boxes):
        assert not any(b.overlaps(o) for o in boxes), labels[i].get_text()
        assert not any(b.overlaps(o) for o in text_boxes[i + 1:]), labels[i].get_text()
        assert inside.contains(b.x0, b.y0) and inside.contains(b.x1, b.y1)


def test_fig5_zooms_on_the_largest_error_when_it_is_invisible_at_full_scale(synthetic_log):
    s = synthetic_log.signals
    err = np.hypot(s["x1_true"] - s["x1_d"], s["x2_true"] - s["x2_d"])
    span = max(np.ptp(s["x1_d"]), np.ptp(s["x2_d"]))
    assert err.max() < figures.VISIBLE * span  # the synthetic run's 2 cm on a 4 m path
    k, x, y, half = figures.zoom_window(synthetic_log)
    assert k == int(np.argmax(err))
    for a, b in (("x1_d", "x2_d"), ("x1_true", "x2_true"), ("x1", "x2")):  # the three poses in view
        assert abs(s[a][k] - x) <= half and abs(s[b][k] - y) <= half
    assert half < 0.05 * span  # magnified
    fig = figures.fig5_path(synthetic_log)
    insets = fig.axes[0].child_axes
    assert len(insets) == 1
    np.testing.assert_allclose(insets[0].get_xlim(), (x - half, x + half), rtol=0, atol=1e-12)
    np.testing.assert_allclose(insets[0].get_ylim(), (y - half, y + half), rtol=0, atol=1e-12)
    _, panels, legends, title = _layout(fig)
    box = insets[0].get_window_extent(fig.canvas.get_renderer())
    here = fig.axes[0].transData.transform([[x, y]])[0]
    assert not box.contains(*here)  # the zoom does not cover the place it magnifies


def test_fig5_has_no_zoom_where_the_errors_are_visible(synthetic_log):
    s = synthetic_log.signals
    for a, b in (("x1_true", "x1_d"), ("x2_true", "x2_d")):
        s[a] = s[b] + 30 * (s[a] - s[b])  # 60 cm: plain at full scale
    synthetic_log.trace = None
    assert figures.zoom_window(synthetic_log) is None
    assert not figures.fig5_path(synthetic_log).axes[0].child_axes


def test_the_voltage_range_within_each_sample_holds_every_tick_of_that_interval(synthetic_log):
    """Fig. 8's band: the least and largest 1 kHz value in (kT, (k+1)T], here of a saw tooth
    whose extremes in each interval are known."""
    T, n = synthetic_log.T, synthetic_log.samples
    per = int(round(T * 1000))  # ticks per sample
    i = np.arange(1, n * per + 1)  # tick i at i ms closes the step (i - 1, i] ms
    k_of = (i - 1) // per
    v = k_of + 10.0 * (i - per * k_of) / per  # in sample k: k + 10 / per ... k + 10
    lo, hi = figures.sample_range(synthetic_log, i / 1000.0, v)
    k = np.arange(n)
    np.testing.assert_allclose(lo, k + 10.0 / per, rtol=0, atol=1e-12)  # the tick at kT + 1 ms
    np.testing.assert_allclose(hi, k + 10.0, rtol=0, atol=1e-12)  # the tick at (k+1)T


def test_fig8_draws_each_mean_over_its_own_sample_interval_and_zooms_on_the_1khz_peak(synthetic_log):
    tr = synthetic_log.trace
    c = synthetic_log.trace_columns
    tr[7000, c.index("v_l")] = 11.5  # a 1 kHz spike at t = 7 s
    fig = figures.fig8_voltages(synthetic_log)
    full_r, full_l, zoom_r, zoom_l = fig.axes
    T, s = synthetic_log.T, synthetic_log.signals
    step = next(ln for ln in full_r.get_lines() if ln.get_label().startswith("mean over the sample"))
    tx, ty = step.get_data()
    np.testing.assert_array_equal(tx, np.append(s["t"], s["t"][-1] + T))  # drawn from kT, held to (k+1)T
    np.testing.assert_array_equal(ty[:-1], s["v_r"])
    for zoom in (zoom_r, zoom_l):
        lo, hi = zoom.get_xlim()
        assert lo <= 7.0 <= hi and hi - lo == pytest.approx(figures.ZOOM_SAMPLES * T, abs=1e-12)
        assert lo / T == pytest.approx(round(lo / T), abs=1e-9)  # starts at a sampling instant
    assert "11.5 V" in " ".join(t.get_text() for t in full_l.texts)  # the clipped peak is named
    assert full_l.get_ylim()[1] < 11.5  # and the panel is scaled to the bulk


def test_the_controller_figure_names_the_papers_columns_in_mathtext(synthetic_log):
    fig = figures.controller_signals(synthetic_log)
    assert [ax.get_ylabel() for ax in fig.axes] == [figures.COLUMN_LABELS[c][0] for c in synthetic_log.numeric_columns()]
    # the held columns (w1, w2, xi2) are steps of len + 1 points, the others lines through the samples
    n = synthetic_log.samples
    for ax, c in zip(fig.axes, synthetic_log.numeric_columns()):
        assert len(ax.get_lines()[0].get_xdata()) == (n + 1 if figures.COLUMN_LABELS[c][1] else n), c


# -- what the panels draw: the run's signals, in the unit each axis states ---------------------------

AXIS_PER_SI = {"mm": 1000.0, "mrad": 1000.0, "m": 1.0, "rad": 1.0, "m/s": 1.0, "rad/s": 1.0, "V": 1.0}


def _axis_unit(ax) -> float:
    """The axis' units per SI unit of its signal, from the [unit] its y label states."""
    label = ax.get_ylabel()
    return AXIS_PER_SI[label[label.rindex("[") + 1:label.rindex("]")]]


def _drawn(line, t: np.ndarray) -> np.ndarray:
    """A panel curve's values at the sample times t (a held step ends with its last value repeated)."""
    x, y = (np.asarray(d, dtype=float) for d in line.get_data())
    np.testing.assert_array_equal(x[:len(t)], t)
    assert len(x) in (len(t), len(t) + 1)
    return y[:len(t)]


def test_fig9_draws_each_error_and_its_true_value_in_the_axis_unit(synthetic_log):
    """Fig. 9: in each panel the odometry curve is the run's e_i and the dashed one the true error,
    x_true - x_d, both in the axis' stated unit (mm, mrad): a curve 1000x off beside the other fails."""
    s, t = synthetic_log.signals, synthetic_log.signals["t"]
    fig = figures.fig9_errors(synthetic_log)
    rows = [("e1", "x1_true", "x1_d"), ("e2", "x2_true", "x2_d"), ("e3", "theta0_true", "theta0_d")]
    assert len(fig.axes) == len(rows)
    for ax, (e, true, desired) in zip(fig.axes, rows):
        unit = _axis_unit(ax)
        assert unit == 1000.0, ax.get_ylabel()  # mm and mrad
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        np.testing.assert_allclose(_drawn(lines["odometry"], t), unit * s[e], rtol=1e-15, atol=0)
        np.testing.assert_allclose(_drawn(lines["true"], t), unit * (s[true] - s[desired]), rtol=1e-15, atol=0)


@pytest.mark.parametrize("draw, columns", [
    (figures.fig7_inputs, ["w1", "w2"]),
    (figures.controller_signals, None),  # the run's numeric controller columns
])
def test_each_time_series_panel_draws_its_column_in_the_axis_unit(synthetic_log, draw, columns):
    s, t = synthetic_log.signals, synthetic_log.signals["t"]
    columns = columns or list(synthetic_log.numeric_columns())
    fig = draw(synthetic_log)
    assert len(fig.axes) == len(columns)
    for ax, c in zip(fig.axes, columns):
        curve = ax.get_lines()[0]
        expected = _axis_unit(ax) * np.asarray(s[c], dtype=float)
        np.testing.assert_allclose(_drawn(curve, t), expected, rtol=1e-15, atol=0)


def test_the_paper_style_drops_the_titles_and_fits_a_column(tmp_path, synthetic_log):
    """--figure-style paper: no title naming the run (a caption does that), every figure 3.5 in
    wide; the full style keeps the title and its 8 in width."""
    from dwmr.views import figures
    from dwmr.views.figure_options import STYLES

    for name, draw, applies in figures.FIGURES:
        if not applies(synthetic_log):
            continue
        full, paper = draw(synthetic_log, STYLES["full"]), draw(synthetic_log, STYLES["paper"])
        assert full.get_suptitle() and not paper.get_suptitle(), name
        assert paper.get_size_inches()[0] == pytest.approx(3.5, abs=1e-9, rel=0), name
        assert full.get_size_inches()[0] >= 7.0, name
    with pytest.raises(ValueError, match="--figure-style takes one of full, paper"):
        figures.parse_style("poster")


def test_a_controllers_columns_are_labelled_with_its_units(kinematic_log):
    """The controller figure's axes carry the units a controller declares (config.controller.units),
    and say so where it declares none; the paper's columns keep their typeset names."""
    import dataclasses

    from dwmr.views import figures

    n = kinematic_log.samples
    log = dataclasses.replace(kinematic_log, signals={**kinematic_log.signals, "gap": np.zeros(n), "slack": np.ones(n)},
                              controller_columns=(*kinematic_log.controller_columns, "gap", "slack"),
                              config={**kinematic_log.config,
                                      "controller": {**kinematic_log.config["controller"], "units": {"gap": "m"}}})
    labels = [ax.get_ylabel() for ax in figures.controller_signals(log).axes]
    assert "gap [m]" in labels and "slack (no unit declared)" in labels, labels
    assert figures.COLUMN_LABELS["w1"][0] in labels
