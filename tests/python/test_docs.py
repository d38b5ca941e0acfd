"""Docs that run: every shell and Python block of README.md and docs/*.md runs as written.

One test per fenced block whose info string is bash, sh, shell, console or python (id:
`file:line` of the opening fence). The conventions are in docs/index.md, "Commands in these
pages"; in short:

- a block runs in a fresh temporary directory in which `examples`, `tests` and `.venv` are
  symlinks to the repository's (the venv is the one running this test), so that outputs such as
  `out/...` land there, never in the repository; the venv's `bin` is first on PATH,
  MPLBACKEND=Agg;
- bash, sh and shell blocks run as one script with `bash -euo pipefail`; python blocks run as
  one script with the venv's python; console blocks are transcripts: every `$ ` line is a
  command (run by `bash -euo pipefail`), and the lines up to the next command are its expected
  output, line by line, where `...` stands for any text within a line;
- HTML comments directly above the fence (one directive per line) change that:
  `<!-- docs-test: skip: REASON -->` (REASON names where the block is run instead),
  `<!-- docs-test: in-repo -->` (run in the repository root, for the scripts that work on the
  repository itself), `<!-- docs-test: expect-files: PATH ... -->` (each file exists, is not
  empty and was written by the block), `<!-- docs-test: expect-output: REGEX -->` (re.search
  on the block's stdout, MULTILINE);
- each block has a timeout of TIMEOUT seconds; a failure reports its stdout and stderr.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHELL = {"bash", "sh", "shell"}
LANGUAGES = SHELL | {"console", "python"}
#: Repository folders a block sees under its own relative name (the docs' paths).
LINKS = ("examples", "tests")
#: The venv running this test, linked as `.venv`: `source .venv/bin/activate` runs as written.
VENV = Path(sys.prefix)
TIMEOUT = 300.0
DIRECTIVE = re.compile(r"^\s*<!--\s*docs-test:\s*(?P<body>.*?)\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})\s*(?P<info>[^\s`]*)")
#: The first line of an untagged block that would be a command or a Python snippet.
COMMAND_START = re.compile(r"^\s*(\$ |drivefeel\b|bash\b|source\b|python\b|pip\b|import\b|from\b)")


@dataclass
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    lang: str
    code: str
    skip: str | None = None
    in_repo: bool = False
    expect_files: list[str] = field(default_factory=list)
    expect_output: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"


def _apply(block: Block, body: str) -> None:
    """One `docs-test:` directive; a malformed one is recorded as an error of the block."""
    name, _, arg = body.partition(":")
    name, arg = name.strip(), arg.strip()
    if name == "skip":
        if not arg:
            block.errors.append("skip needs a reason naming where the block is run instead")
        block.skip = arg
    elif name == "in-repo" and not arg:
        block.in_repo = True
    elif name == "expect-files" and arg:
        block.expect_files += shlex.split(arg)
    elif name == "expect-output" and arg:
        try:
            re.compile(arg)
        except re.error as e:
            block.errors.append(f"expect-output: bad regex {arg!r}: {e}")
        block.expect_output.append(arg)
    else:
        block.errors.append(f"unknown or malformed directive 'docs-test: {body}'")


def fences(lines: list[str]) -> Iterator[tuple[int, str, list[str]]]:
    """Every fenced block: (index of its opening line, info string in lower case, body with
    the fence's indent removed)."""
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, indent = m["fence"], len(m["indent"])
        end = i + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        body = [ln[indent:] if ln[:indent].strip() == "" else ln for ln in lines[i + 1 : end]]
        yield i, m["info"].lower(), body
        i = end + 1


def parse(page: Path) -> tuple[list[Block], list[tuple[int, str]], list[tuple[int, str]]]:
    """The page's runnable blocks; directives that stand above no fence (line, text); untagged
    blocks (line, first line)."""
    lines = page.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    untagged: list[tuple[int, str]] = []
    used: set[int] = set()
    for i, info, body in fences(lines):
        if info in LANGUAGES:
            block = Block(page, i + 1, info, "\n".join(body) + "\n")
            j = i - 1
            while j >= 0 and DIRECTIVE.match(lines[j]):
                used.add(j)
                j -= 1
            for k in range(j + 1, i):
                _apply(block, DIRECTIVE.match(lines[k])["body"])  # type: ignore[index]
            blocks.append(block)
        elif info == "":
            first = next((ln for ln in body if ln.strip()), "")
            untagged.append((i + 1, first))
    orphans = [
        (n + 1, ln.strip()) for n, ln in enumerate(lines) if DIRECTIVE.match(ln) and n not in used
    ]
    return blocks, orphans, untagged


BLOCKS = [b for page in PAGES for b in parse(page)[0]]


def toml_blocks(page: Path) -> list[tuple[str, str]]:
    """The page's ```toml blocks: (page:line, text). Model and table excerpts must be valid
    TOML as written (a schematic that is not goes in a ```text block)."""
    lines = page.read_text(encoding="utf-8").splitlines()
    where = page.relative_to(REPO)
    return [(f"{where}:{i + 1}", "\n".join(b)) for i, info, b in fences(lines) if info == "toml"]


TOML_BLOCKS = [b for page in PAGES for b in toml_blocks(page)]


@pytest.mark.parametrize("where,text", TOML_BLOCKS, ids=[w for w, _ in TOML_BLOCKS])
def test_toml_block_parses(where: str, text: str) -> None:
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        pytest.fail(f"{where}: not valid TOML: {e}", pytrace=False)


def test_blocks_are_found() -> None:
    assert {b.page.name for b in BLOCKS} >= {"README.md", "index.md", "vehicle-templates.md"}
    assert len(BLOCKS) >= 15, [b.id for b in BLOCKS]


def test_every_directive_stands_above_a_block() -> None:
    bad = [f"{page.relative_to(REPO)}:{n}: {text}" for page in PAGES for n, text in parse(page)[1]]
    assert not bad, (
        "docs-test directives must stand on the lines just above a fence:\n" + "\n".join(bad)
    )


def test_commands_are_tagged() -> None:
    """A block without an info string is not run: it must not hold a command or a snippet
    (tag it bash, console or python)."""
    bad = [
        f"{page.relative_to(REPO)}:{n}: {first}"
        for page in PAGES
        for n, first in parse(page)[2]
        if COMMAND_START.match(first)
    ]
    assert not bad, "untagged blocks that look runnable:\n" + "\n".join(bad)


def _workdir(tmp_path: Path) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    for name in LINKS:
        (work / name).symlink_to(REPO / name, target_is_directory=True)
    (work / ".venv").symlink_to(VENV, target_is_directory=True)
    return work


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONHOME", None)
    return env


def _run(argv: list[str], cwd: Path, what: str) -> subprocess.CompletedProcess[str]:
    """Run in its own process group; at the timeout the whole group is killed."""
    proc = subprocess.Popen(
        argv,
        cwd=cwd,
        env=_env(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{what}: timed out after {TIMEOUT:.0f} s\nstdout:\n{out}\nstderr:\n{err}")
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _check(res: subprocess.CompletedProcess[str], what: str) -> None:
    if res.returncode != 0:
        pytest.fail(
            f"{what}: exit status {res.returncode}\nstdout:\n{res.stdout[-4000:]}\n"
            f"stderr:\n{res.stderr[-8000:]}"
        )


def _transcript(code: str) -> list[tuple[str, list[str]]]:
    """A console block as (command, expected output lines)."""
    steps: list[tuple[str, list[str]]] = []
    for ln in code.splitlines():
        if ln.startswith("$ "):
            steps.append((ln[2:], []))
        elif steps:
            steps[-1][1].append(ln)
        elif ln.strip():
            raise ValueError(f"console block: output before the first '$ ' command: {ln!r}")
    return steps


def _trimmed(lines: list[str]) -> list[str]:
    out = [ln.rstrip() for ln in lines]
    while out and not out[-1]:
        out.pop()
    return out


def _line_matches(expected: str, actual: str) -> bool:
    pattern = ".*?".join(re.escape(part) for part in expected.split("..."))
    return re.fullmatch(pattern, actual) is not None


def _run_console(block: Block, cwd: Path) -> str:
    stdout = []
    steps = _transcript(block.code)
    assert steps, f"{block.id}: a console block needs at least one '$ ' command"
    for cmd, expected in steps:
        res = _run(["bash", "-euo", "pipefail", "-c", cmd], cwd, f"{block.id}: $ {cmd}")
        _check(res, f"{block.id}: $ {cmd}")
        want, got = _trimmed(expected), _trimmed(res.stdout.splitlines())
        ok = len(want) == len(got) and all(map(_line_matches, want, got))
        assert ok, (
            f"{block.id}: $ {cmd}: the output differs from the transcript ('...' matches any "
            "text)\n--- transcript\n" + "\n".join(want) + "\n--- actual\n" + "\n".join(got)
        )
        stdout.append(res.stdout)
    return "".join(stdout)


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.id)
def test_block_runs(block: Block, tmp_path: Path) -> None:
    assert not block.errors, f"{block.id}: " + "; ".join(block.errors)
    if block.skip is not None:
        pytest.skip(f"{block.id}: {block.skip}")
    cwd = REPO if block.in_repo else _workdir(tmp_path)
    started = math.floor(time.time())
    if block.lang == "console":
        stdout = _run_console(block, cwd)
    else:
        script = tmp_path / ("snippet.py" if block.lang == "python" else "snippet.sh")
        script.write_text(block.code, encoding="utf-8")
        if block.lang == "python":
            argv = [sys.executable, str(script)]
        else:
            argv = ["bash", "-euo", "pipefail", str(script)]
        res = _run(argv, cwd, block.id)
        _check(res, block.id)
        stdout = res.stdout
    for pattern in block.expect_output:
        assert re.search(pattern, stdout, re.MULTILINE), (
            f"{block.id}: expect-output {pattern!r} not in stdout:\n{stdout[-4000:]}"
        )
    for name in block.expect_files:
        p = cwd / name
        assert p.is_file(), f"{block.id}: expect-files: {name} was not written"
        st = p.stat()
        assert st.st_size > 0, f"{block.id}: expect-files: {name} is empty"
        assert st.st_mtime >= started, f"{block.id}: expect-files: {name} is older than the run"
