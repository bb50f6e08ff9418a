"""The sweep runner shared by every study: many RunSpecs, run in parallel, each to its own run directory.

A run's directory is named from its spec (readable prefix + a hash of the whole spec) and is
written atomically (dwmr.runs.rundir). A finished run is reused only if its marker says complete,
its spec and the code that produced it (dwmr.runs.rundir.code_fingerprint) match, and its files are
as written; anything else is recomputed, and the sweep says so in one line (`force` recomputes
everything). A sweep holds a lock on its folder: a second sweep on the same folder is refused
with one line. Only temporaries whose writer is provably dead are removed.

Runs go to worker processes started with `spawn` (MuJoCo state is never shared), or to a Ray
cluster (`backend="ray"`). Workers ignore Ctrl-C and die with the sweep (PR_SET_PDEATHSIG on
Linux, and a watchdog on the parent's pid everywhere). Ctrl-C or SIGTERM cancels what has not
started, stops the workers, keeps every finished run and raises `Interrupted` with the rows of
the finished ones; a second Ctrl-C ends the process at once. A run that fails inside the loop
(singular state, robot off the floor) is a finished run with `failure` set; one that raises is
reported as failed and the sweep goes on.
"""
from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Iterable, Iterator
from dataclasses import replace
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from dwmr.runs import folders, rundir
from dwmr.runs.ensemble import check_members
from dwmr.logs.metrics import FIGURES
from dwmr.plants.prototype.kernel_choice import prefer_compiled
from dwmr.versions import as_text
from dwmr.runs.registry import label
from dwmr.runs.spec import RunSpec, execute

BACKENDS = ("process", "ray")
SWEEP_MARKER = ".dwmr-sweep.json"


class Interrupted(Exception):
    """Ctrl-C or SIGTERM stopped the sweep. `rows`: one per spec, None for a run not finished."""

    def __init__(self, rows: list[dict | None], signum: int) -> None:
        self.rows, self.signum = rows, signum
        done = sum(r is not None for r in rows)
        super().__init__(f"interrupted: {done} of {len(rows)} runs finished and kept")


def run_id(spec: RunSpec) -> str:
    # the user's files (a path file, FILE.py parts) are part of what a run depends on: an edited
    # file is a new run
    key = json.dumps([spec.as_config(), spec.user_sources()], sort_keys=True)
    digest = hashlib.sha1(key.encode()).hexdigest()[:10]
    return f"{label(spec.path)}-{label(spec.plant)}-{label(spec.controller)}-T{spec.T:g}-{digest}"


def flat_row(spec: RunSpec, metrics: dict, run_dir: Path) -> dict:
    """One row of a study's results table: the spec's fields, then the run's figures."""
    row = {"run": run_dir.name, "path": spec.path, "plant": spec.plant, "controller": spec.controller,
           "T": spec.T, "eps": metrics.get("eps", spec.eps), "init_error": ",".join(f"{v:g}" for v in spec.init_error),
           "member": spec.member,
           "plant_options": json.dumps(spec.plant_options, sort_keys=True),
           "controller_options": json.dumps(spec.controller_kwargs(), sort_keys=True),
           "path_options": json.dumps(spec.path_options, sort_keys=True)}
    for key in ("samples", *FIGURES, "wall_s"):
        row[key] = metrics.get(key)
    row["failure"] = metrics.get("failure") or ""
    row["versions"] = as_text(metrics["versions"]) if metrics.get("versions") else ""
    return row


def _run_one(spec: RunSpec, run_dir: Path, rrd: bool, figures: bool) -> dict:
    try:
        metrics = execute(spec, run_dir, rrd=rrd, figures=figures)
    except Exception as exc:  # the study records it and goes on; the message says what happened
        metrics = {"failure": f"{type(exc).__name__}: {exc}"}
    return flat_row(spec, metrics, run_dir)


