#!/usr/bin/env python3
"""``hapticsim video`` as a program of its own (``video.py --help``): a thin shell over
:mod:`hapticsim.cli.video`."""

import sys

from hapticsim.cli.video import main

if __name__ == "__main__":
    sys.exit(main())
