"""A run, described as data: which path, plant, controller, period, options and initial error.

`RunSpec` is what the command line, config files, the experiment scripts and the study runners
build; `execute` turns one into a run directory. There is one way to run dwmr, and this is it.
Its parts are named in the registries (dwmr.runs.registry) and built as `factory(T, **options)`.
"""
from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from dwmr.runs.ensemble import Spread, check_members, offset
from dwmr.model.bounds import FLOOR_M
from dwmr.model.gains import Poles
from dwmr.runs.loop import run
from dwmr.logs.evaluation import LOST_PATH_M, TRANSIENT_S
from dwmr.logs.metrics import compute_metrics
from dwmr.runs import folders, rundir
from dwmr.validation import finite_number, plain
from dwmr.model.paths.files import is_path_file
from dwmr.runs.registry import CONTROLLERS, PATHS, PLANTS, absolute, source_file
from dwmr.logs.runlog import GrowingLog, RunLog
from dwmr.views.display import has_display

__all__ = ["CONTROLLERS", "PATHS", "PLANTS", "RunSpec", "build", "execute", "simulate", "summary"]


@dataclass(frozen=True)
class RunSpec:
    """Defaults are the paper's experiment (Section 5.2) on the MuJoCo prototype.

    path, plant, controller: registered names (dwmr.runs.registry), or FILE.py:NAME / MODULE:NAME;
        path also a path file (.csv, .toml, .json: dwmr.model.paths.files). controller None (not
        given): `default_controller(path)`, the paper's design on the paper's path only.
    path_options, plant_options, controller_options: keyword options of their factories. The
        MuJoCo plant's are groups: {"model": {ModelParams fields}, "inner_loop": {InnerLoopParams
        fields}, "faults": {Faults fields}}.
    eps, poles, printed_gains: shortcuts of the exact design's options (eps; poles_e1,
        poles_e2, poles_et1; printed_gains), None / False when not set; they are passed to the
        controller like its other options, so a controller without them refuses them.
    sensor_dropout: the sample from which the measured pose is lost (a test fault), or None.
    calibration: the MuJoCo robot's effective wheel radii and separation as a calibration found
        them (`dwmr calibrate`; fields of dwmr.model.calibration.OdometryParams), used by its inner loop
        (wheel-speed setpoints and odometry), or None for the nominal; the controller's own model
        (the paper's laws, any gains) is untouched.
    member: a round-off ensemble's member (dwmr.runs.ensemble): 0 is the run as specified; m >= 1
        offsets the initial pose by about 1e-9 (m, m, rad), seeded by m.

    Values are checked and normalised on construction (numpy scalars become Python numbers,
    lists become tuples where a field is a tuple); a bad type or value is a ValueError naming
    the field. A spec is hashable (by its JSON form) and `from_config(spec.as_config())` is the
    same spec.
    """

    path: str = "paper"
    plant: str = "mujoco"
    controller: str | None = None  # default_controller
    T: float = 0.5
    eps: float | None = None
    poles: Poles | None = None
    init_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    plant_options: dict = field(default_factory=dict)
    sensor_dropout: int | None = None
    printed_gains: bool = False  # Section 5.2's gains as printed (unsigned): the erratum, on purpose
    controller_options: dict = field(default_factory=dict)
    path_options: dict = field(default_factory=dict)
    calibration: dict | None = None
    member: int = 0

    def __post_init__(self) -> None:
        if self.controller is None:
            object.__setattr__(self, "controller", default_controller(self.path, self.eps, self.poles,
                                                                      self.printed_gains))
        for name, where in (("path", "path"), ("plant", "--plant"), ("controller", "--controller")):
            if not (isinstance(getattr(self, name), str) and getattr(self, name)):
                raise ValueError(f"{where} must be a name (a string), got {getattr(self, name)!r}")
            object.__setattr__(self, name, absolute(getattr(self, name)))
        if is_path_file(self.path):  # recorded absolute, so that the spec re-runs from anywhere
            object.__setattr__(self, "path", str(Path(self.path).expanduser().resolve()))
        T = finite_number("--T", self.T, " > 0 s")
        if not T > 0:
            raise ValueError(f"--T must be a finite number > 0 s, got {self.T!r}")
        object.__setattr__(self, "T", T)
        if self.eps is not None:
            eps = finite_number("--eps", self.eps, " > 0 rad/s")
            if not eps > 0:
                raise ValueError(f"--eps must be a finite number > 0 rad/s, got {self.eps!r}")
            object.__setattr__(self, "eps", eps)
        if self.poles is not None and not isinstance(self.poles, Poles):
            p = self.poles
            if not (isinstance(p, Mapping) and set(p) == {"e1", "e2", "et1"}):
                raise ValueError(f"poles must be a dwmr.model.gains.Poles or a table with e1, e2, et1, got {p!r}")
            object.__setattr__(self, "poles", Poles(**{k: _tuple(plain(v, f"poles {k}")) for k, v in p.items()}))
        if not isinstance(self.printed_gains, (bool, np.bool_)):
            raise ValueError(f"--printed-gains must be true or false, got {self.printed_gains!r}")
        object.__setattr__(self, "printed_gains", bool(self.printed_gains))
        err = self.init_error
        if isinstance(err, (str, bytes, Mapping)) or not hasattr(err, "__len__") or len(err) != 3:
            raise ValueError(f"--init-error must be three finite numbers DX,DY,DTHETA, got {err!r}")
        object.__setattr__(self, "init_error",
                           tuple(finite_number("--init-error", v, " (DX,DY,DTHETA in m, m, rad)") for v in err))
        if max(map(abs, self.init_error)) > FLOOR_M:  # the robot starts on the floor, a heading a few turns off
            raise ValueError(f"--init-error must be within {FLOOR_M:g} (m, m, rad) of the path's start, "
                             f"got {err!r}")
        offset(self.member)  # a bad member is refused by name
        object.__setattr__(self, "member", int(self.member))
        d = self.sensor_dropout
        if d is not None:
            if isinstance(d, (bool, np.bool_)) or not isinstance(d, (int, np.integer)) or d < 1:
                raise ValueError(f"sensor_dropout must be None or a sample index >= 1, got {d!r}")
            object.__setattr__(self, "sensor_dropout", int(d))
        for name in ("plant_options", "controller_options", "path_options"):
            value = getattr(self, name)
            if not isinstance(value, Mapping):
                raise ValueError(f"{name} must be a table (dict) of options, got {type(value).__name__} {value!r}")
            object.__setattr__(self, name, plain(dict(value), name))
        if self.calibration is not None:
            from dwmr.model.calibration import OdometryParams

            if not isinstance(self.calibration, Mapping):
                raise ValueError(f"calibration must be None or a table of {', '.join(OdometryParams.fields())}, "
                                 f"got {self.calibration!r}")
            object.__setattr__(self, "calibration", OdometryParams.from_mapping(self.calibration).as_dict())
        # the options' names are checked now; their values when the parts are built
        PATHS.check(self.path, self.path_options)
        PLANTS.check(self.plant, self.plant_effective_options())
        CONTROLLERS.check(self.controller, self.controller_kwargs())

    def plant_effective_options(self) -> dict:
        """plant_options with the calibration (if any) in the MuJoCo plant's inner_loop group."""
        if self.calibration is None:
            return self.plant_options
        from dwmr.model.calibration import OdometryParams

        if "inner_loop" not in (PLANTS.options(self.plant) or {}):
            raise ValueError(f"calibration: applies to the MuJoCo plant's odometry, not to --plant {self.plant}")
        inner = dict(self.plant_options.get("inner_loop", {}))
        odometry = OdometryParams(**self.calibration).inner_loop_options()
        twice = sorted(set(inner) & set(odometry))
        if twice:
            raise ValueError(f"calibration: inner_loop.{twice[0]} is also set in plant_options; give one of them")
        return {**self.plant_options, "inner_loop": {**inner, **odometry}}

    def controller_kwargs(self) -> dict:
        """The controller's options: controller_options and the set shortcuts (eps, poles, printed_gains)."""
        shortcuts = {}
        if self.eps is not None:
            shortcuts["eps"] = self.eps
        if self.poles is not None:
            shortcuts.update(poles_e1=list(self.poles.e1), poles_e2=list(self.poles.e2), poles_et1=list(self.poles.et1))
        if self.printed_gains:
            shortcuts["printed_gains"] = True
        twice = sorted(set(shortcuts) & set(self.controller_options))
        if twice:
            raise ValueError(f"controller option {twice[0]} is given twice (as a shortcut and in controller_options)")
        return {**self.controller_options, **shortcuts}

    def user_sources(self) -> dict[str, str]:
        """{file: sha256} of the user's files (FILE.py parts, a path file): recorded with the run,
        so that a result can be told from one of an edited file."""
        files = [source_file(getattr(self, name)) for name in ("path", "plant", "controller")]
        return {str(f): folders.file_record(f)["sha256"] for f in files if f is not None and f.is_file()}

    def as_config(self) -> dict:
        """The spec as plain JSON data (metrics.json's config.spec; a config file's fields)."""
        d = asdict(self)
        d["poles"] = None if self.poles is None else {k: list(v) for k, v in d["poles"].items()}
        d["init_error"] = list(self.init_error)
        return d

    @classmethod
    def from_config(cls, d: Mapping) -> RunSpec:
        """A spec from its fields as data (as_config's output, a parsed config file)."""
        if not isinstance(d, Mapping):
            raise ValueError(f"a run spec must be a table of RunSpec fields, got {type(d).__name__}")
        known = [f.name for f in fields(cls)]
        unknown = [k for k in d if k not in known]
        if unknown:
            raise ValueError(f"RunSpec has no field {unknown[0]!r} (its fields: {', '.join(known)})")
        return cls(**d)

    def __hash__(self) -> int:
        return hash(json.dumps(self.as_config(), sort_keys=True))


