"""`dwmr calibrate`: UMBmark on the simulated prototype, as a lab calibrates its odometry.

The robot drives the UMBmark square (test tracks `umbmark_ccw`, `umbmark_cw`: `side` m, both
directions, `runs` times each, one encoder-noise seed per run when the faults have a random side)
and a straight line of the same length, on the MuJoCo plant with the given faults, under its own
odometry. At the end of each run the lab measures on the floor where the robot really is: the
end-point error is the true position minus the odometry's (the last sample, robot at rest).
`dwmr.model.calibration.fit` turns the errors into the effective right and left radii and separation;
the robot then drives again with the fitted odometry and the remaining error is fitted, until the
update is below `tol` (relative) or after `rounds` rounds. The last round's runs, with the final
values, give the "after" errors of the report. Then the drive is identified from setpoint step
tests on the same robot with the fitted odometry (dwmr.studies.drive_steps, dwmr.model.drive): the
calibration file's `drive` table, which a drive-aware controller (`exact_drive`) reads.

Every run is a run directory under OUT/runs (the sweep runner: parallel, resumable; Ctrl-C keeps
the finished runs and the same command resumes); OUT (a study folder: new, empty or an earlier
calibration's) gets `calibration.toml` (for `dwmr run --calibration`), `report.json` and
`report.md`.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dwmr.studies import arguments
from dwmr.validation import Parser, count, number_in
from dwmr.model.calibration import Manoeuvre, OdometryParams, fit, write_calibration
from dwmr.runs.options import option

SQUARES = ("umbmark_ccw", "umbmark_cw")
LINE = "line"


class RunFailed(RuntimeError):
    """A run of a round failed (its run directory says at which sample): no fit can use it."""


@dataclass(frozen=True)
class Round:
    """One round of runs with the odometry `used`: the measured errors and the fit they give."""

    used: OdometryParams
    errors: dict  # path -> list of (dx, dy) per run, m
    fitted: OdometryParams


def specs(odometry: OdometryParams, faults: dict, side: float, runs: int, T: float, controller: str) -> list:
    """The RunSpecs of one round: each square `runs` times (seeds 0 .. runs - 1 when the faults
    are random), then the straight line once per seed."""
    from dwmr.runs.spec import RunSpec

    random = any(faults.get(k, 0) for k in ("encoder_noise_counts", "missed_count_prob"))
    seeds = range(runs) if random else [faults.get("seed", 0)]
    out = []
    for path in (*SQUARES, LINE):
        for seed in seeds:
            f = {**faults, "seed": seed} if random else dict(faults)
            out.append(RunSpec(path=path, path_options={"side": side} if path != LINE else {"length": side},
                               plant="mujoco", controller=controller, T=T,
                               plant_options={"faults": f}, calibration=odometry.as_dict()))
    return out


def end_errors(run_dirs: list[Path]) -> list[np.ndarray]:
    """(dx, dy): true minus odometry position at each run's last sample (signals.csv)."""
    import csv

    out = []
    for d in run_dirs:
        with open(d / "signals.csv", newline="") as fh:
            *_, last = csv.DictReader(fh)
        out.append(np.array([float(last["x1_true"]) - float(last["x1"]), float(last["x2_true"]) - float(last["x2"])]))
    return out


def drive(robots: list[tuple[OdometryParams, dict]], side: float, runs: int, T: float, controller: str,
          root: Path, workers: int | None, progress: bool) -> list[tuple[list[Manoeuvre], dict]]:
    """One round for every robot (odometry used, faults) in one sweep: per robot its manoeuvres with
    their measured errors, and the errors by path."""
    from dwmr.runs.registry import PATHS
    from dwmr.runs.sweep import run_id, sweep

    per_robot = [specs(odometry, faults, side, runs, T, controller) for odometry, faults in robots]
    rows = sweep([s for group in per_robot for s in group], root, workers=workers, progress=progress)
    failed = [r for r in rows if r["failure"]]
    if failed:
        raise RunFailed(f"calibration run {failed[0]['run']} failed: {failed[0]['failure']}")
    out = []
    for group in per_robot:
        manoeuvres, by_path = [], {}
        for spec, e in zip(group, end_errors([root / run_id(s) for s in group])):
            ref = PATHS.create(spec.path, spec.T, spec.path_options)
            manoeuvres.append(Manoeuvre(ref.inputs, ref.T, ref.poses[0], e))
            by_path.setdefault(spec.path, []).append(e.tolist())
        out.append((manoeuvres, by_path))
    return out


