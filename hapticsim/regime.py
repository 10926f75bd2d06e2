"""What a run does in the end: it settles, it keeps oscillating (a limit cycle), or it diverges.

The root test answers this for the linear loop. Coulomb friction, quantisation, saturation and the
one-sided wall make the loop nonlinear, and then only a rollout can say: friction can stop a
linearly unstable wall (the device sticks), quantisation can keep a linearly stable one buzzing,
and friction with quantisation or delay gives the stick-slip limit cycles of Diolaiti et al.
(docs/loop.md, "Regimes"). :func:`classify` reads the regime off the position over the last half
of the horizon, cut into equal windows W1 .. Wm, with A_i = (max x - min x) / 2 over W_i. A window
must span an oscillation's period for A_i not to depend on its phase: it is 1.25 periods long
(the period read from the crossings of the last half's mid-line), at least an eighth and at most
a quarter of the horizon, so m is 4 for fast oscillations and 2 for slow ones:

- ``diverges``: the run left the divergence bounds, or its oscillation grows steadily (A_i never
  falls from one window to the next, and Am > (1 + ``tolerance``) A1);
- ``settles``: it came to rest (Am at most ``rest`` times the run's largest |x - x_0|, e.g. a
  device stuck by friction) or converges steadily (A_i never rises, and
  Am < (1 - ``tolerance``) A1);
- ``limit-cycle``: anything else, a bounded oscillation that neither grows nor decays steadily
  (a periodic cycle, or the irregular buzz of a coarse quantiser), reported with its amplitude
  Am (m) and its frequency (Hz, from the crossings of the last half's mid-line).

A steady trend is what tells a linear mode (its amplitude changes by the same factor every
window) from a nonlinear oscillation, whose amplitude may wander from window to window.

The last half must hold a few periods of the slowest oscillation for the call to be right, so the
horizon should be several times the loop's slowest period (the CLI defaults are 0.2 s and more).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import ParameterError
from .trajectory import Trajectory

__all__ = ["REGIMES", "Regimes", "classify"]

REGIMES = ("settles", "limit-cycle", "diverges")


@dataclass(frozen=True)
class Regimes:
    """The regime of each of B runs.

    Attributes
    ----------
    label : ndarray of str, shape (B,)
        One of :data:`REGIMES`.
    amplitude : ndarray, shape (B,)
        Half the peak-to-peak position over the last window, m (0 for a run at rest; inf for a
        run that left the bounds).
    frequency : ndarray, shape (B,)
        Oscillation frequency over the last window, Hz; NaN where there is none to measure.
    growth : ndarray, shape (B,)
        Am / A1, the amplitude ratio of the last window to the first (inf when the run left the
        bounds, 0 at rest).
    """

    label: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    growth: np.ndarray

    def row(self, i: int = 0) -> dict:
        """Run ``i`` as a JSON-ready dict: regime, amplitude (m) and frequency (Hz) of a limit
        cycle (None otherwise)."""
        cycle = self.label[i] == "limit-cycle"
        f = float(self.frequency[i])
        return {"regime": str(self.label[i]),
                "amplitude": float(self.amplitude[i]) if cycle else None,
                "frequency": f if cycle and np.isfinite(f) else None}

    def describe(self, i: int = 0) -> str:
        """Run ``i`` in words, e.g. ``limit-cycle (0.12 mm at 43 Hz)``."""
        if self.label[i] != "limit-cycle":
            return str(self.label[i])
        f = self.frequency[i]
        at = f" at {f:.3g} Hz" if np.isfinite(f) else ""
        return f"limit-cycle ({self.amplitude[i] * 1e3:.3g} mm{at})"


def _period(x: np.ndarray) -> float:
    """Period of the oscillation in ``x``, in samples, from its crossings of the mid-line (with
    a hysteresis of a quarter of the half-range, so that noise near the line counts once); inf
    with fewer than two crossings."""
    mid = 0.5 * (x.max() + x.min())
    band = 0.25 * 0.5 * (x.max() - x.min())
    upper, lower = x > mid + band, x < mid - band
    side = np.where(upper, 1, np.where(lower, -1, 0))
    idx = np.flatnonzero(side)
    if idx.size < 2:
        return float("inf")
    s = side[idx]
    times = idx[1:][s[1:] != s[:-1]]            # where the side changes, past the hysteresis
    if times.size < 2:
        return float("inf")
    return 2.0 * (times[-1] - times[0]) / (times.size - 1)


def classify(traj: Trajectory, *, tolerance: float = 0.02, rest: float = 1e-7) -> Regimes:
    """The regime of every run of ``traj`` (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        From any engine; read at its sample instants.
    tolerance : float
        Relative change of amplitude between the first and the last window below which an
        oscillation counts as persistent, in (0, 1).
    rest : float
        Amplitude, as a fraction of the run's largest excursion |x - x_0|, below which the
        device counts as at rest, in [0, 1).

    Raises
    ------
    ParameterError
        If a tolerance is out of range or the run has fewer than 16 samples.
    """
    if not 0.0 < tolerance < 1.0:
        raise ParameterError(f"tolerance must lie in (0, 1), got {tolerance!r}")
    if not 0.0 <= rest < 1.0:
        raise ParameterError(f"rest must lie in [0, 1), got {rest!r}")
    tr = traj.at_samples()
    x = tr.x
    n = x.shape[1]
    if n < 16:
        raise ParameterError(f"a regime needs at least 16 samples, got {n}")
    half = x[:, n - n // 2:]
    periods = np.array([_period(row) for row in half])
    b = x.shape[0]
    amp = np.empty((b, 4))
    for i in range(b):
        w = int(np.clip(np.ceil(1.25 * periods[i]) if np.isfinite(periods[i]) else n,
                        n // 8, n // 4))
        m = (n // 2) // w
        win = x[i, n - m * w:].reshape(m, w)
        amp[i, :m] = 0.5 * (win.max(axis=1) - win.min(axis=1))
        amp[i, m:] = amp[i, m - 1]                    # pad: repeated values change no trend
    a1, a2 = amp[:, 0], amp[:, -1]
    step = np.diff(amp, axis=1)
    scale = np.abs(x - x[:, :1]).max(axis=1)
    at_rest = a2 <= rest * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        growth = np.where(at_rest, 0.0, a2 / a1)
    grows = (step >= 0).all(axis=1) & (a2 > (1.0 + tolerance) * a1)
    decays = (step <= 0).all(axis=1) & (a2 < (1.0 - tolerance) * a1)
    diverged = tr.diverged | (~at_rest & grows)
    settles = ~diverged & (at_rest | decays)
    label = np.where(diverged, "diverges", np.where(settles, "settles", "limit-cycle"))
    amplitude = np.where(tr.diverged, np.inf, np.where(at_rest, 0.0, a2))
    growth = np.where(tr.diverged, np.inf, growth)
    dt = float(tr.t[1] - tr.t[0])
    with np.errstate(divide="ignore"):
        frequency = np.where((label == "limit-cycle") & np.isfinite(periods),
                             1.0 / (periods * dt), np.nan)
    return Regimes(label=label.astype(object), amplitude=amplitude, frequency=frequency,
                   growth=growth)