def default_controller(path: str, eps=None, poles=None, printed_gains=False) -> str:
    """The controller of a spec that names none: the paper's commuted exact design on the paper's
    path (Section 5.2's experiment, with its printed poles) or when the spec sets that design's
    own options (eps, poles, printed_gains), `exact_point` on every other path.

    The printed poles are time constants of 8-10 s, set for the paper's line-arc-line: on paths
    that turn again and again (the figure-eight, a sine, a zigzag of the user's) the paper's design
    falls metres behind, and its commutation does not help. `exact_point` at lambda = 1 rad/s holds
    every built-in path within millimetres (tests/test_default_controller.py)."""
    paper_options = eps is not None or poles is not None or printed_gains is True
    return "exact" if path == "paper" or paper_options else "exact_point"


def _tuple(value) -> tuple:
    return tuple(value) if isinstance(value, list) else (value,)


def build(spec: RunSpec):
    """(controller, plant, reference) for a spec."""
    reference = PATHS.create(spec.path, spec.T, spec.path_options)
    plant = PLANTS.create(spec.plant, spec.T, spec.plant_effective_options())
    if spec.sensor_dropout is not None:
        from dwmr.plants.base import SensorDropout

        plant = SensorDropout(plant, spec.sensor_dropout)
    controller = CONTROLLERS.create(spec.controller, spec.T, spec.controller_kwargs())
    return controller, plant, reference


