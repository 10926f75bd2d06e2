"""Tune the virtual wall's stiffness k and damping c with the paper's GA and m-PSO (and
Ziegler-Nichols, DE, CMA-ES) on full simulated rollouts, against the certified global optimum,
then cross-check every result and recommend the best stable pair.

The default is the paper's study: case 2 (td = 10 ms, Delta = 1), ITAE, the global search, GA,
m-PSO and ZN on MuJoCo, in the wide box derived from the device's stable region.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import textwrap
import time
from dataclasses import dataclass, replace
from pathlib import Path

from hapticsim import ENGINES
from hapticsim.analysis.regime import settling_words
from hapticsim.cli import _common as _cli
from hapticsim.cli import _table
from hapticsim.cli._outputs import OutputFile, out_help
from hapticsim.loop.extras import require
from hapticsim.loop.paper import DEFAULT_ITERATIONS, TABLE4
from hapticsim.loop.params import MAX_GAIN, ParameterError, Params
from hapticsim.output.io import json_text, prepare_output
from hapticsim.output.report import ReportFiles
from hapticsim.output.scenario import file_sha256
from hapticsim.tuning import checkpoint as checkpoints
from hapticsim.tuning.bounds import named_bounds
from hapticsim.tuning.confirm import LONG
from hapticsim.tuning.constraints import Constraints
from hapticsim.tuning.objective import DEFAULT_GAIN_MARGIN, OBJECTIVES, ROBUST_MODES, Objective
from hapticsim.tuning.pareto import pareto_front
from hapticsim.tuning.problem import ROOT_TEST_REFUSAL
from hapticsim.tuning.result import SearchBounds, as_bounds
from hapticsim.tuning.study import (
    BOX_NAMES,
    DEFAULT_TRAVEL,
    DEFAULT_METHODS,
    METHODS,
    STIFFEST,
    StudyOptions,
    VARIANTS,
    rollout_note,
    run_study,
)

#: Exit status when no method found an exactly stable pair.
EXIT_NO_STABLE_PAIR = 3

EPILOG = """exit status:
  0    done; the last line recommends the best exactly stable pair
  2    invalid input (one line on stderr, nothing written)
  3    done, but no method found an exactly stable pair: results.json has "recommended": null
       and the last line says why
  130  interrupted (Ctrl-C): what was done is written; continue with --resume"""


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("--engine", choices=ENGINES, default="mujoco",
                   help="engine the candidates are scored on (%(default)s)")
    p.add_argument("--method", action="append", choices=METHODS + ("all",),
                   help="method, repeatable (default global, ga, mpso and zn; global, the "
                        "reference of every gap, always runs)")
    p.add_argument("--variant", choices=VARIANTS, default="improved",
                   help="GA, m-PSO, DE and CMA-ES as the project runs them (log genes, start "
                        "inside the stable set, feasibility first) or as the paper prints them "
                        "(linear genes, uniform start, additive penalty) (%(default)s)")
    p.add_argument("--objective", choices=OBJECTIVES, default="itae",
                   help="metric of the force error to minimise, or stiffness: the stiffest "
                        "feasible wall (%(default)s)")
    g = p.add_argument_group("constraints (any objective, every method: feasibility first)")
    g.add_argument("--min-stiffness", type=float, metavar="K",
                   help="k >= K, N/m (a bound of the box)")
    g.add_argument("--max-penetration", type=float, metavar="X",
                   help="the steady penetration F_h / k <= X, m (--min-stiffness F_h/X); the "
                        "peak is --max-peak-penetration")
    g.add_argument("--max-peak-penetration", type=float, metavar="X",
                   help="the peak penetration, the largest x - x_w over the rollout (what the "
                        "hand feels), <= X, m (robust: the largest over the scored Deltas)")
    g.add_argument("--max-overshoot", type=float, metavar="P",
                   help="peak overshoot of the force <= P, percent")
    g.add_argument("--max-settling", type=float, metavar="S",
                   help="2%% settling time of the force <= S, s")
    g.add_argument("--max-ripple", type=float, metavar="N",
                   help="the force's peak to peak over the last quarter of the rollout <= N, "
                        "newtons; with friction, TDPA or energy bounding a limit cycle within it "
                        "is then feasible")
    g.add_argument("--passive", action="store_true",
                   help="the wall passes the exact passivity test with delay (Colgate-Schenkel; "
                        "for every Delta in [-1, 1] when robust)")
    g.add_argument("--max-spectral-radius", type=float, metavar="R",
                   help="every closed-loop root inside radius R < 1 (a stability margin)")
    g.add_argument("--gain-margin", type=float, metavar="G",
                   help="stiffness gain margin G >= 1: the wall stays exactly stable while k "
                        "grows by G at the same damping, so a wall designed at the stability "
                        f"boundary is 1/G of it (default {DEFAULT_GAIN_MARGIN:g}, 6 dB, for "
                        "--objective stiffness and the stiffest row; none for a transparency "
                        "metric; 1: the boundary itself; docs/walls.md)")
    p.add_argument("--travel", type=float, default=DEFAULT_TRAVEL, metavar="X",
                   help="the device's travel, m: the recommendation warns where its steady or "
                        "peak penetration exceeds it (%(default)s: a desktop device's range "
                        "along one axis; docs/walls.md)")
    p.add_argument("--pareto", action="store_true",
                   help="also the front of stiffness against the objective (an epsilon-"
                        "constraint sweep of the global method): pareto.csv, pareto.png")
    p.add_argument("--pareto-points", type=int, default=16, metavar="N",
                   help="stiffness floors of the --pareto sweep (%(default)s)")
    p.add_argument("--seed", type=_cli.seed_type, default=0,
                   help="random seed, a whole number >= 0 (%(default)s)")
    p.add_argument("--population", type=int, default=TABLE4["population"],
                   help="population of every method (%(default)s, Table 4)")
    p.add_argument("--iterations", type=int,
                   help="iterations of m-PSO and generations of GA (default "
                        f"{DEFAULT_ITERATIONS['mpso']} and {DEFAULT_ITERATIONS['ga']})")
    p.add_argument("--budget", type=int,
                   help="evaluations for DE and CMA-ES (default: m-PSO's population x iterations)")
    p.add_argument("--bounds", choices=BOX_NAMES, default="wide",
                   help="wide: k and c from 0 to 1.02 times the stable region's extent (derived "
                        "for the scenario); table3: the paper's GA box, c in [3, 8], k in "
                        "[300, 2000] (%(default)s)")
    p.add_argument("--stiffness-bounds", type=float, nargs=2, metavar=("LO", "HI"),
                   help="override the k bounds, N/m")
    p.add_argument("--damping-bounds", type=float, nargs=2, metavar=("LO", "HI"),
                   help="override the c bounds, N s/m")
    p.add_argument("--robust", choices=ROBUST_MODES, default="none",
                   help="score over Delta in {-1, -0.5, 0, 0.5, 1}: worst case or mean "
                        "(%(default)s)")
    p.add_argument("--duration", type=float, default=0.3,
                   help="horizon of each rollout, s (%(default)s)")
    _cli.add_evaluator_args(p)
    p.add_argument("--out", metavar="DIR", default="out/tune",
                   help=out_help(_OUTPUTS, default="out/tune"))
    p.add_argument("--resume", metavar="DIR",
                   help="continue the interrupted run in DIR (its checkpoint.json and .npz) "
                        "with its own settings; the result is bit-identical to an uninterrupted "
                        "run")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--paper-gains", action=argparse.BooleanOptionalAction,
                   help="the rows paper-zn, paper-ga and paper-mpso: the Table 5 gains of the "
                        "paper's device (default: shown for the paper's device, its mass and "
                        "damping, and left out for a device of your own)")
    p.add_argument("--wide", action="store_true",
                   help="the full table: also K and B, the stability tests, the other engines' "
                        "ITAE and the confirmation (default: the columns a user needs first, "
                        "within 100 columns; results.json has every column)")
    _cli.add_scenario_args(p)
    _cli.add_model_arg(p)


class Progress:
    """A line per method every few seconds (and at the end): iteration, evaluations, best."""

    def __init__(self, quiet: bool, totals: dict):
        self.quiet, self.totals, self._last = quiet, totals, 0.0

    def __call__(self, method, opt):
        now = time.monotonic()
        total = self.totals.get(method)
        last = getattr(opt, "done", False) or (total is not None and opt.nit >= total)
        if self.quiet or (now - self._last < 2.0 and not last and opt.nit != 1):
            return
        self._last = now
        best = opt.best_x
        of = f"/{total}" if total else ""
        print(f"[{method}] iteration {opt.nit}{of}  evaluations {opt.nfev}  best {opt.best_f:.6g}"
              f"  k = {best[0]:.5g} N/m, c = {best[1]:.5g} N s/m", file=sys.stderr, flush=True)


def _gap(r):
    if r.gap is None:
        return "-"
    return f"{100 * r.gap:+.2f}%" if abs(r.gap) < 10 else f"{100 * r.gap:+.3g}%"


#: The width the default table and its notes fit.
WIDTH = 100
#: Where a verdict too long for its row goes on: the next lines, indented past the method.
_VERDICT_INDENT = 11


def _peak(r) -> str:
    """The peak penetration cell: the depth, m, or ``diverged`` for a run that left the bounds
    (its position held at the bound)."""
    return "diverged" if r.metrics.get("diverged") else f"{r.peak_penetration:.3g}"


def _row_words(r, on_rollouts: bool) -> str:
    """A row's verdict as the tables print it: the stability verdict and the regime, the
    constraints it breaks, and for a feasible row that its confirmation fails, on every engine
    (the exact engine itself too), why."""
    word = r.verdict if on_rollouts else f"{r.verdict}, {r.regime.get('regime', '?')}"
    word += f"; breaks {', '.join(r.violated)}" if r.violated else ""
    if r.feasible and r.check is not None and not r.check.confirmed:
        word += f"; not confirmed: {r.check.words() or 'see results.json'}"
    return word


def _notes(study, wrap) -> list:
    """The lines under the table: why the linear checks do not apply, and how the reference
    search went on (``wrap``: each note to lines)."""
    lines = []
    if study.objective.params.rollouts_decide:

        lines += wrap(f"n/a: {rollout_note(study.objective.params)}")
    ref = study.reference
    cert = {} if ref is None or ref.result is None else ref.result.extra.get("certificate", {})
    if cert.get("continued_from"):
        lines += wrap(f"global: {cert['note']}")
    return lines


def table(study, *, wide: bool = False) -> str:
    """The study as printed: the columns a user needs first within :data:`WIDTH` columns, or
    with ``wide`` every column on one line per row."""
    return wide_table(study) if wide else narrow_table(study)


def _cell(text: str, width: int) -> str:
    """``text`` right-aligned in ``width`` columns, and at least one space before it."""
    return f"{text:>{width}}" if len(text) < width else f" {text}"


def _short_gap(r) -> str:
    """The gap in at most 9 characters."""
    if r.gap is None:
        return "-"
    return f"{100 * r.gap:+.2f}%" if abs(r.gap) < 10 else f"{100 * r.gap:+.2g}%"


def _objective_column(study) -> tuple[str, str]:
    """The objective column's name and unit (the stiffness objective's is the compliance)."""
    metric = study.objective.metric
    return ("1/k" if metric == "stiffness" else metric.upper()), _table.METRIC_UNITS[metric]


def narrow_table(study) -> str:
    """Method, gains, steady and peak penetration, t_s, M_p (the ripple under a ripple bound),
    objective, gap and verdict, every line within :data:`WIDTH` columns: a verdict too long for
    its row follows on the next lines."""
    name, unit = _objective_column(study)
    on_rollouts = study.objective.params.rollouts_decide
    show_ripple = study.objective.constraints.max_ripple is not None
    widths = [8, 8, 8, 9, 8, 9] + ([9] if show_ripple else []) + [10, 10]
    names = (["k", "c", "F_h/k", "peak", "t_s", "M_p"]
             + (["ripple"] if show_ripple else []) + [name, "gap"])
    units = (["N/m", "N s/m", "m", "m", "s", "%"] + (["N"] if show_ripple else [])
             + [unit, ""])
    head, units_line = _table.header(zip(names, units, widths), lead=("method", 11))
    head += " verdict"
    lines = [head, units_line, "-" * len(head)]
    for r in study.rows:
        values = ([f"{r.stiffness:.5g}", f"{r.damping:.4g}", f"{r.penetration:.3g}", _peak(r),
                   settling_words(r.metrics["settling_time"], r.regime, bound_digits=3),
                   f"{r.metrics['overshoot']:.3g}"]
                  + ([f"{r.ripple:.3g}"] if show_ripple else [])
                  + [f"{r.objective:.4g}", _short_gap(r)])
        cells = f"{r.method:<11}" + "".join(map(_cell, values, widths))
        word = _row_words(r, on_rollouts)
        if len(cells) + 1 + len(word) <= WIDTH:
            lines.append(f"{cells} {word}")
        else:
            lines.append(cells)
            indent = " " * _VERDICT_INDENT
            lines += textwrap.wrap(word, WIDTH, initial_indent=indent, subsequent_indent=indent,
                                   break_long_words=False, break_on_hyphens=False)
    lines += _notes(study, lambda text: _table.wrapped(text).split("\n"))
    return "\n".join(lines)


def wide_table(study) -> str:
    """Every column, one line per row: besides the narrow table's, K and B, the stability
    tests, the other engines' ITAE and the confirmation."""
    others = [e for e in ENGINES if e != study.objective.engine]
    name, unit = _objective_column(study)
    on_rollouts = study.objective.params.rollouts_decide
    # The ripple column where it matters: rollout verdicts, or a ripple bound.
    show_ripple = on_rollouts or study.objective.constraints.max_ripple is not None
    columns = ([("k", "N/m", 10), ("c", "N s/m", 10), ("K", "N s/m", 10), ("B", "N/m", 9),
                ("F_h/k", "m", 9), ("peak", "m", 9), ("t_s", "s", 8), ("M_p", "%", 10)]
               + ([("ripple", "N", 10)] if show_ripple else [])
               + [(name, unit, 11), ("gap", "", 11), ("exact", "", 7), ("(5)", "", 6),
                  ("(6)", "", 6), ("pass.", "", 6), ("allD", "", 6)]
               + [("ITAE " + e, _table.METRIC_UNITS["itae"], 14) for e in others]
               + [("conf.", "", 7)])
    head, units_line = _table.header(columns, lead=("method", 11))
    head += "  verdict"
    lines = [head, units_line, "-" * len(head)]
    # Where rollouts decide the linear checks describe only the loop's linear part: shown as n/a.
    yn = ({True: "n/a", False: "n/a"} if on_rollouts else {True: "yes", False: "no"})
    for r in study.rows:
        m, s = r.metrics, r.stability
        cross = "".join(f"{'n/a':>14}" if r.cross_check[e] is None else
                        f"{r.cross_check[e]:>14.4g}" for e in others)
        conf = "-" if not r.feasible or r.check is None else ("yes" if r.confirmed else "NO")
        lines.append(
            f"{r.method:<11}{r.stiffness:>10.5g}{r.damping:>10.4g}{r.damping:>10.4g}"
            f"{r.stiffness:>9.5g}{r.penetration:>9.3g}{_peak(r):>9}"
            f"{settling_words(r.metrics['settling_time'], r.regime, bound_digits=3):>8}"
            f"{m['overshoot']:>10.4g}" + (f"{r.ripple:>10.3g}" if show_ripple else "") +
            f"{r.objective:>11.4g}{_gap(r):>11}{yn[s['exact_stable']]:>7}{yn[s['condition5']]:>6}"
            f"{yn[s['condition6']]:>6}{yn[s['passive']]:>6}{yn[r.stable_all_delta]:>6}"
            + cross + f"{conf:>7}  {_row_words(r, on_rollouts)}")
    lines += _notes(study, lambda text: [text])
    return "\n".join(lines)


