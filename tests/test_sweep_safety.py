"""A sweep trusts nothing on disk and deletes only what it can prove is its own and abandoned;
Ctrl-C, SIGTERM and SIGKILL on a real sweep process (real signals, bounded in time, cleaning up
only the processes the test started)."""
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from dwmr.runs import folders, rundir
from dwmr.runs.spec import RunSpec
from dwmr.runs import sweep as sweep_module
from dwmr.runs.sweep import STUDY_MARKER, Interrupted, run_id, sweep, sweep_lock


def specs(n: int = 3):
    return [RunSpec(path="circle", plant="kinematic", T=0.5, init_error=(0.0, 0.001 * i, 0.0)) for i in range(n)]


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def fake_temporary(folder: Path, target: str, pid: int) -> Path:
    """A temporary as a writer `pid` of run `target` leaves it while it writes."""
    t = folder / folders._temp_name(Path(target), folders.TEMP_PREFIX)
    t.mkdir()
    (t / "signals.csv").write_text("k\n0\n")
    (t / folders.MARKER).write_text(json.dumps({"format": folders.FORMAT, "version": 1, "complete": False,
                                               "name": target, "files": {},
                                               "writer": {"pid": pid, "host": os.uname().nodename}}))
    return t


def test_a_sweep_removes_only_its_own_abandoned_temporaries(tmp_path):
    sweep(specs(1), tmp_path, workers=1, progress=False)
    abandoned = fake_temporary(tmp_path, "a", dead_pid())
    live = fake_temporary(tmp_path, "b", os.getpid())  # another writer, alive
    users = tmp_path / ".my-Thesis.backup"
    users.mkdir()
    (users / "thesis.tex").write_text("x")
    lookalike = tmp_path / f".{run_id(specs()[1])}.abc123"  # the old temporaries' pattern, not dwmr's now
    lookalike.mkdir()
    sweep(specs(2), tmp_path, workers=1, progress=False)
    assert not abandoned.exists()
    assert live.exists() and (users / "thesis.tex").read_text() == "x" and lookalike.exists()


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads /proc")
def test_a_workers_watchdog_thread_blocks_the_stop_signals_and_its_main_thread_does_not():
    """A SIGTERM to a worker must reach its main thread, where rundir holds it off while a claim is
    half made: the watchdog thread _worker_init starts has SIGINT and SIGTERM blocked (its
    SigBlk mask in /proc), the main thread's mask is as before."""
    code = textwrap.dedent("""
        import os, threading
        from dwmr.runs.sweep import _worker_init
        _worker_init(os.getppid())
        def blocked(tid):
            line = next(l for l in open(f"/proc/self/task/{tid}/status") if l.startswith("SigBlk:"))
            mask = int(line.split()[1], 16)
            return [s for s in (2, 15) if mask >> (s - 1) & 1]
        watchdog = next(t for t in threading.enumerate() if t.name == "dwmr-parent-watchdog")
        print(blocked(watchdog.native_id), blocked(threading.main_thread().native_id))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[0] == "[2, 15] []"


def test_a_run_finished_as_the_stop_came_gets_its_row(tmp_path, monkeypatch):
    """The race behind an intermittent Ctrl-C test, made to happen every time: a worker finishes a
    run (complete on disk) and the stop comes before its row reaches the sweep. The interrupted
    sweep reads that run back from disk: a row for every finished run, the one the worker would have
    sent, and none for the run that never started."""
    sent = []

    def runner(jobs, index, workers, address):
        sent.append(sweep_module._run_one(*jobs[0]))
        yield index[0], sent[0]
        sent.append(sweep_module._run_one(*jobs[1]))  # finished on disk ...
        raise KeyboardInterrupt  # ... and the stop comes before its row

    monkeypatch.setattr(sweep_module, "_run_processes", runner)
    with pytest.raises(Interrupted) as stopped:
        sweep(specs(3), tmp_path / "s", workers=2, progress=False)
    rows = stopped.value.rows
    assert rows[0] == sent[0] and rows[2] is None
    assert rows[1] is not None and rows[1]["failure"] == ""  # the run itself succeeded
    assert rows[1] == sent[1]
    assert str(stopped.value) == "interrupted: 2 of 3 runs finished and kept"


def test_a_second_sweep_on_one_folder_is_refused_in_one_line(tmp_path):
    sweep(specs(1), tmp_path, workers=1, progress=False)
    before = sorted(p.name for p in tmp_path.iterdir())
    with sweep_lock(tmp_path):  # a sweep is running here (the lock is per open file, so this holds)
        with pytest.raises(ValueError, match=r"another sweep \(pid \d+\) is running in this folder"):
            sweep(specs(2), tmp_path, workers=1, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    sweep(specs(2), tmp_path, workers=1, progress=False)  # the lock died with its holder


def test_a_sweep_into_a_folder_it_did_not_make_is_refused(tmp_path):
    (tmp_path / "thesis.tex").write_text("x")
    with pytest.raises(ValueError, match="not a dwmr sweep folder"):
        sweep(specs(1), tmp_path, workers=1, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["thesis.tex"]


CORRUPTIONS = {
    "metrics.json empty": lambda d: (d / "metrics.json").write_text(""),
    "metrics.json truncated": lambda d: (d / "metrics.json").write_text((d / "metrics.json").read_text()[:50]),
    "metrics.json {}": lambda d: _same_size(d / "metrics.json", "{}"),
    "metrics.json []": lambda d: _same_size(d / "metrics.json", "[]"),
    "metrics.json missing": lambda d: (d / "metrics.json").unlink(),
    "signals.csv missing": lambda d: (d / "signals.csv").unlink(),
    "signals.csv garbage": lambda d: (d / "signals.csv").write_text("garbage"),
    "run.rrd 0 bytes": lambda d: (d / "run.rrd").write_bytes(b""),
    "marker incomplete": lambda d: _edit_marker(d, complete=False),
    "another spec's run": lambda d: _edit_marker(d, spec="0" * 64),
    "marker garbage": lambda d: (d / folders.MARKER).write_text("{"),
    "signals.csv a digit changed": lambda d: _one_digit(d / "signals.csv"),
    "metrics.json a digit changed": lambda d: _one_digit(d / "metrics.json", after='"max_position_error_true": '),
}


def _one_digit(path: Path, after: str = "\n") -> None:
    """A same-size edit: the first digit after `after` changed, as a hand edit would."""
    data = path.read_bytes()  # bytes: signals.csv's rows end in \r\n
    i = data.index(after.encode()) + len(after)
    while not data[i:i + 1].isdigit():
        i += 1
    path.write_bytes(data[:i] + str((int(data[i:i + 1]) + 1) % 10).encode() + data[i + 1:])


def _same_size(path: Path, text: str) -> None:
    """Garbage of the size the marker recorded, so that only parsing can catch it."""
    n = path.stat().st_size
    path.write_text(text + " " * (n - len(text)))


def _edit_marker(d: Path, **change) -> None:
    m = json.loads((d / folders.MARKER).read_text())
    m.update(change)
    (d / folders.MARKER).write_text(json.dumps(m))


@pytest.mark.parametrize("kind", list(CORRUPTIONS))
def test_a_corrupt_run_folder_is_recomputed_and_the_sweep_says_so(tmp_path, capfd, kind):
    s = specs(1)
    sweep(s, tmp_path, workers=1, progress=False, rrd=True)
    d = tmp_path / run_id(s[0])
    CORRUPTIONS[kind](d)
    rows = sweep(s, tmp_path, workers=1, progress=False, rrd=True)
    err = capfd.readouterr().err
    if kind == "marker garbage":  # no marker: not provably dwmr's, so never replaced
        assert "is not a dwmr run directory" in rows[0]["failure"] and (d / "metrics.json").exists()
        return
    assert rows[0]["failure"] == "" and rows[0]["samples"] == 30
    assert rundir.verify_run(d, s[0].as_config())[1] == ""
    assert "1 to run (recomputed: 1 " in err, err
    if "digit" in kind:  # the edited value never reaches a row: the recomputed run's does
        assert "changed" in err and rows[0] == sweep(s, tmp_path, workers=1, progress=False, rrd=True)[0]


def test_a_copied_run_of_another_spec_is_not_used(tmp_path):
    a, b = RunSpec(path="paper", plant="kinematic", T=0.5), RunSpec(path="paper", plant="kinematic", T=0.1)
    sweep([a], tmp_path, workers=1, progress=False)
    shutil.copytree(tmp_path / run_id(a), tmp_path / run_id(b))
    rows = sweep([b], tmp_path, workers=1, progress=False)
    assert rows[0]["samples"] == 702  # T = 0.1's own, not T = 0.5's 142


def test_code_changes_and_force_recompute_and_an_edit_changes_the_fingerprint(tmp_path, monkeypatch, capfd):
    import dwmr

    s = specs(2)
    sweep(s, tmp_path, workers=1, progress=False)
    stamp = (tmp_path / run_id(s[0]) / "metrics.json").stat().st_mtime_ns
    sweep(s, tmp_path, workers=1, progress=False)
    assert (tmp_path / run_id(s[0]) / "metrics.json").stat().st_mtime_ns == stamp  # reused
    monkeypatch.setattr(rundir, "code_fingerprint", lambda: "0.1.0+edited")
    capfd.readouterr()
    sweep(s, tmp_path, workers=1, progress=False)
    assert "(recomputed: 2 code changed)" in capfd.readouterr().err
    assert json.loads((tmp_path / run_id(s[0]) / folders.MARKER).read_text())["code"] == "0.1.0+edited"
    stamp = (tmp_path / run_id(s[0]) / "metrics.json").stat().st_mtime_ns
    sweep(s, tmp_path, workers=1, progress=False, force=True)
    assert (tmp_path / run_id(s[0]) / "metrics.json").stat().st_mtime_ns != stamp
    # the fingerprint itself: a copy of the package, one source file edited
    copy = tmp_path / "copy" / "dwmr"
    shutil.copytree(Path(dwmr.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = rundir.source_hash(copy)
    assert rundir.source_hash(copy) == before
    (copy / "controllers" / "paper.py").write_text((copy / "controllers" / "paper.py").read_text() + "\n# an edit\n")
    assert rundir.source_hash(copy) != before


# ---------------------------------------------------------------- real signals on real processes

STUDY = textwrap.dedent("""
    import sys
    from dwmr.runs.spec import RunSpec
    from dwmr.runs.sweep import run_study, write_table
    specs = [RunSpec(path="paper", plant="kinematic", T=0.05, init_error=(0.0, 1e-4 * i, 0.0)) for i in range(N)]
    def tables(rows, name):
        write_table(rows, name("results.csv"))
    sys.exit(run_study("study", sys.argv[1], specs, [{"i": i} for i in range(N)], tables, workers=2, progress=False))
""")


def start_study(folder: Path, n: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", STUDY.replace("N", str(n)), str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        if int(text[text.rindex(")") + 2:].split()[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return state[state.rindex(")") + 2] != "Z"


def finished_runs(runs: Path) -> int:
    return sum(1 for d in runs.glob("[!.]*") if rundir.verify_run(d)[1] == "")


def wait_for(predicate, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


@pytest.fixture
def study(tmp_path):
    started = []

    def start(n: int = 40):
        proc = start_study(tmp_path / "study", n)
        started.append(proc)
        return proc

    yield start
    for proc in started:  # only what this test started
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


pytestmark_linux = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")


@pytest.mark.slow
@pytestmark_linux
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_stops_a_sweep_keeps_finished_runs_and_writes_partial_tables(study, tmp_path, signum, code):
    proc = study()
    runs = tmp_path / "study" / "runs"
    wait_for(lambda: runs.is_dir() and finished_runs(runs) >= 2)
    workers = children(proc.pid)
    t0 = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    stopped = time.monotonic() - t0
    assert proc.returncode == code and stopped < 5.0, (stopped, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "run the same command again to resume" in err
    kept = finished_runs(runs)
    table = (tmp_path / "study" / "results.partial.csv").read_text().splitlines()
    assert len(table) - 1 == kept >= 2  # a row for every finished run, and only those
    assert not (tmp_path / "study" / "results.csv").exists()
    assert not any(p.name.startswith(folders.TEMP_PREFIX) for p in runs.iterdir())  # stopped runs cleaned
    wait_for(lambda: not any(alive(w) for w in workers), timeout=5)


@pytest.mark.slow
@pytestmark_linux
def test_a_second_ctrl_c_ends_at_once_and_the_study_resumes(study, tmp_path):
    # 20 runs, not the fixture's 40: the second start runs all the rest (the cost of this test);
    # the first is interrupted as soon as one run has finished, so 20 leave it far from done
    proc = study(20)
    runs = tmp_path / "study" / "runs"
    wait_for(lambda: runs.is_dir() and finished_runs(runs) >= 1)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=10)
    assert proc.returncode == 130
    kept = finished_runs(runs)
    again = study(20)
    out, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    assert f"{kept} finished and reused" in err
    assert len((tmp_path / "study" / "results.csv").read_text().splitlines()) == 21
    assert not (tmp_path / "study" / "results.partial.csv").exists()
    assert json.loads((tmp_path / "study" / STUDY_MARKER).read_text())["partial"] == {}


@pytest.mark.slow
@pytestmark_linux
def test_workers_die_with_a_killed_sweep(study, tmp_path):
    proc = study()
    runs = tmp_path / "study" / "runs"
    wait_for(lambda: runs.is_dir() and finished_runs(runs) >= 1)
    workers = children(proc.pid)
    assert workers
    proc.kill()  # SIGKILL: nothing in the sweep runs; the kernel and the watchdog must end them
    proc.communicate(timeout=10)
    wait_for(lambda: not any(alive(w) for w in workers), timeout=5)


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("cmd, names", [
    (["-m", "dwmr", "bench", "--seconds", "1e-9"], "--seconds"),
    (["-m", "dwmr", "bench", "--seconds", "1e9"], "--seconds"),
    (["-m", "dwmr", "bench", "--repeats", "1000000000"], "--repeats"),
    (["-m", "dwmr", "bench", "--trace-every", "3"], "--trace-every"),
    (["-m", "dwmr", "bench", "--paper-repeats", "1_0"], "--paper-repeats"),
    (["-m", "dwmr", "throughput", "--runs", "100000000"], "--runs"),
    (["-m", "dwmr", "throughput", "--workers", "100000"], "--workers"),
    (["-m", "dwmr", "throughput", "--seconds", "inf"], "--seconds"),
    ([str(ROOT / "experiments" / "robustness.py"), "--address", "auto", "--out", "study"], "--address"),
    ([str(ROOT / "experiments" / "robustness.py"), "--out", "file"], "--out file"),
    ([str(ROOT / "experiments" / "robustness.py"), "--out", "/dev/null"], "--out /dev/null"),
    ([str(ROOT / "experiments" / "sampling_period.py"), "--out", "/proc/x"], "--out /proc/x"),
    ([str(ROOT / "experiments" / "sampling_period.py"), "--out", "."], "--out ."),
    ([str(ROOT / "experiments" / "sampling_period.py"), "--out", "mine"], "not a dwmr study folder"),
    ([str(ROOT / "experiments" / "sampling_period.py"), "--workers", "1000"], "--workers"),
    (["-m", "dwmr", "sweep", "grid.toml", "--out", "file"], "--out file"),
])
def test_benchmarks_and_studies_validate_with_bounds_and_create_nothing(tmp_path, cmd, names):
    (tmp_path / "file").write_text("x")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    (tmp_path / "grid.toml").write_text('path = "circle"\nplant = "kinematic"\n[grid]\nT = [0.5]\n')
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    res = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and names in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before


@pytest.mark.slow
def test_backend_ray_without_ray_creates_nothing(tmp_path):
    # ray is an optional extra: without it the study must refuse before creating anything
    try:
        import ray  # noqa: F401
        pytest.skip("ray is installed here")
    except ImportError:
        pass
    res = subprocess.run([sys.executable, str(ROOT / "experiments" / "robustness.py"), "--backend", "ray",
                          "--out", "study"], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert res.returncode == 2 and "--backend ray needs the ray extra" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_recomputes_a_run_whose_user_controller_file_was_edited(tmp_path, capfd):
    """The docs' controller file: edited after a sweep, its runs are not the old results."""
    import re

    readme = (ROOT / "docs" / "guide" / "extending.md").read_text()
    code = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if b.startswith("# my_law.py"))
    law = tmp_path / "my_law.py"
    law.write_text(code)
    s = [RunSpec(path="circle", plant="kinematic", controller=f"{law}:Pursuit")]
    root = tmp_path / "runs"
    first = sweep(s, root, workers=1, progress=False)[0]["run"]
    sweep(s, root, workers=1, progress=False)
    assert "1 finished and reused" in capfd.readouterr().err
    law.write_text(code + "\n# an edit\n")
    again = sweep(s, root, workers=1, progress=False)[0]
    assert "reused" not in capfd.readouterr().err and again["failure"] == ""
    assert again["run"] != first  # the run's name carries the file's hash: a new run, never the old one
    marker = json.loads((root / again["run"] / folders.MARKER).read_text())
    assert marker["sources"] == {str(law.resolve()): __import__("hashlib").sha256(law.read_bytes()).hexdigest()}


