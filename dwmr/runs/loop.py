"""The zero-order-hold loop: the one place where controller, plant and reference meet.

At each sample k: read the plant's measured pose, let the controller act, hold (u1, u2) for T.
Row k of the log holds the state the controller used at k, its output, and what happened in the
plant over [kT, (k+1)T) (so the plant also runs the sample after the path's last one, with the
reference at rest). A failure (a singular state, a plant leaving the floor) ends the run with
the rows logged so far and the reason, never an exception in the caller's face. So does whatever
a part's own code raises during the run (a user's controller raising KeyError, or calling
sys.exit, at sample k), and an action that is not one: u1 or u2 not a finite number, a column
value that is neither a number nor a string.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dwmr.controllers.base import Action, ControlFailure, Controller
from dwmr.plants.base import Hold, Plant, PlantFailure
from dwmr.model.references import Reference
from dwmr.logs.runlog import Event, GrowingLog, RunLog
from dwmr.validation import PLAIN_NUMBERS, shown

POSE = ("x1", "x2", "theta0")
REFERENCE = ("x1_d", "x2_d", "theta0_d")
TRUE = ("x1_true", "x2_true", "theta0_true")
# the generic columns of every run (dwmr.controllers.base's schema); the controller's own go after the pose
GENERIC_COLUMNS = ("k", "t", *POSE, *REFERENCE, "u1_d", "u2_d", "u1", "u2", "e1", "e2", "e3", *TRUE)


def run(
    controller: Controller,
    plant: Plant,
    reference: Reference,
    init_error: tuple[float, float, float] = (0.0, 0.0, 0.0),
    config: dict | None = None,
    observe: Callable[[GrowingLog], None] | None = None,
) -> RunLog:
    """Run the closed loop over the reference's samples 0 .. reference.last; return the log.

    The log's config is namespaced: `controller`, `plant` (their describe()), `reference` (path
    name, T, geometry), `init_error`, plus what the caller passes in `config` (RunSpec: `spec`).
    `observe(log)` is called after each sample with the log growing (a progress bar, the live
    Rerun stream): it reads, never writes.
    """
    if not np.isclose(plant.T, reference.T, rtol=1e-12, atol=0):
        raise ValueError(f"plant period T = {plant.T} s differs from the reference's {reference.T} s")
    error = np.asarray(init_error, dtype=float)
    if error.shape != (3,) or not np.all(np.isfinite(error)):
        raise ValueError(f"--init-error must be three finite numbers DX,DY,DTHETA, got {init_error}")
    columns = controller_columns(controller)
    units = controller_units(controller, columns)
    declared = set(columns)
    name = getattr(controller, "name", type(controller).__name__)
    T = reference.T

    def describe() -> dict:
        return {**(config or {}),
                "controller": {"controller": name, **description(controller, f"controller {name}"),
                               "columns": list(columns), **({"units": units} if units else {})},
                "plant": description(plant, f"plant {plant.name}"),
                "reference": {"path": reference.name, "T": T, "samples": reference.last + 1,
                              "geometry": reference.geometry},
                "init_error": error.tolist()}

    wall = time.perf_counter()
    # a run that fails in its first sample still has every generic and declared column
    log = GrowingLog(config=describe(), T=T, columns=(*GENERIC_COLUMNS[:5], *columns, *GENERIC_COLUMNS[5:]),
                     controller_columns=columns, trace_columns=plant.trace_columns, reference=reference)
    try:
        measured, true = calling(f"plant {plant.name}'s reset", plant.reset, reference.poses[0] + error)
        calling(f"controller {name}'s reset", controller.reset, reference, measured)
        for k in range(reference.last + 1):
            action = checked(calling(f"controller {name}", controller.act, k, measured), k, name, declared)
            row, hold = calling(f"plant {plant.name}", step, k, action, columns, plant, reference, measured, true)
            if k == 0 and declared & set(hold.extras):
                raise ValueError(f"controller {name} declares plant column(s) "
                                 f"{sorted(declared & set(hold.extras))}")
            log.rows.append(row)
            log.traces.append(hold.trace)
            _note_events(log.events, log.rows, T)
            measured, true = hold.measured, hold.true
            if observe is not None:
                observe(log)
    except (ControlFailure, PlantFailure, PartRaised) as exc:  # each names the sample: "sample k: why"
        _fail(log, str(exc) if isinstance(exc, ControlFailure) else f"sample {log.samples}: {exc}")
    log.wall_s = time.perf_counter() - wall
    try:
        log.config = describe()  # as the parts describe themselves at the end
    except ValueError as exc:  # ... or as they did at the start, when they no longer can
        if log.failure is None:
            _fail(log, f"after sample {log.samples - 1}: {exc}")
    return log.log()


class PartRaised(RuntimeError):
    """A part's own code raised something other than a ControlFailure or PlantFailure during the
    run: the run fails at that sample (its rows kept), the message names the part and the exception."""


def calling(who: str, fn: Callable, *args: Any) -> Any:
    """fn(*args), code of a run's part (a user's controller or plant): what it raises, SystemExit
    included, becomes a PartRaised naming `who`; a failure, Ctrl-C and SIGTERM pass as they are."""
    try:
        return fn(*args)
    except (ControlFailure, PlantFailure):
        raise
    except (Exception, SystemExit) as exc:  # a controller's sys.exit(0) must not end dwmr with status 0
        raise PartRaised(f"{who} raised {type(exc).__name__}: {exc}") from exc


def checked(action: Any, k: int, name: str, declared: set[str]) -> Action:
    """The controller's action at sample k, or a ControlFailure saying what is wrong with it."""
    if not isinstance(action, Action):
        raise ControlFailure(k, f"controller {name} returned {type(action).__name__} {shown(action)}, "
                                f"not an Action(u1, u2, columns) (dwmr.controllers.base)")
    for which, u in (("u1", action.u1), ("u2", action.u2)):
        if not (_scalar(u) and math.isfinite(float(u))):
            raise ControlFailure(k, f"controller {name} returned {which} = {shown(u)}: it must be a finite number")
    if not isinstance(action.columns, dict) or action.columns.keys() != declared:
        raise ControlFailure(k, f"controller {name} returned columns "
                                f"{sorted(action.columns) if isinstance(action.columns, dict) else shown(action.columns)}, "
                                f"it declares {sorted(declared)}")
    for column, value in action.columns.items():
        if not (isinstance(value, str) or _scalar(value)):
            raise ControlFailure(k, f"controller {name} returned {column} = {shown(value)}: a column's value "
                                    f"must be a number or a string")
    return action


