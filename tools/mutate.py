"""Mutation test of the suite: does each of a list of realistic one-line bugs make a test fail?

Each mutant is (file, the exact original line, its replacement). For each mutant, one at a time,
the checkout's files (tracked and untracked, not ignored) are copied to a temporary directory,
the one line is replaced there, and the tests are run in that copy (`python -m pytest -x -q` by
default). A mutant is *killed* when the tests fail and *survived* when they pass. The checkout is
never modified. A mutant whose original line is not found exactly once fails the whole run at
once (the code moved: update the mutant, do not let it pass silently).

    python tools/mutate.py                 # every mutant, the whole suite each (minutes: see README)
    python tools/mutate.py --e2e           # only the end-to-end runs (test_cli, test_faults, test_testbed)
    python tools/mutate.py --only K1 L2    # some mutants
    python tools/mutate.py --list          # the mutants, without running anything

Runs are serial (one pytest at a time) so that the machine stays usable. Not collected by
pytest (it lives outside tests/ and is not named test_*).
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
E2E = ("tests/test_cli.py", "tests/test_faults.py", "tests/test_testbed.py")
# the quick unit tests, run first (the rest of tests/ follows in name order)
FAST_FIRST = ("tolerances", "kinematics", "tracking", "evaluation", "model", "inner_loop", "prototype", "faults",
              "sweep")


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    original: str  # the line as it is in the file, without its indentation
    replacement: str  # the same line mutated, without indentation
    what: str  # the bug it stands for


MUTANTS = [
    # kinematics
    Mutant("K1", "dwmr/model/kinematics.py",
           "return np.stack([(u1 + l * u2) / r, (u1 - l * u2) / r], axis=-1)",
           "return np.stack([(u1 + 2 * l * u2) / r, (u1 - 2 * l * u2) / r], axis=-1)",
           "wheel-speed map: turning term doubled (the full axle instead of half of it)"),
    Mutant("K2", "dwmr/model/kinematics.py",
           "return theta + 0.5 * T * u2",
           "return theta + T * u2",
           "exact model: chord along the final heading instead of the mean one"),
    Mutant("K3", "dwmr/model/kinematics.py",
           "return np.stack([0.5 * r * (wr + wl), 0.5 * r * (wr - wl) / l], axis=-1)",
           "return np.stack([0.5 * r * (wr + wl), r * (wr - wl) / l], axis=-1)",
           "forward wheel map: yaw rate doubled"),
    # the paper's laws
    Mutant("L1", "dwmr/controllers/paper.py",
           'law = self.mode if self.mode != "commuted" else ("w_tilde" if dist < self.eps else "w")',
           'law = self.mode if self.mode != "commuted" else ("w_tilde" if dist < 2 * self.eps else "w")',
           "commutation band of eq. 21 twice as wide"),
    Mutant("L2", "dwmr/controllers/paper.py",
           "nabla1 = y1d[k + 2] - g.k1 * e1p - g.k0 * e1",
           "nabla1 = y1d[k + 2] + g.k1 * e1p - g.k0 * e1",
           "law w: sign of the k1 gain flipped"),
    Mutant("L3", "dwmr/controllers/paper.py",
           "v1 = yt1d[k + 1] - g.kt0 * et1",
           "v1 = yt1d[k + 1] + g.kt0 * et1",
           "law w~: sign of the k~0 gain flipped"),
    Mutant("L4", "dwmr/controllers/paper.py",
           "nabla2 = y2d[k + 3] - g.m2 * e2pp - g.m1 * e2p - g.m0 * e2",
           "nabla2 = y2d[k + 3] - g.m2 * e2pp - g.m1 * e2 - g.m0 * e2p",
           "w2: m1 and m0 applied to each other's error"),
    Mutant("L5", "dwmr/controllers/robust.py",
           "b_t = yt1d[1] - g.kt0 * et1 - (x1 * math.cos(gamma) + x2 * math.sin(gamma))  # law w~: 2 psi w1 = b_t",
           "b_t = yt1d[1] + g.kt0 * et1 - (x1 * math.cos(gamma) + x2 * math.sin(gamma))  # law w~: 2 psi w1 = b_t",
           "exact_robust: sign of law w~'s gain flipped in the blend"),
    # gains
    Mutant("G1", "dwmr/model/gains.py",
           "k1, k0 = coefficients(self.e1).tolist()",
           "k0, k1 = coefficients(self.e1).tolist()",
           "law w's two gains swapped"),
    Mutant("G2", "dwmr/model/gains.py",
           "if len(set(poles)) != n:",
           "if len(set(poles)) > n:",
           "Assumption 4.1: repeated poles no longer refused"),
    # baselines
    Mutant("B1", "dwmr/controllers/euler.py",
           "self.c1, self.c0 = -(p[0] + p[1]), p[0] * p[1]",
           "self.c1, self.c0 = (p[0] + p[1]), p[0] * p[1]",
           "Euler-model law: sign of c1 flipped"),
    Mutant("B2", "dwmr/controllers/dfl.py",
           "self._xi = xi + T * a",
           "self._xi = xi + 0.5 * T * a",
           "DFL: integrator advanced by T / 2"),
    Mutant("B3", "dwmr/controllers/kanayama.py",
           "omega = wr + vr * (self.ky * ey + self.ktheta * math.sin(eth))",
           "omega = wr + vr * (self.ky * ey - self.ktheta * math.sin(eth))",
           "Kanayama: sign of the heading gain flipped"),
    Mutant("T1", "dwmr/controllers/lqr.py",
           "delta = -(k_e * proj.lateral + k_th * e_th)",
           "delta = -(k_e * proj.lateral - k_th * e_th)",
           "LQR steering: sign of the heading gain flipped"),
    Mutant("T2", "dwmr/controllers/pure_pursuit.py",
           "kappa = 2 * yg / d2 if d2 > 0 else 0.0",
           "kappa = yg / d2 if d2 > 0 else 0.0",
           "pure pursuit: the arc's curvature halved (misses the goal point)"),
    # the prototype's inner loop
    Mutant("I1", "dwmr/plants/prototype/motor.py",
           "coul = motor.coulomb if omega > 0 else (-motor.coulomb if omega < 0 else 0.0)",
           "coul = -motor.coulomb if omega > 0 else (motor.coulomb if omega < 0 else 0.0)",
           "friction feed-forward: Coulomb sign reversed"),
    Mutant("I2", "dwmr/plants/prototype/motor.py",
           "v = motor.gear * motor.ke * omega",
           "v = motor.ke * omega",
           "back-EMF feed-forward at the motor shaft's speed instead of the wheel's x N"),
    Mutant("I3", "dwmr/plants/prototype/kernel.py",
           "k_speed=1.0 / (cpw * W * dt),",
           "k_speed=1.0 / (cpw * (W + 1) * dt),",
           "speed estimate divided by one tick too many"),
    Mutant("I4", "dwmr/plants/prototype/kernel.py",
           "if er <= 0.0:",
           "if er >= 0.0:",
           "anti-windup: the right wheel's integrator winds up while saturated"),
    # odometry
    Mutant("O1", "dwmr/plants/prototype/kernel.py",
           "ds *= sin(h) / h",
           "ds *= 1.0",
           "odometry: a midpoint step instead of the exact arc"),
    Mutant("O2", "dwmr/plants/prototype/odometry.py",
           "return 0.5 * rm / cpw, 0.5 * rd / cpw, 0.5 * rm / (l * cpw), 0.5 * rd / (l * cpw)",
           "return 0.5 * rm / cpw, 0.5 * rd / cpw, 0.5 * rm / (2 * l * cpw), 0.5 * rd / (l * cpw)",
           "odometry: heading increments over the full axle"),
    # evaluation
    Mutant("E1", "dwmr/logs/evaluation.py",
           '"iae": float(T * pos.sum()),',
           '"iae": float(pos.sum()),',
           "IAE without the sample period"),
    Mutant("E2", "dwmr/logs/evaluation.py",
           "self.c = self.start + R[:, None] * np.column_stack([-np.sin(self.theta), np.cos(self.theta)])",
           "self.c = self.start + R[:, None] * np.column_stack([np.sin(self.theta), -np.cos(self.theta)])",
           "path deviation: arc centre on the wrong side"),
    # transient metrics
    Mutant("M1", "dwmr/logs/evaluation.py",
           "settled = 0 if len(outside) == 0 else outside[-1] + 1",
           "settled = 0 if len(outside) == 0 else outside[-1]",
           "settling time: the last sample outside the band taken for the settling sample (one sample early)"),
    Mutant("M2", "dwmr/logs/evaluation.py",
           '"settling_time_s": float(settled * T) if settled < len(pos) else None,',
           '"settling_time_s": float(settled * T),',
           "settling time: a run that never settles reports a time instead of None"),
    # speed profiles
    Mutant("P1", "dwmr/model/paths/profile.py",
           "v = np.minimum(v, self.wheel_max * NOMINAL.wheel_radius / (1 + NOMINAL.half_axle * k))",
           "v = np.minimum(v, self.wheel_max * NOMINAL.wheel_radius / (1 + 2 * NOMINAL.half_axle * k))",
           "wheel-speed limit more conservative than the kinematics (the full axle in the outer wheel's speed)"),
    # odometry calibration
    Mutant("C1", "dwmr/model/calibration.py",
           "w_l = (u[:, 0] - 0.5 * bo * u[:, 1]) / ro_l",
           "w_l = (u[:, 0] - 0.5 * bo * u[:, 1]) / ro_r",
           "UMBmark model: the left wheel's speed through the right wheel's radius"),
    # run folders
    Mutant("R1", "dwmr/runs/folders.py",
           'if who.get("host") != socket.gethostname() or not isinstance(pid, int) or pid <= 0:',
           "if not isinstance(pid, int) or pid <= 0:",
           "temporary's owner check: the pid alone, a writer on another host taken for dead and its temporary removed"),
    # figures
    Mutant("F1", "dwmr/views/figures.py",
           'Row("e3", r"$e_3 = \\theta_0 - \\theta_{0d}$ [mrad]", "tab:green", False, "odometry", 1000.0, true.get("e3"))]',
           'Row("e3", r"$e_3 = \\theta_0 - \\theta_{0d}$ [mrad]", "tab:green", False, "odometry", 1.0, true.get("e3"))]',
           "Fig. 9: the heading panel's odometry curve in rad on its mrad axis (1000x too small)"),
    # the sweep
    Mutant("S1", "dwmr/runs/sweep.py",
           "if done is not None:",
           "if False:",
           "sweep: finished runs recomputed on restart"),
    Mutant("S3", "dwmr/runs/sweep.py",
           "for i in todo:  # a run a worker finished while the stop came, before its row did",
           "for i in []:  # a run a worker finished while the stop came, before its row did",
           "sweep interrupt: a run a worker finished as the stop came gets no row (the fix of face478 undone)"),
    Mutant("S2", "dwmr/runs/sweep.py",
           "key = json.dumps([spec.as_config(), spec.user_sources()], sort_keys=True)",
           "key = json.dumps([spec.path, spec.T], sort_keys=True)",
           "sweep: run id from the path and T only (runs differing otherwise collide)"),
]


def checkout_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=root,
                         capture_output=True, text=True, check=True).stdout
    return [f for f in out.splitlines() if (root / f).is_file()]


def link_package_dirs(tree: Path) -> None:
    """Packages that pyproject.toml maps to another folder (dwmr.models = models/) are linked into
    the copy, so that the copy imports its own files, not the installed ones."""
    config = tomllib.loads((tree / "pyproject.toml").read_text())
    for package, folder in config.get("tool", {}).get("setuptools", {}).get("package-dir", {}).items():
        link = tree.joinpath(*package.split("."))
        if package and not link.exists():
            link.symlink_to(os.path.relpath(tree / folder, link.parent), target_is_directory=True)


def apply(mutant: Mutant, tree: Path) -> None:
    """Replace the mutant's line in `tree` (keeping its indentation); ValueError unless found once."""
    path = tree / mutant.file
    lines = path.read_text().splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.strip() == mutant.original]
    if len(hits) != 1:
        raise ValueError(f"mutant {mutant.id}: the line {mutant.original!r} occurs {len(hits)} times in "
                         f"{mutant.file} (expected once): update the mutant")
    i = hits[0]
    indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
    lines[i] = indent + mutant.replacement + "\n"
    path.write_text("".join(lines))


