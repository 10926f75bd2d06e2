"""Off-screen rendering: frames decode, move with the simulated handle, and fail clearly."""

import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import SCRIPTS, needs_gl


@pytest.fixture(autouse=True)
def _gl():
    needs_gl()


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


def default_ga_panel():
    """The video's default scenario with the paper's GA pair (stable: it settles in the wall)."""
    from hapticsim import Params, simulate
    from hapticsim.cli.video import SCENE
    from hapticsim.loop.paper import TABLE5
    from hapticsim.output.render import Panel

    p = Params(**SCENE)
    g = TABLE5["ga"].gains
    traj = simulate(p, [[g.stiffness, g.damping]], engine="mujoco", duration=0.2)
    return Panel("ga", traj, 20.0), traj


def test_the_default_run_shows_the_penetration():
    # Between the first sample in the wall and the last (settled at F_h / k = 6.2 mm) the
    # handle's face sweeps a band of changed pixels: tens of pixels at 320 x 240 (the MJCF's own
    # view gives ~14), and as wide as the framing's scale says within a few pixels.
    from hapticsim.output.render import contact_framing, render_panels

    panel, traj = default_ga_panel()
    x = traj.x[0]
    first, last = int(np.argmax(x >= traj.params.wall_position)), x.size - 1
    assert x[last] - x[first] > 0.003
    framing = contact_framing([panel])
    frames = render_panels([panel], fps=1, slowmo=1 / traj.params.period, overlay=False,
                           framing=framing)                    # one frame per sample
    assert len(frames) == x.size and frames[0].shape == (240, 320, 3)
    changed = np.abs(frames[first].astype(int) - frames[last].astype(int)).sum(axis=2) > 30
    band = np.nonzero(changed[60])[0]                         # a row above the site's marker
    assert band.size > 30
    assert band.max() - band.min() + 1 == pytest.approx(
        (x[last] - x[first]) * framing.pixels_per_metre, abs=3)


def face_column(frame, row):
    """Right-most column of the handle's blue pixels in ``row`` (its face, outside the wall)."""
    r, g, b = (frame[row, :, i].astype(int) for i in range(3))
    cols = np.nonzero((b > 140) & (b - r > 90) & (b > g))[0]      # lit more than in 160 x 120
    return cols.max() if cols.size else np.nan


def bar_pixels(frame):
    """Length of the longest run of pure white pixels in the scale bar's rows (h - 16 .. h - 14)."""
    h = frame.shape[0]
    best = 0
    for row in range(h - 16, h - 13):
        white = np.all(frame[row] == 255, axis=1).astype(int)
        edges = np.diff(np.concatenate([[0], white, [0]]))
        runs = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
        best = max(best, runs.max() if runs.size else 0)
    return best


def test_scale_bar_matches_the_rendered_motion():
    # The bar's pixel length is its labelled length times the scale the rendered handle moves at
    # (its face's column against the simulated x over the approach, fitted by a line).
    from hapticsim.output.render import contact_framing, render_panels

    panels, traj = approach_panels()
    framing = contact_framing(panels, size=(320, 240))
    plain = render_panels(panels, fps=30, slowmo=500, overlay=False, framing=framing)
    k = np.floor(np.arange(len(plain)) / (30 * 500) / 0.001 + 1e-9).astype(int)
    cols = np.array([face_column(f, 60) for f in plain])
    assert np.all(np.isfinite(cols))
    slope = np.polyfit(traj.x[0, k], cols, 1)[0]                 # px per m, as rendered
    drawn = render_panels(panels, fps=30, slowmo=500, framing=framing)
    bar = bar_pixels(drawn[0])
    assert bar == pytest.approx(framing.scale_bar * slope, abs=3)
    assert 320 / 5 / 1.6 < bar < 320 / 5 * 1.6                     # about a fifth of the panel
    assert bar_pixels(plain[0]) < 10                                # the overlay drew it
    # The label's white pixels lie to the left of the bar, on its rows.
    h, right = 240, 320 - 6
    label = drawn[0][h - 20:h - 10, right - bar - 40:right - bar - 3]
    assert np.all(label > 200, axis=2).sum() > 10                   # (anti-aliased)


