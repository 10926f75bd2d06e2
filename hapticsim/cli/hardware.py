"""The hardware report: the velocity cut-off under quantisation, amplifier and transmission.

On MuJoCo rollouts, for each cut-off of the first-order and Butterworth velocity filters at two
encoder steps, the largest stiffness whose wall settles with a force ripple within 2 % of F_h
(each verdict run again on the exact engine), and whether an ideal cut-off exists; and the root
test's Z-width against the cut-off, the amplifier bandwidth and the transmission stiffness,
beside the rigid ideal device's. Table 1 device, td = 1 ms, Delta = 0. Every number in the
report comes from this run (about a minute).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hapticsim.cli import _common as _cli
from hapticsim.cli._table import wrapped
from hapticsim.loop.params import ParameterError
from hapticsim.output.io import json_ready, json_text, prepare_output
from hapticsim.output.report import ReportFiles

#: The rollouts' horizon, s (hapticsim.studies.velocity_cutoff.DURATION, without importing
#: mujoco).
DURATION = 1.0
#: The report's files (hapticsim.reports.hardware.FILES).
FILES = ("hardware.md", "hardware.json", "figures/fig_cutoff_study.png",
         "figures/fig_zwidth_hardware.png")
FILTERS = ("first-order", "butterworth2")


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("--out", metavar="DIR", default="out/hardware",
                   help="report folder, created if missing (%(default)s; the committed copy: "
                        "scripts/regenerate_reports.sh): hardware.md, "
                        "hardware.json, figures/fig_cutoff_study.png, "
                        "figures/fig_zwidth_hardware.png")
    p.add_argument("--engine", choices=("mujoco", "discrete"), default="mujoco",
                   help="engine of the rollouts (%(default)s); the exact engine (discrete) "
                        "confirms them")
    p.add_argument("--duration", type=float, default=DURATION,
                   help="horizon of each rollout, s (%(default)s); the exact engine confirms "
                        "over 4 x it")
    p.add_argument("--points", type=int, default=7,
                   help="cut-offs of the study's grid, 10 to 400 Hz (%(default)s)")
    p.add_argument("--dampings", type=int, default=5,
                   help="dampings of the study's grid (%(default)s)")
    p.add_argument("--filters", nargs="+", choices=FILTERS, default=list(FILTERS),
                   help="the study's velocity filters (%(default)s)")
    p.add_argument("--quiet", action="store_true")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    if args.points < 3 or args.dampings < 1 or not 0.05 <= args.duration <= 20.0:
        raise ParameterError("--points must be >= 3, --dampings >= 1 and --duration in "
                             "[0.05, 20] s")
    out = _prepare(args.out)
    from hapticsim.reports.hardware import render_markdown, reproduce  # imports mujoco

    def say(text):
        if not args.quiet:
            print(f"[hardware] {text}", file=sys.stderr, flush=True)

    data, figures = reproduce(engine=args.engine, duration=args.duration, points=args.points,
                              dampings=args.dampings, filters=args.filters, progress=say)
    data = json_ready(data)
    ReportFiles({**{f"figures/{name}": png for name, png in figures.items()},
                 "hardware.json": json_text(data),
                 "hardware.md": render_markdown(data)}).write(out)
    best = "; ".join(
        f"q = {c['quantization'] * 1e3:g} mm {c['velocity_filter']}: "
        + (f"{c['best_stiffness']:.4g} N/m at {c['best_cutoff']:.3g} Hz"
           if c["best_cutoff"] is not None else "none held")
        + (" (interior)" if c["interior"] else "") for c in data["study"]["curves"])
    print(wrapped(f"wrote {out}/hardware.md, .json and figures/{', '.join(figures)}; best "
                  f"cut-off: {best}; exact-engine flags: {data['study']['disagreements']}"))
    return 0


def _prepare(folder) -> Path:
    """Check that every report file can be written under ``folder`` (before any run)."""
    out = Path(folder)
    for name in FILES:
        prepare_output(out / name, what="--out")
    return out


main = _cli.standalone(__name__, prog="hardware.py")