def calibrate(robots: list[dict], out: Path, side: float = 4.0, runs: int = 3, T: float = 0.5,
              controller: str = "kanayama", rounds: int = 4, tol: float = 1e-5, workers: int | None = None,
              progress: bool = False) -> list[list[Round]]:
    """Rounds of UMBmark runs and fits, for each robot (its faults) until its relative update is
    below `tol`; see the module docstring. Returns every robot's rounds; the last one's `fitted`
    is its calibration. The robots still calibrating share each round's sweep."""
    from dwmr.plants.prototype.inner_loop import InnerLoopParams

    lp = InnerLoopParams()
    nominal = OdometryParams.nominal(lp.wheel_radius, lp.half_axle)
    history: list[list[Round]] = [[] for _ in robots]
    active = list(range(len(robots)))
    used = {i: nominal for i in active}
    for _ in range(rounds):
        results = drive([(used[i], robots[i]) for i in active], side, runs, T, controller, Path(out) / "runs",
                        workers, progress)
        still = []
        for i, (manoeuvres, errors) in zip(active, results):
            fitted = fit(manoeuvres, used[i])
            history[i].append(Round(used[i], errors, fitted))
            if np.max(np.abs(fitted.as_array() / used[i].as_array() - 1)) >= tol:
                used[i] = fitted
                still.append(i)
        active = still
        if not active:
            break
    return history


def simulated_truth(faults: dict) -> OdometryParams:
    """The simulated robot's geometric radii and separation (ModelParams scaled by the faults);
    the effective rolling radius is smaller by about half the contact penetration."""
    from dwmr.plants.prototype.faults import Faults
    from dwmr.plants.prototype.model import ModelParams

    p = Faults(**faults).model_params(ModelParams())
    r_r = p.wheel_radius_right if p.wheel_radius_right is not None else p.wheel_radius
    r_l = p.wheel_radius_left if p.wheel_radius_left is not None else p.wheel_radius
    return OdometryParams(r_r, r_l, p.wheel_separation)


def report(history: list[Round], faults: dict, settings: dict) -> dict:
    nominal, final = history[0].used, history[-1].fitted
    truth = simulated_truth(faults)

    def worst(errors: dict) -> dict:
        return {path: max(float(np.hypot(*e)) for e in es) for path, es in errors.items()}

    return {
        "settings": settings,
        "faults": faults,
        "rounds": len(history),
        "converged": bool(np.max(np.abs(final.as_array() / history[-1].used.as_array() - 1)) < settings["tol"]),
        "nominal": asdict(nominal),
        "fitted": asdict(final),
        "simulated_geometric": asdict(truth),
        "fitted_vs_geometric": {k: getattr(final, k) / getattr(truth, k) - 1 for k in asdict(final)},
        "end_error_before_m": history[0].errors,
        "end_error_after_m": history[-1].errors,
        "max_end_error_before_m": worst(history[0].errors),
        "max_end_error_after_m": worst(history[-1].errors),
    }


def drive_report(fitted, measured) -> dict:
    """The identified drive, its standard errors, and each step test's net lags, measured and predicted."""
    from dwmr.studies.drive_steps import lag_ms

    steps = []
    for m in measured:
        lag, predicted = lag_ms(fitted.params, m)
        steps.append({"from": list(m.base), "to": list(m.step), "saturated_fraction": m.saturated,
                      "net_lag_ms": [None if x != x else x for x in lag],
                      "predicted_lag_ms": [None if x != x else x for x in predicted]})
    return {"params": fitted.params.as_dict(), "sigma": fitted.sigma, "rms_lag_residual_s": fitted.rms,
            "steps": steps}


