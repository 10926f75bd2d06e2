"""The header of every table the commands print: a row of column names and under it a row of
their units in brackets, so that a name such as ``F_h/k`` over ``[m]`` does not read as a
product with its unit."""

from __future__ import annotations

__all__ = ["METRIC_UNITS", "header", "radius", "unit"]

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
