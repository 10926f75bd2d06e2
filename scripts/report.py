#!/usr/bin/env python3
"""``hapticsim report`` as a program of its own (``report.py --help``): a thin shell over
:mod:`hapticsim.cli.report`."""

import sys

from hapticsim.cli.report import main

if __name__ == "__main__":
    sys.exit(main())