def markdown(rep: dict) -> str:
    lines = ["# Odometry calibration (UMBmark)", "",
             f"Faults: {json.dumps(rep['faults'], sort_keys=True)}; {rep['rounds']} rounds "
             f"({'converged' if rep['converged'] else 'NOT converged'}).", "",
             "| value | nominal | fitted | simulated (geometric) | fitted / geometric - 1 |", "|---|---|---|---|---|"]
    for k in rep["fitted"]:
        lines.append(f"| {k} | {rep['nominal'][k]:.7g} m | {rep['fitted'][k]:.7g} m | "
                     f"{rep['simulated_geometric'][k]:.7g} m | {100 * rep['fitted_vs_geometric'][k]:+.4f} % |")
    lines += ["", "| manoeuvre | max end-point error before | after |", "|---|---|---|"]
    for path, before in rep["max_end_error_before_m"].items():
        lines.append(f"| {path} | {1000 * before:.3g} mm | {1000 * rep['max_end_error_after_m'][path]:.3g} mm |")
    drive = rep.get("drive")
    if drive:
        lines += ["", "## Drive (setpoint step tests)", "",
                  "| field | identified | 1-sigma |", "|---|---|---|"]
        lines += [f"| {k} | {v:.6g} | {drive['sigma'][k]:.2g} |" for k, v in drive["params"].items()]
        lines += ["", f"rms residual {1e3 * drive['rms_lag_residual_s']:.3g} ms of the step (travel over step size).", "",
                  "| step (u1, u2) | at the voltage limit | net lag right, left: measured | predicted |",
                  "|---|---|---|---|"]

        def ms(xs):
            return ", ".join("-" if x is None else f"{x:.1f}" for x in xs) + " ms"

        for st in drive["steps"]:
            lines.append(f"| {tuple(st['from'])} -> {tuple(st['to'])} | {100 * st['saturated_fraction']:.1f} % | "
                         f"{ms(st['net_lag_ms'])} | {ms(st['predicted_lag_ms'])} |")
    return "\n".join(lines) + "\n"


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="dwmr calibrate", description=__doc__.splitlines()[0])
    p.add_argument("--fault", type=option("a field of dwmr.plants.prototype.faults.Faults"), action="append",
                   default=[], metavar="NAME=VALUE", help="a fault of the simulated robot, repeatable (as dwmr run's)")
    arguments.out(p, Path("runs/calibration"), help="output folder (runs/calibration)")
    p.add_argument("--side", type=number_in(0.5, 20.0, "the square's side, m"), default=4.0,
                   help="UMBmark square side and straight-line length, m (4)")
    p.add_argument("--runs", type=count(1, "runs per direction", maximum=50), default=3,
                   help="runs per direction, one encoder seed each, when the faults are random (3)")
    p.add_argument("--rounds", type=count(1, "calibration rounds", maximum=10), default=4,
                   help="at most this many rounds (4)")
    p.add_argument("--T", type=number_in(0.001, 2.0, "sampling period, s"), default=0.5,
                   help="sampling period, s (0.5)")
    p.add_argument("--controller", default="kanayama", help="the tracker that drives the runs (kanayama)")
    arguments.workers(p, what="worker processes", help="worker processes (all cores)")
    return p


def main(argv: list[str] | None = None) -> int:
    from dwmr.runs.sweep import Interrupted, study_folder

    args = parser().parse_args(argv)
    names = [k for k, _ in args.fault]
    if len(set(names)) < len(names):
        parser().error(f"argument --fault: {next(k for k in names if names.count(k) > 1)} is given twice")
    faults = dict(args.fault)
    tol = 1e-5
    try:
        from dwmr.plants.prototype.faults import Faults

        from dwmr.runs.spec import check_parts

        Faults.from_dict(faults)  # one-line errors before anything runs, or is created
        built: set = set()
        for spec in specs(OdometryParams.nominal(0.065, 0.144), faults, args.side, args.runs, args.T, args.controller):
            check_parts(spec, built)
        out = study_folder(args.out, "dwmr calibrate")  # new, empty, or an earlier calibration's: resumed
        [history] = calibrate([faults], out, args.side, args.runs, args.T, args.controller, args.rounds, tol,
                              args.workers, progress=sys.stderr.isatty())
        from dwmr.studies.drive_steps import identify

        drive, measured = identify(faults, history[-1].fitted.inner_loop_options())
    except ValueError as exc:
        print(f"dwmr calibrate: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"dwmr calibrate: {exc}; its run directory is kept under {args.out / 'runs'}", file=sys.stderr)
        return 1
    except Interrupted as stop:
        print(f"dwmr calibrate: {stop}, in {args.out / 'runs'}; run the same command again to resume",
              file=sys.stderr)
        return 128 + stop.signum
    settings = {"side_m": args.side, "runs": args.runs, "T": args.T, "controller": args.controller, "tol": tol}
    rep = report(history, faults, settings)
    rep["drive"] = drive_report(drive, measured)
    write_calibration(out / "calibration.toml", history[-1].fitted, drive=drive.params)
    (out / "report.json").write_text(json.dumps(rep, indent=2, allow_nan=False) + "\n")
    (out / "report.md").write_text(markdown(rep))
    print(markdown(rep))
    print(f"Calibration: {out / 'calibration.toml'} (use: dwmr run PATH --calibration {out / 'calibration.toml'})")
    return 0
