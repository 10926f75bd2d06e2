"""Off-screen rendering of the slider and wall-contact videos, headless by default.

MuJoCo fixes its OpenGL backend when ``mujoco`` is first imported, from ``MUJOCO_GL``. So
:func:`select_gl_backend` runs before that import (this module imports ``mujoco`` only inside
functions): unless the user set ``MUJOCO_GL``, it tries EGL, then OSMesa, each in a short
subprocess that makes a tiny off-screen render, and sets ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM``
to the first that works. No window is ever opened. When neither works it raises
:class:`GLUnavailable`, saying what to install.

Videos are written through imageio: MP4 as H.264 (imageio-ffmpeg, yuv420p) or GIF (Pillow).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hapticsim.loop.extras import require
from hapticsim.loop.params import ParameterError

__all__ = ["GLUnavailable", "select_gl_backend", "Panel", "render_panels", "write_video",
           "BACKENDS", "INSTALL_HINT"]

#: Backends tried in order when MUJOCO_GL is not set (both render without a display).
BACKENDS = ("egl", "osmesa")
INSTALL_HINT = ("install EGL (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or "
                "OSMesa (apt-get install libosmesa6), or set MUJOCO_GL to a backend that works")

_PROBE = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom "
          "size=\"1\"/></worldbody></mujoco>'); r = mujoco.Renderer(m, 8, 8); "
          "d = mujoco.MjData(m); mujoco.mj_forward(m, d); r.update_scene(d); r.render()")


class GLUnavailable(RuntimeError):
    """No OpenGL backend can render off screen here (the message says what was tried)."""


def _probe(backend: str, timeout: float = 120.0) -> str | None:
    """None if ``backend`` renders in a fresh interpreter, else the last line of its error."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timed out"
    if proc.returncode == 0:
        return None
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


def select_gl_backend(candidates=None) -> str:
    """Choose and set MuJoCo's OpenGL backend; returns its name.

    Parameters
    ----------
    candidates : sequence of str, optional
        Backends to try in order (default :data:`BACKENDS`, or the comma-separated
        ``HAPTICSIM_GL_CANDIDATES``). Ignored when ``MUJOCO_GL`` is already set.

    Raises
    ------
    GLUnavailable
        If no candidate renders, or ``mujoco`` was imported before a backend was chosen.
    """
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if "mujoco" in sys.modules:
        raise GLUnavailable("mujoco was imported before an OpenGL backend was chosen; set "
                            "MUJOCO_GL=egl (or osmesa) in the environment")
    if candidates is None:
        env = os.environ.get("HAPTICSIM_GL_CANDIDATES")
        candidates = tuple(env.split(",")) if env else BACKENDS
    failures = []
    for backend in candidates:
        error = _probe(backend)
        if error is None:
            os.environ["MUJOCO_GL"] = backend
            os.environ["PYOPENGL_PLATFORM"] = backend
            return backend
        failures.append(f"{backend}: {error}")
    raise GLUnavailable("no OpenGL backend can render off screen (" + "; ".join(failures)
                        + f"); {INSTALL_HINT}")


@dataclass(frozen=True)
class Panel:
    """One labelled run to draw: its trajectory (run 0) and the force range of its bar."""

    label: str
    trajectory: object
    force_scale: float


def _renderer(model, width: int, height: int):
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - any GL failure means the same to the user
        raise GLUnavailable(f"cannot render with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
                            f"{exc}; {INSTALL_HINT}") from None


def _overlay(img: np.ndarray, lines: list[str], force_fraction: float) -> np.ndarray:
    """Text readout at the top left and a wall-force bar along the bottom (orange)."""
    require("PIL", "video", "the video's readout")
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    h, w = img.shape[:2]
    y = 3
    for line in lines:
        draw.text((5, y), line, fill=(255, 255, 255))
        y += 12
    bar = int(round(np.clip(force_fraction, 0.0, 1.0) * (w - 10)))
    draw.rectangle([5, h - 9, w - 5, h - 4], outline=(90, 90, 90))
    if bar > 0:
        draw.rectangle([5, h - 9, 5 + bar, h - 4], fill=(255, 140, 0))
    return np.asarray(im)


def render_panels(panels: list[Panel], *, fps: int = 30, slowmo: float = 20.0,
                  size: tuple[int, int] = (320, 240), camera: str = "side",
                  duration: float | None = None, overlay: bool = True, progress=None,
                  model=None) -> list[np.ndarray]:
    """Frames (H x W*n x 3 uint8) of every panel side by side, ``slowmo`` times slower than real.

    Each frame shows the handle where the MuJoCo trajectory had it at that instant (the sample
    at or before it); the readout gives simulated time, the wall force F_f and the penetration
    x - x_w, and the bar the force as a fraction of the panel's ``force_scale``. With ``model``
    (a device MJCF, :mod:`hapticsim.plants.device`) the device is drawn in the joint positions its
    trajectories carry.
    """
    import mujoco

    from hapticsim.plants.mjcf import ModelIndex, load_model

    width, height = size
    first = panels[0].trajectory
    params = first.params
    if model is not None:
        from hapticsim.plants.device import load_device

        if any(p.trajectory.qpos is None for p in panels):
            raise ParameterError("a device video needs MuJoCo trajectories of that device")
        model = load_device(model, params).model
        idx = None
    else:
        model = load_model(params)
        idx = ModelIndex.of(model)
    data = mujoco.MjData(model)
    renderer = _renderer(model, width, height)
    sim_end = first.horizon if duration is None else min(duration, first.horizon)
    n_frames = max(1, int(np.floor(sim_end * fps * slowmo + 1e-9)))
    frames = []
    try:
        for f in range(n_frames):
            t = f / (fps * slowmo)
            tiles = []
            for panel in panels:
                tr = panel.trajectory
                k = min(int(np.floor(t / tr.params.period + 1e-9)), tr.t.size - 1)
                if idx is None:
                    data.qpos[:] = tr.qpos[0, k]
                else:
                    data.qpos[idx.qpos] = tr.x[0, k]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                img = renderer.render()
                if overlay:
                    pen = (tr.x[0, k] - tr.params.wall_position) * 1e3
                    img = _overlay(img, [panel.label, f"t = {t * 1e3:6.1f} ms",
                                         f"wall force {tr.force[0, k]:6.2f} N",
                                         f"penetration {pen:6.2f} mm"],
                                   abs(tr.force[0, k]) / panel.force_scale)
                tiles.append(img)
            frames.append(np.concatenate(tiles, axis=1))
            if progress is not None:
                progress(f + 1, n_frames)
    finally:
        renderer.close()
    return frames


def write_video(path, frames: list[np.ndarray], *, fps: int = 30) -> None:
    """Write frames to ``path`` (.mp4 as H.264, or .gif) through a temporary file and a rename.

    Raises
    ------
    ParameterError
        For another extension.
    MissingExtra
        Without the ``video`` extra.
    """
    require("imageio_ffmpeg", "video", "writing videos")
    iio = require("imageio.v2", "video", "writing videos")

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".mp4", ".gif"):
        raise ParameterError(f"video file must end in .mp4 or .gif, got {path.name!r}")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=ext, dir=path.parent)
    os.close(fd)
    try:
        if ext == ".mp4":
            with iio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                pixelformat="yuv420p", macro_block_size=2,
                                ffmpeg_log_level="error") as writer:
                for frame in frames:
                    writer.append_data(frame)
        else:
            iio.mimsave(tmp, frames, format="GIF", duration=1000.0 / fps, loop=0)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
