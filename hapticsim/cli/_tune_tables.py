"""The tune command's printed study: its rows within 100 columns, or every column on one line
(``--wide``), the Pareto front, and the verdict with the settings it advises named by their
flags.
"""

from __future__ import annotations

import textwrap

from hapticsim import ENGINES
from hapticsim.analysis.regime import settling_words
from hapticsim.cli import _table
from hapticsim.tuning.study import rollout_note

__all__ = ["table", "narrow_table", "wide_table", "pareto_table", "WIDTH", "ADVICE_FLAGS",
           "verdict_words", "verdict_lines"]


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
