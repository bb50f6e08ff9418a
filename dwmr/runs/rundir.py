"""The run directory: `metrics.json`, `signals.csv`, `run.rrd` and the figures of one run.

The file and key names are a contract that studies and users rely on. A run directory is a
folder written as one transaction (dwmr.runs.folders): its marker, `.dwmr-run.json`, also holds
the hash of the spec, the fingerprint of the code that ran it (and the sha256 of a user's own
source files). `--out` takes a new name, an empty folder or a run directory; anything else is
refused before the run and nothing is touched (`check_out`); `.`, `..`, the working folder or
one of its parents, the home folder and a filesystem root never are. A sweep reuses a finished
run only if its marker is complete and its spec and code match (`verify_run`).

metrics.json is strict JSON: a value that is not finite (an infinite integral band, a metric of
an empty run) is written as `null`.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import json
import os
import re
import time
from pathlib import Path

from dwmr.logs.metrics import FIGURES, compute_metrics
from dwmr.logs.runlog import RunLog
from dwmr.runs.ensemble import ROUNDOFF, figures as figures_spread
from dwmr.runs.folders import FORMAT, FORMAT_VERSION, MARKER, Claim, claim, dumps, file_changes, file_record, \
    owner, plain_json, read_marker, run_dir_problem, safe_replace, write_marker
from dwmr.versions import installed


# ---------------------------------------------------------------- spec hash, code

def spec_hash(spec_config: dict | None) -> str | None:
    """sha256 of a spec's config (RunSpec.as_config()), as the marker and the sweep compare it."""
    if spec_config is None:
        return None
    return hashlib.sha256(json.dumps(plain_json(spec_config), sort_keys=True).encode()).hexdigest()


@functools.cache
def code_fingerprint() -> str:
    """dwmr's version and a hash of every source file of the package (and of the MJCF models
    beside it in a checkout): a sweep reuses a finished run only if this is unchanged. Hashing
    the files, not a git commit, also notices uncommitted edits and works in an installed copy."""
    return f"{installed('dwmr')}+{source_hash(Path(__file__).resolve().parents[1])}"