def check_all(mutants: list[Mutant]) -> None:
    """Every mutant applies to the checkout as it is (on a scratch copy of its file)."""
    with tempfile.TemporaryDirectory() as tmp:
        for m in mutants:
            dst = Path(tmp) / m.id / m.file
            dst.parent.mkdir(parents=True)
            shutil.copy2(ROOT / m.file, dst)
            apply(m, Path(tmp) / m.id)


def suite_order(tree: Path) -> list[str]:
    """Every test file of the suite, the fast unit tests first: a killed mutant then fails within
    seconds instead of after the slow end-to-end and study tests (-x stops at the first failure)."""
    files = sorted(str(p.relative_to(tree)) for p in (tree / "tests").glob("test_*.py"))
    first = [f"tests/test_{name}.py" for name in FAST_FIRST]
    return [f for f in first if f in files] + [f for f in files if f not in first]


def run_tests(tree: Path, pytest_args: list[str], timeout: float) -> tuple[str, str, float]:
    """('killed' | 'survived' | 'timeout' | 'error', the first failure or the summary line, seconds)."""
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *pytest_args]
    t0 = time.perf_counter()
    # its own process group, so that an interrupted mutation run takes its pytest (and the
    # pytest's subprocesses) with it
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", f"no result in {timeout:.0f} s", time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    wall = time.perf_counter() - t0
    lines = out.strip().splitlines()
    failed = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
    summary = f"exit status {proc.returncode}: " + (lines[-1] if lines else err.strip()[-300:])
    # pytest: 0 all passed, 1 a test failed, 2 an error while collecting (e.g. an import failed);
    # anything else (an internal error, a signal) says nothing about the tests
    status = {0: "survived", 1: "killed", 2: "killed"}.get(proc.returncode, "error")
    return status, (failed[0] if failed else summary), wall


