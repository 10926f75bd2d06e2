"""Command-line plumbing shared by the subcommands: scenario and gain flags, one-line errors.

Only :mod:`hapticsim.cli` imports this; the library never parses flags or prints. Every
subcommand module has a docstring (its first paragraph is the help text), ``add_arguments(p)``,
``run(args) -> int`` and optionally ``EPILOG``; :func:`configure` builds its parser, whether it
runs as ``hapticsim <command>`` or as its own program (``scripts/*.py``, :func:`standalone`), and
:func:`guarded` holds the error contract: invalid input is one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from hapticsim import Gains, ParameterError, Params
from hapticsim.cli import _options
from hapticsim.loop.options import declared
from hapticsim.loop.paper import TABLE5
from hapticsim.loop.params import CONCERNS
from hapticsim.output.io import OutputError, prepare_output
from hapticsim.output.render import GLUnavailable

EXIT_USAGE = 2

#: How the library's messages name a setting the command line takes as a flag, and the flag:
#: :func:`guarded` prints the flag, so that a user reads what they typed.
_FLAGS_OF = (("device model ", "--model "),)


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def add_scenario_args(parser: argparse.ArgumentParser, *, repeatable: tuple = (),
                      defaults: dict | None = None) -> None:
    """The scenario's flags, a group per concern of :class:`Params` (its field declarations:
    help, unit, choices; defaults: Table 1, case 2, unless ``defaults`` says).

    Flags named in ``repeatable`` (``delay``, ``uncertainty``) may be given several times; see
    :func:`params_list_from_args`.
    """
    options = declared(Params)
    changed = ", ".join(f"{_options.flag(n, options[n])} {v}" for n, v in (defaults or {}).items())
    _options.add_fields(
        parser, Params, repeatable=repeatable, defaults=defaults,
        groups={c: (f"scenario, {c}", words) for c, words in CONCERNS.items()},
        intro="defaults: the paper's Table 1, case 2" + (f", here {changed}" if changed else ""))


def add_report_args(parser: argparse.ArgumentParser, *, duration: float, what: str,
                    points: int, files: str) -> None:
    """The flags of the report commands (friction, passivity): folder (``files``: the names
    written there), engine, horizons, the Z-width search's size, quiet."""
    parser.add_argument("--out", metavar="DIR", default="reports",
                        help=f"report folder, created if missing (%(default)s): {files}")
    parser.add_argument("--engine", choices=("mujoco", "discrete"), default="mujoco",
                        help="engine of the rollouts (%(default)s)")
    parser.add_argument("--duration", type=float, default=duration,
                        help=f"horizon of each {what} rollout, s (%(default)s)")
    parser.add_argument("--samples", type=int, default=1500,
                        help="samples per Z-width rollout (%(default)s)")
    parser.add_argument("--points", type=int, default=points,
                        help="dampings of the Z-width search (%(default)s)")
    parser.add_argument("--quiet", action="store_true")


def check_report_args(args, names: tuple, out_dir: str) -> Path:
    """Validate the report flags and prepare the report's files; returns the folder."""
    if args.samples < 100 or args.points < 2 or not args.duration >= 0.05:
        raise ParameterError("--samples must be >= 100, --points >= 2 and --duration >= 0.05 s")
    out = Path(out_dir)
    for name in names:
        prepare_output(out / name, what="--out")
    return out


def add_model_arg(parser: argparse.ArgumentParser) -> None:
    """``--model PATH``: a device MJCF that follows hapticsim.plants.device's convention."""
    parser.add_argument(
        "--model", metavar="PATH",
        help="a device MJCF that follows the device convention (docs/loop.md, 'Bring your own "
             "device'): MuJoCo rollouts simulate it against its Cartesian wall; the root test, "
             "the conditions and the discrete and tf engines use its linearisation along the "
             "wall normal (--mass and --device-damping are then the model's own)")


def model_params(args, params: Params) -> tuple[Params, str | None]:
    """(the loop the analysis sees, the model path): with ``--model``, ``params`` with the
    device's effective mass and damping along the wall normal
    (hapticsim.plants.device.linearised)."""
    model = getattr(args, "model", None)
    if not model:
        return params, None
    from hapticsim.plants.device import linearised

    return linearised(params, model), str(model)