def history_csv(study) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["method", "iteration", "nfev", "best", "mean", "stiffness", "damping"])
    for r in study.rows:
        if r.result is None:
            continue
        for h in r.result.history:
            w.writerow([r.method, h["nit"], h["nfev"], repr(h["best"]), repr(h["mean"]),
                        repr(h["x"][0]), repr(h["x"][1])])
    return buf.getvalue()


def write_outputs(out: Path, study) -> dict:
    """The rendered files of the run (path -> content), for one :class:`ReportFiles`."""
    from hapticsim.output.plotting import plot_bars, plot_convergence, plot_responses

    params = study.objective.params
    doc = study.results(advice=ADVICE_FLAGS)
    files = {out / "results.json": json_text(doc), out / "history.csv": history_csv(study)}
    if not study.rows:
        return files
    files[out / "responses.png"] = plot_responses(
        study.rollouts(), title=f"{study.objective.engine}: T = {params.period} s, td = "
                                f"{params.delay} s, Delta = {params.uncertainty}",
        legend={r.method: f"{r.method}: k = {r.stiffness:.4g} N/m, c = {r.damping:.4g} N s/m"
                for r in study.rows})
    files[out / "convergence.png"] = plot_convergence(
        {r.method: r.result.history for r in study.rows if r.result is not None},
        ylabel=f"best {study.objective.metric.upper()}")
    files[out / "bars.png"] = plot_bars(
        [r.method for r in study.rows], [r.metrics["settling_time"] for r in study.rows],
        [r.metrics["overshoot"] for r in study.rows], horizon=study.objective.duration)
    return files


