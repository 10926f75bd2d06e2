"""MuJoCo's warnings as Python warnings, instead of lines in a ``MUJOCO_LOG.TXT`` that MuJoCo
would otherwise write into the user's working folder.

:func:`route` installs the handler once; :mod:`hapticsim.plants.mjcf` and the MuJoCo engine call it
on import, so every MuJoCo call the project makes reports through :class:`MujocoWarning` (shown on
stderr by Python's default filters, or turned into errors with ``-W error::...``).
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
