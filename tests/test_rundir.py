"""A user's files are never at risk: what --out accepts and refuses, unique default folders,
atomic replacement, one writer per folder, abandoned temporaries, strict JSON, the umask,
strict numbers; and Ctrl-C / SIGTERM on `dwmr run` with real signals on a real process."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dwmr.runs import folders, rundir
from dwmr.cli import main
from dwmr.runs.spec import RunSpec, execute

FAST = ["--plant", "kinematic", "--no-rrd", "--no-figures"]


def run_cli(capsys, *args):
    try:
        code = main(["run", "circle", *FAST, *args])
    except SystemExit as exc:  # argparse's errors
        code = exc.code
    err = capsys.readouterr().err
    return code, err


def tree(folder: Path) -> dict:
    """Every file under folder with its bytes: what must be left exactly as it was."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_a_folder_with_a_metrics_json_is_not_a_run_directory_and_is_left_alone(cwd, capsys):
    (cwd / "p" / "src").mkdir(parents=True)
    (cwd / "p" / "metrics.json").write_text("{}")
    (cwd / "p" / "src" / "thesis.tex").write_text("x")
    before = tree(cwd)
    code, err = run_cli(capsys, "--out", "p")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "not a dwmr run directory" in err
    assert tree(cwd) == before


@pytest.mark.parametrize("out", [".", "..", "", "a/..", "./", "/", "~"])
def test_the_working_folder_its_parents_home_and_root_are_never_replaced(cwd, capsys, out):
    (cwd / "a").mkdir()
    (cwd / "keep.txt").write_text("mine")
    before = tree(cwd.parent) if out in ("..",) else tree(cwd)
    code, err = run_cli(capsys, "--out", os.path.expanduser(out))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--out" in err, err
    assert (tree(cwd.parent) if out in ("..",) else tree(cwd)) == before


def test_a_run_directory_with_a_users_file_added_is_no_longer_replaced(cwd, capsys):
    assert run_cli(capsys, "--out", "r")[0] == 0
    (cwd / "r" / "notes.txt").write_text("my notes")
    before = tree(cwd)
    code, err = run_cli(capsys, "--out", "r")
    assert code == 2 and "not a dwmr run directory" in err
    assert tree(cwd) == before


def test_a_run_directory_is_replaced_by_the_new_run(cwd, capsys):
    assert run_cli(capsys, "--out", "r", "--T", "0.5")[0] == 0
    assert run_cli(capsys, "--out", "r", "--T", "0.25")[0] == 0
    assert json.loads((cwd / "r" / "metrics.json").read_text())["T"] == 0.25
    assert sorted(p.name for p in cwd.iterdir()) == ["r"]  # no temporary or set-aside copy left
    assert folders.is_run_dir(cwd / "r")


@pytest.mark.parametrize("kind", ["to an empty folder", "to a run", "dangling"])
def test_out_a_symbolic_link_is_refused_before_the_run(cwd, capsys, kind):
    target = cwd / "target"
    if kind == "to an empty folder":
        target.mkdir()
    elif kind == "to a run":
        assert run_cli(capsys, "--out", "target")[0] == 0
    (cwd / "link").symlink_to(target)
    before = tree(cwd)
    code, err = run_cli(capsys, "--out", "link")
    assert code == 2 and "symbolic link" in err and len(err.strip().splitlines()) == 1
    assert tree(cwd) == before


def test_any_name_the_filesystem_accepts_is_accepted_and_a_longer_one_refused_before_the_run(cwd, capsys):
    assert run_cli(capsys, "--out", "a" * 255)[0] == 0
    assert folders.is_run_dir(cwd / ("a" * 255))
    code, err = run_cli(capsys, "--out", "b" * 256)
    assert code == 2 and "256 bytes" in err
    assert sorted(p.name for p in cwd.iterdir()) == ["a" * 255]