#: Flags a resumed run may change: where and how it computes, not what.
_FREE_ON_RESUME = ("workers", "scheduler", "dask_local", "quiet", "resume", "wide")
#: The checkpoint's setting that lists the flags the run was given (hapticsim.cli._common.given).
_GIVEN = "given_flags"
#: The checkpoint's setting that holds the SHA-256 of the --model file the run read.
_MODEL_HASH = "model_sha256"

#: The files a run writes in --out (and, while it runs, checkpoint.json and .npz).
_OUTPUTS = (OutputFile("results.json", "every method's row, the recommendation, the verdict"),
            OutputFile("history.csv", "each method's best per iteration"),
            OutputFile("responses.png", "the rows' step responses"),
            OutputFile("convergence.png", "best objective per iteration"),
            OutputFile("bars.png", "settling time and overshoot per row"),
            OutputFile("pareto.csv", "with --pareto, the front"),
            OutputFile("pareto.png", "with --pareto, the front drawn"))

#: The flag of each setting a study's verdict may advise changing (its library words:
#: hapticsim.tuning.study.ADVICE).
ADVICE_FLAGS = {"robust": "--robust worst", "box": "--stiffness-bounds and --damping-bounds",
                "budget": "--population and --iterations",
                "floor": "--min-stiffness or --max-penetration", "wide": "--bounds wide",
                "penetration": "--max-penetration", "peak": "--max-peak-penetration",
                "stiffness": "--objective stiffness"}


