"""pyproject declares what the code imports and nothing else, an extra's modules are imported
only behind ``hapticsim.loop.extras.require`` naming that extra, the floors' features are there,
and a missing extra is a one-line instruction, not a traceback."""

import ast
import importlib.metadata as md
import inspect
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib

from hapticsim.loop.extras import EXTRAS, MissingExtra

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
#: The project's own top-level names: hapticsim, tuning/ and models/ as the repository root
#: has them, and the tests' conftest.
OWN = {"hapticsim", "tuning", "models", "conftest"}


def _dist(requirement: str) -> str:
    """The distribution a requirement names, normalised as PEP 503 does:
    'dask[distributed]>=2023.1' -> 'dask', 'Pillow' -> 'pillow'."""
    name = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


#: Extra -> the distributions it declares; FEATURES: the optional parts (``all`` and ``test``
#: aside).
DECLARED = {extra: {_dist(r) for r in reqs if _dist(r) != "hapticsim"}
            for extra, reqs in PROJECT["optional-dependencies"].items()}
FEATURES = {extra: dists for extra, dists in DECLARED.items() if extra not in ("all", "test")}
CORE = {_dist(r) for r in PROJECT["dependencies"]}
#: Import name -> the installed distributions that provide it (the environment's own record).
PROVIDERS = {name: {_dist(d) for d in dists} for name, dists in md.packages_distributions().items()}


class _Imports(ast.NodeVisitor):
    """Every module a file imports, statically (``import x``, ``from x import y``) or through
    ``require("x", "extra", ...)``: (how, module, extra, enclosing function or None, line)."""

    def __init__(self):
        self.found, self._function = [], None

    def visit_FunctionDef(self, node):
        outer, self._function = self._function, node.name
        self.generic_visit(node)
        self._function = outer

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Import(self, node):
        for alias in node.names:
            self.found.append(("import", alias.name, None, self._function, node.lineno))

    def visit_ImportFrom(self, node):
        if node.level == 0:
            self.found.append(("import", node.module, None, self._function, node.lineno))

    def visit_Call(self, node):
        args = node.args
        if (isinstance(node.func, ast.Name) and node.func.id == "require" and len(args) >= 2
                and all(isinstance(a, ast.Constant) for a in args[:2])):
            self.found.append(("require", args[0].value, args[1].value, self._function,
                               node.lineno))
        self.generic_visit(node)


def _scan(path: Path, name) -> list:
    """(name, how, module, extra, function, line) of each import in the file ``path`` of a
    module that is neither the standard library's nor the project's."""
    visitor = _Imports()
    visitor.visit(ast.parse(path.read_text()))
    return [(name, *row) for row in visitor.found
            if row[1].split(".")[0] not in sys.stdlib_module_names | OWN]


def _third_party(*folders) -> list:
    """:func:`_scan` of every Python file under ``folders`` of the repository."""
    return [row for folder in folders for path in sorted((ROOT / folder).rglob("*.py"))
            for row in _scan(path, path.relative_to(ROOT))]


def _providers(module: str) -> set:
    top = module.split(".")[0]
    assert top in PROVIDERS, f"{module} is imported but no installed distribution provides it"
    return PROVIDERS[top]


def _unguarded(rows) -> list[str]:
    """The imports of an extra's module in ``rows`` without a ``require`` of it earlier in the
    same function, and the ``require`` calls that name an extra the module is not in."""
    optional = set().union(*FEATURES.values())
    required, bad = {}, []             # (file, function, top-level name) -> require() lines
    for path, how, mod, extra, function, line in rows:
        key = (path, function, mod.split(".")[0])
        if how == "require":
            required.setdefault(key, []).append(line)
            if not _providers(mod) & FEATURES.get(extra, set()):
                bad.append(f"{path}:{line} require({mod!r}, {extra!r}): not that extra's")
        elif _providers(mod) & optional:
            if function is None or not any(first < line for first in required.get(key, [])):
                bad.append(f"{path}:{line} imports {mod} without require() before it")
    return bad


LIBRARY = _third_party("hapticsim", "tuning", "models")