def _terminate(signum, frame):
    print(f"mutate.py: stopped by {signal.Signals(signum).name}; the copy and its pytest are removed", file=sys.stderr)
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    for signum in (signal.SIGINT, signal.SIGTERM):  # a stopped run removes its copy and its pytest, quietly
        signal.signal(signum, _terminate)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    ap.add_argument("--e2e", action="store_true", help=f"run only the end-to-end tests ({', '.join(E2E)})")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per mutant (default 1800)")
    ap.add_argument("pytest_args", nargs="*", help="tests to run instead of the whole suite")
    args = ap.parse_args(argv)
    known = {m.id for m in MUTANTS}
    unknown = set(args.only or ()) - known
    if unknown:
        ap.error(f"--only: unknown mutant(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(known))}")
    mutants = [m for m in MUTANTS if not args.only or m.id in args.only]
    try:
        check_all(mutants)  # before spending minutes: every line must still be where it was
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    if args.list:
        for m in mutants:
            print(f"{m.id:3} {m.file}: {m.what}\n      - {m.original}\n      + {m.replacement}")
        return 0
    pytest_args = list(args.pytest_args) or (list(E2E) if args.e2e else suite_order(ROOT))
    files = checkout_files(ROOT)
    with tempfile.TemporaryDirectory(prefix="dwmr-mutate-") as tmp:
        tree = Path(tmp) / "tree"
        for f in files:
            (tree / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, tree / f)
        link_package_dirs(tree)
        probe = subprocess.run([sys.executable, "-c", "import dwmr, dwmr.models; print(dwmr.__file__); "
                                "print(dwmr.models.__file__)"], cwd=tree,
                               env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True)
        seen = probe.stdout.split()
        if len(seen) != 2 or not all(f.startswith(str(tree)) for f in seen):
            print(f"the copy's dwmr is not the one imported ({probe.stdout.strip() or probe.stderr.strip()})")
            return 1
        what = "the whole suite (tests/, the quick unit tests first)" if not (args.pytest_args or args.e2e) \
            else " ".join(pytest_args)
        print(f"{len(mutants)} mutants, each against: python -m pytest -x -q {what}", flush=True)
        status, detail, wall = run_tests(tree, pytest_args, args.timeout)
        if status != "survived":
            print(f"the unmutated tree does not pass ({detail}): nothing to measure")
            return 1
        print(f"unmutated: passes in {wall:.0f} s", flush=True)
        results = []
        for m in mutants:
            original = (tree / m.file).read_text()
            apply(m, tree)
            try:
                status, detail, wall = run_tests(tree, pytest_args, args.timeout)
            finally:
                (tree / m.file).write_text(original)
            results.append((m, status))
            print(f"{m.id:3} {status:8} {wall:5.0f} s  {m.what}\n      {detail}", flush=True)
    killed = sum(status == "killed" for _, status in results)
    print(f"\nkilled {killed} of {len(results)} mutants ({100 * killed / len(results):.0f} %)")
    survivors = [f"{m.id} ({status})" for m, status in results if status != "killed"]
    if survivors:
        print("not killed: " + ", ".join(survivors))
    return 0 if not survivors else 3


if __name__ == "__main__":
    sys.exit(main())