def verdict_words(study) -> str:
    """The study's verdict with the settings it advises changing named by their flags."""
    return study.verdict(advice=ADVICE_FLAGS)


def verdict_lines(study) -> str:
    """:func:`verdict_words` as printed: wrapped at :data:`WIDTH` columns, the continuation
    indented by four (results.json has it on one line)."""
    return _table.wrapped(verdict_words(study))


def constraints_from_args(args, params) -> Constraints:
    """The constraints the flags ask for (the stiffness floor the larger of --min-stiffness and
    F_h / --max-penetration)."""
    kw = dict(min_stiffness=0.0 if args.min_stiffness is None else args.min_stiffness,
              max_overshoot=args.max_overshoot, max_settling=args.max_settling,
              passive=args.passive, max_spectral_radius=args.max_spectral_radius,
              max_ripple=args.max_ripple, max_peak_penetration=args.max_peak_penetration)
    names = {"min_stiffness": "--min-stiffness", "max_overshoot": "--max-overshoot",
             "max_ripple": "--max-ripple",
             "max_settling": "--max-settling", "max_spectral_radius": "--max-spectral-radius",
             "max_peak_penetration": "--max-peak-penetration",
             "max_penetration": "--max-penetration"}
    try:
        if args.max_penetration is not None:
            return Constraints.from_penetration(args.max_penetration, params.force, **kw)
        return Constraints(**kw)
    except ParameterError as exc:
        msg = str(exc)
        for key, flag in names.items():
            msg = msg.replace(key, flag)
        raise ParameterError(msg) from None