def check_parts(spec: RunSpec, built: set) -> None:
    """Build the spec's path, plant and controller, each once per distinct configuration (`built`
    remembers them across calls: a grid's runs share most of theirs), so that a bad option value is
    a ValueError before any run, not a failed run in a study's table."""
    for registry, name, options in ((PATHS, spec.path, spec.path_options),
                                    (PLANTS, spec.plant, spec.plant_effective_options()),
                                    (CONTROLLERS, spec.controller, spec.controller_kwargs())):
        key = (registry.kind, name, spec.T, json.dumps(options, sort_keys=True, default=repr))
        if key not in built:
            registry.create(name, spec.T, options)
            built.add(key)


def simulate(spec: RunSpec, progress: bool = False, parts: tuple | None = None,
             observe: Callable[[GrowingLog], None] | None = None) -> RunLog:
    """Run `spec` in memory; `progress` shows a bar over its samples. `parts`: build(spec), if made.
    `observe`: called after each sample with the growing log (dwmr.views.recording.LiveStream)."""
    controller, plant, reference = parts or build(spec)
    sources = spec.user_sources()
    init_error = tuple(e + d for e, d in zip(spec.init_error, offset(spec.member)))
    kwargs = dict(init_error=init_error, config={"spec": spec.as_config(), **({"sources": sources} if sources else {})})
    if not progress:
        return run(controller, plant, reference, observe=observe, **kwargs)
    from tqdm import tqdm

    with tqdm(total=reference.last + 1, unit="sample", desc=f"{spec.path} on {spec.plant}", leave=False) as bar:
        def both(log: GrowingLog) -> None:
            bar.update(1)
            if observe is not None:
                observe(log)

        return run(controller, plant, reference, observe=both, **kwargs)


