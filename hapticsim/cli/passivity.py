"""The passivity report: TDPA, energy bounding and local damping, on MuJoCo.

For the paper's Table 5 pairs in case 2 and stiff pure springs at td = 0, 1 and 10 ms, each
passivity controller's outcome (bounded, regime, penetration, ripple, ITAE), the largest
settling stiffness with each controller beside the plain loop's, what local damping costs, and
tuning with each controller on. Every number in the report comes from this run (about 45 s on
MuJoCo).
"""

from __future__ import annotations

import sys

from hapticsim.loop.params import PASSIVITY_CONTROLS
from hapticsim.output.io import json_ready, json_text
from hapticsim.output.report import ReportFiles

from hapticsim.cli import _common as _cli
from hapticsim.cli._table import wrapped

#: The outcome runs' horizon, s (hapticsim.reports.passivity.DURATION, without importing mujoco).
DURATION = 3.0


def add_arguments(p):
    """The subcommand's flags."""
    _cli.add_report_args(p, out="out/passivity", duration=DURATION, what="outcome", points=6,
                         files="passivity_reproduction.md, passivity_reproduction.json")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    from hapticsim.reports.passivity import render_markdown, reproduce  # imports mujoco

    out = _cli.check_report_args(
        args, ("passivity_reproduction.md", "passivity_reproduction.json"), args.out)

    def say(text):
        if not args.quiet:
            print(f"[passivity] {text}", file=sys.stderr, flush=True)

    data = reproduce(engine=args.engine, duration=args.duration, samples=args.samples,
                     points=args.points, progress=say)
    data = json_ready(data)
    ReportFiles({"passivity_reproduction.json": json_text(data),
                 "passivity_reproduction.md": render_markdown(data)}).write(out)
    bounded = {c: sum(r["bounded"] for r in data["table5"] if r["control"] == c)
               for c in PASSIVITY_CONTROLS}
    print(wrapped(f"wrote {out}/passivity_reproduction.md and .json; Table 5 pairs bounded: "
                  + ", ".join(f"{c} {v} of 3" for c, v in bounded.items())))
    return 0


main = _cli.standalone(__name__, prog="passivity.py")
