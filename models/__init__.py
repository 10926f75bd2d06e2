"""MJCF scenarios of hapticsim, installed as the package data ``hapticsim.models``."""

if __name__ != "hapticsim.models":
    # Imported as the top-level ``models`` from the repository root: the installed package.
    import importlib as _importlib
    import sys as _sys

    _sys.modules[__name__] = _importlib.import_module("hapticsim.models")
