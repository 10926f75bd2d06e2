"""The friction report: Coulomb friction and quantisation on MuJoCo.

Measures MuJoCo's dry friction against the exact event-driven reference, rolls out pure-spring
walls over a grid of K, f_c, q and td and places them on the (beta, sigma) plane against Abbott &
Okamura's passivity lines and Diolaiti et al.'s regions, and draws how much stiffness friction
buys over the linear Z-width. Every number in the report comes from this run (about a minute).
"""

from __future__ import annotations

import sys

from hapticsim.cli import _common as _cli
from hapticsim.cli._table import wrapped
from hapticsim.output.io import json_ready, json_text
from hapticsim.output.report import ReportFiles


def add_arguments(p):
    """The subcommand's flags."""
    _cli.add_report_args(p, out="out/friction", duration=1.0, what="grid", points=8,
                         files="friction_reproduction.md, friction_reproduction.json, "
                               "figures/*.png")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    from hapticsim.reports.friction import render_markdown, reproduce  # imports mujoco

    out = _cli.check_report_args(
        args, ("friction_reproduction.md", "friction_reproduction.json", "figures/x.png"),
        args.out)

    def say(text):
        if not args.quiet:
            print(f"[friction] {text}", file=sys.stderr, flush=True)

    data, figures = reproduce(engine=args.engine, duration=args.duration, samples=args.samples,
                              points=args.points, progress=say)
    data = json_ready(data)
    ReportFiles({**{f"figures/{name}": png for name, png in figures.items()},
                 "friction_reproduction.json": json_text(data),
                 "friction_reproduction.md": render_markdown(data)}).write(out)
    ok, total = data["grid"]["consistent"]
    print(wrapped(f"wrote {out}/friction_reproduction.md, .json and figures/"
                  f"{', '.join(figures)}; {ok} of {total} grid rollouts in a regime their "
                  "region allows"))
    return 0


main = _cli.standalone(__name__, prog="friction.py")
