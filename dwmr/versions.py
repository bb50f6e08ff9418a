"""The versions a run uses, held against the lock the project's tables were produced with.

`dwmr/constraints.txt` is the lock: the exact version of every package that `pip install
".[test,ray,gym,video,docs,fast]"` brings, resolved on one day and read by pip as a constraints file
(`pip install -c dwmr/constraints.txt ...`, the README's Quick start and CI). The pyproject keeps
compatible ranges, so dwmr also installs into an environment of its own; there a different engine
version or CPU may move the figures of a sensitive run in their last digits or, for an
ill-conditioned one, by more (docs: "Numbers and their spread"), and `dwmr versions` says which
packages differ from the lock.
"""
from __future__ import annotations

import functools
import platform
import re
from importlib import metadata, resources

# the packages a run's figures depend on, recorded in every metrics.json (key `versions`)
RUN_PACKAGES = ("dwmr", "numpy", "scipy", "mujoco", "dm_control", "rerun-sdk")


def canonical(name: str) -> str:
    """A distribution's name as pip compares them (PEP 503): dm_control == dm-control."""
    return re.sub(r"[-_.]+", "-", name).lower()


@functools.cache
def locked() -> dict[str, str]:
    """{canonical name: version} of the lock (the `name==version` lines of dwmr/constraints.txt)."""
    text = resources.files("dwmr").joinpath("constraints.txt").read_text()
    pins = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, sep, version = line.partition("==")
            if not sep:
                raise ValueError(f"dwmr/constraints.txt: expected NAME==VERSION, got {line!r}")
            pins[canonical(name.split("[", 1)[0])] = version.strip()
    return pins


@functools.cache  # importlib.metadata reads the installed files: ~7 ms a package, every run
def installed(name: str) -> str | None:
    """The installed version of a distribution, None if it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def run_versions() -> dict[str, str | None]:
    """metrics.json's `versions`: Python's and the run packages' installed versions."""
    return {"python": platform.python_version(), **{pkg: installed(pkg) for pkg in RUN_PACKAGES}}


def differences(names=None) -> list[str]:
    """'mujoco 4.0.1 (lock 4.2.0)' for each installed package (of `names`, default the lock's)
    whose version is not the lock's; dwmr itself is not compared."""
    lock = locked()
    out = []
    for name in (lock if names is None else [canonical(n) for n in names]):
        have, want = installed(name), lock.get(name)
        if name != "dwmr" and have is not None and want is not None and have != want:
            out.append(f"{name} {have} (lock {want})")
    return out


def report() -> str:
    """What `dwmr versions` prints: dwmr, Python, then every locked package, installed or not."""
    lock = locked()
    width = max(map(len, lock))
    rows = [f"dwmr {installed('dwmr')}, Python {platform.python_version()} ({platform.platform()})",
            f"{'package':<{width}}  {'installed':<12} lock"]
    for name in sorted(lock):
        have = installed(name)
        mark = "" if have == lock[name] else "  not installed (optional)" if have is None else "  DIFFERS"
        rows.append(f"{name:<{width}}  {have or '-':<12} {lock[name]}{mark}")
    diff = differences()
    rows.append(f"{len(diff)} installed package(s) differ from the lock: {', '.join(diff)}" if diff
                else "every installed package is the lock's version")
    return "\n".join(rows)


def as_text(run: dict[str, str | None]) -> str:
    """A run's `versions` as one line: 'python 3.11.7, dwmr 0.1.0, numpy 2.4.6, ...'."""
    return ", ".join(f"{name} {v}" for name, v in run.items() if v is not None)


def produced_by(texts) -> str:
    """The sentence a study's tables carry: the versions (as_text lines, from its results.csv's
    `versions` column) that produced its runs, and whether they are the lock's."""
    distinct = sorted({t for t in texts if t})
    if not distinct:
        return "Versions: not recorded (runs made before results.csv had a versions column)."
    lock = locked()
    parts = []
    for text in distinct:
        pins = dict(item.rsplit(" ", 1) for item in text.split(", "))
        off = [f"{n} {v} (lock {lock[canonical(n)]})" for n, v in pins.items()
               if n not in ("python", "dwmr") and canonical(n) in lock and lock[canonical(n)] != v]
        parts.append(f"{text} ({'the lock' if not off else 'not the lock: ' + ', '.join(off)})")
    return ("Produced with " if len(parts) == 1 else "Produced with several sets of versions: ") + "; ".join(parts) + "."
