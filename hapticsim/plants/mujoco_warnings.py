"""MuJoCo's warnings as Python warnings, instead of lines in a ``MUJOCO_LOG.TXT`` that MuJoCo
would otherwise write into the user's working folder.

:func:`route` installs the handler once, when the project first builds a MuJoCo model (the model
loaders, :func:`hapticsim.plants.mjcf.load_spec` and :func:`hapticsim.plants.device.load_device`,
call it; importing a module installs nothing), so every MuJoCo call the project makes on its
models reports through :class:`MujocoWarning` (shown on stderr by Python's default filters, or
turned into errors with ``-W error::...``).
"""

from __future__ import annotations

import warnings

import mujoco

__all__ = ["MujocoWarning", "route"]


class MujocoWarning(UserWarning):
    """A warning MuJoCo raised (the message is MuJoCo's)."""


def _forward(message: str) -> None:
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def route() -> None:
    """Send MuJoCo's warnings to :class:`MujocoWarning` (unless a handler is already set)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_forward)
