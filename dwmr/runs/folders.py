"""Folders written as one transaction: dwmr replaces or deletes only folders it can prove it wrote.

A folder dwmr writes carries a marker, `.dwmr-run.json`, written last: the format and its
version, `complete`, its writer, and the name, size and sha256 of every file it holds; a folder
is one dwmr wrote only if its marker says so, it holds nothing the marker does not list, and
every entry is a plain file, not a folder or a link (`is_run_dir`). A marker is data from disk:
names in it are trusted only as plain names inside its own folder.

- A folder is written into a hidden temporary beside its target, `.dwmr-w-HASH`, whose marker
  (complete = false) names the writing process; that temporary is the claim on the target
  (`claim`): a second writer of the same target while the first is alive is refused with one
  line. A temporary whose writer is dead (killed, SIGKILL, power cut; `owner_alive`) is removed
  by the next writer into that folder (`remove_abandoned`), and so is one cut short before its
  marker, if it holds nothing else. Only names of dwmr's exact pattern (`.dwmr-w-` and 16 hex
  digits, `.dwmr-old-`, 16 hex digits and a pid) whose marker names the target they hash from are
  considered; a hidden folder of any other name is never touched.
- The finished folder replaces the target by rename-aside then rename-in, under a lock on the
  parent folder (`parent_lock`), with Ctrl-C and SIGTERM held off between the two renames
  (`safe_replace`).

Markers and the other files are strict JSON (`dumps`): a value that is not finite is `null`.
"""
from __future__ import annotations

import contextlib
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

MARKER = ".dwmr-run.json"
FORMAT = "dwmr-run"
FORMAT_VERSION = 2  # 2: every file's sha256 beside its size; 1: sizes only (still recognised)
TEMP_PREFIX = ".dwmr-w-"  # a run being written (its claim on the target)
ASIDE_PREFIX = ".dwmr-old-"  # a replaced run, between the two renames of safe_replace
_TEMP = re.compile(re.escape(TEMP_PREFIX) + r"[0-9a-f]{16}")
_ASIDE = re.compile(re.escape(ASIDE_PREFIX) + r"([0-9a-f]{16})-([1-9][0-9]{0,9})")

# ---------------------------------------------------------------- strict JSON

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


def os_error(exc: OSError) -> str:
    """A filesystem error in one line: what failed, where (`No space left on device: r/run.rrd`)."""
    where = f": {exc.filename}" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"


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
    """A real folder (not a link) whose marker says dwmr wrote it, that holds nothing else, and
    whose every entry is a plain file (not a folder or a link): a folder dwmr may replace.
    Whether its files are still as written is `file_changes`' question (a sweep's reuse)."""
    return not run_dir_problem(folder)


def run_dir_problem(folder: Path) -> str:
    """"" for a run directory (is_run_dir); else why it is not one, in a few words."""
    folder = Path(folder)
    if folder.is_symlink() or not folder.is_dir():
        return "not a folder"
    marker = read_marker(folder)
    if marker is None:
        return f"no {MARKER} marker"
    try:
        entries = list(folder.iterdir())
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    for p in entries:
        if p.name != MARKER and p.name not in marker["files"]:
            return f"holds {p.name}, which dwmr did not write"
        if p.is_symlink() or not p.is_file():
            return f"{p.name} is not a plain file"
    return ""


def file_record(path: Path) -> dict:
    """What a marker lists of a file: its size and sha256."""
    with open(path, "rb") as fh:
        return {"size": os.fstat(fh.fileno()).st_size, "sha256": hashlib.file_digest(fh, "sha256").hexdigest()}


def file_changes(folder: Path, files: dict) -> str:
    """"" if every file of `files` (a marker's: name -> {size, sha256}; a size alone in a
    version-1 marker) is in `folder` with that size and content; else the first that is not and
    why, e.g. "signals.csv changed"."""
    for name, listed in files.items():
        path = folder / name
        size = listed.get("size") if isinstance(listed, dict) else listed
        try:
            if path.is_symlink() or not path.is_file():
                return f"{name} missing"
            if path.stat().st_size != size:
                return f"{name} truncated or changed"
            if isinstance(listed, dict) and file_record(path)["sha256"] != listed.get("sha256"):
                return f"{name} changed"
        except OSError:
            return f"{name} unreadable"
    return ""


# ---------------------------------------------------------------- writing: claim, replace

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

    Only a folder of dwmr's exact name pattern is considered, and only if its marker names the
    target its name hashes from (an aside: and its writer's pid). A temporary without a marker
    is a claim cut short between its mkdir and its marker (SIGKILL, or a signal taken by another
    thread of the writer): `claim` makes both under the same lock, so under that lock its writer
    is dead. It is removed only if it holds nothing but the marker's partial file: then nothing
    in it can be anyone else's."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for p in entries:
        temp, aside = _TEMP.fullmatch(p.name), _ASIDE.fullmatch(p.name)
        if not ((temp or aside) and p.is_dir() and not p.is_symlink()):
            continue
        marker = read_marker(p)
        if marker is None:
            if temp and _cut_short(p):
                shutil.rmtree(p)
                removed.append(p)
            continue
        name = marker.get("name")
        prefix = TEMP_PREFIX if temp else ASIDE_PREFIX
        if not (isinstance(name, str) and name == Path(name).name and name not in ("", ".", "..")
                and p.name.startswith(_temp_name(Path(name), prefix))):
            continue  # a copy, or a marker that does not belong to this name: not dwmr's to touch
        if aside and (marker.get("writer") or {}).get("pid") != int(aside.group(2)):
            continue
        if owner_alive(marker):
            continue
        if aside:  # a finished run: put it back if its place is empty, else remove it if it is whole
            if not is_run_dir(p):
                continue
            target = p.parent / name
            if not target.exists() and not target.is_symlink():
                os.rename(p, target)
                continue
        shutil.rmtree(p)
        removed.append(p)
    return removed


def _cut_short(p: Path) -> bool:
    """Whether the folder holds nothing, or only the partial marker `write_marker` writes first."""
    part = p / (MARKER + ".part")
    try:
        return {e.name for e in p.iterdir()} <= {part.name} and (not part.exists() or
                                                               (part.is_file() and not part.is_symlink()))
    except OSError:
        return False


def write_marker(folder: Path, marker: dict) -> None:
    """Write the marker whole or not at all (a full disk leaves no partial file behind)."""
    part = folder / (MARKER + ".part")
    try:
        part.write_text(dumps(marker))
        os.replace(part, folder / MARKER)
    finally:
        with contextlib.suppress(FileNotFoundError):
            part.unlink()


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
        with signals_held():  # Ctrl-C waits until the claim is whole (then undoes it below)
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
                write_marker(tmp, {"format": FORMAT, "version": FORMAT_VERSION, "complete": False,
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


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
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
    with parent_lock(parent), signals_held():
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
        try:
            os.rename(tmp, out)  # replaces an empty folder atomically
        except OSError:
            if replaced:  # the old run goes back: --out is as it was
                os.rename(aside, out)
            raise
    if replaced:
        shutil.rmtree(aside, ignore_errors=True)


def _write_marker_writer(run: Path) -> None:
    """Rewrite a run's marker with this process as its writer, before it is set aside."""
    marker = read_marker(run)
    marker["writer"] = owner()
    marker["name"] = run.name
    write_marker(run, marker)
