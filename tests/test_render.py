"""Off-screen rendering: frames decode, move with the simulated handle, and fail clearly."""

import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from conftest import GL_BACKEND, SCRIPTS

pytestmark = pytest.mark.skipif(GL_BACKEND is None, reason="no headless OpenGL backend here")


def handle_centroid(frame):
    """Mean column of the handle's blue pixels (material rgba 0.15 0.45 0.85)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    mask = (b > 140) & (r < 90) & (b - r > 90)
    cols = np.nonzero(mask)[1]
    return cols.mean() if cols.size > 50 else np.nan


def approach_panels():
    from hapticsim import Gains, Params, simulate
    from hapticsim.render import Panel

    p = Params(delay=0.001, uncertainty=0.0, wall="one-sided", initial_position=-0.01)
    traj = simulate(p, Gains(800.0, 4.0), engine="mujoco", duration=0.006)
    return [Panel("approach", traj, 20.0)], traj


def test_handle_moves_with_the_simulated_position():
    from hapticsim.render import render_panels

    panels, traj = approach_panels()
    frames = render_panels(panels, fps=30, slowmo=500, size=(160, 120), overlay=False)
    assert len(frames) == 90 and frames[0].shape == (120, 160, 3)
    cx = np.array([handle_centroid(f) for f in frames])
    # Frame i shows the sample at t = i / (30 * 500) s; over the approach (x < x_w) the handle's
    # pixel centroid must rise with x.
    k = np.floor(np.arange(90) / (30 * 500) / 0.001 + 1e-9).astype(int)
    x = traj.x[0, k]
    assert np.all(np.isfinite(cx)) and np.all(x < 0)
    moved = np.diff(x) > 0
    assert np.all(np.diff(cx)[moved] > 0)
    assert np.all(np.abs(np.diff(cx)[~moved]) < 1e-9)    # same sample, same picture
    # And in proportion (the camera looks square-on at the slide): a straight line in x fits
    # the centroid to within a pixel over a travel of ~20 pixels.
    slope, offset = np.polyfit(x, cx, 1)
    assert slope > 0 and np.max(np.abs(cx - (slope * x + offset))) < 1.0
    assert cx[-1] - cx[0] > 10


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_video_decodes_with_expected_frames(tmp_path, ext):
    from hapticsim.render import render_panels, write_video

    panels, _ = approach_panels()
    frames = render_panels(panels * 2, fps=10, slowmo=500, size=(96, 64))
    path = tmp_path / f"v{ext}"
    write_video(path, frames, fps=10)
    got = iio.imread(path, index=None)
    assert got.shape[0] == len(frames) == 30
    assert got.shape[1:3] == (64, 192)
    assert got[..., :3].std() > 10                          # not blank
    assert np.isfinite(handle_centroid(got[0][..., :3]))   # the handle is in the picture
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())   # no temporary left


def test_script_default_comparison(run_cli, tmp_path):
    rc, out, err = run_cli("render_video.py", "--out", "c.gif", "--duration", "0.02",
                              "--fps", "10", "--slowmo", "10", "--size", "96x64")
    assert rc == 0, err
    assert out.count("stable") >= 4 and "paper zn" in out and "ITAE optimum" in out
    tuned = [line for line in out.splitlines() if line.startswith("ITAE optimum")][0]
    assert " stable " in tuned and "unstable" not in tuned
    got = iio.imread(tmp_path / "c.gif", index=None)
    assert got.shape[0] == 2 and got.shape[2] == 4 * 96


@pytest.mark.slow
def test_no_backend_is_a_clear_error(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["HAPTICSIM_GL_CANDIDATES"] = "nogl1,nogl2"
    proc = subprocess.run([sys.executable, str(SCRIPTS / "render_video.py"), "--out", "x.mp4",
                           "--duration", "0.01"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no OpenGL backend" in lines[0] and "apt-get install" in lines[0]
    assert "nogl1" in lines[0] and "nogl2" in lines[0] and not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("args, word", [(["--size", "321x240"], "--size"),
                                        (["--out", "v.avi"], "--out"),
                                        (["--gains", "nan", "1"], "stiffness"),
                                        (["--camera", "front"], "--camera")])
def test_bad_input(run_cli, args, word):
    rc, _, err = run_cli("render_video.py", *args)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and word in err