@dataclass(frozen=True, kw_only=True)
class Job:
    """A tune run, its flags checked: what to search (``study``: :func:`run_study`'s options),
    on what loop, where to write, and how to show it. The flags stop at :func:`job_from_args`:
    ``settings`` is the checkpoint's record of them, ``statement`` the lines that state the
    scenario before the run."""

    params: Params
    model: str | None
    objective: Objective
    study: StudyOptions
    out: Path
    box: str
    box_overridden: bool
    pareto: bool
    pareto_points: int
    quiet: bool
    wide: bool
    settings: dict
    statement: tuple = ()

    @property
    def methods(self) -> list:
        return list(self.study.methods)

    @property
    def bounds(self) -> SearchBounds:
        return self.study.bounds

    @property
    def baselines(self) -> bool:
        return self.study.baselines


def resumed(args) -> tuple[argparse.Namespace, dict | None]:
    """(the flags, the checkpoint's state): with --resume, the interrupted run's own flags
    (but those of :data:`_FREE_ON_RESUME`) and where it stopped; else ``args`` and None.

    Raises
    ------
    ParameterError
        If a flag given beside --resume (but those of :data:`_FREE_ON_RESUME`) asks for a
        value other than the saved run's: the run continues its own scenario and method.
    """
    if not args.resume:
        return args, None
    try:
        saved, state = checkpoints.load(args.resume)
    except checkpoints.CheckpointError as exc:
        raise ParameterError(f"--resume: {exc}") from None
    # The flags the saved run was given (a checkpoint that lists none takes every saved value
    # as given), so that --case and a device of the user's own resolve as they did.
    flags = saved.pop(_GIVEN, None)
    digest = saved.pop(_MODEL_HASH, None)
    if saved.get("model") and digest is not None and file_sha256(saved["model"]) != digest:
        raise ParameterError(f"--resume: the model file {saved['model']} (--model) changed "
                             "since the run (its sha256 differs): the saved run is of another "
                             "device")
    saved_given = frozenset(saved) if flags is None else frozenset(flags)
    kept = {**saved, "out": args.resume}
    changed = [k for k in sorted(_cli.given(args) - set(_FREE_ON_RESUME) - {"command"})
               if getattr(args, k) != kept.get(k)]
    if changed:
        names = ", ".join("--" + k.replace("_", "-") for k in changed)
        raise ParameterError(f"--resume continues the saved run's scenario and methods; "
                             f"{names} cannot change {'them' if len(changed) > 1 else 'it'}")
    free = {k: getattr(args, k) for k in _FREE_ON_RESUME}
    return argparse.Namespace(**{**saved, **free, "out": args.resume,
                                 "_given": saved_given}), state


def _methods(args) -> list:
    methods = args.method or list(DEFAULT_METHODS)
    methods = list(METHODS) if "all" in methods else list(dict.fromkeys(methods))
    if "cmaes" in methods:
        require("cma", "cmaes", "CMA-ES")         # before any work is done or written
    return methods


