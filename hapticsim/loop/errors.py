"""The error of a parameter that breaks its rule, :class:`ParameterError`, in a module of its own:
every module of the loop raises it (:mod:`hapticsim.loop.params` and
:mod:`hapticsim.loop.linearity` alike), and the command line maps it to one line and exit code 2.
"""

from __future__ import annotations

__all__ = ["ParameterError"]


class ParameterError(ValueError):
    """A parameter breaks the rule its message states (the message names both)."""
