#!/usr/bin/env python3
"""``hapticsim map`` as a program of its own (``map.py --help``): a thin shell over
:mod:`hapticsim.cli.map`."""

import sys

from hapticsim.cli.map import main

if __name__ == "__main__":
    sys.exit(main())
