"""Optional parts of hapticsim and what to install when one is missing.

The core (simulation, stability, the global search, GA, m-PSO, Ziegler-Nichols, DE, plots) needs
only the base install. Three parts are extras: ``video`` (imageio, imageio-ffmpeg and Pillow, for
``hapticsim video``), ``dask`` (the Dask evaluator: ``scheduler`` or ``dask_local`` of
:func:`hapticsim.tuning.evaluators.make_evaluator`) and ``cmaes`` (the ``cmaes`` comparator).
:func:`require` imports a module of an extra or says, in one line, which extra to install.
"""

from __future__ import annotations

import importlib

from hapticsim.loop.params import ParameterError

__all__ = ["MissingExtra", "require", "EXTRAS"]

#: Extra -> the modules it provides.
EXTRAS = {"video": ("imageio", "imageio_ffmpeg", "PIL"), "dask": ("dask.distributed",),
          "cmaes": ("cma",)}


class MissingExtra(ParameterError):
    """A part of hapticsim was asked for whose optional dependencies are not installed."""


def require(module: str, extra: str, purpose: str):
    """``module`` imported, or :class:`MissingExtra` naming ``extra`` and ``purpose``."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(f"{purpose} needs the '{extra}' extra ({module} is not installed): "
                           f"pip install 'hapticsim[{extra}]'") from None
