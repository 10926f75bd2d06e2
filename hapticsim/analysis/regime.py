"""What a run does in the end, decided from the rollout, or said to be undecided.

The root test answers this for the linear loop; with Coulomb friction, quantisation,
saturation, the one-sided wall or passivity control only a rollout can say. :func:`classify`
reads the force error and ripple over the confirmation window (the last quarter of the horizon,
:data:`hapticsim.analysis.metrics.CONFIRM`) and the trend of the motion over the last half, and
names one of ``diverges``, ``settles``, ``steady-error``, ``limit-cycle`` (verdicts) or
``undecided`` (the honest answer of a horizon too short for one; :func:`decide` extends the
rollout up to a stated cap). docs/loop.md, "Regimes", gives the windows and each regime's rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hapticsim.analysis.metrics import BAND, CONFIRM, confirmation_samples
from hapticsim.loop.params import ParameterError
from hapticsim.loop.trajectory import Trajectory

__all__ = ["REGIMES", "STABLE", "Regimes", "classify", "decide", "settling_words", "CYCLES",
           "DIVERGE"]

REGIMES = ("settles", "steady-error", "limit-cycle", "diverges", "undecided")
#: The regimes of a wall that comes to rest: what tuning counts as stable where the rollout
#: decides.
STABLE = ("settles", "steady-error")
#: Periods of an oscillation the last half must hold before its amplitude counts as steady.
CYCLES = 3
#: Growth of the amplitude over the last half, never falling, that counts as divergence for a
#: run still within the bounds (a smaller growth can level off into a limit cycle, or stop by
#: sticking: it is undecided).
DIVERGE = 2.0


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
        Oscillation frequency over the last half, Hz; NaN where there is none to measure.
    growth : ndarray, shape (B,)
        Am / A1, the amplitude ratio of the last window to the first (inf when the run left the
        bounds, 0 at rest).
    steady_error : ndarray, shape (B,)
        e at the end of the horizon, N.
    diverged_at : ndarray, shape (B,)
        When the run left the divergence bounds, s; inf if it did not.
    horizon : ndarray, shape (B,)
        The horizon each run was classified on, s.
    window : ndarray, shape (B,)
        The length of each run's confirmation window, s.
    """

    label: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    growth: np.ndarray
    steady_error: np.ndarray
    diverged_at: np.ndarray
    horizon: np.ndarray
    window: np.ndarray

    @property
    def decided(self) -> np.ndarray:
        """True where the label is a verdict (not ``undecided``)."""
        return self.label != "undecided"

    def row(self, i: int = 0) -> dict:
        """Run ``i`` as a JSON-ready dict: regime, amplitude (m) and frequency (Hz) of a limit
        cycle, the steady error (N) of ``steady-error``, the divergence time (s), the horizon
        and the confirmation window (s); None where a value does not apply."""
        label = str(self.label[i])
        cycle = label == "limit-cycle"
        f = float(self.frequency[i])
        at = float(self.diverged_at[i])
        return {"regime": label,
                "amplitude": float(self.amplitude[i]) if cycle else None,
                "frequency": f if cycle and np.isfinite(f) else None,
                "steady_error": (float(self.steady_error[i]) if label == "steady-error"
                                 else None),
                "growing": bool(label == "diverges" and not np.isfinite(at)),
                "regime_horizon": float(self.horizon[i]),
                "confirmation_window": float(self.window[i])}

    def describe(self, i: int = 0) -> str:
        """Run ``i`` in words, e.g. ``limit-cycle (0.12 mm at 43 Hz)``, ``diverges at 1.53 s``,
        ``steady-error (e = 0.153 N)``, ``undecided within 0.3 s``."""
        label = str(self.label[i])
        if label == "limit-cycle":
            f = self.frequency[i]
            at = f" at {f:.3g} Hz" if np.isfinite(f) else ""
            return f"limit-cycle ({self.amplitude[i] * 1e3:.3g} mm{at})"
        if label == "diverges":
            t = self.diverged_at[i]
            if np.isfinite(t):
                return f"diverges at {t:.4g} s"
            return f"diverges (growing x{self.growth[i]:.3g} over the last half)"
        if label == "steady-error":
            return f"steady-error (e = {self.steady_error[i]:.3g} N)"
        if label == "undecided":
            return f"undecided within {self.horizon[i]:.4g} s"
        return label


def settling_words(settling, row: dict, *, unit: str = "", digits: int = 4,
                   bound_digits: int = 4) -> str:
    """A settling time as the tables print it: its value, ``never`` where the run's regime
    (``row``, from :meth:`Regimes.row`) says it will not settle, and where the regime is
    undecided a form that says so: ``>X`` when the force is not in the band to the end (a
    settling time would come after X, the start of its confirmation window), ``t?`` when it
    is, from ``t`` (the horizon does not show that it stays there: a longer one confirms ``t``
    or not)."""
    undecided = row.get("regime") == "undecided"
    if settling is not None:
        return f"{settling:.{digits}g}{unit}" + ("?" if undecided else "")
    if undecided and row.get("regime_horizon"):
        start = row["regime_horizon"] - row["confirmation_window"]
        return f">{start:.{bound_digits}g}{unit}"
    return "never"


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


