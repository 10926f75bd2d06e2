"""Identify a device's mass, damping and Coulomb friction from a logged force and position.

Reads LOG.csv (the columns t,x,force: x the encoder's position, force the net force on the handle
into the wall, held over each period; or a hapticsim simulate --csv file) and fits m x'' + b x'
(+ f_c sgn x' with --coulomb) = force by output error on the exact sampled model. Prints the
estimates with standard errors, the residual and whether the log determines every parameter, and
writes the estimates as JSON (with the flags that give hapticsim tune the device) and a figure of
the logged and the model's x with the residual into --out DIR (docs/identify.md).
"""

from __future__ import annotations

import numpy as np

from hapticsim.cli import _common as _cli
from hapticsim.cli import _options, _table
from hapticsim.cli._outputs import OutputFile, add_output_args, output_paths
from hapticsim.cli._table import say
from hapticsim.loop.options import declared
from hapticsim.loop.params import ParameterError, Params
from hapticsim.output.io import json_ready, json_text
from hapticsim.output.report import ReportFiles

#: The files of --out DIR (and the flag that puts each elsewhere).
FILES = (OutputFile("identify.json", "the estimates under the Params field names (mass, "
                    "device_damping, coulomb), their standard errors, the residual, the "
                    "verdict and tune_flags, the flags for hapticsim tune (null for a fit that "
                    "means nothing)", "--json"),
         OutputFile("identify.png", "the logged and the model's x against t, and the "
                    "residual", "--plot"))

#: Exit status of a fit that means nothing: the model does not fit the log, or the log does
#: not determine a parameter (the verdict says which); no tune flags are printed.
EXIT_MEANINGLESS = 3

EPILOG = """\
exit status:
  0    the fit determines the device; the last lines are the hapticsim tune command (with the
       log's period, --period) and what the log cannot tell (the loop delay, --delay)
  2    invalid input (one line on stderr, nothing written)
  3    the fit means nothing (the verdict says why: the model does not fit the log, or the log
       does not determine a parameter): no tune flags; the files asked for are written

log format (docs/identify.md): a CSV with the header t,x,force, a row per sample:
  t      s, uniform steps T (each within 0.1 % of the mean)
  x      m, the position the encoder read (+x into the wall)
  force  N, the net force on the handle along +x, held over [t_k, t_k + T)
or the CSV of hapticsim simulate --csv (header t,x,v,force,error): its force is the coupling
force F_f, which pushes out of the wall, so the net force is F_h - F_f, its error column.
"""


def add_arguments(p):
    """The subcommand's flags."""
    p.add_argument("log", metavar="LOG.csv", help="the log (format below)")
    p.add_argument("--coulomb", action="store_true",
                   help="fit Coulomb friction f_c too (stick-slip: the device sticks while "
                        "|force| <= f_c at rest)")
    p.add_argument("--transmission", action="store_true",
                   help="fit a flexible transmission: force on the motor side, x the "
                        "motor-side encoder; m_m, b_m, k_t, b_t and the handle's m, b")
    add_output_args(p, FILES, default="out/identify")


def _plot(result, title: str) -> bytes:
    from hapticsim.output.plotting import figure_png, subplots

    fig, (top, low) = subplots(2, 1, figsize=(7, 6), sharex=True,
                                   gridspec_kw={"height_ratios": (2, 1)})
    t_ms = result.t * 1e3
    top.plot(t_ms, result.measured * 1e3, lw=1.0, label="logged x")
    top.plot(t_ms, result.fitted * 1e3, lw=1.0, ls="--", label="model x")
    top.set_ylabel("position x (mm)")
    top.legend(loc="best")
    top.set_title(title, fontsize=9)
    low.plot(t_ms, result.residual * 1e6, lw=0.8, color="0.3")
    low.axhline(0.0, color="0.6", lw=0.8)
    low.set_ylabel("residual x - model (um)")
    low.set_xlabel("t (ms)")
    return figure_png(fig)


def _value_words(result, name: str) -> str:
    value, se, unit, symbol = result.estimate(name)
    rel = result.relative_stderr(name)
    rel_words = f"{100 * rel:.2g} %" if np.isfinite(rel) else "unbounded"
    return f"{symbol} = {value:.6g} {unit} +- {se:.2g} ({rel_words})"


