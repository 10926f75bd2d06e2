import functools
import os
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@functools.lru_cache(maxsize=None)
def gl_backend() -> str | None:
    """The headless OpenGL backend (EGL, else OSMesa) this process renders with, or None where
    none works: probed on the first call, so that only a run with a rendering test pays for it."""
    from hapticsim.output.render import GLUnavailable, select_gl_backend

    try:
        return select_gl_backend()
    except GLUnavailable:
        return None


def needs_gl() -> None:
    """Skip the calling test where no headless OpenGL backend renders."""
    if gl_backend() is None:
        pytest.skip("no headless OpenGL backend here")

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


def _named(config) -> list[str]:
    """The node ids the command line names (``tests/test_x.py::test_y[...]``), relative to the
    root directory as pytest's own node ids are."""
    named = []
    for arg in config.args:
        path, sep, rest = str(arg).partition("::")
        if sep:
            rel = os.path.relpath(os.path.abspath(path), config.rootpath)
            named.append(Path(rel).as_posix() + "::" + rest)
    return named


def pytest_collection_modifyitems(config, items):
    """The fast tier by default: the slow tests are left out unless ``-m`` chooses the tests or
    the command line names a slow test by its node id (then that one runs)."""
    if config.getoption("markexpr"):
        return
    named = _named(config)

    def asked(item) -> bool:
        return any(item.nodeid == n or item.nodeid.startswith((n + "[", n + "::"))
                   for n in named)

    slow = [i for i in items if i.get_closest_marker("slow") and not asked(i)]
    if slow:
        config.hook.pytest_deselected(items=slow)
        left = set(slow)
        items[:] = [i for i in items if i not in left]


def statement(out: str) -> str:
    """The first statement a command prints: its first line and the continuation lines
    (indented by four) that wrap it at 100 columns, joined."""
    lines = out.splitlines()
    n = 1
    while n < len(lines) and lines[n].startswith("    "):
        n += 1
    return " ".join(line.strip() for line in lines[:n])



@pytest.fixture
def run_cli(tmp_path, monkeypatch, capsys):
    """Run ``scripts/<name>``'s entry point in this process, in ``tmp_path``: (rc, stdout,
    stderr). The same code as :func:`run_script` without a fresh interpreter per call
    (``scripts/<command>.py`` runs the subcommand ``<command>``, tests/test_cli.py)."""
    import importlib

    from hapticsim.cli import SUBCOMMANDS

    def run(name, *args):
        module = importlib.import_module(SUBCOMMANDS[Path(name).stem])
        monkeypatch.chdir(tmp_path)
        capsys.readouterr()
        try:
            rc = module.main([str(a) for a in args])
        except SystemExit as exc:             # argparse's usage errors
            rc = exc.code
        out, err = capsys.readouterr()
        return rc, out, err

    return run


@pytest.fixture
def run_script(tmp_path):
    """Run a script as a user would: a fresh interpreter, returning (rc, stdout, stderr)."""
    import subprocess

    def run(name, *args, cwd=None):
        proc = subprocess.run([sys.executable, str(SCRIPTS / name), *map(str, args)],
                              capture_output=True, text=True, cwd=cwd or tmp_path, timeout=600)
        return proc.returncode, proc.stdout, proc.stderr

    return run


def sphere(x, centre=(0.0, 0.0)):
    """Analytic test function: a paraboloid with its minimum 0 at ``centre``."""
    return np.sum((x - np.asarray(centre)) ** 2, axis=1)


def rosenbrock(x):
    """Analytic test function: the curved valley with its minimum 0 at (1, 1)."""
    return (1 - x[:, 0]) ** 2 + 100 * (x[:, 1] - x[:, 0] ** 2) ** 2