@pytest.mark.slow
@pytest.mark.parametrize("args, names", [
    (["--plant", "mujoco", "--T", "0.0005"], "multiple of the physics timestep"),
    (["--plant", "mujoco", "--fault", "wobble=1"], "wobble"),
    (["--plant", "mujoco", "--fault", "delay_s=0.7"], "delay_s"),
    (["--T", "40"], "T"),
])
def test_errors_found_late_create_nothing(cwd, capsys, args, names):
    code = main(["run", "circle", "--no-rrd", "--no-figures", "--out", "a/b/c", *args])
    err = capsys.readouterr().err
    assert code == 2 and names in err and len(err.strip().splitlines()) == 1, err
    assert list(cwd.iterdir()) == []


def test_runs_without_out_never_share_a_folder(cwd, capsys):
    """Four runs in a row, the same second, different controllers or the same: four folders;
    the default name holds the controller and T."""
    for c in ("exact", "euler", "exact", "exact"):
        assert main(["run", "circle", *FAST, "--controller", c]) == 0
    names = sorted(p.name for p in (cwd / "runs").iterdir())
    assert len(names) == 4 and all(folders.is_run_dir(cwd / "runs" / n) for n in names)
    assert sum("-euler-T0.5-" in n for n in names) == 1 and sum("-exact-T0.5-" in n for n in names) == 3


@pytest.mark.slow
def test_parallel_runs_without_out_never_share_a_folder(cwd):
    procs = [subprocess.Popen([sys.executable, "-m", "dwmr", "run", "circle", *FAST], cwd=cwd,
                              stdout=subprocess.DEVNULL) for _ in range(4)]
    assert [p.wait(60) for p in procs] == [0, 0, 0, 0]
    names = [p.name for p in (cwd / "runs").iterdir()]
    assert len(names) == 4 and all(folders.is_run_dir(cwd / "runs" / n) for n in names)


@pytest.mark.slow
def test_a_second_writer_of_one_out_is_refused_while_the_first_is_alive(cwd):
    spec = RunSpec(path="circle", plant="kinematic")
    with folders.claim(rundir.check_out(cwd / "r")):
        with pytest.raises(ValueError, match=r"--out .*r: another dwmr run \(pid \d+\) is writing it"):
            execute(spec, cwd / "r", rrd=False, figures=False)
    execute(spec, cwd / "r", rrd=False, figures=False)  # the claim is released
    assert folders.is_run_dir(cwd / "r")