def print_device(doc: dict) -> None:
    """One line on the device of ``--model``."""
    print(f"device {doc['model']}: end effector at configuration "
          f"{[round(q, 6) for q in doc['contact_configuration']]}, wall normal "
          f"{doc['wall_normal']}; along it m_eff = {doc['effective_mass']:.6g} kg, b_eff = "
          f"{doc['effective_damping']:.6g} N s/m (the root test is of that linearisation)")


def params_from_args(args) -> Params:
    """The :class:`Params` of the scenario flags of :func:`add_scenario_args`."""
    return _options.from_args(args, Params)


def params_list_from_args(args) -> list[Params]:
    """One Params per combination of the repeated --delay and --uncertainty values."""
    d = Params()

    def values(v, default):
        if v is None:
            return [default]
        return v if isinstance(v, list) else [v]

    delays, deltas = values(args.delay, d.delay), values(args.uncertainty, d.uncertainty)
    out = []
    for td in delays:
        for delta in deltas:
            out.append(_options.from_args(args, Params, delay=td, uncertainty=delta))
    return out


def add_gain_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("gains (k, c); the paper's (K, B) are (c, k)")
    g.add_argument("--stiffness", type=float, help="virtual stiffness k, N/m")
    g.add_argument("--damping", type=float, help="virtual damping c, N s/m")
    g.add_argument("--paper-gains", choices=tuple(TABLE5),
                   help="Table 5 gains of a method (default zn when no gain is given)")


def gains_from_args(args) -> tuple[str, Gains]:
    """(label, gains) from --stiffness/--damping or --paper-gains."""
    given = args.stiffness is not None or args.damping is not None
    if given and args.paper_gains:
        raise ParameterError("give either --stiffness and --damping or --paper-gains, not both")
    if given:
        if args.stiffness is None or args.damping is None:
            raise ParameterError("--stiffness and --damping must be given together")
        return "custom", Gains(stiffness=args.stiffness, damping=args.damping)
    name = args.paper_gains or "zn"
    return name, TABLE5[name].gains


def gains_from_results(paths) -> list[tuple[str, float, float]]:
    """(method, k, c) of the tuned rows (not the paper's) of tune.py results.json files.

    Raises
    ------
    ParameterError
        If a file cannot be read as tune.py results.
    """
    import json
    from pathlib import Path

    pairs = []
    for path in paths or []:
        try:
            doc = json.loads(Path(path).read_text())
            pairs += [(m["method"], float(m["stiffness"]), float(m["damping"]))
                      for m in doc["methods"] if not m["method"].startswith("paper-")]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ParameterError(f"--results: cannot read gains from {path}: {exc}") from None
    return pairs


def configure(parser: argparse.ArgumentParser, module) -> argparse.ArgumentParser:
    """Give ``parser`` the description, epilog and flags of the subcommand ``module``."""
    doc = (module.__doc__ or "").strip().split("\n\n")
    parser.description = doc[0]
    epilog = getattr(module, "EPILOG", None)
    if epilog:
        parser.epilog = epilog
        parser.formatter_class = argparse.RawDescriptionHelpFormatter
    module.add_arguments(parser)
    parser.set_defaults(_run=module.run)
    return parser


def flag_words(text: str, flags) -> str:
    """``text`` with each library phrase of the (phrase, flag) pairs ``flags`` replaced by its
    flag."""
    for words, flag in flags:
        text = text.replace(words, flag)
    return text


def guarded(run, args) -> int:
    """``run(args)``, with input and output errors as one line on stderr and exit 2.

    Ctrl-C ends with exit 130 after ``run`` has had its chance to keep what is done.
    """
    try:
        return run(args) or 0
    except (ParameterError, OutputError, GLUnavailable) as exc:
        print(f"error: {flag_words(str(exc), _FLAGS_OF)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def standalone(module_name: str, *, prog: str):
    """``main(argv=None)`` running the subcommand ``module_name`` as a program of its own."""
    def main(argv=None):
        module = importlib.import_module(module_name)
        parser = configure(Parser(prog=prog), module)
        return guarded(module.run, parser.parse_args(argv))

    main.__doc__ = f"Run ``{prog}``: the subcommand of {module_name} as its own program."
    return main