def _check_pareto(args, params) -> None:
    if args.pareto and args.objective == "stiffness":
        raise ParameterError("--pareto needs a transparency metric as --objective (the front "
                             "is stiffness against it), not stiffness")
    if args.pareto_points < 2:
        raise ParameterError(f"--pareto-points must be >= 2, got {args.pareto_points}")
    if args.pareto and params.rollouts_decide:
        raise ParameterError(ROOT_TEST_REFUSAL.format(what="--pareto")
                             + " (hapticsim map runs them)")


def bounds_from_args(args, objective) -> SearchBounds:
    """The search box: --stiffness-bounds and --damping-bounds, and the named box (--bounds)
    for a gain whose flag is not given."""
    flags = ("--stiffness-bounds", "--damping-bounds")
    given = [args.stiffness_bounds, args.damping_bounds]
    for pair, flag in zip(given, flags):
        if pair is not None:
            as_bounds([pair], [flag])
            if pair[0] < 0:
                raise ParameterError(f"{flag} must be >= 0 (a wall's gains are not negative), "
                                     f"got {pair[0]}")
            if pair[1] > MAX_GAIN:
                raise ParameterError(f"{flag} must be <= {MAX_GAIN:g} (a wall stiffer or more "
                                     f"damped than any device can sense; MuJoCo cannot "
                                     f"integrate its forces), got {pair[1]:g}")
    if None in given:
        named = named_bounds(args.bounds, objective)
        given = [g if g is not None else [named.lower[i], named.upper[i]]
                 for i, g in enumerate(given)]
    return as_bounds(given, list(flags))


def _check_sizes(args) -> None:
    for name, value in (("--population", args.population), ("--iterations", args.iterations),
                        ("--budget", args.budget)):
        if value is not None and value < (2 if name == "--population" else 1):
            raise ParameterError(f"{name} must be >= {2 if name == '--population' else 1}, "
                                 f"got {value}")


def job_from_args(args) -> Job:
    """The run the flags ask for, every flag checked and the output files prepared, in the
    order a user reads the errors: nothing is computed or written before all are checked."""
    params = _cli.params_from_args(args)
    methods = _methods(args)
    _check_pareto(args, params)
    params, model = _cli.model_params(args, params)
    if args.engine == "mujoco":
        _cli.check_mujoco_steps(params, horizon=args.duration, runs=args.population)
    if model and params.has_friction:
        raise ParameterError("--coulomb cannot be used with --model: friction lives on the "
                             "model's joints (frictionloss)")
    margin = getattr(args, "gain_margin", None)    # a checkpoint of before the flag: none
    if margin is not None and not (margin >= 1 and margin < float("inf")):
        raise ParameterError(f"--gain-margin must be a finite number >= 1 (1: the stability "
                             f"boundary itself), got {margin!r}")
    travel = getattr(args, "travel", DEFAULT_TRAVEL)
    if not (travel > 0 and travel < float("inf")):
        raise ParameterError(f"--travel must be a finite length > 0 m, got {travel!r}")
    objective = Objective(params, engine=args.engine, metric=args.objective,
                          duration=args.duration, robust=args.robust,
                          constraints=constraints_from_args(args, params),
                          engine_options={"model": model} if model else {},
                          gain_margin=margin)
    bounds = bounds_from_args(args, objective)
    _check_sizes(args)
    out = Path(args.out)
    for f in _OUTPUTS:
        prepare_output(out / f.name, what="--out")
    baselines = getattr(args, "paper_gains", None)
    if baselines is None:      # a checkpoint written before the flag existed has none
        baselines = _cli.paper_device(args, params)
    study = StudyOptions(methods=tuple(methods), bounds=bounds, seed=args.seed,
                         variant=args.variant, population=args.population,
                         iterations=({"mpso": args.iterations, "ga": args.iterations}
                                     if args.iterations else None),
                         budget=args.budget, baselines=baselines, travel=travel)
    cost = _cli.mujoco_cost_words(args, params)
    return Job(params=params, model=model, objective=objective, study=study, out=out,
               box=args.bounds,
               box_overridden=bool(args.stiffness_bounds or args.damping_bounds),
               pareto=args.pareto, pareto_points=args.pareto_points, quiet=args.quiet,
               wide=args.wide, settings=_settings(args, model),
               statement=(_cli.scenario_words(args, params),) + ((cost,) if cost else ()))


def _settings(args, model: str | None) -> dict:
    """The checkpoint's record of the flags (but those of :data:`_FREE_ON_RESUME`), the flags
    given, and the SHA-256 of the --model file: what :func:`resumed` reads back."""
    settings = {k: v for k, v in vars(args).items()
                if k not in _FREE_ON_RESUME and not k.startswith("_") and k != "command"}
    settings[_GIVEN] = sorted(_cli.given(args) - set(_FREE_ON_RESUME) - {"command"})
    if model:
        settings[_MODEL_HASH] = file_sha256(model)
    return settings