def _scalar(value: Any) -> bool:
    """A real number (Python's or numpy's, not a bool, a string or an array of several)."""
    if type(value) in PLAIN_NUMBERS:
        return True
    if isinstance(value, (bool, np.bool_, str, bytes)) or np.ndim(value) != 0:
        return False
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not np.iscomplexobj(value)


def _fail(log: GrowingLog, reason: str) -> None:
    log.failure = reason
    n = log.samples
    log.events.append(Event(k=n, t=n * log.T, kind="failure", message=reason))


def description(part: Any, who: str) -> dict:
    """part.describe(), a JSON-like dict (ValueError naming `who` if it raises or is not a dict)."""
    try:
        described = part.describe()
    except (Exception, SystemExit) as exc:
        raise ValueError(f"{who}: describe() raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(described, dict):
        raise ValueError(f"{who}: describe() must return a dict of its options, got {shown(described)}")
    return described


def controller_columns(controller: Controller) -> tuple[str, ...]:
    """The controller's declared columns, checked: distinct names, none of them a generic one."""
    try:
        columns = getattr(controller, "columns", None)
    except Exception as exc:  # a user's property
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r}: reading its columns raised "
                         f"{type(exc).__name__}: {exc}") from exc
    if isinstance(columns, str) or not isinstance(columns, (tuple, list)) or \
            not all(isinstance(c, str) and c for c in columns):
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r} must declare `columns`, "
                         f"a tuple of column names (dwmr.controllers.base), got {columns!r}")
    clash = sorted(set(columns) & set(GENERIC_COLUMNS))
    if clash or len(set(columns)) != len(columns):
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r} declares columns {list(columns)}: "
                         f"names must be distinct and not generic ({', '.join(clash) or 'repeated'})")
    return tuple(columns)


def controller_units(controller: Controller, columns: tuple[str, ...]) -> dict[str, str]:
    """The controller's optional `units`, checked: a dict from declared columns to unit strings."""
    units = getattr(controller, "units", None)
    if units is None:
        return {}
    name = getattr(controller, "name", controller)
    if not isinstance(units, dict) or not all(isinstance(u, str) for u in units.values()):
        raise ValueError(f"controller {name!r}: `units` must be a dict of column name -> unit string, got {units!r}")
    unknown = sorted(set(units) - set(columns))
    if unknown:
        raise ValueError(f"controller {name!r}: `units` names columns it does not declare: {', '.join(unknown)}")
    return dict(units)


def step(k: int, action: Action, columns: tuple[str, ...], plant: Plant, reference: Reference,
         measured: np.ndarray, true: np.ndarray) -> tuple[dict, Hold]:
    """Sample k of the loop: hold the action's (u1, u2) for T from the poses (measured, true) at
    kT. Returns the sample's signals.csv row (the state used at k, the action's `columns`, the
    reference, the errors, what the plant did over [kT, (k+1)T)) and the plant's Hold. `run`
    calls it for every sample; so does the Gymnasium environment (dwmr.gym), with its agent's
    action."""
    hold = plant.hold(action.u1, action.u2)
    # the poses as Python floats: the same values, without a numpy scalar per column
    pose, ref = np.asarray(measured, dtype=float).tolist(), reference.poses[k].tolist()
    row = {"k": k, "t": k * reference.T}
    row.update(zip(POSE, pose))
    for col in columns:
        row[col] = action.columns[col]
    row.update(zip(REFERENCE, ref))
    row.update(zip(("u1_d", "u2_d"), reference.inputs[k].tolist()))
    row.update({"u1": action.u1, "u2": action.u2})
    row.update(zip(("e1", "e2", "e3"), (m - r for m, r in zip(pose, ref))))
    row.update(zip(TRUE, np.asarray(true, dtype=float).tolist()))
    row.update(hold.extras)
    return row, hold


def _note_events(events: list[Event], rows: list[dict], T: float) -> None:
    """Commutations (the paper's `law` column changed at this sample) and saturations."""
    row = rows[-1]
    k = row["k"]
    if "law" in row and len(rows) > 1 and row["law"] != rows[-2]["law"]:
        why = f" (dist {row['dist']:.4g} rad/s)" if "dist" in row else ""
        events.append(Event(k, k * T, "commutation", f"{rows[-2]['law']} -> {row['law']}{why}"))
    if row.get("sat", 0.0) > 0.0:
        events.append(Event(k, k * T, "saturation", f"motor voltage saturated {100 * row['sat']:.0f} % of the sample"))
