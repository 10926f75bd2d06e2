#!/usr/bin/env python3
"""``hapticsim friction`` as a program of its own (``friction.py --help``): a thin shell over
:mod:`hapticsim.cli.friction`."""

import sys

from hapticsim.cli.friction import main

if __name__ == "__main__":
    sys.exit(main())
