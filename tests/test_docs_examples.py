"""Every shell and Python example of README.md and docs/ runs, as a reader would run it.

A page's fenced blocks run in order in a fresh folder of their own, which holds beforehand every
file the pages name (a block whose first line is `# NAME.py` or `# NAME.toml`: `my_law.py` of the
controller guide, say, which the config examples use), as a reader who followed the guide has it. What counts as an example, and how each is run:

- ```sh / ```bash: each command line (a trailing backslash continues it) runs with bash in that
  folder and must exit 0, with `python` and `dwmr` those of this interpreter's environment;
- ```python: a block whose first line is `# NAME.py` is written as that file (a module the page's
  commands use) and imported; any other block runs as a script;
- ```toml whose first line is `# NAME.toml` is written as that file, for the commands after it.

Five kinds of line cannot run as written here, and each is run in the closest way that still
fails when the example is wrong:
- `pip install ...` resolves with `--dry-run` from the repository root (it must succeed; nothing
  is installed or changed);
- `mkdocs build ...` builds into the page's folder, from the repository root (it needs the
  `docs` extra; without mkdocs the example is reported as not run);
- `python -m pytest ...`, the suite itself (CI runs it as the Quick start's second command), is
  collected with `--collect-only` from the repository root: its options must be valid and every
  test must collect;
- `python experiments/STUDY.py ...`, a whole study (up to an hour), runs with `--quick`, the small
  grid of the same study (the commands with `--report` then read that grid); `--check DESIGN`,
  which exits 1 when the design misses a target (a result, not an error), may exit 0 or 1 but not
  2 or with a traceback;
- a viewer (`rerun FILE`, `rerun &`, `dwmr run ... --spawn`) needs a display: with none, `rerun
  FILE` is replaced by `rerun rrd verify FILE` (the file must be a valid recording), a viewer
  started with `&` by a headless `rerun --serve-grpc` on the same port (so `--connect` has
  something to stream to), and `--spawn` must be refused with exit status 2 and one line.
  `rerun ... --web-viewer ...` (with or without `&`) runs as written, in the background: it is a
  server, which needs no display; it must serve its page, and is stopped at the block's end. A
  server started in a block stops the one before it (the examples are alternatives: one viewer at
  a time).

The examples take minutes (paper runs on MuJoCo, quick studies), so they are their own tier:
`python -m pytest -m examples` (CI runs it); the default run of the suite leaves them out.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted(p for p in (ROOT / "docs").rglob("*.md")
                                      if "results" not in p.relative_to(ROOT / "docs").parts)
FENCE = re.compile(r"(?ms)^```(\w*)\n(.*?)^```")
RUN = {"sh", "bash", "python"}
HAS_DISPLAY = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
STUDY = re.compile(r"^python (experiments/\w+\.py)\b")

@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # of the opening fence
    lang: str
    body: str

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    return [Block(page, text[:m.start()].count("\n") + 1, m.group(1), m.group(2))
            for m in FENCE.finditer(text)]


def named_file(block: Block) -> str | None:
    """`NAME.ext` when the block's first line is `# NAME.ext` (optionally `: a comment`)."""
    m = re.match(r"#\s*([\w.-]+\.(?:py|toml))\b", block.body)
    return m.group(1) if m else None


def commands(body: str) -> list[str]:
    """The block's command lines: continuations joined, comments and blank lines dropped."""
    out, pending = [], ""
    for raw in body.splitlines():
        line = pending + raw.strip()
        if line.endswith("\\"):
            pending = line[:-1].rstrip() + " "
            continue
        pending = ""
        if line and not line.startswith("#"):
            out.append(line)
    return out


def env() -> dict[str, str]:
    e = dict(os.environ, MPLBACKEND="Agg")
    e["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{e.get('PATH', '')}"
    return e


def sh(cmd: str, cwd: Path, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=cwd, env=env(), text=True,
                          capture_output=True, timeout=timeout)


def ok(result: subprocess.CompletedProcess, what: str) -> None:
    assert result.returncode == 0, (f"{what}: exit {result.returncode}\n"
                                    f"{result.stdout[-2000:]}\n{result.stderr[-3000:]}")


def wait_for_port(port: int, seconds: float = 20) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"nothing listens on port {port} after {seconds} s")


def strip_comment(cmd: str) -> str:
    """The command without a trailing `# comment`: the first `#` after a blank, outside quotes."""
    i = cmd.find("#")
    while i != -1:
        if i == 0 or cmd[i - 1].isspace():
            try:
                shlex.split(cmd[:i])  # balanced quotes before it: not inside a string
                return cmd[:i]
            except ValueError:
                pass
        i = cmd.find("#", i + 1)
    return cmd


