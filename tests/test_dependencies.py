"""The installed packages meet pyproject's floors, the floors' features are there, and a
missing extra is a one-line instruction, not a traceback."""

import importlib.metadata as md
import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib
from packaging.requirements import Requirement

from hapticsim.loop.extras import MissingExtra

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _requirements():
    reqs = [Requirement(r) for r in PROJECT["dependencies"]]
    for extra in PROJECT["optional-dependencies"].values():
        reqs += [Requirement(r) for r in extra if not r.startswith("hapticsim")]
    return reqs


@pytest.mark.parametrize("req", _requirements(), ids=str)
def test_installed_version_meets_pyproject(req):
    version = md.version(req.name)
    assert req.specifier.contains(version, prereleases=True), f"{req.name} {version} vs {req}"


def test_floors_are_what_the_code_uses():
    import mujoco
    import scipy.optimize
    from mujoco import rollout

    assert "rng" in inspect.signature(scipy.optimize.differential_evolution).parameters
    assert hasattr(rollout, "Rollout") and hasattr(mujoco, "set_mju_user_warning")
    assert Requirement(next(r for r in PROJECT["dependencies"] if r.startswith("mujoco"))
                       ).specifier.contains("4.99") is True
    assert not Requirement(next(r for r in PROJECT["dependencies"] if r.startswith("mujoco"))
                           ).specifier.contains("5.0")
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
