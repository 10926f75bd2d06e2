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
    from hapticsim.output.render import Panel

    p = Params(delay=0.001, uncertainty=0.0, wall="one-sided", initial_position=-0.01)
    traj = simulate(p, Gains(800.0, 4.0), engine="mujoco", duration=0.006)
    return [Panel("approach", traj, 20.0)], traj


def test_handle_moves_with_the_simulated_position():
    from hapticsim.output.render import render_panels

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


@pytest.mark.parametrize("ext", [".mp4", pytest.param(".gif", marks=pytest.mark.slow)])
def test_video_decodes_with_expected_frames(tmp_path, ext):
    from hapticsim.output.render import render_panels, write_video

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
    rc, out, err = run_cli("video.py", "--video", "c.gif", "--duration", "0.02",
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
    proc = subprocess.run([sys.executable, str(SCRIPTS / "video.py"), "--video", "x.mp4",
                           "--duration", "0.01"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no OpenGL backend" in lines[0] and "apt-get install" in lines[0]
    assert "nogl1" in lines[0] and "nogl2" in lines[0] and not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("args, word", [(["--size", "321x240"], "--size"),
                                        (["--video", "v.avi"], "--video"),
                                        (["--out", "v.gif"], "--video v.gif"),
                                        (["--gains", "nan", "1"], "stiffness"),
                                        (["--camera", "front"], "--camera")])
def test_bad_input(run_cli, args, word):
    rc, _, err = run_cli("video.py", *args)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and word in err


def test_a_device_model_is_drawn_in_its_simulated_configuration():
    # The PHANToM pushed into its table: the arm's blue pixels move as the joints do, and the
    # last frame is the arm at the run's last joint positions.
    import mujoco

    from hapticsim import Params, simulate
    from hapticsim.output.render import Panel, render_panels
    from hapticsim.plants.device import load_device
    from hapticsim.plants.mjcf import model_path

    phantom = model_path("phantom_premium.xml")
    p = Params(delay=0.001, uncertainty=0.0, force=3.0)
    traj = simulate(p, [(100.0, 0.2)], engine="mujoco", duration=0.06, model=phantom)
    assert traj.qpos.shape == (1, 60, 3)
    frames = render_panels([Panel("phantom", traj, 10.0)], fps=30, slowmo=20, size=(160, 120),
                           overlay=False, model=phantom)
    assert len(frames) == 36
    arm = [np.argwhere(handle_centroid_mask(f)).mean(axis=0) for f in (frames[0], frames[-1])]
    assert np.linalg.norm(arm[1] - arm[0]) > 1.0            # pixels: the arm moved down
    # The configuration drawn last is the trajectory's (the tip lies on the run's x).
    dev = load_device(phantom, p)
    data = mujoco.MjData(dev.model)
    data.qpos[:] = traj.qpos[0, -1]
    mujoco.mj_forward(dev.model, data)
    assert dev.penetration(data.site_xpos[dev.site]) == pytest.approx(traj.x[0, -1], abs=1e-12)


def handle_centroid_mask(frame):
    """The arm's blue pixels (material rgba 0.2 0.45 0.8)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (b > 120) & (r < 100) & (b - r > 70)


@pytest.mark.slow
def test_video_of_a_device_model_from_a_fresh_interpreter(run_script, tmp_path):
    # A fresh process: loading the device must not import MuJoCo before the GL backend is set.
    from hapticsim.plants.mjcf import model_path

    rc, out, err = run_script("video.py", "--model", model_path("phantom_premium.xml"),
                              "--force", "0.5", "--gains", "300", "0.5", "--duration", "0.02",
                              "--fps", "10", "--slowmo", "10", "--size", "96x64",
                              "--video", "p.gif")
    assert rc == 0, err
    got = iio.imread(tmp_path / "p.gif", index=None)
    assert got.shape[0] == 2 and got.shape[2] == 96


def test_video_compares_the_passivity_controls(run_cli, tmp_path):
    rc, out, err = run_cli("video.py", "--paper-gains", "zn", "--compare-controls",
                           "--duration", "0.02", "--fps", "10", "--slowmo", "10", "--size",
                           "96x64", "--video", "c.gif")
    assert rc == 0, err
    for control in ("eba", "tdpa", "local-damping"):
        assert f"paper zn, {control}" in out
    got = iio.imread(tmp_path / "c.gif", index=None)
    assert got.shape[0] == 2 and got.shape[2] == 4 * 96