@pytest.mark.parametrize("ppm", [1e3, 3.3e3, 1.03e4, 7e4, 2.5e5])
def test_scale_bar_length_is_the_nearest_round_length(ppm):
    from hapticsim.output.render import scale_bar_length

    got = scale_bar_length(ppm, 320)
    round_lengths = [m * 10.0 ** e for e in range(-6, 2) for m in (1, 2, 5)]
    target = 320 / 5 / ppm
    assert got == pytest.approx(min(round_lengths, key=lambda v: abs(np.log(v / target))))


def test_sequence_panels_share_one_framing(run_cli, tmp_path):
    # ZN bounces out of the wall, GA settles in it: filmed in sequence, both are framed over
    # both runs, so the wall surface (the orange box's left edge) sits in the same column.
    rc, out, err = run_cli("video.py", "--paper-gains", "zn", "--paper-gains", "ga",
                           "--layout", "sequence", "--duration", "0.1", "--fps", "10",
                           "--slowmo", "1", "--video", "s.gif")
    assert rc == 0, err
    got = iio.imread(tmp_path / "s.gif", index=None)[..., :3]
    assert got.shape == (2, 240, 320, 3)

    def wall_edge(frame):
        r, g, b = (frame[60, :, i].astype(int) for i in range(3))
        return np.nonzero((r > 120) & (r - b > 60))[0].min()

    assert wall_edge(got[0]) == wall_edge(got[1])