def classify(traj: Trajectory, *, tolerance: float = 0.02, rest: float = 1e-7,
             band: float = BAND, confirm: float = CONFIRM) -> Regimes:
    """The regime of every run of ``traj`` (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        From any engine; read at its sample instants.
    tolerance : float
        Relative change of amplitude between windows below which an oscillation counts as
        steady, in (0, 1).
    rest : float
        Amplitude, as a fraction of the run's largest excursion |x - x_0|, below which the
        device counts as at rest, in [0, 1).
    band : float
        The settling band, a fraction of |F_h|, in (0, 1).
    confirm : float
        The confirmation window, a fraction of the horizon at its end, in (0, 0.5].

    Raises
    ------
    ParameterError
        If an option is out of range.

    Notes
    -----
    A run of fewer than :data:`MIN_SAMPLES` samples is too short to tell a regime from: it is
    ``undecided`` (``diverges`` where it left the bounds), its trajectory as it is.
    """
    if not 0.0 < tolerance < 1.0:
        raise ParameterError(f"tolerance must lie in (0, 1), got {tolerance!r}")
    if not 0.0 <= rest < 1.0:
        raise ParameterError(f"rest must lie in [0, 1), got {rest!r}")
    if not 0.0 < band < 1.0:
        raise ParameterError(f"band must lie in (0, 1), got {band!r}")
    if not 0.0 < confirm <= 0.5:
        raise ParameterError(f"confirm must lie in (0, 0.5], got {confirm!r}")
    tr = traj.at_samples()
    x = tr.x
    b, n = x.shape
    if n < MIN_SAMPLES:
        return _too_short(tr, confirm)
    dt = float(tr.t[1] - tr.t[0])
    half_n = n // 2
    half = x[:, n - half_n:]
    periods = np.array([_period(row) for row in half])
    scale = np.abs(x - x[:, :1]).max(axis=1)
    # Rest, and a slow motion's growth, from the half peak-to-peak over windows of an eighth to a
    # quarter of the horizon.
    amp = np.empty((b, 4))
    for i in range(b):
        w = int(np.clip(np.ceil(1.25 * periods[i]) if np.isfinite(periods[i]) else n,
                        n // 8, n // 4))
        m = half_n // w
        win = x[i, n - m * w:].reshape(m, w)
        amp[i, :m] = 0.5 * (win.max(axis=1) - win.min(axis=1))
        amp[i, m:] = amp[i, m - 1]                    # pad: repeated values change no trend
    a1, am = amp[:, 0], amp[:, -1]
    at_rest = am <= rest * scale
    # An oscillation's trend from its RMS amplitude over windows of whole periods (at least
    # three windows over the last half), which sampling does not bias as it does sampled peaks.
    trend = np.zeros(b)
    steady = np.zeros(b, dtype=bool)
    up = np.zeros(b, dtype=bool)
    cycles = np.where(np.isfinite(periods), half_n / periods, 0.0)
    for i in np.flatnonzero(~at_rest & (cycles >= CYCLES)):
        per = periods[i]
        w = int(round(per * max(1, np.floor(cycles[i] / 4))))
        m = half_n // w
        win = x[i, n - m * w:].reshape(m, w)
        r = np.sqrt(2.0) * win.std(axis=1)
        if not r[-1] > 0:
            continue
        step = np.diff(r)
        trend[i] = r[-1] / r[0] - 1.0
        up[i] = (step >= 0).all()
        # Steady: the RMS amplitude (a near-sinusoid) or the envelope, half the peak to peak
        # (an irregular buzz, whose waveform varies while its extremes repeat), within the
        # tolerance in every window, with no steady trend beyond half of it.
        env = 0.5 * (win.max(axis=1) - win.min(axis=1))
        for a in (r, env):
            if not a[-1] > 0:
                continue
            d = np.diff(a)
            monotone = (d >= 0).all() or (d <= 0).all()
            if (np.max(np.abs(a / a[-1] - 1.0)) <= tolerance
                    and not (monotone and abs(a[-1] / a[0] - 1.0) > 0.5 * tolerance)):
                steady[i] = True
        # ... and still swinging at the end: the last 1.25 periods hold at least half the
        # envelope (an orbit that stopped inside the last window is not one).
        tail = x[i, n - int(np.ceil(1.25 * per)):]
        if 0.5 * np.ptp(tail) < 0.5 * env[-1]:
            steady[i] = False
    slow = ~at_rest & (cycles < CYCLES)
    step = np.diff(amp, axis=1)
    # (A slow motion grows only from a first window that moved: a device that starts moving
    # late is not an oscillation that grows.)
    grows = (up & (trend >= DIVERGE - 1.0)) | (slow & (step >= 0).all(axis=1)
                                               & (a1 > rest * scale) & (am >= DIVERGE * a1))
    with np.errstate(divide="ignore", invalid="ignore"):
        growth = np.where(at_rest, 0.0, np.where(cycles >= CYCLES, 1.0 + trend, am / a1))
    # The confirmation window: the force error and the held force's ripple.
    tol = band * abs(tr.params.force)
    q = confirmation_samples(n, confirm)
    e, f = tr.error[:, n - q:], tr.force[:, n - q:]
    in_band = np.abs(e).max(axis=1) <= tol
    quiet = np.ptp(f, axis=1) <= tol
    e_steady = np.ptp(e, axis=1) <= tol
    still = np.ptp(x[:, n - q:], axis=1) <= 2.0 * rest * scale    # at rest over the window
    left = tr.diverged
    diverges = left | grows
    settles = ~diverges & in_band & quiet
    offset = (~diverges & ~settles & still & e_steady & quiet
              & (np.abs(tr.error[:, -1]) > tol))
    cycle = ~diverges & ~settles & ~offset & steady
    label = np.select([diverges, settles, offset, cycle],
                      ["diverges", "settles", "steady-error", "limit-cycle"], "undecided")
    amplitude = np.where(left, np.inf, np.where(at_rest, 0.0, am))
    growth = np.where(left, np.inf, growth)
    with np.errstate(divide="ignore"):
        frequency = np.where((label == "limit-cycle") & np.isfinite(periods),
                             1.0 / (periods * dt), np.nan)
    diverged_at = np.where(left, tr.t[np.maximum(tr.diverged_index, 0)], np.inf)
    return Regimes(label=label.astype(object), amplitude=amplitude, frequency=frequency,
                   growth=growth, steady_error=tr.error[:, -1].copy(), diverged_at=diverged_at,
                   horizon=np.full(b, n * dt), window=np.full(b, q * dt))


#: The fewest samples a run is classified on: the windows of the trend (an eighth of the
#: horizon each, over its last half) need at least two samples each.
MIN_SAMPLES = 16


def _too_short(tr: Trajectory, confirm: float) -> Regimes:
    """The regimes of runs too short to classify: ``diverges`` where a run left the bounds,
    else ``undecided`` (within its horizon)."""
    b, n = tr.x.shape
    dt = float(tr.t[1] - tr.t[0]) if n > 1 else float(tr.params.period)
    left = tr.diverged
    label = np.where(left, "diverges", "undecided").astype(object)
    q = confirmation_samples(n, confirm)
    return Regimes(label=label, amplitude=np.where(left, np.inf, np.nan),
                   frequency=np.full(b, np.nan), growth=np.where(left, np.inf, np.nan),
                   steady_error=tr.error[:, -1].copy(),
                   diverged_at=np.where(left, tr.t[np.maximum(tr.diverged_index, 0)], np.inf),
                   horizon=np.full(b, n * dt), window=np.full(b, q * dt))


_FIELDS = ("label", "amplitude", "frequency", "growth", "steady_error", "diverged_at", "horizon",
           "window")


def decide(simulate_runs, duration: float, *, cap: float, factor: float = 2.0):
    """Classify runs, extending the horizon of the undecided ones up to ``cap``.

    Parameters
    ----------
    simulate_runs : callable
        ``simulate_runs(index, duration) -> Trajectory`` of the runs ``index`` (an int array,
        or None for all of them) over ``duration`` s.
    duration : float
        The first horizon, s.
    cap : float
        The longest horizon, s (>= ``duration``).
    factor : float
        Each extension multiplies the horizon by this, > 1.

    Returns
    -------
    (Regimes, list of Trajectory)
        The regimes, each run's at the horizon that decided it (or at ``cap``: then
        ``undecided``), and each run's trajectory at that horizon (a batch of one).

    Raises
    ------
    ParameterError
        If ``cap`` < ``duration`` or ``factor`` <= 1.
    """
    if not cap >= duration:
        raise ParameterError(f"the regime's horizon cap must be >= the horizon {duration!r} s, "
                             f"got {cap!r} s")
    if not factor > 1.0:
        raise ParameterError(f"the horizon's extension factor must be > 1, got {factor!r}")
    first = simulate_runs(None, duration)
    regimes = classify(first)
    b = regimes.label.size
    runs = [first.run(i) for i in range(b)]
    parts = {name: list(getattr(regimes, name)) for name in _FIELDS}
    todo = np.flatnonzero(~regimes.decided)
    h = float(duration)
    while todo.size and h < cap * (1 - 1e-12):
        h = min(float(cap), h * factor)
        tr = simulate_runs(todo, h)
        r = classify(tr)
        for j, i in enumerate(todo):
            runs[i] = tr.run(j)
            for name in parts:
                parts[name][i] = getattr(r, name)[j]
        todo = todo[~r.decided]
    out = Regimes(label=np.array(parts["label"], dtype=object),
                  **{name: np.array(parts[name], dtype=float) for name in _FIELDS[1:]})
    return out, runs
