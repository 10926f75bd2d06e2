#!/usr/bin/env python3
"""``hapticsim passivity`` as a program of its own (``passivity.py --help``): a thin shell over
:mod:`hapticsim.cli.passivity`."""

import sys

from hapticsim.cli.passivity import main

if __name__ == "__main__":
    sys.exit(main())
