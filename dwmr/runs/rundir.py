"""The run directory: `metrics.json`, `signals.csv`, `run.rrd` and the figures of one run.

The file and key names are a contract that studies and users rely on. dwmr replaces or deletes
only folders it can prove it wrote:

- A run directory carries a marker, `.dwmr-run.json`, written last: the format and its version,
  the hash of the spec, the fingerprint of the code that ran it (and the sha256 of a user's own
  source files), `complete`, and the name and size of every file it holds. A folder is a run directory only if its marker says so and it
  holds nothing the marker does not list (`is_run_dir`). `--out` takes a new name, an empty
  folder or a run directory; anything else is refused before the run and nothing is touched
  (`check_out`); `.`, `..`, the working folder or one of its parents, the home folder and a
  filesystem root never are.
- A run is written into a hidden temporary folder beside its target, `.dwmr-w-HASH`, whose marker
  (complete = false) names the writing process; that folder is the claim on the target: a second
  writer of the same target while the first is alive is refused with one line. A temporary whose
  writer is dead (killed, SIGKILL, power cut) is removed by the next writer into that folder
  (`remove_abandoned`), and so is one cut short before its marker, if it holds nothing else;
  nothing else is ever removed.
- The finished folder replaces the target by rename-aside then rename-in, under a lock on the
  parent folder, with Ctrl-C and SIGTERM held off between the two renames (`safe_replace`).

metrics.json is strict JSON: a value that is not finite (an infinite integral band, a metric of
an empty run) is written as `null`.
"""
from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import json
import math
import os
import re
import shutil
import signal
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dwmr.runs.ensemble import ROUNDOFF, figures as figures_spread
from dwmr.logs.metrics import FIGURES, compute_metrics
from dwmr.versions import installed
from dwmr.logs.runlog import RunLog

MARKER = ".dwmr-run.json"
FORMAT = "dwmr-run"
FORMAT_VERSION = 1
TEMP_PREFIX = ".dwmr-w-"  # a run being written (its claim on the target)
ASIDE_PREFIX = ".dwmr-old-"  # a replaced run, between the two renames of safe_replace


# ---------------------------------------------------------------- strict JSON, spec hash, code