def search(job: Job, resume: dict | None, evaluator):
    """(the study, the Pareto front or None): the methods run with progress lines and a
    checkpoint after every iteration, from ``resume`` (a checkpoint's state) when given, on
    ``evaluator``, which this closes."""
    iterations = job.study.iterations or {}
    totals = {m: iterations.get(m) or n for m, n in DEFAULT_ITERATIONS.items()}

    def checkpoint(state):
        # Written whole after every iteration: a killed run loses at most the one in progress.
        checkpoints.save(job.out, settings=job.settings, state=state)

    try:
        study = run_study(job.objective, **job.study.keywords(), evaluator=evaluator,
                          progress=Progress(job.quiet, totals), checkpoint=checkpoint,
                          resume=resume)
        front = None
        if job.pareto and not study.interrupted and study.stable_region_found:
            front = pareto_front(job.objective, as_bounds([list(x) for x in study.bounds]),
                                 points=job.pareto_points, evaluator=evaluator,
                                 progress=None if job.quiet else _pareto_progress)
    finally:
        evaluator.close()
    return study, front


def _legend(job: Job) -> str:
    """The lines under the table that say what its columns mean (one line under --wide, else
    wrapped to :data:`WIDTH` columns)."""
    params, cons, engine = job.params, job.objective.constraints, job.objective.engine
    peak_words = ("F_h/k: steady penetration; peak: the largest penetration x - x_w over the "
                  "rollout (what the hand feels; diverged: the run left the bounds); ")
    stiffest_words = (
        "global: the best of lattices on rollouts (not certified); stiffest: the "
        "stiffest wall whose rollout comes to rest"
        + (" or stays within the ripple bound" if cons.max_ripple is not None else "")
        + " and meets the constraints"
        if params.rollouts_decide else "stiffest: the stiffest wall stable for every Delta"
        + _margin_words(replace(job.objective, metric="stiffness").margin))
    long = LONG * job.objective.duration
    conf_where = (f"over {long:g} s ({LONG} x the horizon) on "
                  + ("mujoco and the exact engine, which agree within 1 % and on the regime"
                     if engine == "mujoco" and not job.model else
                     "the exact engine itself" if engine == "discrete" else engine))
    if not job.wide:
        text = (peak_words + "gap: objective against the global row; t_s: confirmed by the "
                "band holding over the last quarter of the horizon (>X or t?: undecided); "
                + ("ripple: the force's peak to peak over the last quarter; "
                   if cons.max_ripple is not None else "")
                + stiffest_words + f"; every feasible row is checked {conf_where} (a row "
                "that fails says why); --wide adds K and B, the stability tests, the other "
                "engines' ITAE and the confirmation column")
        return _table.wrapped(text)
    conf_words = (f"conf.: checked {conf_where} (NO: not recommended, the row's verdict "
                  "says why); ")
    return ("K and B are the paper's names (K = c, B = k); " + peak_words + "gap: "
            "objective against the global row; exact: root test of the sampled loop; pass.: "
            "exact passivity test with delay; allD: stable for every Delta in [-1, 1]; "
            + conf_words +
            "t_s: confirmed by the band holding over the last quarter of the horizon "
            "(>X or t?: undecided); "
            + ("ripple: the force's peak to peak over the last quarter; " if
               params.rollouts_decide or cons.max_ripple is not None else "")
            + stiffest_words)


def _margin_words(margin: float) -> str:
    """The stiffest row's gain margin, in words."""
    return (f" with a gain margin of {margin:g} (1/{margin:g} of the boundary's stiffness)"
            if margin > 1 else " (no gain margin: at the boundary)")


def _no_stiffest_words(job: Job, study) -> str | None:
    """Why the table has no stiffest row, or None when it has one or needs none."""
    metric = job.objective.metric
    if any(r.method == STIFFEST for r in study.rows) or study.interrupted:
        return None
    if job.params.rollouts_decide:
        if metric != "stiffness":
            return (f"{STIFFEST}: no wall of the box comes to rest on rollouts and meets the "
                    "constraints")
        return None
    if not (metric == "stiffness" and job.objective.robust == "worst"):
        return f"{STIFFEST}: no wall stable for every Delta in [-1, 1] meets the constraints"
    return None