def test_the_scan_sees_static_and_required_imports():
    rows = {(str(p), how, mod) for p, how, mod, *_ in LIBRARY}
    assert ("hapticsim/output/render.py", "require", "imageio_ffmpeg") in rows
    assert ("hapticsim/output/render.py", "import", "PIL") in rows
    assert ("tuning/evaluators.py", "require", "dask.distributed") in rows
    assert ("hapticsim/engines/tf.py", "import", "control") in rows
    assert not any(mod.split(".")[0] in ("os", "json", "hapticsim") for _, _, mod in rows)


def test_every_module_the_code_imports_is_declared():
    allowed = CORE.union(*FEATURES.values())
    undeclared = sorted({f"{path}:{line} {mod}" for path, _, mod, _, _, line in LIBRARY
                         if not _providers(mod) & allowed})
    assert undeclared == [], "imported, but in no dependency list of pyproject.toml"


def test_the_tests_import_only_what_the_test_extra_installs():
    allowed = CORE.union(*DECLARED.values())
    undeclared = sorted({f"{path}:{line} {mod}" for path, _, mod, _, _, line
                         in _third_party("tests", "scripts") if not _providers(mod) & allowed})
    assert undeclared == []


@pytest.mark.parametrize("dist", sorted(CORE.union(*FEATURES.values())))
def test_every_declared_dependency_is_imported(dist):
    where = [f"{p}:{line}" for p, _, mod, _, _, line in LIBRARY if dist in _providers(mod)]
    assert where, f"pyproject.toml declares {dist}, which no module of the package imports"


def test_an_extra_is_imported_only_behind_require_naming_it():
    assert set(EXTRAS) == set(FEATURES)      # hapticsim.loop.extras knows pyproject's extras
    for extra, modules in EXTRAS.items():
        for module in modules:
            assert _providers(module) & FEATURES[extra], (extra, module)
    assert _unguarded(LIBRARY) == []


def test_the_check_sees_an_unguarded_import_and_a_wrong_extra(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("import numpy\nimport cma\n\n\ndef f():\n    from PIL import Image\n"
                   "    require('PIL', 'video', 'x')\n\n\ndef g():\n"
                   "    require('cma', 'video', 'x')\n    import cma\n")
    assert _unguarded(_scan(src, "m.py")) == [
        "m.py:2 imports cma without require() before it",
        "m.py:6 imports PIL without require() before it",
        "m.py:11 require('cma', 'video'): not that extra's"]


def test_floors_are_what_the_code_uses():
    import mujoco
    import scipy.optimize
    from mujoco import rollout

    assert "rng" in inspect.signature(scipy.optimize.differential_evolution).parameters
    assert hasattr(rollout, "Rollout") and hasattr(mujoco, "set_mju_user_warning")
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


@pytest.mark.parametrize("module, call, extra", [
    ("cma", lambda: __import__("hapticsim.tuning.comparators", fromlist=["x"]).minimize_cmaes(
        lambda x: np.sum(x ** 2, axis=1), [(0, 1), (0, 1)], budget=20, population=4), "cmaes"),
    ("dask.distributed", lambda: __import__("hapticsim.tuning.evaluators", fromlist=["x"])
     .DaskEvaluator(local_workers=1), "dask"),
    ("imageio_ffmpeg", lambda: __import__("hapticsim.output.render", fromlist=["x"]).write_video(
        "v.mp4", [np.zeros((16, 16, 3), np.uint8)], fps=10), "video"),
])
def test_missing_extra_says_what_to_install(monkeypatch, tmp_path, module, call, extra):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)          # import of it now fails
    with pytest.raises(MissingExtra, match=rf"pip install 'hapticsim\[{extra}\]'"):
        call()


def test_missing_extra_on_the_command_line_is_one_line(tmp_path):
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "cma.py").write_text("raise ImportError('not installed')\n")
    env = {"PYTHONPATH": str(fake), "PATH": ""}
    proc = subprocess.run([sys.executable, "-m", "hapticsim", "tune", "--engine", "discrete",
                           "--method", "cmaes", "--population", "6", "--budget", "12",
                           "--quiet", "--out", "o"], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'hapticsim[cmaes]'" in lines[0]
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and fake not in p.parents]
