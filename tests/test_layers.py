"""The package's layers: every import points down (or sideways within a folder), and the
top-level ``tuning`` and ``models`` of the repository root are the installed packages."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Each layer's rank: a module may import its own layer and the layers below it, never above.
#: ``hapticsim`` itself is the public facade over loop, engines and analysis.
LAYERS = {"loop": 0, "models": 0, "plants": 1, "engines": 2, "analysis": 3, "output": 4,
          "hapticsim": 4, "tuning": 5, "studies": 6, "reports": 7, "cli": 8}


def _layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "hapticsim":
        raise ValueError(module)
    if len(parts) == 1 or parts[1] in ("__init__", "__main__"):
        return "cli" if parts[-1] == "__main__" else "hapticsim"
    return parts[1]


def _sources():
    for path in sorted((ROOT / "hapticsim").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        yield path, ".".join(p for p in rel.parts if p != "__init__")
    for path in sorted((ROOT / "tuning").glob("*.py")):
        yield path, "hapticsim.tuning" + ("" if path.stem == "__init__" else f".{path.stem}")


def _imports(path: Path):
    """Every hapticsim module ``path`` imports, at its top or inside a function."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{path}: relative import (the layers read absolute names)")
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module] if isinstance(node, ast.ImportFrom) else [])
        for name in names:
            if name and name.split(".")[0] == "hapticsim":
                yield node.lineno, name


def test_every_module_sits_in_a_layer_folder():
    loose = [p.name for p in (ROOT / "hapticsim").glob("*.py")
             if p.name not in ("__init__.py", "__main__.py")]
    assert loose == []
    folders = {p.name for p in (ROOT / "hapticsim").iterdir()
               if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(LAYERS) - {"hapticsim", "tuning", "models"}


@pytest.mark.parametrize("path, module", list(_sources()), ids=lambda v: str(v).split("/")[-1])
def test_imports_point_down(path, module):
    rank = LAYERS[_layer(module)]
    upward = [f"line {line}: {name}" for line, name in _imports(path)
              if LAYERS[_layer(name)] > rank]
    assert upward == [], f"{module} ({_layer(module)}) imports a layer above it"


def test_the_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from hapticsim.tuning.study import run_study\n")
    assert [n for _, n in _imports(bad)] == ["hapticsim.tuning.study"]
    assert LAYERS[_layer("hapticsim.tuning.study")] > LAYERS[_layer("hapticsim.analysis.x")]


def _printed(code: str) -> list[str]:
    """What a fresh interpreter started in the repository root prints for ``code``, split."""
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.split()


def test_root_packages_are_the_installed_ones():
    assert _printed("import tuning, tuning.study, models, hapticsim.tuning, "
                    "hapticsim.tuning.study, hapticsim.models; print(tuning is hapticsim.tuning, "
                    "tuning.study is hapticsim.tuning.study, models is hapticsim.models)"
                    ) == ["True", "True", "True"]


def test_the_facade_shadows_no_module():
    # ``hapticsim.stability`` is the function; the module it comes from keeps its own name, so
    # importing that module does not rebind the function, nor the function the module.
    # ``m`` is the module (a function's __name__ has no dots), the facade's function is the
    # module's own, and the module's function is the same object.
    assert _printed("import hapticsim, hapticsim.analysis.stability as m; "
                    "print(callable(hapticsim.stability), m.__name__, "
                    "hapticsim.stability.__module__, hapticsim.stability is m.stability)"
                    ) == ["True", "hapticsim.analysis.stability", "hapticsim.analysis.stability",
                          "True"]
    public = set(__import__("hapticsim").__all__)
    submodules = {p.stem for p in (ROOT / "hapticsim").iterdir()}
    assert public.isdisjoint(submodules)


_SIDE_EFFECTS = """
import importlib, json, os, sys
import matplotlib
backend = dict.__getitem__(matplotlib.rcParams, "backend")   # unresolved until chosen
environ = dict(os.environ)
for name in json.loads(sys.argv[1]):
    importlib.import_module(name)
import mujoco
print(json.dumps({
    "backend chosen": dict.__getitem__(matplotlib.rcParams, "backend") is not backend,
    "environ changed": sorted(k for k in {*environ, *os.environ}
                              if environ.get(k) != os.environ.get(k)),
    "mujoco warning hook": mujoco.get_mju_user_warning() is not None,
}))
"""


def _side_effects(code: str, names: list[str]) -> dict:
    """What :data:`_SIDE_EFFECTS` (or ``code``) reports in a fresh interpreter whose environment
    chooses no matplotlib backend and no OpenGL backend, after importing ``names``."""
    import json
    import os

    env = {k: v for k, v in os.environ.items()
           if k not in ("MPLBACKEND", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(names)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_importing_every_module_sets_no_global_state():
    # Importing the package and every module leaves matplotlib's backend, os.environ and
    # MuJoCo's warning hook as they were (pyplot may load, as python-control imports it: it
    # chooses its backend only when it draws).
    names = ["hapticsim"] + [m for _, m in _sources() if not m.endswith("__main__")]
    assert _side_effects(_SIDE_EFFECTS, names) == {
        "backend chosen": False, "environ changed": [],
        "mujoco warning hook": False}


def test_the_side_effect_check_sees_a_chosen_backend_and_a_hook():
    # The check above can fail: a backend chosen, a hook set and a variable set are seen.
    code = _SIDE_EFFECTS.replace(
        "import mujoco\n", "import mujoco\nmatplotlib.use('Agg')\n"
        "mujoco.set_mju_user_warning(print)\nos.environ['MUJOCO_GL'] = 'egl'\n", 1)
    assert _side_effects(code, []) == {"backend chosen": True, "environ changed": ["MUJOCO_GL"],
                                       "mujoco warning hook": True}


@pytest.mark.parametrize("folder", sorted(set(LAYERS) - {"hapticsim", "models"}))
def test_each_package_docstring_names_its_modules(folder):
    base = ROOT / ("tuning" if folder == "tuning" else f"hapticsim/{folder}")
    doc = ast.get_docstring(ast.parse((base / "__init__.py").read_text()))
    # A module by its name; a subcommand's module by the command it is.
    unnamed = [p.stem for p in sorted(base.glob("*.py"))
               if p.stem != "__init__" and f"hapticsim.{folder}.{p.stem}`" not in doc
               and not (folder == "cli" and f"``hapticsim {p.stem}" in doc)]
    assert unnamed == []