def check_root(root: Path, what: str = "sweep folder") -> Path:
    """The sweep's folder: new, empty, or one a sweep made (its marker); ValueError otherwise."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise ValueError(f"{what} {root}: exists and is not a folder")
    if root.is_dir() and not (root / SWEEP_MARKER).is_file() and any(root.iterdir()):
        raise ValueError(f"{what} {root}: a folder that is not a dwmr sweep folder (no {SWEEP_MARKER}); "
                         f"name a new folder")
    return root


@contextlib.contextmanager
def sweep_lock(root: Path) -> Iterator[None]:
    """Hold the sweep's folder for this process; ValueError if another live sweep holds it."""
    marker = root / SWEEP_MARKER
    fd = os.open(marker, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:
            pass
        except OSError:
            try:
                pid = json.loads(os.pread(fd, 4096, 0) or b"{}").get("writer", {}).get("pid", "?")
            except ValueError:
                pid = "?"
            raise ValueError(f"{root}: another sweep (pid {pid}) is running in this folder; "
                             f"wait for it or use another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, folders.dumps({"format": "dwmr-sweep", "writer": folders.owner()}).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def check_options(workers: int | None = None, backend: str = "process", address: str | None = None) -> int:
    """The number of workers; ValueError (one line, naming the option) for a bad combination."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError("--address names a Ray cluster: it needs --backend ray")
    if backend == "ray":
        _import_ray()
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers!r}")
    return workers


def sweep(
    specs: Iterable[RunSpec],
    root: Path,
    workers: int | None = None,
    rrd: bool = False,
    figures: bool = False,
    backend: str = "process",
    address: str | None = None,
    progress: bool = True,
    force: bool = False,
) -> list[dict]:
    """Run every spec not yet finished under `root` (all of them with `force`); return one row
    per spec, in order. Raises `Interrupted` on Ctrl-C or SIGTERM, ValueError on bad arguments."""
    workers = check_options(workers, backend, address)
    specs = list(specs)
    root = check_root(root)
    root.mkdir(parents=True, exist_ok=True)
    with sweep_lock(root), _stopped_by_signals() as stop:
        with folders.parent_lock(root):
            folders.remove_abandoned(root)
        dirs = [root / run_id(s) for s in specs]
        rows: list[dict | None] = [None] * len(specs)
        todo, first, redo = [], {}, collections.Counter()
        for i, (spec, d) in enumerate(zip(specs, dirs)):
            if d in first:  # the same run listed twice is run once
                continue
            first[d] = i
            done, why = (None, "forced") if force else rundir.verify_run(d, spec.as_config(), spec.user_sources())
            if done is not None:
                rows[i] = flat_row(spec, done, d)
                continue
            problem = folders.run_dir_problem(d) if why != "not run yet" else ""
            if problem:  # not dwmr's, or no longer as dwmr wrote it: never replaced
                rows[i] = flat_row(spec, {"failure": f"{d} exists and is not a dwmr run directory ({problem}); "
                                                     f"move it away to run this spec"}, d)
                continue
            if why != "not run yet":
                redo[why] += 1
            todo.append(i)
        if progress or redo or len(todo) < len(first):
            _say(f"{len(first)} runs: {len(first) - len(todo)} finished and reused, {len(todo)} to run"
                 + (f" (recomputed: {', '.join(f'{n} {why}' for why, n in sorted(redo.items()))})" if redo else ""))
        jobs = [(specs[i], dirs[i], rrd, figures) for i in todo]
        bar = _bar(len(todo), progress)
        runner = (_run_ray if backend == "ray" else _run_processes)(jobs, todo, workers, address)
        try:
            for i, row in runner:
                rows[i] = row
                bar.update(1)
        except KeyboardInterrupt:
            runner.close()  # the workers are stopped before what they left is read
            bar.close()
            with folders.parent_lock(root):
                folders.remove_abandoned(root)  # the temporaries of the runs stopped midway
            for i in todo:  # a run a worker finished while the stop came, before its row did
                finished = rows[i] is None and rundir.verify_run(dirs[i], specs[i].as_config(),
                                                                 specs[i].user_sources())[0]
                if finished:
                    rows[i] = flat_row(specs[i], finished, dirs[i])
            raise Interrupted(_copy_duplicates(rows, dirs, first), stop.signum) from None
        bar.close()
    return _copy_duplicates(rows, dirs, first)


def _copy_duplicates(rows, dirs, first):
    return [row if row is not None or rows[first[d]] is None else dict(rows[first[d]]) for row, d in zip(rows, dirs)]


def _say(line: str) -> None:
    print(f"sweep: {line}", file=sys.stderr)


class _Stop:
    signum = signal.SIGINT


@contextlib.contextmanager
def _stopped_by_signals() -> Iterator[_Stop]:
    """In the main thread: Ctrl-C and SIGTERM raise KeyboardInterrupt once (the sweep stops its
    workers and keeps what finished); a second one ends the process at once."""
    stop = _Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def first(signum, frame):
        stop.signum = signum
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, second)
        raise KeyboardInterrupt

    def second(signum, frame):
        os._exit(128 + signum)

    old = {s: signal.signal(s, first) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="run", disable=not enabled or total == 0)


def _worker_init(parent: int) -> None:
    """A worker ignores Ctrl-C (the sweep decides) and dies with the sweep's process.

    It ignores Ctrl-C from its first instruction (`_spawning`), so a Ctrl-C to the whole process
    group during its start-up prints no KeyboardInterrupt traceback from the middle of an import."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prefer_compiled()  # a worker runs many runs: the compiled kernel's start-up is paid once
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            PR_SET_PDEATHSIG = 1
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)

    def watchdog() -> None:  # where there is no prctl, or the parent is re-parented
        while True:
            threading.Event().wait(1.0)
            if os.getppid() != parent:
                os._exit(1)

    # the thread starts with SIGINT and SIGTERM blocked (a thread inherits its creator's mask), so
    # that a SIGTERM reaches the main thread, where rundir holds it off while a claim is half made
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if hasattr(signal, "pthread_sigmask") else None
    try:
        threading.Thread(target=watchdog, daemon=True, name="dwmr-parent-watchdog").start()
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _run_processes(jobs, index, workers, address):
    if workers == 1 or len(jobs) <= 1:
        for i, job in zip(index, jobs):
            yield i, _run_one(*job)
        return
    ctx = multiprocessing.get_context("spawn")
    pool = None
    try:
        with _spawning():
            pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                                       initializer=_worker_init, initargs=(os.getpid(),))
            futures = {pool.submit(_run_one, *job): i for i, job in zip(index, jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                yield i, fut.result()
            except BrokenProcessPool:
                spec, run_dir = jobs[index.index(i)][:2]
                yield i, flat_row(spec, {"failure": "BrokenProcessPool: the worker process died (out of memory, "
                                                    "or killed)"}, run_dir)
    except BaseException:
        if pool is not None:
            _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


@contextlib.contextmanager
def _spawning() -> Iterator[None]:
    """The processes started in the block ignore Ctrl-C from their start (an ignored signal stays
    ignored across exec; a blocked mask is not inherited by spawn). This process's own Ctrl-C or
    SIGTERM meanwhile is held (a blocked signal stays pending even while ignored) and taken when
    the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with folders.signals_held():
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (the runs in flight are dropped)."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
    # the pool's manager thread sees its workers gone and closes its wake-up pipe; until it has,
    # the interpreter's exit hook may write to that pipe as it closes and print a traceback
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=5)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs the ray extra: pip install -e '.[ray]'") from None
    return ray


def _run_ray(jobs, index, workers, address):
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        # an address joins an existing cluster; without one Ray starts a local instance
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False)
    remote = ray.remote(num_cpus=1)(_run_one)
    pending = {remote.remote(*job): i for i, job in zip(index, jobs)}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield pending.pop(ref), ray.get(ref)
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def write_table(rows: list[dict], path: Path) -> None:
    """results.csv: one row per run, the columns of flat_row (written whole, then renamed in)."""
    import csv

    with atomic_write(path) as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["run"])
        w.writeheader()
        w.writerows(rows)


def read_table(path: Path, numbers: tuple[str, ...] = ()) -> list[dict]:
    """A results.csv's rows as write_table wrote them, the columns `numbers` as floats (NaN where
    empty: a failed run's figure)."""
    import csv
    import math

    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for key in numbers:
            r[key] = float(r[key]) if r.get(key) not in (None, "", "None") else math.nan
    return rows


@contextlib.contextmanager
def atomic_write(path: Path):
    """Open `path` for writing text; it appears, whole, only when the block ends without error."""
    path = Path(path)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        with open(part, "w", newline="") as fh:
            yield fh
        os.replace(part, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(part)


STUDY_MARKER = ".dwmr-study.json"


def study_folder(out: Path, study: str) -> Path:
    """A study's folder (tables, figures, runs/): new, empty, or one this study wrote (its
    marker); created here. ValueError (one line, naming --out) for anything else: a file,
    /dev/null, a place where no folder can be made, the working or home folder, another folder."""
    out = Path(out)
    rundir.refuse_protected(out)
    if out.is_symlink() and not out.is_dir():
        raise ValueError(f"--out {out}: is a dangling symbolic link")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a folder")
    if out.is_dir():
        marker = _study_marker(out)
        if marker is None and any(out.iterdir()):
            raise ValueError(f"--out {out}: a folder that is not a dwmr study folder (no {STUDY_MARKER}); "
                             f"name a new folder")
        if marker is not None and marker.get("study") != study:
            raise ValueError(f"--out {out}: holds the study {marker.get('study')!r}, not {study!r}; name another folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        if _study_marker(out) is None:
            _write_study_marker(out, {"format": "dwmr-study", "study": study, "partial": {}})
    except OSError as exc:
        raise ValueError(f"--out {out}: cannot create a folder there ({exc.strerror})") from None
    return out


def report_folder(out: Path, study: str) -> Path:
    """The folder a study's `--report` rewrites from its results.csv: one this study wrote (its
    marker) that holds a results.csv. ValueError (one line) otherwise."""
    if not (Path(out) / "results.csv").exists():
        raise ValueError(f"--report: no results.csv in {out}")
    return study_folder(out, study)


def _study_marker(out: Path) -> dict | None:
    try:
        m = json.loads((out / STUDY_MARKER).read_text())
    except (OSError, ValueError):
        return None
    return m if isinstance(m, dict) and m.get("format") == "dwmr-study" else None


def _partial_tables(marker: dict) -> dict[str, str]:
    """The partial tables a study marker lists (name -> sha256 as written) that may be removed: plain
    `.partial.` names in the folder itself. A marker is data from disk: a list (no hashes), a path
    or a name of any other shape proves nothing, and is left alone."""
    listed = marker.get("partial")
    if not isinstance(listed, dict):
        return {}
    return {n: h for n, h in listed.items() if isinstance(n, str) and isinstance(h, str) and n == Path(n).name
            and not n.startswith(".") and ".partial." in n}


def _write_study_marker(out: Path, marker: dict) -> None:
    with atomic_write(out / STUDY_MARKER) as fh:
        fh.write(folders.dumps(marker))


def run_study(prog: str, out: Path, specs: list[RunSpec], labels: list[dict], tables, ensemble: int = 1,
              **sweep_options) -> int:
    """The main of a study script: sweep `specs` into out/runs, then `tables(rows, name)` writes
    the tables and figures, `name("results.csv")` giving each file's path. Returns the exit status.

    Rows are `{**label, **sweep row}`. `ensemble` n: each spec is run as members 0 .. n-1 of its
    round-off ensemble (dwmr.runs.ensemble; column `member`), and a table cell is the members' median
    and spread (dwmr.runs.ensemble.cell). Ctrl-C or SIGTERM: the finished runs are kept, the tables
    of what finished are written as `results.partial.csv` etc. (removed by the next complete run),
    one line says how to resume, status 130 (143). Bad input: one line, status 2.
    """
    try:
        check_options(sweep_options.get("workers"), sweep_options.get("backend", "process"),
                      sweep_options.get("address"))  # before anything is created
        ensemble = check_members(ensemble)
        specs = [replace(s, member=m) for s in specs for m in range(ensemble)]
        labels = [label for label in labels for _ in range(ensemble)]
        out = study_folder(out, prog)
        rows = sweep(specs, out / "runs", **sweep_options)
        suffix = ""
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as stop:
        rows, suffix, signum = stop.rows, ".partial", stop.signum
    except OSError as exc:  # the disk (full, read-only): what finished is kept
        print(f"{prog}: error: {folders.os_error(exc)}; the finished runs are kept", file=sys.stderr)
        return 1
    try:
        return _write_tables(prog, out, [{**label, **row} for label, row in zip(labels, rows) if row is not None],
                             len(rows), tables, suffix, signum if suffix else 0)
    except OSError as exc:
        print(f"{prog}: error: {folders.os_error(exc)}; the tables were not all written, "
              f"the finished runs are kept in {out / 'runs'}", file=sys.stderr)
        return 1


def _write_tables(prog: str, out: Path, finished: list[dict], total: int, tables, suffix: str, signum: int) -> int:
    """run_study's end: the tables of the finished rows (`suffix` ".partial" after a stop by `signum`)."""
    marker = _study_marker(out)
    written: list[str] = []

    def name(base: str) -> Path:
        stem, dot, ext = base.partition(".")
        path = out / f"{stem}{suffix}{dot}{ext}"
        if path.name not in written:  # a table writer may name a file twice (write, then read back)
            written.append(path.name)
        return path

    if finished:
        tables(finished, name)
    if suffix:
        marker["partial"] = {**_partial_tables(marker),
                             **{n: folders.file_record(out / n)["sha256"] for n in written if (out / n).is_file()}}
        _write_study_marker(out, marker)
        print(f"{prog}: interrupted: {len(finished)} of {total} runs finished and kept in {out / 'runs'}; "
              f"partial tables {out}/*.partial.*; run the same command again to resume", file=sys.stderr)
        return 128 + signum
    for stale, digest in _partial_tables(marker).items():  # this study's own partial tables, now superseded
        path = out / stale
        if path.is_file() and not path.is_symlink() and folders.file_record(path)["sha256"] == digest:
            path.unlink()
    marker["partial"] = {}
    _write_study_marker(out, marker)
    failed = sum(1 for r in finished if r["failure"])
    print(f"{len(finished)} runs ({failed} failed): {', '.join(str(out / w) for w in written[:3])}")
    return 0
