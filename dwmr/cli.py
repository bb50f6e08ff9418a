"""The `dwmr` command line: `dwmr run [PATH] [options]`, `dwmr sweep GRID.toml`, `dwmr bench`, `dwmr throughput`.

Bad input ends with one line naming the parameter and what is allowed, and exit status 2.
Ctrl-C or SIGTERM ends a run with one line and exit status 130 (143 for SIGTERM); its temporary
is removed and whatever was at --out before is left as it was.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from pathlib import Path

from dwmr.validation import Parser, count, number, numbers
from dwmr.runs.ensemble import DEFAULT_MEMBERS
from dwmr.runs.options import option
from dwmr.runs.registry import CONTROLLERS, PATHS, PLANTS
from dwmr.studies import arguments


PASSTHROUGH = {
    "bench": ("dwmr.tools.bench", "steps/s of the MuJoCo plant against raw mj_step; the paper run and its recording"),
    "throughput": ("dwmr.tools.throughput", "paper runs per minute, serial and parallel; processes against mujoco.batch"),
    "calibrate": ("dwmr.studies.calibrate", "UMBmark odometry calibration on the MuJoCo prototype: fitted radii and axle"),
}


def _listing(registry) -> str:
    # the built-ins' options come from a generated table (dwmr.runs.part_options): no part is imported
    return f" Registered: {registry.listing()}."


class _Version(argparse.Action):
    """--version: read the installed packages only when asked (~7 ms each)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from dwmr.versions import differences, installed

        diff = differences()
        print(f"dwmr {installed('dwmr')}, " + (f"{len(diff)} package(s) differ from the lock (dwmr versions)"
                                                if diff else "every installed package is the lock's version"))
        parser.exit()


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="dwmr", description=__doc__.splitlines()[0])
    p.add_argument("--version", action=_Version, nargs=0, help="dwmr's version, and whether every package is the lock's")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    r = sub.add_parser("run", help="run one closed-loop experiment and write its run directory")
    r.add_argument("path", nargs="?", default=None,
                   help=f"reference path (default: paper, or the config file's).{_listing(PATHS)}")
    r.add_argument("--plant", default=None,
                   help=f"plant (default: mujoco).{_listing(PLANTS)}")
    r.add_argument("--controller", default=None, metavar="NAME | FILE.py:NAME | MODULE:NAME",
                   help="the paper's commuted exact design (the default on the paper's path; "
                        "exact_point on any other), a baseline, or your own "
                        f"(a factory NAME(T, **options)).{_listing(CONTROLLERS)}")
    r.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="a TOML file of RunSpec fields, or a finished run's metrics.json (re-runs it); "
                        "the other options override it")
    r.add_argument("--T", type=number("sampling period > 0 s"), default=None, help="sampling period, s (0.5)")
    r.add_argument("--init-error", type=numbers(3, "DX,DY,DTHETA in m, m, rad"), default=None,
                   metavar="DX,DY,DTHETA", help="initial pose error (0,0,0)")
    r.add_argument("--controller-option", type=option("an option of the controller"), action="append", default=[],
                   metavar="KEY=VALUE", help="an option of the controller, repeatable (e.g. eps=0.05, kx=0.2)")
    r.add_argument("--path-option", type=option("an option of the path"), action="append", default=[],
                   metavar="KEY=VALUE", help="an option of the path, repeatable (e.g. radius=1.0)")
    r.add_argument("--plant-option", type=option("an option of the plant"), action="append", default=[],
                   metavar="GROUP.KEY=VALUE",
                   help="an option of the plant, repeatable: on MuJoCo model.FIELD (dwmr/plants/prototype/model.py), "
                        "inner_loop.FIELD (inner_loop.py), faults.FIELD (faults.py), e.g. model.wheel_radius=0.07; "
                        "on the kinematic plant model=euler")
    r.add_argument("--fault", type=option("a field of dwmr.plants.prototype.faults.Faults"), action="append",
                   default=[], metavar="NAME=VALUE",
                   help="shortcut for --plant-option faults.NAME=VALUE: e.g. encoder_noise_counts=2, delay_s=0.05, "
                        "slip_patch=X,Y,HX,HY,MU, seed=3 (names, units and ranges: dwmr/plants/prototype/faults.py)")
    g = r.add_argument_group("shortcuts of the exact design's options")
    g.add_argument("--eps", type=number("threshold > 0 rad/s"), default=None, help="commutation threshold (0.05)")
    g.add_argument("--poles-e1", type=numbers(2, "two poles in (0, 1)"), default=None, metavar="P,P")
    g.add_argument("--poles-e2", type=numbers(3, "three poles in (0, 1)"), default=None, metavar="P,P,P")
    g.add_argument("--poles-et1", type=numbers(1, "one pole in (0, 1)"), default=None, metavar="P")
    g.add_argument("--printed-gains", action="store_const", const=True, default=None,
                   help="use Section 5.2's gains as printed (unsigned; they violate Assumption 4.1)")
    r.add_argument("--calibration", type=Path, default=None, metavar="FILE",
                   help="a calibration file written by `dwmr calibrate`: the MuJoCo robot's wheel radii and "
                        "separation for its setpoints and odometry, and its identified drive for a controller "
                        "that models the drive (exact_drive's option drive); other controllers' models are untouched")
    r.add_argument("--out", default=None,
                   help="run directory: a new name, an empty folder or an earlier run directory, replaced "
                        "when this run is complete (default: a new folder "
                        "runs/PATH-PLANT-CONTROLLER-T<T>-<hash>-<date-time>)")
    r.add_argument("--no-rrd", action="store_true", help="do not write run.rrd")
    arguments.ensemble(r, DEFAULT_MEMBERS,
                       help=f"also run members 1 .. N-1 of the run's round-off ensemble (initial pose offsets of "
                            f"about 1e-9) and report each figure's median and spread: ensemble.csv, metrics.json's "
                            f"ensemble (default {DEFAULT_MEMBERS}; 1: the run alone)")
    live = r.add_argument_group("watching live (docs: Viewing and live view)")
    live.add_argument("--spawn", action="store_true",
                      help="start a native Rerun viewer and stream the run to it while it runs (needs a display)")
    live.add_argument("--connect", nargs="?", const="", default=None,
                      metavar="URL",
                      help="stream the run while it runs to a running viewer or `rerun --serve-grpc` / "
                           "`rerun --web-viewer` server: a URL rerun+http://HOST:PORT/proxy or a port "
                           "(without one, rerun's default rerun+http://127.0.0.1:9876/proxy); give the path "
                           "before it, or write --connect=URL")
    r.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    r.add_argument("--figure-format", default="png", metavar="FORMATS",
                   help="the figures' formats, comma-separated from png, pdf, svg (default: png)")
    r.add_argument("--figure-style", default="full", metavar="STYLE",
                   help="full (default: a title naming the run above every figure) or paper (no title, "
                        "sized for a journal column)")
    v = r.add_argument_group("video (MuJoCo plant; docs: Video)")
    v.add_argument("--video", action="store_true",
                   help="render the MuJoCo scene offscreen after the run: run.mp4 (H.264), and the video in run.rrd")
    v.add_argument("--video-views", default=None, metavar="VIEWS",
                   help="tracking (the MJCF's camera following the robot, default), top (above the paths), "
                        "or tracking,top side by side")
    v.add_argument("--video-fps", type=count(1, "frames per second", maximum=60), default=None, metavar="N",
                   help="frames per second of simulated time (25)")
    v.add_argument("--video-size", default=None, metavar="WxH", help="pixels of each view (640x360)")
    s = sub.add_parser("sweep", help="run a study grid (a TOML file) in parallel: a run directory per run, "
                                     "and results.csv")
    s.add_argument("grid", type=Path, help="a TOML file of RunSpec fields with a [grid] table of lists "
                                           "(dwmr/runs/config.py; docs: Experiments from files)")
    arguments.out(s, None, help="study folder (default: runs/GRID); runs go to OUT/runs")
    arguments.workers(s)
    s.add_argument("--no-rrd", action="store_true", help="do not write run.rrd")
    s.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    arguments.force(s)
    arguments.ensemble(s, 1, help="run every grid point as N members of its round-off ensemble (column member; "
                                  "default 1: one run a point; the studies and dwmr run use 5)")
    sub.add_parser("versions", help="dwmr's, Python's and every dependency's version, and which differ from the "
                                    "lock (dwmr/constraints.txt) the documented figures were produced with")
    for name, what in PASSTHROUGH.items():
        sub.add_parser(name, help=f"{what[1]} ({name} --help)", add_help=False)
    return p