def source_hash(package: Path) -> str:
    """sha256 (16 hex digits) over the relative names and bytes of every file of `package` and
    of a `models` folder beside it, bytecode caches left out."""
    h = hashlib.sha256()
    models = package.parent / "models"  # a checkout's MJCF (the installed package holds its own)
    for root in (package, *([models] if (models / "dwmr.xml").is_file() else [])):
        for f in sorted(root.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix not in (".pyc", ".pyo"):
                h.update(f"{f.relative_to(root.parent).as_posix()}\0".encode())
                h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()[:16]


# ---------------------------------------------------------------- what a finished run is

def verify_run(folder: Path, spec_config: dict | None = None, sources: dict | None = None) -> tuple[dict | None, str]:
    """(metrics, "") for a finished run whose marker is complete, whose files are all there with
    the sizes and contents written (their sha256), whose spec and user source files (if given: RunSpec.user_sources) and code
    fingerprint match, and whose metrics.json parses; else (None, why not), e.g. "code changed",
    "metrics.json truncated or changed"."""
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        return None, "not run yet"
    problem = run_dir_problem(folder)
    if problem:
        return None, f"not a dwmr run directory ({problem})"
    marker = read_marker(folder)
    if marker.get("complete") is not True or marker.get("version") != FORMAT_VERSION:
        return None, "incomplete"
    if spec_config is not None and marker.get("spec") != spec_hash(spec_config):
        return None, "spec differs"
    if marker.get("code") != code_fingerprint():
        return None, "code changed"
    if sources is not None and (marker.get("sources") or {}) != sources:
        return None, "a user source file changed"
    changed = file_changes(folder, marker["files"])
    if changed:
        return None, changed
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None, "metrics.json unreadable"
    if not (isinstance(metrics, dict) and isinstance(metrics.get("samples"), int)):
        return None, "metrics.json is not a run's metrics"
    return metrics, ""


# ---------------------------------------------------------------- --out: what is accepted

def check_out(out, what: str = "--out") -> Path:
    """`out` as a Path if a run may be written there; ValueError (one line, naming `what`) if not.

    Accepted: a new name (its parents are created later), an empty folder, or a run directory
    (replaced when the new run is complete). Refused: an empty name, `.`, `..`, the working
    folder or any folder above it, the home folder or above it, a filesystem root, a symbolic
    link, a file, a folder holding anything dwmr did not write, a name longer than the
    filesystem's limit, a place where a folder cannot be created. Creates nothing.
    """
    text = os.fspath(out) if isinstance(out, (str, os.PathLike)) else None
    if not text:
        raise ValueError(f"{what}: an empty name; name a new folder or a dwmr run directory")
    out = Path(text)
    shown = text
    full = refuse_protected(text, what)
    name_max = _name_max(full.parent)
    if len(full.name.encode()) > name_max:
        raise ValueError(f"{what} {shown}: the name is {len(full.name.encode())} bytes, "
                         f"longer than the {name_max} this filesystem allows")
    if full.is_symlink():
        raise ValueError(f"{what} {shown}: is a symbolic link; name the folder itself")
    if full.exists():
        if not full.is_dir():
            raise ValueError(f"{what} {shown}: exists and is not a folder")
        if os.path.ismount(full):  # a run replaces its folder by rename, which a mount point refuses
            raise ValueError(f"{what} {shown}: is a mount point; name a folder inside it")
        try:
            empty = not any(full.iterdir())
        except OSError as exc:
            raise ValueError(f"{what} {shown}: cannot be read ({exc.strerror})") from None
        problem = "" if empty else run_dir_problem(full)
        if problem:
            raise ValueError(f"{what} {shown}: a folder that is not a dwmr run directory ({problem}); "
                             f"name a new folder")
    base = _existing_ancestor(full.parent)
    if not base.is_dir():
        raise ValueError(f"{what} {shown}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        why = "a read-only filesystem" if _read_only(base) else "permission denied"
        raise ValueError(f"{what} {shown}: cannot create a folder in {base} ({why})")
    if ".." in out.parts[:-1]:  # `r/../r`: r is renamed aside mid-way, so name the parent without walking r
        out = Path(os.path.realpath(out.parent)) / out.name
    return out


def refuse_protected(out, what: str = "--out") -> Path:
    """The absolute path of `out`; ValueError if it is empty, `.`, `..`, a filesystem root, the
    working folder, the home folder or a folder above either: never a place dwmr writes into."""
    text = os.fspath(out) if isinstance(out, (str, os.PathLike)) else ""
    if not text:
        raise ValueError(f"{what}: an empty name; name a new folder")
    out = Path(text)
    full = Path(os.path.abspath(out))
    resolved = full.resolve()
    if resolved == Path(resolved.anchor):
        raise ValueError(f"{what} {text}: is a filesystem root; name a new folder")
    if out.name in ("", ".", "..") or text.rstrip("/").endswith(("/.", "/..")) or text.rstrip("/") in (".", ".."):
        raise ValueError(f"{what} {text}: names the current or the parent folder; name a new folder")
    protected = {Path.cwd().resolve(), Path.home().resolve()}
    if any(p == resolved or resolved in p.parents for p in protected):
        raise ValueError(f"{what} {text}: is the working folder, the home folder or a folder above them; "
                         f"name a new folder")
    return full


def _read_only(folder: Path) -> bool:
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def _existing_ancestor(p: Path) -> Path:
    while not (p.exists() or p.is_symlink()) and p != p.parent:
        p = p.parent
    return p


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(_existing_ancestor(folder), "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return 255


def default_out(spec_config: dict, root: Path = Path("runs")) -> Path:
    """runs/PATH-PLANT-CONTROLLER-T<T>-<spec hash>-<date-time to the millisecond>: a name of its
    own for every run; `claim(..., new=True)` adds -2, -3, ... if it is taken all the same."""
    from dwmr.runs.registry import label

    parts = [label(str(spec_config.get(k, ""))) for k in ("path", "plant", "controller")]
    stamp = time.strftime("%Y%m%d-%H%M%S") + f".{int(time.time() * 1000) % 1000:03d}"
    name = "-".join([*parts, f"T{spec_config.get('T', 0):g}", spec_hash(spec_config)[:6], stamp])
    return Path(root) / re.sub(r"[^A-Za-z0-9_.+=-]", "_", name)


# ---------------------------------------------------------------- writing: finish

def finish(c: Claim, spec_config: dict | None, sources: dict | None = None) -> None:
    """Seal the temporary (its marker, complete, listing every file, its size and sha256) and put it at
    `c.out` with safe_replace."""
    files = {p.name: file_record(p) for p in sorted(c.tmp.iterdir()) if p.name != MARKER}
    write_marker(c.tmp, {"format": FORMAT, "version": FORMAT_VERSION, "complete": True, "name": c.out.name,
                          "writer": owner(), "spec": spec_hash(spec_config), "code": code_fingerprint(),
                          "sources": sources or {}, "files": files})
    safe_replace(c.out, c.tmp, empty_only=c.new)



# ---------------------------------------------------------------- the files

class Metrics(dict):
    """A run's metrics (as in its metrics.json) and `run_dir`, the folder they were written to."""

    def __init__(self, metrics: dict, run_dir: Path) -> None:
        super().__init__(metrics)
        self.run_dir = Path(run_dir)


def write_signals(path: Path, log: RunLog) -> None:
    """signals.csv: one row per sample, full float precision (repr round-trips)."""
    names = list(log.signals)
    cols = [log.signals[n].tolist() for n in names]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows(zip(*cols))


def write_run_dir(out: Path | Claim, log: RunLog, rrd: bool = True, figures: bool | tuple[str, ...] = True,
                  video=None, ensemble: list[dict] | None = None, figure_style: str = "full") -> dict:
    """Write the whole run directory and put it at `out` (a path, checked by check_out, or a
    claim taken before the run); returns the metrics. `figures`: False, True (PNG) or the
    formats to write them in (dwmr.views.figure_options.FORMATS), in `figure_style` (its STYLES). `video`: None,
    or the dwmr.views.video.VideoOptions of run.mp4 (then also in run.rrd). `ensemble`: the metrics of the
    other members of this run's round-off ensemble (dwmr.runs.ensemble): ensemble.csv and the
    metrics' `ensemble`."""
    if not isinstance(out, Claim):
        with claim(check_out(out)) as c:
            return write_run_dir(c, log, rrd=rrd, figures=figures, video=video, ensemble=ensemble,
                                 figure_style=figure_style)
    tmp = out.tmp
    if log.samples == 0:  # failed in its first sample: nothing to draw, metrics say why
        rrd = figures = False
        video = None
    metrics = compute_metrics(log)  # once, before any writer: run.rrd shows these
    if ensemble:
        members = [metrics, *ensemble]
        metrics["ensemble"] = {"members": len(members), "roundoff": ROUNDOFF,
                               "failures": sum(1 for m in members if m.get("failure")),
                               "figures": figures_spread(members, FIGURES)}
        write_ensemble(tmp / "ensemble.csv", members)
    mp4 = None
    if video is not None:
        from dwmr.views.video import write_video

        mp4 = tmp / "run.mp4"
        metrics["video"] = write_video(mp4, log, video)
    if rrd:
        from dwmr.views.recording import write_rrd  # rerun is imported only when recording

        metrics["rrd_write_s"] = _timed(write_rrd, tmp / "run.rrd", log, metrics, mp4)
    if figures:
        from dwmr.views.figures import write_figures

        write_figures(tmp, log, ("png",) if figures is True else tuple(figures), figure_style)
    write_signals(tmp / "signals.csv", log)
    (tmp / "metrics.json").write_text(dumps(metrics))
    finish(out, log.config.get("spec"), log.config.get("sources"))
    return metrics


def write_ensemble(path: Path, members: list[dict]) -> None:
    """ensemble.csv: a row per member, its initial pose error as run, its figures and failure."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["member", "init_error", *FIGURES, "failure"])
        for m in members:
            w.writerow([m["config"]["spec"]["member"], ",".join(repr(v) for v in m["config"]["init_error"]),
                        *(m.get(k) for k in FIGURES), m.get("failure") or ""])


def _timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0