def test_installed_command_zooms_on_the_contact(tmp_path):
    # The default GA run through the console command: every panel carries a scale bar and the
    # handle's band between 50 ms and 150 ms is where the wall is.
    hapticsim = os.path.join(os.path.dirname(sys.executable), "hapticsim")
    proc = subprocess.run([hapticsim, "video", "--paper-gains", "ga", "--paper-gains", "ga",
                           "--duration", "0.2", "--fps", "10", "--slowmo", "1", "--video", "v.gif"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = iio.imread(tmp_path / "v.gif", index=None)[..., :3]
    assert got.shape == (2, 240, 640, 3)
    for tile in (got[1][:, :320], got[1][:, 320:]):
        assert 40 < bar_pixels(tile) < 100
    assert np.array_equal(got[1][:, :320], got[1][:, 320:])


def transmission_panel():
    """The video's scene on a soft transmission: the handle runs ahead of the motor side."""
    from hapticsim import Params, simulate
    from hapticsim.cli.video import SCENE
    from hapticsim.output.render import Panel

    p = Params(**SCENE, motor_mass=0.005, motor_damping=0.01, transmission_stiffness=1000.0,
               transmission_damping=0.02)
    traj = simulate(p, [[300.0, 1.0]], engine="mujoco", duration=0.1)
    return Panel("flexible", traj, 20.0), traj


def face_columns(frame, colour):
    """Right-most column of a block's pixels: the handle's blue or the motor side's green
    (material rgba 0.2 0.75 0.3)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    if colour == "blue":
        mask = (b > 140) & (b - r > 90) & (b > g)
    else:
        mask = (g > 140) & (g - r > 70) & (g - b > 70)
    cols = np.nonzero(mask)[1]
    return cols.max() if cols.size > 50 else np.nan


@pytest.mark.slow
def test_a_transmission_video_draws_both_bodies_where_they_are():
    # Both faces against their own simulated positions: one line col = s x + o fits the handle's
    # face at x_h and the motor's at x_m, at the framing's scale; the spring's stretch reaches
    # ~50 pixels, so drawing either body at the other's position cannot fit.
    from hapticsim.output.render import contact_framing, render_panels

    panel, traj = transmission_panel()
    xh, xm = traj.x[0], traj.motor_position[0]
    assert np.ptp(xh - xm) > 0.01
    framing = contact_framing([panel])
    # Every 4th sample (frame f shows sample 4 f), where both faces are clear of the drawn
    # (translucent) wall box, x in [0, 12] mm.
    frames = render_panels([panel], fps=1, slowmo=1 / (4 * traj.params.period), overlay=False,
                           framing=framing)
    shown = {4 * f: frame for f, frame in enumerate(frames)}
    ks = [k for k in shown if all(v < -0.0005 or v > 0.0125 for v in (xh[k], xm[k]))]
    assert len(ks) > 10
    frames = shown
    blue = np.array([face_columns(frames[k], "blue") for k in ks])
    green = np.array([face_columns(frames[k], "green") for k in ks])
    assert np.all(np.isfinite(blue)) and np.all(np.isfinite(green))
    x = np.concatenate([xh[ks], xm[ks]])
    cols = np.concatenate([blue, green])
    slope, offset = np.polyfit(x, cols, 1)
    assert np.max(np.abs(cols - (slope * x + offset))) < 3.5     # pixels and perspective
    assert slope == pytest.approx(framing.pixels_per_metre, rel=0.1)
    assert np.max(np.abs((blue - green) - (xh[ks] - xm[ks]) * slope)) < 4.0
    # The spring is drawn (yellow) between them, and the last frame is not the first.
    r, g, b = (frames[ks[-1]][..., i].astype(int) for i in range(3))
    assert ((r > 200) & (g > 170) & (b < 90)).sum() > 20


def test_a_transmission_video_through_the_command(run_cli, tmp_path):
    rc, out, err = run_cli("video.py", "--motor-mass", "0.005", "--transmission-stiffness",
                           "1000", "--amplifier-bandwidth", "200", "--gains", "300", "1",
                           "--duration", "0.02", "--fps", "10", "--slowmo", "10", "--size",
                           "96x64", "--video", "t.gif")
    assert rc == 0, err
    got = iio.imread(tmp_path / "t.gif", index=None)[..., :3]
    assert got.shape == (2, 64, 96, 3)
    assert np.isfinite(face_columns(got[-1], "green")) or np.isfinite(handle_centroid(got[-1]))


def test_a_transmission_video_needs_the_motor_positions():
    import dataclasses

    from hapticsim import ParameterError
    from hapticsim.output.render import render_panels

    panel, traj = transmission_panel()
    bare = dataclasses.replace(panel, trajectory=dataclasses.replace(traj, motor_position=None))
    with pytest.raises(ParameterError, match="motor_position"):
        render_panels([bare], fps=1, slowmo=1, size=(96, 64))


_AFTER_IMPORT = """
import os, sys
import mujoco, numpy as np
from hapticsim import Params
from hapticsim.output import render
from hapticsim.plants.mjcf import load_model
m = load_model(Params()); d = mujoco.MjData(m); d.qpos[0] = 0.003; mujoco.mj_forward(m, d)
before = os.environ.get("MUJOCO_GL")
own = render._renderer(m, 96, 64); own.update_scene(d, "side"); frame = own.render(); own.close()
ref = None
if sys.argv[1] == "compare":
    r = mujoco.Renderer(m, 64, 96); r.update_scene(d, camera="side"); ref = r.render(); r.close()
print(before, os.environ["MUJOCO_GL"], frame.shape, ref is None or np.array_equal(frame, ref))
"""


def test_the_backend_is_chosen_when_rendering_starts_after_mujoco_is_imported():
    # mujoco imported with no MUJOCO_GL (its own default context), then a frame: the renderer
    # chooses a headless backend itself, and sets MUJOCO_GL only then.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", _AFTER_IMPORT, "alone"], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "None" and out[1] in ("egl", "osmesa") and out[-1] == "True"


def test_frames_are_mujocos_own_renderers():
    # The reference: mujoco.Renderer, in a process whose MUJOCO_GL names the same backend.
    from conftest import gl_backend

    env = {**os.environ, "MUJOCO_GL": gl_backend(), "PYOPENGL_PLATFORM": gl_backend()}
    out = subprocess.run([sys.executable, "-c", _AFTER_IMPORT, "compare"], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[-1] == "True"
