"""A device log read and checked for :func:`hapticsim.analysis.identify.identify`: per sample the
instant, the encoder's position and the net force on the handle (docs/identify.md).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from hapticsim.loop.params import ParameterError

__all__ = ["DeviceLog", "read_log", "check_log", "LOG_COLUMNS", "SIMULATE_COLUMNS", "MIN_SAMPLES",
           "SAMPLING_TOLERANCE"]

#: The columns of a device log.
LOG_COLUMNS = ("t", "x", "force")


#: The first columns of ``hapticsim simulate --csv``: its ``force`` is the coupling force F_f
#: (pushing out of the wall) and ``error`` = F_h - F_f, the net force on the handle.
SIMULATE_COLUMNS = ("t", "x", "v", "force", "error")


#: The fewest samples a log may have (the fit has up to 8 unknowns; fewer samples than this
#: leave too few residual degrees of freedom to estimate the noise).
MIN_SAMPLES = 50


#: Uniform sampling: every step t_{k+1} - t_k within this fraction of the mean step T (logs
#: printed with 6 decimals of a second at T = 1 ms hold within 1e-3).
SAMPLING_TOLERANCE = 1e-3


@dataclass(frozen=True, eq=False)    # compared by identity: it holds arrays
class DeviceLog:
    """A validated log: uniform samples of the position and the net force on the handle.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample instants, s.
    x : ndarray, shape (N,)
        Positions the encoder read, m.
    force : ndarray, shape (N,)
        Net force on the handle along +x (into the wall), N, held over [t_k, t_{k+1}).
    period : float
        The sampling period T, s (the mean step).
    source : str
        ``"log"`` (columns t, x, force) or ``"simulate"`` (a ``hapticsim simulate --csv``
        file, its net force F_h - F_f taken from its ``error`` column).
    name : str
        Where it came from, for messages.
    """

    t: np.ndarray
    x: np.ndarray
    force: np.ndarray
    period: float
    source: str = "log"
    name: str = "log"

    @property
    def samples(self) -> int:
        return int(self.t.size)


def _columns(header: list[str], name: str) -> tuple[str, dict]:
    """(source, column -> index) of a header; ParameterError naming missing columns."""
    cols = [c.strip() for c in header]
    if tuple(cols[:len(SIMULATE_COLUMNS)]) == SIMULATE_COLUMNS:
        if "motor_position" in cols:
            # F_h drives the handle and F_f the motor: no one force acts on one body.
            raise ParameterError(
                f"{name}: a hapticsim simulate CSV of a device with a flexible transmission "
                "(its motor_position column): the user's force acts on the handle and the "
                "coupling force on the motor, and the fit takes one force on one body; log the "
                "motor's force and position (t,x,force) and fit with transmission=True")
        return "simulate", {"t": 0, "x": 1, "force": 4}
    missing = [c for c in LOG_COLUMNS if c not in cols]
    if missing:
        raise ParameterError(
            f"{name}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} (a log "
            f"has the header t,x,force, or is a hapticsim simulate CSV file); got "
            f"{','.join(cols) or 'an empty header'}")
    return "log", {c: cols.index(c) for c in LOG_COLUMNS}


def read_log(path) -> DeviceLog:
    """Read and validate a log file (see :func:`check_log` for the rules).

    Parameters
    ----------
    path : str or Path
        A CSV with the header ``t,x,force`` (more columns are ignored), or a file that
        ``hapticsim simulate --csv`` wrote (detected by its header ``t,x,v,force,error``; the
        net force is its ``error`` column, F_h - F_f).

    Raises
    ------
    ParameterError
        If the file cannot be read or breaks a rule; one line naming the rule.
    """
    name = str(path)
    try:
        # utf-8-sig: a spreadsheet program's CSV starts with a byte-order mark, read past here.
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"{name}: cannot read the log: "
                             f"{getattr(exc, 'strerror', None) or exc}") from None
    if not rows:
        raise ParameterError(f"{name}: empty file (a log has the header t,x,force and a row per "
                             "sample)")
    source, index = _columns(rows[0][1], name)
    data = np.empty((len(rows) - 1, 3))
    width = max(index.values()) + 1            # the cells a row needs: up to the last column read
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) < width:
            raise ParameterError(f"{name} line {line}: short row: {len(row)} cells where the "
                                 f"header {','.join(rows[0][1])} needs {width}")
        for j, col in enumerate(LOG_COLUMNS):
            try:
                data[i, j] = float(row[index[col]])
            except ValueError:
                raise ParameterError(f"{name} line {line}: column {col} must be a number; got "
                                     f"{row[index[col]]!r}") from None
    return check_log(data[:, 0], data[:, 1], data[:, 2], source=source, name=name)


def check_log(t, x, force, *, source: str = "log", name: str = "log") -> DeviceLog:
    """Validate the samples of a log and return it as a :class:`DeviceLog`.

    The rules: at least :data:`MIN_SAMPLES` samples; finite values; uniform sampling (every
    step within :data:`SAMPLING_TOLERANCE` of the mean, the mean positive); excitation (the
    force and the position each take more than one value).

    Raises
    ------
    ParameterError
        Naming the rule broken.
    """
    t, x, force = (np.asarray(a, dtype=float).ravel() for a in (t, x, force))
    if not t.size == x.size == force.size:
        raise ParameterError(f"{name}: t, x and force must have one value per sample; got "
                             f"{t.size}, {x.size} and {force.size}")
    if t.size < MIN_SAMPLES:
        raise ParameterError(f"{name}: too short: {t.size} samples, the fit needs at least "
                             f"{MIN_SAMPLES}")
    for col, values in (("t", t), ("x", x), ("force", force)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ParameterError(f"{name}: column {col} must be finite; sample {bad[0]} (t row "
                                 f"{bad[0] + 1}) is {values[bad[0]]}")
    steps = np.diff(t)
    period = float((t[-1] - t[0]) / (t.size - 1))
    if not period > 0.0:
        raise ParameterError(f"{name}: t must increase; it goes from {t[0]:g} s to {t[-1]:g} s")
    off = np.abs(steps - period)
    worst = int(np.argmax(off))
    if off[worst] > SAMPLING_TOLERANCE * period:
        raise ParameterError(
            f"{name}: non-uniform sampling: step {worst} (t = {t[worst]:.9g} s to "
            f"{t[worst + 1]:.9g} s) is {steps[worst]:.6g} s against the mean {period:.6g} s; "
            f"every step must be within {SAMPLING_TOLERANCE:g} of the mean")
    if np.ptp(force) == 0.0:
        raise ParameterError(f"{name}: no excitation: the force is constant ({force[0]:g} N); "
                             "the fit needs a force that varies")
    if np.ptp(x) == 0.0:
        raise ParameterError(f"{name}: no excitation: the position x is constant ({x[0]:g} m); "
                             "the device must move")
    for a in (t, x, force):
        a.flags.writeable = False
    return DeviceLog(t=t, x=x, force=force, period=period, source=source, name=name)