def execute(spec: RunSpec, out: Path | None = None, rrd: bool = True,
            figures: bool | tuple[str, ...] = True, progress: bool = False, video=None,
            spawn: bool = False, connect: str | None = None, ensemble: int = 1, figure_style: str = "full") -> dict:
    """Run `spec` and write its run directory at `out` (default: a new folder under runs/, see
    rundir.default_out); returns the metrics as written, their `run_dir` the folder written.
    `figures`: False, True (PNG) or the formats; `figure_style`: `full` or `paper`
    (dwmr.views.figure_options.STYLES).
    `video`: None, or the dwmr.views.video.VideoOptions of a run.mp4 (MuJoCo plant only).

    `spawn` (start a native viewer) or `connect` (a viewer's or gRPC server's URL or port):
    stream the run live while it runs (dwmr.views.recording.LiveStream), as well as writing run.rrd
    unless `rrd` is False. A stream that breaks does not stop the run: the returned metrics'
    `live_failure` says why (None when it did not).

    `ensemble` n > 1: members 1 .. n-1 of the spec's round-off ensemble (dwmr.runs.ensemble) run in
    memory first; the folder is member 0's (`spec` as given), with ensemble.csv (a row per
    member) and the figures' median and spread in metrics.json's `ensemble`.

    Everything is checked before anything is created: `out` (rundir.check_out), then the spec's
    parts (build) and, with a video, that it can be rendered, then the live viewer; a second
    writer of the same `out` is refused before its run starts.
    """
    if video is not None:
        from dwmr.views.video import check_plant, check_renderer

        check_plant(spec.plant)
        video = replace(video, progress=progress)
    ensemble = check_members(ensemble)
    if ensemble > 1 and spec.member != 0:
        raise ValueError(f"--ensemble runs members 0 .. n-1 of a spec: give member 0, not {spec.member}")
    target = rundir.check_out(out) if out is not None else rundir.default_out(spec.as_config())
    parts = build(spec)
    members = [replace(spec, member=m) for m in range(1, ensemble)]
    # built before the claim, as member 0's: a signal during a build (the MJCF's parse) could be lost
    member_parts = [build(m) for m in members]
    if video is not None:
        check_renderer()
    live = None
    if spawn or connect is not None:
        from dwmr.views.recording import LiveStream

        live = LiveStream.open(spawn=spawn, connect=connect)
    try:
        with folders.claim(target, new=out is None) as claimed:
            others = [compute_metrics(simulate(m, parts=p)) for m, p in zip(members, member_parts)]
            log = simulate(spec, progress=progress, parts=parts, observe=live)
            if live is not None:
                live.catch_up(log)  # the viewer has the whole run before the files are written
            metrics = rundir.write_run_dir(claimed, log, rrd=rrd, figures=figures, video=video,
                                           ensemble=others or None, figure_style=figure_style)
        if live is not None:  # the metrics as run.rrd shows them (written before its own write time was known)
            live.finish(log, {k: v for k, v in metrics.items() if k != "rrd_write_s"},
                        video=claimed.out / "run.mp4" if metrics.get("video") else None)
    finally:
        if live is not None:
            live.close()
    result = rundir.Metrics(metrics, run_dir=claimed.out)
    result.live_failure = live.failure if live is not None else None  # the run is written; the stream broke
    return result