def tune_flags(result) -> list[str] | None:
    """The flags that give ``hapticsim tune`` the identified device and the log's period (None
    for a fit that means nothing)."""
    if not result.meaningful:
        return None
    options = declared(Params)
    flags = []
    for name, value in result.device_values.items():
        flags += [_options.flag(name, options[name]), f"{value:.6g}"]
    return flags


def delay_words(result) -> str:
    """What the log cannot tell: the loop delay, and the flag that sets it."""
    default = Params(uncertainty=0.0).delay       # tune's own default: the paper's td
    period = result.device_values["period"]        # as the tune command gives it
    periods = default / period
    whole = abs(periods - round(periods)) <= 1e-9 * max(1.0, periods)
    return ("delay: not identified from an open-loop log; --delay TD sets it, in whole periods "
            f"(default {default * 1e3:g} ms" + ("" if whole else f", not a whole number of "
                                                 f"{period * 1e3:.6g} ms") + ")")


#: The library's words for what the flags set (its keywords), and each one's flag.
FLAG_WORDS = (("coulomb=True and transmission=True", "--coulomb and --transmission"),
              ("transmission=True", "--transmission"), ("coulomb=True", "--coulomb"),
              ("hapticsim simulate CSV file", "hapticsim simulate --csv file"))


def run(args) -> int:
    """Run the subcommand on parsed flags; returns the exit status."""
    try:
        return _run(args)
    except ParameterError as exc:
        raise ParameterError(_cli.flag_words(str(exc), FLAG_WORDS)) from None


def _run(args) -> int:
    from hapticsim.analysis.identify import identify, read_log

    log = read_log(args.log)                 # every rule of the log before any file is touched
    if args.coulomb and args.transmission:
        # The library refuses the pair before any work: its error, before any file is touched.
        identify(log, coulomb=True, transmission=True)
    paths = output_paths(args, FILES)
    result = identify(log, coulomb=args.coulomb, transmission=args.transmission)
    verdict = _cli.flag_words(result.verdict, FLAG_WORDS)
    model = {"rigid": "m x'' + b x' = force",
             "coulomb": "m x'' + b x' + f_c sgn(x') = force, stick-slip",
             "transmission": "motor m_m, b_m joined to the handle m, b by k_t, b_t"}[result.model]
    source = (", a hapticsim simulate CSV: net force F_h - F_f, its error column"
              if log.source == "simulate" else "")
    say("identified device: " + ", ".join(_value_words(result, n).split(" +- ")[0]
                                         for n in result.fitted_names)
        + f" (model {model}; from {args.log}: {log.samples} samples, T = "
        f"{log.period * 1e3:.6g} ms{source})")
    for name in result.fitted_names:
        say("  " + _value_words(result, name))
    say(f"  initial state x_0 = {result.initial_position:.6g} m, v_0 = "
        f"{result.initial_velocity:.4g} m/s (fitted)")
    say(f"residual x - model: RMS {result.residual_rms:.3g} m (white position noise of that "
        "size gives the standard errors above; an encoder of resolution q alone gives "
        "q/sqrt(12))")
    say(f"verdict: {verdict}")
    flags = tune_flags(result)
    if flags is not None:
        print(_table.command(["hapticsim", "tune", *flags]))
        say(delay_words(result))
    else:
        say("no tune command: by the verdict the estimates mean nothing (exit status "
            f"{EXIT_MEANINGLESS})")
    title = (f"{args.log}: " + ", ".join(_value_words(result, n).split(" +- ")[0]
                                         for n in result.fitted_names)
             + f"; residual RMS {result.residual_rms:.3g} m")
    files = {}
    if "identify.json" in paths:
        files[paths["identify.json"]] = json_text(json_ready(
            {**result.to_dict(), "verdict": verdict, "tune_flags": flags, "log": str(args.log),
             "cost_evaluations": result.cost_evaluations}))
    if "identify.png" in paths:
        files[paths["identify.png"]] = _plot(result, title)
    if files:
        written = ReportFiles(files).write()
        say("wrote " + ", ".join(str(f) for f in written))
    return 0 if flags is not None else EXIT_MEANINGLESS


main = _cli.standalone(__name__, prog="identify.py")
