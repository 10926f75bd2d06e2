"""Write reports/friction_reproduction.md: Coulomb friction and quantisation on MuJoCo.

Measures MuJoCo's dry friction against the exact event-driven reference, rolls out pure-spring
walls over a grid of K, f_c, q and td and places them on the (beta, sigma) plane against Abbott &
Okamura's passivity lines and Diolaiti et al.'s regions, and draws how much stiffness friction
buys over the linear Z-width. Every number in the report comes from this run (about a minute).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hapticsim.io import json_ready, prepare_output, write_atomic, write_json
from hapticsim.params import ParameterError

from . import _common as _cli


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("--out", default="reports", help="report folder (%(default)s)")
    p.add_argument("--engine", choices=("mujoco", "discrete"), default="mujoco",
                   help="engine of the grid and Z-width rollouts (%(default)s)")
    p.add_argument("--duration", type=float, default=1.0,
                   help="horizon of each grid rollout, s (%(default)s)")
    p.add_argument("--samples", type=int, default=1500,
                   help="samples per Z-width rollout (%(default)s)")
    p.add_argument("--points", type=int, default=8,
                   help="dampings of the Z-width search (%(default)s)")
    p.add_argument("--quiet", action="store_true")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    from hapticsim.friction_report import render_markdown, reproduce  # imports mujoco

    if args.samples < 100 or args.points < 2 or not args.duration >= 0.05:
        raise ParameterError("--samples must be >= 100, --points >= 2 and --duration >= 0.05 s")
    out = Path(args.out)
    for name in ("friction_reproduction.md", "friction_reproduction.json", "figures/x.png"):
        prepare_output(out / name, what="--out")

    def say(text):
        if not args.quiet:
            print(f"[friction] {text}", file=sys.stderr, flush=True)

    data, figures = reproduce(engine=args.engine, duration=args.duration, samples=args.samples,
                              points=args.points, progress=say)
    for name, png in figures.items():
        write_atomic(out / "figures" / name, png)
    data = json_ready(data)
    write_json(out / "friction_reproduction.json", data)
    write_atomic(out / "friction_reproduction.md", render_markdown(data))
    ok, total = data["grid"]["consistent"]
    print(f"wrote {out}/friction_reproduction.md, .json and figures/"
          f"{', '.join(figures)}; {ok} of {total} grid rollouts in a regime their region allows")
    return 0


main = _cli.standalone(__name__, prog="friction_study.py")
