#!/usr/bin/env python3
"""``hapticsim workspace`` as a program of its own (``workspace.py --help``): a thin shell over
:mod:`hapticsim.cli.workspace`."""

import sys

from hapticsim.cli.workspace import main

if __name__ == "__main__":
    sys.exit(main())
