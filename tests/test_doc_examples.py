"""Every example of README.md and docs/*.md runs and prints what the text around it says.

An example is marked in the Markdown by an HTML comment (invisible when rendered) right before
it, which names its tier and the strings the document quotes from its output::

    <!-- doc-test: slow
    expect: recommended: k = 1000 N/m
    expect: settles on mujoco
    -->

The first line is ``doc-test: fast``, ``doc-test: slow`` or ``doc-test: skip REASON``, with
``needs=ID`` to run an earlier example of the same document first in the same folder (one that
writes the log another reads), ``id=ID`` to name this one, ``exit=N`` for the exit status of
its last command where it is not 0 and ``gl`` for one that renders (skipped, as
tests/test_render.py is, where no headless OpenGL backend loads). ``run: COMMAND`` lines give the
commands (for an example written in the prose, or the part of a block that is run); without
them the example is the code block after the marker: a ```` ```python ```` block runs whole, a
```` ```bash ```` block line by line, an indented block its ``$ `` lines. Each ``expect:``
string must appear in the document outside the marker (so that the marker quotes the text, not
the other way round) and in the example's output; both are compared with runs of white space
made one space, so that the text and the output may wrap lines where they like.

Every fenced block that uses ``hapticsim`` and every indented block with a ``$ hapticsim``
line must carry a marker (:func:`test_every_example_is_marked`). The commands run in a fresh
folder through the installed entry point (``hapticsim``) and this interpreter (``python``,
``.venv/bin/python``, ``scripts/*.py``); ``models/`` is the repository's, and a relative file
flag's folder is made first, so that ``--plot docs/response_case2.png`` writes into the test's
folder and never into the repository.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md"] + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))
MARKER = re.compile(r"<!--\s*doc-test:(.*?)-->", re.S)
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
#: An indented code block: after a blank line, lines of 4 spaces (blank lines within it).
INDENTED = re.compile(r"(?:^\n)((?:^ {4}.*\n)(?:^(?: {4}.*)?\n)*)", re.M)
TIERS = ("fast", "slow", "skip")
#: The repository's folders an example reads (``--model models/phantom_premium.xml``).
INPUTS = ("models/",)
#: An example's limit, s: far above any (the slow ones take under a minute on one core).
TIMEOUT = 900


def _flat(text: str) -> str:
    return " ".join(text.split())


@dataclass
class Example:
    doc: str
    line: int
    tier: str
    reason: str = ""
    name: str = ""
    needs: str = ""
    exit: int = 0
    gl: bool = False                                # it renders: skipped without OpenGL
    expect: list = field(default_factory=list)
    runs: list = field(default_factory=list)        # ("bash", command) or ("python", code)
    block_at: int | None = None                     # offset of the code block it marks

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}" + (f"[{self.name}]" if self.name else "")


def _next_block(text: str, start: int):
    """(kind, body, start offset) of the first code block after ``start``, or None: a fenced
    block, or an indented one (4 spaces, after a blank line)."""
    fence = FENCE.search(text, start)
    indented = INDENTED.search(text, start)
    candidates = []
    if fence:
        candidates.append((fence.start(), fence.group(1) or "text", fence.group(2)))
    if indented:
        body = "\n".join(line[4:] for line in indented.group(1).splitlines())
        candidates.append((indented.start(1), "indented", body))
    if not candidates:
        return None
    at, kind, body = min(candidates)
    return kind, body, at


def _commands(kind: str, body: str) -> list:
    if kind == "python":
        return [("python", body)]
    if kind == "indented":
        return [("bash", line[2:]) for line in body.splitlines() if line.startswith("$ ")]
    return [("bash", line) for line in body.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def examples(doc: str) -> list:
    text = (ROOT / doc).read_text()
    out = []
    for m in MARKER.finditer(text):
        lines = m.group(1).strip().splitlines()
        head = lines[0].split()
        tier = head[0] if head else ""
        ex = Example(doc, text.count("\n", 0, m.start()) + 1, tier)
        for word in head[1:]:
            if word.startswith("id="):
                ex.name = word[3:]
            elif word.startswith("needs="):
                ex.needs = word[6:]
            elif word.startswith("exit="):
                ex.exit = int(word[5:])
            elif word == "gl":
                ex.gl = True
            else:
                ex.reason += word + " "
        for line in lines[1:]:
            key, _, value = line.strip().partition(": ")
            if key == "expect":
                ex.expect.append(value)
            elif key == "run":
                ex.runs.append(("bash", value))
            elif line.strip():
                raise ValueError(f"{ex.id}: a marker line is 'expect: ...' or 'run: ...', "
                                 f"got {line!r}")
        block = _next_block(text, m.end())
        if block and text[m.end():block[2]].strip():
            block = None            # prose first: the marker's run: lines are the example
        ex.block_at = block[2] if block else None
        if not ex.runs and block and tier != "skip":
            ex.runs = _commands(block[0], block[1])
        out.append(ex)
    return out


ALL = [ex for doc in DOCS for ex in examples(doc)]


def _prose(doc: str) -> str:
    """The document without its markers, white space flattened (backticks kept)."""
    return _flat(MARKER.sub(" ", (ROOT / doc).read_text()))


def test_every_example_is_marked():
    """A fenced block that uses hapticsim, or an indented block with a ``$ hapticsim`` line,
    has a marker right before it (nothing but blank lines between them)."""
    unmarked = []
    for doc in DOCS:
        text = (ROOT / doc).read_text()
        marked = {ex.block_at for ex in examples(doc) if ex.block_at is not None}
        blocks = [(m.start(), m.group(2)) for m in FENCE.finditer(text)]
        blocks += [(m.start(1), m.group(1)) for m in INDENTED.finditer(text)
                   if re.search(r"^ {4}\$ hapticsim", m.group(1), re.M)]
        for at, body in blocks:
            uses = re.search(r"\bhapticsim |from hapticsim|import hapticsim|scripts/", body)
            if uses and at not in marked:
                unmarked.append(f"{doc}:{text.count(chr(10), 0, at) + 1}")
    assert not unmarked, f"examples without a doc-test marker: {unmarked}"


@pytest.mark.parametrize("ex", ALL, ids=lambda ex: ex.id)
def test_markers_are_well_formed_and_quote_the_document(ex):
    assert ex.tier in TIERS, f"{ex.id}: the tier is one of {TIERS}, got {ex.tier!r}"
    if ex.tier == "skip":
        assert ex.reason.strip(), f"{ex.id}: a skipped example says why"
        return
    assert ex.runs, f"{ex.id}: nothing to run (no run: line and no code block after it)"
    prose = _prose(ex.doc)
    missing = [e for e in ex.expect if _flat(e) not in prose]
    assert not missing, f"{ex.id}: the document does not quote {missing}"
    for kind, command in ex.runs:
        if kind == "bash":      # a command the prose shows, perhaps wrapped or in backticks
            assert _flat(command) in prose.replace("`", ""), f"{ex.id}: {command!r} not shown"
    if ex.needs:
        assert ex.needs in {e.name for e in ALL if e.doc == ex.doc and e.line < ex.line}, \
            f"{ex.id}: needs={ex.needs} names no earlier example of {ex.doc}"


def _argv(command: str) -> list:
    words = shlex.split(command)
    bindir = Path(sys.executable).parent
    if words[0] == "hapticsim":
        exe = bindir / "hapticsim"
        return ([str(exe)] if exe.exists() else [sys.executable, "-m", "hapticsim"]) + words[1:]
    if words[0] in ("python", "python3", ".venv/bin/python"):
        words = [sys.executable] + words[1:]
    else:
        raise ValueError(f"a doc example runs hapticsim or python, got {command!r}")
    return [ROOT / w if w.startswith("scripts/") else w for w in words]


#: Output of the examples already run in this process, by their commands: the same command
#: quoted in two documents runs once (an example that needs another, or is needed, runs anew).
_DONE: dict = {}


def _run(ex: Example, cwd: Path, *, cache: bool = True) -> str:
    key = tuple(ex.runs)
    cache = cache and not ex.needs
    if cache and key in _DONE:
        return _DONE[key]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = []
    for kind, command in ex.runs:
        if kind == "python":
            argv = [sys.executable, "-c", command]
        else:
            argv = [str(a) for a in _argv(command)]
            for word in argv[1:]:
                if word.startswith(INPUTS):       # the repository's models, read where they are
                    top = word.split("/")[0]
                    if not (cwd / top).exists():
                        (cwd / top).symlink_to(ROOT / top, target_is_directory=True)
                elif "/" in word and not word.startswith(("-", "/")) and Path(word).suffix:
                    # a relative file flag's folder must exist: make it here
                    (cwd / word).parent.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=TIMEOUT)
        text = proc.stdout + proc.stderr
        want = ex.exit if (kind, command) == ex.runs[-1] else 0
        assert proc.returncode == want, f"{ex.id}: {command!r} exit {proc.returncode}\n{text}"
        out.append(text)
    if cache:
        _DONE[key] = "\n".join(out)
    return "\n".join(out)


def _check(ex: Example, tmp_path: Path) -> None:
    if ex.gl:
        from conftest import needs_gl

        needs_gl()
    chain = []
    need = ex
    while need.needs:
        need = next(e for e in ALL if e.doc == ex.doc and e.name == need.needs)
        chain.insert(0, need)
    for earlier in chain:
        _run(earlier, tmp_path, cache=False)     # it writes what this one reads
    output = _flat(_run(ex, tmp_path))
    missing = [e for e in ex.expect if _flat(e) not in output]
    assert not missing, f"{ex.id}: the output does not print {missing}:\n{output}"


@pytest.mark.parametrize("ex", [e for e in ALL if e.tier == "fast"], ids=lambda ex: ex.id)
def test_fast_examples_print_what_the_docs_say(ex, tmp_path):
    _check(ex, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("ex", [e for e in ALL if e.tier == "slow"], ids=lambda ex: ex.id)
def test_slow_examples_print_what_the_docs_say(ex, tmp_path):
    _check(ex, tmp_path)