def video_options(args: argparse.Namespace):
    """The VideoOptions of --video (None without it; a --video-* option without it is an error)."""
    given = {k: getattr(args, f"video_{k}") for k in ("fps", "size", "views")}
    if not args.video:
        extra = [f"--video-{k}" for k, v in given.items() if v is not None]
        if extra:
            raise ValueError(f"{extra[0]} is given without --video")
        return None
    from dwmr.views.video import VideoOptions

    return VideoOptions.parse(**given)


class Interrupted(BaseException):
    """Ctrl-C or SIGTERM: the run stops, cleans its temporary and exits 128 + the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum, frame) -> None:
    raise Interrupted(signum)


def run_grid(args: argparse.Namespace) -> int:
    """`dwmr sweep`: every run of the grid (finished ones are not recomputed), then results.csv."""
    from dwmr.runs.config import read_grid
    from dwmr.runs.sweep import run_study, write_table

    out = args.out or Path("runs") / args.grid.stem
    try:
        specs = read_grid(args.grid)
    except ValueError as exc:
        print(f"dwmr: error: {exc}", file=sys.stderr)
        return 2
    return run_study("dwmr sweep", out, specs, [{} for _ in specs],
                     lambda rows, name: write_table(rows, name("results.csv")), ensemble=args.ensemble,
                     workers=args.workers,
                     rrd=not args.no_rrd, figures=not args.no_figures, progress=sys.stderr.isatty(),
                     force=args.force)


def main(argv: list[str] | None = None) -> int:
    handlers = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _main(argv)
    except Interrupted as stop:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # a second Ctrl-C ends at once
        what = "Ctrl-C" if stop.signum == signal.SIGINT else signal.Signals(stop.signum).name
        print(f"dwmr: interrupted by {what}; this run was not written, and --out is as it was", file=sys.stderr)
        return 128 + stop.signum
    except BrokenPipeError:  # `dwmr run ... | head`: the run is written, its summary has nowhere to go
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # the disk failed the writing (full, read-only, gone): the claim was undone
        from dwmr.runs.folders import os_error

        print(f"dwmr: error: {os_error(exc)}; this run was not written, and --out is as it was", file=sys.stderr)
        return 1
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args, rest = parser().parse_known_args(argv)
    if args.command in PASSTHROUGH:  # benchmarks parse their own options
        return importlib.import_module(PASSTHROUGH[args.command][0]).main(rest)
    if rest:
        parser().error(f"unrecognized arguments: {' '.join(rest)}")
    if args.command == "sweep":
        return run_grid(args)
    if args.command == "versions":
        from dwmr.versions import report

        print(report())
        return 0
    from dwmr.runs.config import spec_from_arguments  # a run's machinery: not for --help
    from dwmr.runs.spec import execute, summary

    try:
        from dwmr.views.figure_options import parse_formats, parse_style

        formats = parse_formats(args.figure_format)
        parse_style(args.figure_style)
        spec = spec_from_arguments(args)
        if args.connect is not None:
            from dwmr.views.recording import grpc_url

            grpc_url(args.connect)  # a malformed URL is refused before the run
        metrics = execute(spec, args.out, rrd=not args.no_rrd, figures=False if args.no_figures else formats,
                          progress=sys.stderr.isatty(), video=video_options(args), spawn=args.spawn,
                          connect=args.connect, ensemble=args.ensemble, figure_style=args.figure_style)
    except ValueError as exc:
        print(f"dwmr: error: {exc}", file=sys.stderr)
        return 2
    print(summary(metrics, metrics.run_dir))
    if metrics.live_failure:  # the run and its directory are complete; what was asked to watch it is not
        print(f"dwmr: error: {'--spawn' if args.spawn else '--connect'}: the live stream broke "
              f"({metrics.live_failure}); the run directory is complete: {metrics.run_dir}", file=sys.stderr)
        return 1
    return 1 if metrics.get("failure") else 0


if __name__ == "__main__":
    sys.exit(main())