@pytest.mark.slow
@pytestmark_linux
def test_a_run_killed_with_sigkill_leaves_a_temporary_the_next_run_removes(tmp_path):
    """SIGKILL runs no cleanup: the next run into the same folder proves the writer dead and
    removes its temporary; the earlier run at --out is untouched throughout."""
    cmd = [sys.executable, "-m", "dwmr", "run", "circle", "--plant", "kinematic", "--no-rrd", "--no-figures"]
    assert subprocess.run([*cmd, "--out", "r"], cwd=tmp_path).returncode == 0
    before = (tmp_path / "r" / "metrics.json").read_bytes()
    proc = subprocess.Popen([sys.executable, "-m", "dwmr", "run", "paper", "--T", "0.01", "--no-rrd", "--no-figures",
                             "--out", "r"], cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: any(p.name.startswith(folders.TEMP_PREFIX) for p in tmp_path.iterdir()), timeout=30)
    finally:
        proc.kill()
        proc.wait()
    assert any(p.name.startswith(folders.TEMP_PREFIX) for p in tmp_path.iterdir())
    assert (tmp_path / "r" / "metrics.json").read_bytes() == before
    assert subprocess.run([*cmd, "--out", "other"], cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other", "r"]


@pytest.mark.parametrize("form", ["hashes", "a list"])
def test_a_study_marker_removes_only_its_own_partial_tables_whatever_it_lists(tmp_path, capsys, form):
    """A study folder's marker is data from disk: of the partial tables it lists, a sweep that
    completes removes only plain `.partial.` names in the folder whose content is as dwmr wrote it
    (their sha256); a path outside, an absolute one, an edited table or a list without hashes
    remove nothing."""
    from dwmr.cli import main

    study = tmp_path / "a" / "S"
    study.mkdir(parents=True)
    outside = tmp_path / "thesis.txt"
    outside.write_text("my thesis")
    ours, edited = study / "results.partial.csv", study / "results.partial.md"
    ours.write_text("T,max_position_error_true\n")
    edited.write_text("| T |\n")
    digest = {p: folders.file_record(p)["sha256"] for p in (outside, ours)}
    names = {"../../thesis.txt": digest[outside], str(outside): digest[outside], ours.name: digest[ours],
             edited.name: digest[ours], f"../S/{ours.name}": digest[ours]}
    listed = names if form == "hashes" else sorted(names)
    (study / STUDY_MARKER).write_text(json.dumps({"format": "dwmr-study", "study": "dwmr sweep", "partial": listed}))
    grid = tmp_path / "g.toml"
    grid.write_text('path = "circle"\nplant = "kinematic"\n[grid]\nT = [0.5]\n')
    assert main(["sweep", str(grid), "--out", str(study), "--no-rrd", "--no-figures"]) == 0
    assert outside.read_text() == "my thesis" and edited.read_text() == "| T |\n"
    assert ours.exists() == (form == "a list")
    assert json.loads((study / STUDY_MARKER).read_text())["partial"] == {}