def print_study(job: Job, study, front) -> None:
    """The scenario, the box, the table and what its columns mean, and the front."""
    params, model, objective = job.params, job.model, job.objective
    if study.device is not None:
        _cli.print_device(study.device)
    print(_table.wrapped(
        f"scenario: m = {params.mass} kg, b = {params.device_damping} N s/m"
        f"{' (the device linearised, at Delta = 0)' if model else ''}, T = "
        f"{params.period} s, td = {params.delay} s, Delta = {params.uncertainty}"
        + "".join(f", {w}" for w in params.hardware)
        + (f", passivity control {params.passivity_control}"
           if params.passivity_control != "none" else "") + "; engine "
        f"{objective.engine}, objective {objective.metric}, robust {objective.robust}, seed "
        f"{job.study.seed}"))
    print(_table.wrapped(
        f"bounds: k in [{study.bounds[0][0]:.6g}, {study.bounds[0][1]:.6g}] N/m, c in "
        f"[{study.bounds[1][0]:.6g}, {study.bounds[1][1]:.6g}] N s/m ({job.box}"
        f"{', overridden' if job.box_overridden else ''}"
        f"{', stiffness floor' if objective.constraints.min_stiffness else ''}); "
        f"variant {job.study.variant}"
        + (f"; constraints: {objective.constraints.describe()}"
           if objective.constraints.active else "")))
    print(table(study, wide=job.wide))
    print(_legend(job))
    if model:
        print(_table.wrapped(
            f"--model {model}: the root test, eqs. (5)-(6), passivity, the global search's "
            "certificate and the ITAE discrete / tf columns are of the device's linearisation "
            "along the wall normal; the mujoco objective simulates the device"))
    missing = _no_stiffest_words(job, study)
    if missing:
        print(_table.wrapped(missing))
    if front is not None:
        print(pareto_table(front))


def finish(job: Job, study, front) -> int:
    """Write the outputs, say what was written and the verdict; returns the exit status."""
    out = job.out
    files = write_outputs(out, study)
    wrote = "results.json, history.csv, responses.png, convergence.png, bars.png"
    if front is not None:
        files.update(write_pareto(out, front, study))
        wrote += ", pareto.csv, pareto.png"
    ReportFiles(files).write()
    print(_table.wrapped(f"wrote {out}/{wrote}"))
    if study.interrupted:
        print(f"interrupted: the results above are what was done; continue with "
              f"--resume {out}", file=sys.stderr)
        return 130
    checkpoints.remove(out)
    print(verdict_lines(study))
    return 0 if study.recommended is not None else EXIT_NO_STABLE_PAIR


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    args, state = resumed(args)
    job = job_from_args(args)
    # Started (a Dask scheduler reached) before anything is printed: a refusal is one line.
    evaluator = _cli.evaluator_from_args(args)
    try:
        for line in job.statement:
            print(line, flush=True)
    except BaseException:
        evaluator.close()
        raise
    study, front = search(job, state, evaluator)
    print_study(job, study, front)
    return finish(job, study, front)


def _pareto_progress(i, n, k, metric):
    print(f"[pareto] point {i}/{n}  k = {k:.5g} N/m  objective {metric:.6g}", file=sys.stderr,
          flush=True)


def pareto_table(front) -> str:
    """The front as printed lines."""
    name = front.metric_name.upper()
    lines = [_table.wrapped(f"Pareto front (stiffness against {name}, exactly stable, "
                            f"non-dominated; {front.dropped} dominated sweep points dropped):"),
             *_table.header([("k", "N/m", 10), ("c", "N s/m", 10),
                             (name, _table.METRIC_UNITS[front.metric_name], 12), ("rho", "", 13),
                             ("passive", "", 9)])]
    for k, c, m, r, p in zip(front.stiffness, front.damping, front.metric,
                             front.spectral_radius, front.passive):
        lines.append(f"{k:>10.5g}{c:>10.4g}{m:>12.5g}{_table.radius(r):>13}"
                     f"{'yes' if p else 'no':>9}")
    return "\n".join(lines)


def write_pareto(out: Path, front, study) -> dict:
    """pareto.csv and pareto.png (the Table 5 pairs, the objective's optimum and the stiffest
    wall marked), rendered (path -> content)."""
    from hapticsim.output.plotting import plot_pareto

    files = {out / "pareto.csv": front.csv()}
    marks = {}
    for r in study.rows:
        if r.method == "global" or r.method.startswith("paper-"):
            label = ("optimum of " + front.metric_name.upper() if r.method == "global"
                     else f"Table 5 {r.method[6:]}")
            marks[label] = (r.stiffness, r.objective, r.feasible)
    marks["stiffest stable wall"] = (float(front.stiffness[-1]), float(front.metric[-1]), True)
    o = study.objective
    files[out / "pareto.png"] = plot_pareto(
        front, marks=marks, title=f"{o.engine}, robust {o.robust}: T = {o.params.period} s, "
                                  f"td = {o.params.delay} s, Delta = {o.params.uncertainty}")
    return files


main = _cli.standalone(__name__, prog="tune.py")