def plain_json(obj):
    """`obj` as strict-JSON data: numpy scalars and arrays, tuples and paths made plain, and every
    non-finite float (inf, nan) made None (written `null`)."""
    if isinstance(obj, dict):
        return {str(k): plain_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain_json(obj.tolist())
    if isinstance(obj, np.generic):
        return plain_json(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def dumps(obj) -> str:
    """Strict JSON (no NaN or Infinity tokens, which most parsers reject), indented."""
    return json.dumps(plain_json(obj), indent=2, allow_nan=False) + "\n"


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
    import dwmr

    return f"{installed('dwmr')}+{source_hash(Path(dwmr.__file__).resolve().parent)}"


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


# ---------------------------------------------------------------- what a run directory is

def read_marker(folder: Path) -> dict | None:
    """The folder's dwmr marker, or None if it has none that parses as one."""
    try:
        marker = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not (isinstance(marker, dict) and marker.get("format") == FORMAT and isinstance(marker.get("files"), dict)):
        return None
    return marker


def is_run_dir(folder: Path) -> bool:
    """A real folder (not a link) whose marker says dwmr wrote it and that holds nothing else."""
    folder = Path(folder)
    if folder.is_symlink() or not folder.is_dir():
        return False
    marker = read_marker(folder)
    if marker is None:
        return False
    try:
        names = {p.name for p in folder.iterdir()}
    except OSError:
        return False
    return names <= set(marker["files"]) | {MARKER}


def verify_run(folder: Path, spec_config: dict | None = None, sources: dict | None = None) -> tuple[dict | None, str]:
    """(metrics, "") for a finished run whose marker is complete, whose files are all there with
    the sizes written, whose spec and user source files (if given: RunSpec.user_sources) and code
    fingerprint match, and whose metrics.json parses; else (None, why not), e.g. "code changed",
    "metrics.json truncated or changed"."""
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        return None, "not run yet"
    if not is_run_dir(folder):
        return None, "not a dwmr run directory"
    marker = read_marker(folder)
    if marker.get("complete") is not True or marker.get("version") != FORMAT_VERSION:
        return None, "incomplete"
    if spec_config is not None and marker.get("spec") != spec_hash(spec_config):
        return None, "spec differs"
    if marker.get("code") != code_fingerprint():
        return None, "code changed"
    if sources is not None and (marker.get("sources") or {}) != sources:
        return None, "a user source file changed"
    for name, size in marker["files"].items():
        try:
            actual = (folder / name).stat().st_size
        except OSError:
            return None, f"{name} missing"
        if actual != size:
            return None, f"{name} truncated or changed"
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
        try:
            empty = not any(full.iterdir())
        except OSError as exc:
            raise ValueError(f"{what} {shown}: cannot be read ({exc.strerror})") from None
        if not (empty or is_run_dir(full)):
            raise ValueError(f"{what} {shown}: a folder that is not a dwmr run directory (no {MARKER} marker, "
                             f"or files dwmr did not write); name a new folder")
    base = _existing_ancestor(full.parent)
    if not base.is_dir():
        raise ValueError(f"{what} {shown}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {shown}: cannot create a folder in {base} (permission denied)")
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


# ---------------------------------------------------------------- writing: claim, finish, replace

@dataclass
class Claim:
    """A run being written: `tmp` (the hidden temporary) will become `out`."""

    out: Path
    tmp: Path
    new: bool  # out is a fresh folder made for this run (default names): it must not be replaced
    made: list[Path]  # parent folders this claim created, removed again if the run is abandoned


def _temp_name(out: Path, prefix: str) -> str:
    """A fixed-length hidden name from the target's: any name the filesystem accepts fits."""
    return prefix + hashlib.sha256(out.name.encode()).hexdigest()[:16]


@contextlib.contextmanager
def parent_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on a folder (flock on its descriptor) for the short steps where writers
    into it must not interleave: claiming a name, replacing a run, removing an abandoned one."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, rename semantics still protect a finished run
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a filesystem without flock
            pass
        yield
    finally:
        os.close(fd)


def _process_start(pid: int) -> str | None:
    """The process's start time (Linux), which tells a live writer from a reused pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat[stat.rindex(")") + 2:].split()[19]
    except (OSError, ValueError, IndexError):
        return None


def owner() -> dict:
    return {"pid": os.getpid(), "start": _process_start(os.getpid()), "host": socket.gethostname()}


def owner_alive(marker: dict) -> bool:
    """True unless the marker's writer is provably gone (same host, no such process, or a
    different process now holding its pid)."""
    who = marker.get("writer") or {}
    pid = who.get("pid")
    if who.get("host") != socket.gethostname() or not isinstance(pid, int) or pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    start = who.get("start")
    return start is None or _process_start(pid) in (None, start)


def remove_abandoned(folder: Path) -> list[Path]:
    """Remove the temporaries in `folder` that dwmr wrote and whose writer is dead; put back a run
    set aside by a replacement that was killed between its two renames. Returns what it removed.
    Call with parent_lock(folder) held.

    A temporary without a marker is a claim cut short between its mkdir and its marker (SIGKILL,
    or a signal taken by another thread of the writer): `claim` makes both under the same lock,
    so under that lock its writer is dead. It is removed only if it holds nothing but the marker's
    partial file: then nothing in it can be anyone else's."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for p in entries:
        if not (p.name.startswith((TEMP_PREFIX, ASIDE_PREFIX)) and p.is_dir() and not p.is_symlink()):
            continue
        marker = read_marker(p)
        if marker is None:
            if p.name.startswith(TEMP_PREFIX) and _cut_short(p):
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
            continue
        if owner_alive(marker):
            continue
        if p.name.startswith(ASIDE_PREFIX):  # a finished run: put it back if its place is empty
            target = p.parent / str(marker.get("name", ""))
            if marker.get("name") and not target.exists() and not target.is_symlink():
                os.rename(p, target)
                continue
            if not is_run_dir(p):
                continue
        shutil.rmtree(p, ignore_errors=True)
        removed.append(p)
    return removed


def _cut_short(p: Path) -> bool:
    """Whether the folder holds nothing, or only the partial marker `_write_marker` writes first."""
    try:
        return {e.name for e in p.iterdir()} <= {MARKER + ".part"} and not (p / (MARKER + ".part")).is_symlink()
    except OSError:
        return False


def _write_marker(folder: Path, marker: dict) -> None:
    part = folder / (MARKER + ".part")
    part.write_text(dumps(marker))
    os.replace(part, folder / MARKER)


@contextlib.contextmanager
def claim(out: Path, new: bool = False) -> Iterator[Claim]:
    """Claim `out` for one run: create its parents and its temporary; on leaving by an exception
    (a failure, Ctrl-C) remove the temporary and what this claim created. `new`: `out` is a
    default name to be made fresh (an exclusive mkdir; -2, -3, ... if it is taken).

    ValueError (one line, naming --out) if another live process is writing `out`, or a folder
    cannot be made there.
    """
    out = Path(out)
    parent = Path(os.path.abspath(out)).parent
    made: list[Path] = []
    tmp, fresh, claimed = None, False, False
    try:
        with _signals_held():  # Ctrl-C waits until the claim is whole (then undoes it below)
            try:
                for p in reversed([parent, *parent.parents]):
                    if not p.exists():
                        os.mkdir(p)  # mode 0777 less the umask, like mkdir(1)
                        made.append(p)
            except OSError as exc:
                raise ValueError(f"--out {out}: cannot create {exc.filename} ({exc.strerror})") from None
            with parent_lock(parent):
                remove_abandoned(parent)
                if new:
                    out, fresh = _make_fresh(out), True
                path = parent / _temp_name(out, TEMP_PREFIX)
                if path.exists():  # a writer alive: remove_abandoned left it
                    who = (read_marker(path) or {}).get("writer", {})
                    raise ValueError(f"--out {out}: another dwmr run (pid {who.get('pid', '?')}) is writing it; "
                                     f"wait for it or name another folder")
                os.mkdir(path)
                tmp = path
                _write_marker(tmp, {"format": FORMAT, "version": FORMAT_VERSION, "complete": False,
                                    "name": out.name, "writer": owner(), "files": {}})
        claimed = True
        yield Claim(out=out, tmp=tmp, new=new, made=made)
    except OSError as exc:
        if claimed:
            raise
        raise ValueError(f"--out {out}: cannot write there ({exc.strerror})") from None
    finally:
        if tmp is None or tmp.exists():  # not finished: an error, Ctrl-C, or a claim left unused
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            if fresh:
                _rmdir_quiet(out)
            _remove_made(made)


def _make_fresh(out: Path) -> Path:
    for i in range(1, 1000):
        candidate = out if i == 1 else out.with_name(f"{out.name}-{i}")
        try:
            os.mkdir(candidate)
            return candidate
        except FileExistsError:
            continue
    raise ValueError(f"--out {out}: a thousand runs of that name already exist")


def _rmdir_quiet(p: Path) -> None:
    with contextlib.suppress(OSError):
        os.rmdir(p)  # only if empty


def _remove_made(made: list[Path]) -> None:
    for p in reversed(made):
        _rmdir_quiet(p)


def finish(c: Claim, spec_config: dict | None, sources: dict | None = None) -> None:
    """Seal the temporary (its marker, complete, listing every file and its size) and put it at
    `c.out` with safe_replace."""
    files = {p.name: p.stat().st_size for p in sorted(c.tmp.iterdir()) if p.name != MARKER}
    _write_marker(c.tmp, {"format": FORMAT, "version": FORMAT_VERSION, "complete": True, "name": c.out.name,
                          "writer": owner(), "spec": spec_hash(spec_config), "code": code_fingerprint(),
                          "sources": sources or {}, "files": files})
    safe_replace(c.out, c.tmp, empty_only=c.new)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM wait until the block is done (main thread, POSIX)."""
    held = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (AttributeError, ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def safe_replace(out: Path, tmp: Path, empty_only: bool = False) -> None:
    """Put the finished folder `tmp` at `out`: out may be absent, an empty folder, or (unless
    `empty_only`) a run directory, which is renamed aside, replaced, then removed. The target is
    checked again under the parent's lock, so a folder that appeared meanwhile is never touched;
    the new run is then kept under a new name and the error says where."""
    out, tmp = Path(out), Path(tmp)
    parent = tmp.parent
    aside = parent / (_temp_name(out, ASIDE_PREFIX) + f"-{os.getpid()}")
    with parent_lock(parent), _signals_held():
        if out.is_symlink() or (out.exists() and not out.is_dir()):
            problem = "became a link or a file"
        elif out.is_dir() and any(out.iterdir()) and (empty_only or not is_run_dir(out)):
            problem = "became a folder that is not a dwmr run directory"
        else:
            problem = ""
        if problem:
            keep = _make_fresh(out.with_name(out.name[:200] + time.strftime("-%Y%m%d-%H%M%S")))
            os.rename(tmp, keep)
            raise ValueError(f"--out {out}: {problem} during the run and was left alone; "
                             f"this run was written to {keep}")
        replaced = out.is_dir() and any(out.iterdir())
        if replaced:
            _write_marker_writer(out)  # the aside names this process: abandoned only if it dies
            os.rename(out, aside)
        os.rename(tmp, out)  # replaces an empty folder atomically
    if replaced:
        shutil.rmtree(aside, ignore_errors=True)


def _write_marker_writer(run: Path) -> None:
    """Rewrite a run's marker with this process as its writer, before it is set aside."""
    marker = read_marker(run)
    marker["writer"] = owner()
    marker["name"] = run.name
    _write_marker(run, marker)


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
                  video=None, ensemble: list[dict] | None = None) -> dict:
    """Write the whole run directory and put it at `out` (a path, checked by check_out, or a
    claim taken before the run); returns the metrics. `figures`: False, True (PNG) or the
    formats to write them in (dwmr.views.figures.FORMATS). `video`: None, or the
    dwmr.views.video.VideoOptions of run.mp4 (then also in run.rrd). `ensemble`: the metrics of the
    other members of this run's round-off ensemble (dwmr.runs.ensemble): ensemble.csv and the
    metrics' `ensemble`."""
    if not isinstance(out, Claim):
        with claim(check_out(out)) as c:
            return write_run_dir(c, log, rrd=rrd, figures=figures, video=video, ensemble=ensemble)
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

        write_figures(tmp, log, ("png",) if figures is True else tuple(figures))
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