class Runner:
    """Runs one page's examples in `folder`, keeping its background servers until `close`."""

    def __init__(self, folder: Path):
        self.folder, self.background = folder, []
        (folder / "experiments").symlink_to(ROOT / "experiments")

    def line(self, cmd: str, where: str) -> None:
        cmd = strip_comment(cmd).strip()
        what = f"{where}: {cmd}"
        if cmd.startswith("pip install"):
            for part in cmd.split("&&"):
                part = part.strip()
                if part.startswith("pip install"):
                    ok(sh(f"{sys.executable} -m pip install --dry-run --quiet " + part[len("pip install"):],
                          ROOT, timeout=600), what)
                else:
                    self.line(part, where)
            return
        if cmd.startswith("mkdocs build"):
            if shutil.which("mkdocs", path=env()["PATH"]) is None:
                pytest.skip(f"{what}: mkdocs is not installed (the docs extra)")
            args = re.sub(r"--site-dir\s+\S+", "", cmd[len("mkdocs build"):])
            ok(sh(f"mkdocs build {args} --site-dir {self.folder / 'site'}", ROOT), what)
            return
        if cmd.startswith("python -m pytest"):
            ok(sh(f"{sys.executable} -m pytest --collect-only -q " + cmd[len("python -m pytest"):], ROOT,
                  timeout=600), what)
            return
        study = STUDY.match(cmd)
        if study and "--report" not in cmd and "--quick" not in cmd:
            cmd += " --quick"
        if study and "--check" in cmd:
            r = sh(cmd, self.folder)
            assert r.returncode in (0, 1) and "Traceback" not in r.stderr, (
                f"{what}: exit {r.returncode}\n{r.stderr[-3000:]}")
            return
        if cmd.endswith("&") or re.match(r"^rerun\b.*--web-viewer", cmd):
            self.start(cmd.rstrip("&").strip(), what)
            return
        if not HAS_DISPLAY:
            if re.match(r"^rerun \S+\.rrd$", cmd):
                cmd = "rerun rrd verify " + cmd.split()[1]
            elif re.match(r"^dwmr run .*--spawn\b", cmd):
                r = sh(cmd, self.folder)
                assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, (
                    f"{what}: without a display --spawn must be refused in one line, exit 2; "
                    f"got {r.returncode}: {r.stderr[-1000:]}")
                return
        ok(sh(cmd, self.folder), what)

    def start(self, cmd: str, what: str) -> None:
        self.close()  # one viewer at a time
        if cmd == "rerun" and not HAS_DISPLAY:
            cmd = "rerun --serve-grpc --port 9876"  # the native viewer's port, headless
        port = 9090 if "--web-viewer" in cmd else 9876
        proc = subprocess.Popen(["bash", "-c", f"exec {cmd}"], cwd=self.folder, env=env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        self.background.append(proc)
        try:
            wait_for_port(port)
        except AssertionError as e:
            raise AssertionError(f"{what}: {e}") from None

    def close(self) -> None:
        for proc in self.background:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=20)
        self.background.clear()


def named_files() -> dict[str, str]:
    """Every file the pages name, by name: each name once."""
    files = [(named_file(b), b) for p in PAGES for b in blocks(p) if b.lang in ("toml", "python")]
    named = {}
    for name, block in files:
        if name:
            assert name not in named, f"{block.where}: {name} is named twice"
            named[name] = block.body
    return named


def run_page(page: Path, folder: Path) -> int:
    runner, ran = Runner(folder), 0
    for name, body in named_files().items():
        (folder / name).write_text(body)
    try:
        for block in blocks(page):
            name = named_file(block)
            if block.lang == "python":
                script = folder / (name or f"example_{block.line}.py")
                script.write_text(block.body)
                ok(sh(f"{sys.executable} {script.name}", folder), block.where)
                ran += 1
            elif block.lang in ("sh", "bash"):
                for cmd in commands(block.body):
                    runner.line(cmd, block.where)
                runner.close()
                ran += 1
    finally:
        runner.close()
    return ran


def examples_of(page: Path) -> list[Block]:
    return [b for b in blocks(page) if b.lang in RUN]


@pytest.mark.slow
@pytest.mark.examples
@pytest.mark.parametrize("page", [p for p in PAGES if examples_of(p)],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_every_example_of_the_page_runs(page: Path, tmp_path: Path) -> None:
    assert run_page(page, tmp_path) == len(examples_of(page))


def test_the_pages_name_each_file_once() -> None:
    assert {"my_law.py", "exp.toml", "grid.toml", "loop.toml"} <= set(named_files())


def test_the_rules_see_every_block_kind() -> None:
    """A fenced block of another language is data shown, not an example: the pages use only
    these (a new language would need a rule here before its examples can be trusted)."""
    langs = {b.lang for p in PAGES for b in blocks(p)}
    assert langs <= RUN | {"toml", "text", ""}, langs


def test_commands_join_continuations_and_drop_comments() -> None:
    body = "# a comment\ndwmr run circle \\\n    --T 0.2   # two lines\n\nrerun x.rrd\n"
    assert commands(body) == ["dwmr run circle --T 0.2   # two lines", "rerun x.rrd"]
    assert strip_comment("dwmr run circle --T 0.2   # two lines").strip() == "dwmr run circle --T 0.2"
    assert strip_comment("echo '#not a comment' # but this is").strip() == "echo '#not a comment'"


def test_the_readmes_links_name_files_of_the_repository() -> None:
    """The README is read on its own (not built into the site): its relative links and pictures
    must name files that exist."""
    text = (ROOT / "README.md").read_text()
    targets = [t.split("#")[0] for t in re.findall(r"\]\(([^)\s]+)\)", text) if "://" not in t]
    missing = [t for t in targets if t and not (ROOT / t).exists()]
    assert targets and not missing, missing


def test_the_readmes_headline_table_is_the_studys_own():
    """The README's results table is a copy of docs/results/headline.md, which the sampling study's
    --report writes from its results.csv: never typed, never stale."""
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- headline:[^\n]*-->\n(.*?)<!-- headline end -->", readme, re.S)
    assert m, "the README has no headline block"
    assert m.group(1).strip() == (ROOT / "docs" / "results" / "headline.md").read_text().strip()