@pytest.mark.slow
def test_concurrent_writers_on_one_out_end_with_one_complete_run(cwd):
    """Pairs of real processes on one --out: every pair ends with one complete run directory
    there (one of the two specs, never a mix), nothing else beside it, and every process either
    wrote it or was told, in one line, that another run was writing it."""
    first = subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", *FAST, "--out", "r"], cwd=cwd)
    assert first.returncode == 0
    for pair in range(3):
        procs = [subprocess.Popen([sys.executable, "-m", "dwmr", "run", "circle", *FAST, "--out", "r",
                                   "--T", T], cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                 for T in ("0.25", "0.5")]
        results = [(p.communicate(timeout=60)[1], p.returncode)[::-1] for p in procs]
        for code, err in results:
            assert code == 0 or (code == 2 and "another dwmr run" in err and len(err.strip().splitlines()) == 1), err
        metrics, why = rundir.verify_run(cwd / "r")
        assert why == "" and metrics["T"] in (0.25, 0.5)
        assert [p.name for p in cwd.iterdir()] == ["r"]


def test_a_killed_writers_temporary_is_removed_by_the_next_run_into_that_folder(cwd, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = cwd / folders._temp_name(cwd / "elsewhere", folders.TEMP_PREFIX)
    stale.mkdir()
    (stale / "signals.csv").write_text("k\n0\n")
    (stale / folders.MARKER).write_text(json.dumps({"format": folders.FORMAT, "version": 1, "complete": False,
                                                    "name": "elsewhere", "files": {},
                                                    "writer": {"pid": dead.pid, "host": os.uname().nodename}}))
    mine = cwd / ".dwmr-w-my-own-folder"  # a look-alike without dwmr's marker
    mine.mkdir()
    (mine / "data.txt").write_text("mine")
    assert run_cli(capsys, "--out", "o")[0] == 0
    assert not stale.exists() and (mine / "data.txt").read_text() == "mine"


def test_a_writer_on_another_host_is_alive_whatever_its_pid_here(cwd, capsys):
    """On a shared filesystem (a Ray cluster writing into one study folder) a temporary's writer may
    run on another node, where its pid means nothing here. A pid that is dead on this host, written
    beside another host's name: the writer counts as alive (with this host's name it does not), its
    temporary for another run is left whole, and a run into the folder it claims is refused in one
    line, leaving the temporary as it was."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    here, there = os.uname().nodename, "another-node-" + os.uname().nodename
    assert not folders.owner_alive({"writer": {"pid": dead.pid, "host": here}})
    assert folders.owner_alive({"writer": {"pid": dead.pid, "host": there}})
    marker = {"format": folders.FORMAT, "version": 1, "complete": False, "files": {},
              "writer": {"pid": dead.pid, "host": there}}
    for name in ("elsewhere", "o"):
        tmp = cwd / folders._temp_name(cwd / name, folders.TEMP_PREFIX)
        tmp.mkdir()
        (tmp / "signals.csv").write_text("k\n0\n")
        (tmp / folders.MARKER).write_text(json.dumps({**marker, "name": name}))
    before = tree(cwd)
    code, err = run_cli(capsys, "--out", "o")
    assert code == 2 and err.strip().count("\n") == 0
    assert f"another dwmr run (pid {dead.pid}) is writing it" in err
    assert tree(cwd) == before
    assert run_cli(capsys, "--out", "p")[0] == 0  # a run beside them leaves both as they were
    assert {k: v for k, v in tree(cwd).items() if not k.startswith("p")} == before


def test_a_claim_cut_short_before_its_marker_is_removed_and_nothing_that_holds_more(cwd, capsys):
    """A writer killed between the mkdir of its temporary and its marker (both under the folder's
    lock) leaves it empty or holding only the partial marker: the next run into the folder removes
    it. A marker-less look-alike holding anything else, or a set-aside folder without a marker,
    is left alone."""
    empty = cwd / (folders.TEMP_PREFIX + "0" * 16)
    empty.mkdir()
    partial = cwd / (folders.TEMP_PREFIX + "1" * 16)
    partial.mkdir()
    (partial / (folders.MARKER + ".part")).write_text('{"format": "dwmr-r')
    holds = cwd / (folders.TEMP_PREFIX + "2" * 16)
    holds.mkdir()
    (holds / (folders.MARKER + ".part")).write_text("{}")
    (holds / "notes.txt").write_text("mine")
    aside = cwd / (folders.ASIDE_PREFIX + "3" * 16)
    aside.mkdir()
    assert run_cli(capsys, "--out", "o")[0] == 0
    assert not empty.exists() and not partial.exists()
    assert (holds / "notes.txt").read_text() == "mine" and aside.is_dir()


def test_run_folders_respect_the_umask(cwd, capsys):
    old = os.umask(0o022)
    try:
        assert run_cli(capsys, "--out", "deep/er/r")[0] == 0
    finally:
        os.umask(old)
    for p in (cwd / "deep", cwd / "deep" / "er", cwd / "deep" / "er" / "r"):
        assert p.stat().st_mode & 0o777 == 0o755, p


def test_metrics_json_is_strict_json_with_null_for_non_finite_values(tmp_path):
    """A MuJoCo run's config holds the inner loop's integral band, infinite by default."""
    execute(RunSpec(path="circle", T=1.0), tmp_path / "r", rrd=False, figures=False)
    text = (tmp_path / "r" / "metrics.json").read_text()
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON token {c}"))
    assert '"integral_band": null' in text  # inf: the integrator always runs
    assert folders.dumps({"a": float("inf"), "b": [float("nan"), 1.5]}) == '{\n  "a": null,\n  "b": [\n    null,\n    1.5\n  ]\n}\n'


@pytest.mark.parametrize("args", [
    ["--init-error", "-0.05,0,0"], ["--init-error", "-5e-2,-0.01,-.1"], ["--poles-et1", "0.9"],
])
def test_negative_first_values_parse_in_comma_lists(cwd, capsys, args):
    code, err = run_cli(capsys, "--out", "r", *args)
    assert code == 0, err
    first = float(args[1].split(",")[0])
    if args[0] == "--init-error":
        spec = json.loads((cwd / "r" / "metrics.json").read_text())["config"]["spec"]
        assert spec["init_error"][0] == first


@pytest.mark.parametrize("args, names", [
    (["--T", "0_5"], "--T"), (["--T", "0x1"], "--T"), (["--T", "inf"], "--T"), (["--eps", "5e"], "--eps"),
    (["--init-error", "0,0_1,0"], "--init-error"), (["--plant", "mujoco", "--fault", "delay_s=1_0"], "delay_s"),
    (["--plant", "mujoco", "--fault", "seed=0x3"], "seed"), (["--controller-option", "eps=nan"], "eps"),
    (["--plant", "mujoco", "--plant-option", "model.wheel_radius=6_5e-2"], "--plant-option model"),
    (["--plant", "mujoco", "--fault", "seed=1", "--fault", "seed=2"], "--fault seed is given twice"),
    (["--plant", "mujoco", "--fault", "seed=1", "--plant-option", "faults.seed=2"], "seed is given twice"),
    (["--controller-option", "eps=0.1", "--controller-option", "eps=0.2"], "--controller-option eps is given twice"),
])
def test_numbers_are_plain_decimal_or_scientific_and_a_fault_is_given_once(cwd, capsys, args, names):
    code, err = run_cli(capsys, "--out", "r", *args)
    assert code == 2 and names in err and len(err.strip().splitlines()) == 1, err
    assert list(cwd.iterdir()) == []


def _wait_for(predicate, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_during_a_run_is_one_line_and_leaves_the_previous_run(cwd, signum, code):
    """A real signal to a real `dwmr run` process while it writes: one line, exit 128 + signal,
    no traceback, the previous run at --out byte for byte, no temporary left behind."""
    assert subprocess.run([sys.executable, "-m", "dwmr", "run", "circle", *FAST, "--out", "r"], cwd=cwd).returncode == 0
    before = tree(cwd)
    proc = subprocess.Popen([sys.executable, "-m", "dwmr", "run", "paper", "--T", "0.01", "--no-rrd",
                             "--no-figures", "--out", "r"], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        _wait_for(lambda: any(p.name.startswith(folders.TEMP_PREFIX) for p in cwd.iterdir()))
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == code
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err and "Traceback" not in err, err
    assert tree(cwd) == before


def test_a_users_folder_in_place_of_a_listed_file_makes_it_not_a_run_directory(cwd, capsys):
    """Only names were checked once: a folder of the user's named like a listed file was deleted."""
    assert run_cli(capsys, "--out", "r")[0] == 0
    (cwd / "r" / "signals.csv").unlink()
    (cwd / "r" / "signals.csv").mkdir()
    (cwd / "r" / "signals.csv" / "notes.txt").write_text("mine")
    before = tree(cwd)
    code, err = run_cli(capsys, "--out", "r")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "signals.csv is not a plain file" in err, err
    assert tree(cwd) == before


def test_hidden_folders_with_dwmr_like_names_are_never_touched(cwd, capsys):
    """Only dwmr's exact temporary names whose marker names the target they hash from, and whose
    writer is dead, are removed or put back: a user's copies, whatever they are called, are not."""
    assert run_cli(capsys, "--out", "r")[0] == 0
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    marker = json.loads((cwd / "r" / folders.MARKER).read_text())
    own_hash = folders._temp_name(cwd / "r", folders.ASIDE_PREFIX)
    copies = {
        ".dwmr-w-backup": marker,  # a backup of a run
        folders.ASIDE_PREFIX + "0" * 16 + f"-{dead.pid}": {**marker, "writer": {**marker["writer"], "pid": dead.pid}},
        own_hash + f"-{dead.pid}": marker,  # its marker names another writer than its pid
        folders.TEMP_PREFIX + "f" * 16: {**marker, "complete": False, "writer": {**marker["writer"], "pid": dead.pid}},
    }
    for name, m in copies.items():
        (cwd / name).mkdir()
        for f in (cwd / "r").iterdir():
            (cwd / name / f.name).write_bytes(f.read_bytes())
        (cwd / name / folders.MARKER).write_text(json.dumps(m))
    (cwd / ".dwmr-w-backup" / "notes.txt").write_text("mine")
    (cwd / ".dwmr-w-mine").mkdir()  # empty, but not of dwmr's pattern
    (cwd / "r").rename(cwd / "old-r")  # the copies' target free: nothing may be put back there
    before = tree(cwd)
    assert run_cli(capsys, "--out", "o")[0] == 0
    assert {k: v for k, v in tree(cwd).items() if not k.startswith("o/") and k != "o"} == before


def test_out_through_the_parent_replaces_the_run(cwd, capsys):
    assert run_cli(capsys, "--out", "r", "--T", "0.5")[0] == 0
    code, err = run_cli(capsys, "--out", "r/../r", "--T", "0.25")
    assert code == 0, err
    assert json.loads((cwd / "r" / "metrics.json").read_text())["T"] == 0.25
    assert sorted(p.name for p in cwd.iterdir()) == ["r"]


def test_a_replacement_that_fails_midway_puts_the_old_run_back(cwd, capsys, monkeypatch):
    """A full disk or a vanished folder between the two renames: one line, exit 1, and the old run
    at --out as it was."""
    assert run_cli(capsys, "--out", "r")[0] == 0
    before = tree(cwd)
    rename = os.rename

    def failing(src, dst):
        if Path(src).name.startswith(folders.TEMP_PREFIX):
            raise OSError(28, "No space left on device", str(dst))
        rename(src, dst)

    monkeypatch.setattr(folders.os, "rename", failing)
    code, err = run_cli(capsys, "--out", "r", "--T", "0.25")
    assert code == 1 and err.strip().count("\n") == 0 and "No space left on device" in err, err
    assert tree(cwd) == before


def test_a_marker_write_that_fails_leaves_no_partial_file(tmp_path, monkeypatch):
    """The old run's marker is rewritten before it is set aside: a full disk then must not leave a
    `.part` file that would make the run no longer a run directory."""
    monkeypatch.setattr(folders.os, "replace", lambda *a: (_ for _ in ()).throw(OSError(28, "No space left")))
    with pytest.raises(OSError):
        folders.write_marker(tmp_path, {"format": folders.FORMAT, "files": {}})
    assert list(tmp_path.iterdir()) == []


def test_a_mount_point_is_refused_before_the_run(cwd, capsys, monkeypatch):
    (cwd / "mnt").mkdir()
    monkeypatch.setattr(rundir.os.path, "ismount", lambda p: Path(p) == cwd / "mnt")
    code, err = run_cli(capsys, "--out", "mnt")
    assert code == 2 and "is a mount point" in err and not any((cwd / "mnt").iterdir())


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE and SIGXFSZ as on Linux")
def test_a_disk_that_fills_while_run_rrd_is_written_fails_in_one_line(tmp_path):
    """A file-size limit makes every write past 300 kB fail, as a full disk does: the run ends
    with one line and status 1, promptly (rerun's own file sink once blocked here, or left a
    truncated run.rrd in a run reported as written), and nothing is left behind."""
    import resource

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))

    p = subprocess.run([sys.executable, "-m", "dwmr", "run", "paper", "--plant", "kinematic", "--no-figures",
                        "--out", "r"], cwd=tmp_path, preexec_fn=limit, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and p.stderr.strip().count("\n") == 0, p.stderr
    assert "File too large" in p.stderr and list(tmp_path.iterdir()) == []