def summary(metrics: dict, out: Path) -> str:
    """The paragraph printed at the end of a run."""
    err = metrics["max_abs_error"]
    lines = [
        f"{metrics['path']} path on the {metrics['plant']} plant, {metrics['controller']} controller, "
        f"T = {metrics['T']} s, {metrics['samples']} samples "
        f"({metrics['duration_s']:.1f} s simulated in {metrics['wall_s']:.2f} s wall).",
    ]
    if metrics.get("failure"):
        lines.append(f"The run FAILED, {metrics['failure']}; what was logged until then is kept.")
    elif metrics.get("lost_path"):
        late = metrics["max_position_error_after_transient"]
        when = f"after its first {TRANSIENT_S:g} s" if late is not None else "at its end"
        lines.append(f"The robot LOST ITS PATH: {when} it was up to "
                     f"{late if late is not None else metrics['final_position_error_true']:.3g} m off the reference "
                     f"(lost: beyond {LOST_PATH_M} m); another --controller or --T may track it.")
    if err["e1"] is not None:
        line = (f"Max |e1|, |e2| = {err['e1']:.3g}, {err['e2']:.3g} m, |e3| = {err['e3']:.3g} rad (odometry); "
                f"max true position error {metrics['max_position_error_true']:.3g} m.")
        if "law_counts" in metrics:
            line += (f" Laws: w {metrics['law_counts']['w']}, w~ {metrics['law_counts']['w_tilde']} samples, "
                     f"{metrics['switches']} switches.")
        lines.append(line)
    if metrics.get("ensemble"):
        lines.append(ensemble_line(metrics["ensemble"]))
    if metrics.get("versions_differ_from_lock"):
        lines.append(f"Versions not the lock's (dwmr versions): {', '.join(metrics['versions_differ_from_lock'])}.")
    lines.append(f"Run directory: {out}")
    if metrics.get("video"):
        v = metrics["video"]
        lines.append(f"Video: {Path(out) / v['file']} ({v['frames']} frames at {v['fps']} fps, {', '.join(v['views'])}).")
    if (Path(out) / "run.rrd").exists():
        lines.append(viewer_hint(Path(out) / "run.rrd"))
    return "\n".join(lines)


def ensemble_line(ensemble: dict) -> str:
    """The summary's line on metrics.json's `ensemble`: the max true position error's median and spread."""
    n, failed = ensemble["members"], ensemble["failures"]
    line = f"Round-off ensemble of {n} runs (initial pose offsets of about {ensemble['roundoff']:g} m, rad)"
    fig = ensemble["figures"].get("max_position_error_true")
    if fig is None:
        return line + f": every member failed."
    s = Spread(fig["median"], fig["min"], fig["max"], fig["members"])
    line += (f": max true position error median {s.median:.3g} m, min-max {s.lo:.3g}-{s.hi:.3g} m "
             f"({s.relative:.1%} of the median{', SENSITIVE: quote the median and spread' if s.sensitive else ''})")
    return line + (f"; {failed} member(s) failed." if failed else ".")


def viewer_hint(rrd: Path, environ: dict | None = None) -> str:
    """How to open `rrd`: the native viewer with a display, else the web viewer on localhost (the
    native one fails without a display: winit EventLoopError)."""
    if has_display(environ):
        return f"Open the recording with: rerun {rrd}"
    return (f"No display here: serve the recording to a browser with: rerun {rrd} --web-viewer --bind 127.0.0.1 "
            "(then open http://127.0.0.1:9090; from another machine forward ports 9090 and 9876 with ssh -L)")
