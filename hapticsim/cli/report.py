"""The paper-reproduction report: the paper's Table 5 and claims, recomputed.

Evaluates the paper's gains on MuJoCo and on its transfer-function model for case 1 and case 2,
tunes with the certified global search, GA, m-PSO, ZN, DE and CMA-ES (GA and m-PSO also as the
paper prints them, and robustly over Delta), draws the case-2 stability map with every gain pair
and the case-1 objective landscape, and measures what the paper's misprints change.
Every number in the report comes from this run. Takes a few minutes at the default budget.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hapticsim.cli import _common as _cli
from hapticsim.cli._table import say
from hapticsim.loop.paper import TABLE4
from hapticsim.loop.params import ParameterError
from hapticsim.output.io import json_text, prepare_output
from hapticsim.output.report import ReportFiles


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("--out", metavar="DIR", default="out/report",
                   help="report folder, created if missing (%(default)s; the committed copy: "
                        "scripts/regenerate_reports.sh): paper_reproduction.md, "
                        "paper_reproduction.json, figures/*.png")
    p.add_argument("--engine", choices=("mujoco", "discrete"), default="mujoco",
                   help="tuning engine (%(default)s)")
    p.add_argument("--seed", type=_cli.seed_type, default=0,
                   help="random seed, a whole number >= 0 (%(default)s)")
    p.add_argument("--population", type=int, default=TABLE4["population"])
    p.add_argument("--iterations", type=int, help="m-PSO iterations and GA generations "
                                                  "(default 50 and 150)")
    p.add_argument("--budget", type=int, help="DE and CMA-ES evaluations")
    p.add_argument("--empirical", type=int, default=9, help="N x N MuJoCo map check (9)")
    p.add_argument("--samples", type=int, default=3000, help="samples per map rollout")
    p.add_argument("--quiet", action="store_true")


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    from hapticsim.reports.paper import (  # imports mujoco
        render_markdown,
        reproduce,
    )
    if args.population < 2 or (args.iterations is not None and args.iterations < 1):
        raise ParameterError("--population must be >= 2 and --iterations >= 1")
    out = Path(args.out)
    names = ["paper_reproduction.md", "paper_reproduction.json"]
    for name in names:
        prepare_output(out / name, what="--out")
    prepare_output(out / "figures" / "x.png", what="--out")

    def progress(method, opt):
        if not args.quiet and (opt.nit == 1 or getattr(opt, "done", False)):
            print(f"[{method}] iteration {opt.nit}, evaluations {opt.nfev}, best {opt.best_f:.5g}",
                  file=sys.stderr, flush=True)

    iterations = {"mpso": args.iterations, "ga": args.iterations} if args.iterations else None
    data, figures = reproduce(engine=args.engine, seed=args.seed, population=args.population,
                              iterations=iterations, budget=args.budget,
                              empirical_points=args.empirical, samples=args.samples,
                              progress=progress)
    ReportFiles({**{f"figures/{name}": png for name, png in figures.items()},
                 "paper_reproduction.json": json_text(data),
                 "paper_reproduction.md": render_markdown(data)}).write(out)
    say(f"wrote {out}/paper_reproduction.md, paper_reproduction.json and "
        f"{len(figures)} figures")
    t5 = data["table5"]["case2"]
    say("case 2 exact verdicts: " + ", ".join(
        f"{n} {'stable' if r['stability']['exact_stable'] else 'unstable'}"
        for n, r in t5.items()))
    say(json.dumps({c: round(m["max_stable_stiffness"], 4) for c, m in data["maps"].items()}))


main = _cli.standalone(__name__, prog="report.py")
