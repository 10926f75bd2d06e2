"""The package installs and finds its MJCF from an editable install and from a built wheel."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import hapticsim
from hapticsim.plants.mjcf import model_path

ROOT = Path(__file__).resolve().parents[1]


def test_model_found_from_this_install():
    path = Path(model_path())
    assert path.is_file() and path.name == "haptic_slider.xml"


def test_missing_model_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match="no scenario model"):
        model_path("nope.xml")


@pytest.mark.slow
def test_built_wheel_carries_and_finds_the_model(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, src / name)
    for folder in ("hapticsim", "tuning", "models"):
        shutil.copytree(ROOT / folder, src / folder,
                        ignore=shutil.ignore_patterns("__pycache__"))
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(wheels), str(src)], check=True, capture_output=True)
    wheel = next(wheels.glob("hapticsim-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "hapticsim/models/haptic_slider.xml" in names
    # The tuning layer installs under the package's own name, with the command line beside it.
    assert "hapticsim/tuning/__init__.py" in names and "hapticsim/cli/__init__.py" in names
    assert not any(n.startswith("tuning/") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "hapticsim = hapticsim.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, capture_output=True)
    code = ("import hapticsim, hapticsim.plants.mjcf as m, hapticsim.tuning as t; "
            "print(hapticsim.__file__); print(m.model_path()); print(t.__file__); "
            "print(m.load_model(hapticsim.Params.case(2)).body('handle').mass[0])")
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, env=env, cwd=tmp_path).stdout.split()
    assert all(o.startswith(str(target)) for o in out[:3])
    assert float(out[3]) == pytest.approx(0.015)
    version = subprocess.run([sys.executable, "-m", "hapticsim", "--version"], check=True,
                             capture_output=True, text=True, env=env, cwd=tmp_path).stdout
    assert version.strip() == f"hapticsim {hapticsim.__version__}"
