"""The layout of what the commands print, within 100 columns: every table's header is a row of
column names and under it a row of their units in brackets (so that a name such as ``F_h/k``
over ``[m]`` does not read as a product with its unit), a spectral radius is printed so that
it never reads 1 unless it is, and prose wraps with a hanging indent."""

from __future__ import annotations

import re
import textwrap

__all__ = ["METRIC_UNITS", "WIDTH", "command", "header", "radius", "say", "unit", "with_words",
           "wrapped"]

#: The unit of each objective a table's column may hold (the stiffness objective is the
#: compliance 1/k).
METRIC_UNITS = {"itae": "N s^2", "iae": "N s", "ise": "N^2 s", "itse": "N^2 s^2",
                "stiffness": "m/N"}


def unit(text: str) -> str:
    """``text`` in brackets, or '' for a column without a unit."""
    return f"[{text}]" if text else ""


def header(columns, *, lead: tuple = ("", 0), gap: str = "") -> list[str]:
    """The two header lines of a table: names, and their units in brackets.

    Parameters
    ----------
    columns : iterable of (name, unit, width)
        Each column right-aligned in ``width`` characters (at least one space before it);
        ``unit`` '' for none.
    lead : (str, int)
        A first column, left-aligned in the given width (e.g. ``("method", 11)``).
    gap : str
        What separates the columns (besides the alignment).
    """
    name, width = lead
    names, units = [f"{name:<{width}}"], [" " * width]
    for n, u, w in columns:
        u = unit(u)
        w = max(w, len(n) + 1, len(u) + 1)
        names.append(f"{n:>{w}}")
        units.append(f"{u:>{w}}")
    return [gap.join(names), gap.join(units).rstrip()]


def radius(rho: float, digits: int = 6) -> str:
    """A spectral radius with ``digits`` decimals, or where those round it to 1 (or a radius of
    1 exactly) as 1 and its distance from 1, so that a stable and an unstable radius never
    print alike: ``0.997802``, ``1 + 2.3e-09``, ``1 - 1.2e-09``, ``1``."""
    text = f"{rho:.{digits}f}"
    if float(text) != 1.0:
        return text
    if rho == 1.0:
        return "1"
    return f"1 {'+' if rho > 1 else '-'} {abs(rho - 1.0):.2g}"


#: The width every printed line keeps to (the tables and the prose; tune's --wide table, which
#: says it is wide, excepted).
WIDTH = 100


#: The space between a number and its unit, which a wrap keeps on one line.
_UNIT = re.compile(r"(?<=\d) (?=(N\u00a0s/m|N/m|m|s|N|Hz|%|x)(?![\w/]))")


def wrapped(text: str, *, indent: str = "    ") -> str:
    """``text`` (one or more lines) with each line wrapped at :data:`WIDTH` columns: a line's
    continuation keeps its leading spaces and ``indent`` more, so that it reads as the same
    statement; words are never broken (a path longer than the width keeps its line), and a
    number keeps its unit on its line."""
    out = []
    for line in text.split("\n"):
        lead = line[:len(line) - len(line.lstrip(" "))]
        # No-break spaces while wrapping: between a number and its unit, and inside N s/m.
        line = _UNIT.sub("\u00a0", line.replace("N s/m", "N\u00a0s/m"))
        out += [w.replace("\u00a0", " ") for w in textwrap.wrap(
            line, WIDTH, subsequent_indent=lead + indent, break_long_words=False,
            break_on_hyphens=False)] or [""]
    return "\n".join(out)


def command(words, *, indent: str = "    ") -> str:
    """A shell command a user copies, within :data:`WIDTH` columns: where it does not fit on
    one line it goes on over the next ones after a backslash, so that it still pastes as one
    command (a wrapped command would run as two)."""
    lines, line = [], ""
    for word in words:
        if line and len(line) + 1 + len(word) + 2 > WIDTH:
            lines.append(line + " \\")
            line = indent + word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join(lines + [line])


def with_words(cells: str, words: str, *, indent: int, sep: str = "  ") -> str:
    """A table row ``cells`` followed by its ``words`` (a verdict, a regime), on the same line
    where they fit in :data:`WIDTH` columns, else on the next lines, ``indent`` columns in."""
    if len(cells) + len(sep) + len(words) <= WIDTH:
        return f"{cells}{sep}{words}"
    pad = " " * indent
    return "\n".join([cells.rstrip()] + textwrap.wrap(
        words, WIDTH, initial_indent=pad, subsequent_indent=pad, break_long_words=False,
        break_on_hyphens=False))


def say(text: str = "", **kwargs) -> None:
    """Print ``text`` :func:`wrapped` (``kwargs`` as :func:`print`'s)."""
    print(wrapped(str(text)), **kwargs)
