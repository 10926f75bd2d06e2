"""Transparency metrics of a trajectory (docs/loop.md, "Metrics"; the paper's Table 2 and
section 6).

Over the horizon [0, t_end]:

- IAE = int |e| dt, ISE = int e^2 dt, ITSE = int t e^2 dt, ITAE = int t |e| dt (Table 2 with the
  absolute values it omits). On held signals (the sampled engines) they are exact sums over the
  periods, e.g. ITAE = sum_k |e_k| T^2 (2k + 1) / 2; on the tf engine's grid they are trapezoidal
  integrals.
- Settling time t_s: the first time after which |e| stays within ``band`` (2 %) of |F_h| up to
  t_end, confirmed: it counts only when the error stays in the band over the whole confirmation
  window at the end of the horizon (its last quarter, :data:`CONFIRM`), so t_s <= 3 t_end / 4; it
  is infinite otherwise (never in the band at the end, or in it too briefly to tell). The regime
  of :mod:`hapticsim.analysis.regime` reads the same window.
- Peak overshoot M_p = 100 max(0, max F_f - F_h) / F_h, percent.
- Steady-state error: e at the end of the horizon, N.
- Peak penetration: max over the rollout's samples of x - x_w, m, the deepest the handle goes
  into the wall (the steady penetration is F_h / k; the transient peak is what the hand feels).
  It is negative for a handle that never reaches a one-sided wall's surface.

A diverged run's signals are held at the divergence bounds (see :mod:`hapticsim.loop.trajectory`),
so its metrics are finite and large (its peak penetration at most the position bound less x_w);
``diverged`` flags it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from hapticsim.loop.params import ParameterError
from hapticsim.loop.trajectory import Trajectory

__all__ = ["Metrics", "compute_metrics", "oscillation_growth", "ripple", "METRIC_NAMES",
           "CONFIRM", "BAND", "confirmation_samples"]

METRIC_NAMES = ("itae", "iae", "ise", "itse")
#: The settling band, a fraction of |F_h| (docs/loop.md: 2 %).
BAND = 0.02
#: The confirmation window: the last quarter of the horizon. A settling time, and the regimes
#: ``settles`` and ``steady-error``, count only when the run holds over all of it.
CONFIRM = 0.25


def confirmation_samples(n: int, confirm: float = CONFIRM) -> int:
    """Samples in the confirmation window of a run of ``n`` samples: ceil(confirm n), >= 1."""
    return max(1, int(np.ceil(confirm * n - 1e-9)))


@dataclass(frozen=True)
class Metrics:
    """Metrics of B runs, one array entry per run.

    Attributes
    ----------
    itae : ndarray
        N s^2.
    iae : ndarray
        N s.
    ise : ndarray
        N^2 s.
    itse : ndarray
        N^2 s^2.
    settling_time : ndarray
        s; ``inf`` when the error is not confirmed settled within the horizon (it is outside the
        band somewhere in the confirmation window).
    overshoot : ndarray
        Percent of F_h.
    steady_state_error : ndarray
        N.
    peak_penetration : ndarray
        m; max over the samples of x - x_w (finite for a diverged run: its position is held at
        the divergence bound).
    diverged : ndarray of bool
    diverged_at : ndarray
        s; ``inf`` for runs that did not diverge.
    """

    itae: np.ndarray
    iae: np.ndarray
    ise: np.ndarray
    itse: np.ndarray
    settling_time: np.ndarray
    overshoot: np.ndarray
    steady_state_error: np.ndarray
    peak_penetration: np.ndarray
    diverged: np.ndarray
    diverged_at: np.ndarray

    def row(self, i: int = 0) -> dict:
        """Run ``i`` as a JSON-ready dict; an infinite settling time is written as None."""
        ts = float(self.settling_time[i])
        return {
            "itae": float(self.itae[i]), "iae": float(self.iae[i]), "ise": float(self.ise[i]),
            "itse": float(self.itse[i]), "settling_time": ts if np.isfinite(ts) else None,
            "overshoot": float(self.overshoot[i]),
            "steady_state_error": float(self.steady_state_error[i]),
            "peak_penetration": float(self.peak_penetration[i]),
            "diverged": bool(self.diverged[i]),
        }


def _last_outside(abs_e: np.ndarray, tol: float) -> np.ndarray:
    """Index of each run's last point outside the band, -1 where none is."""
    out = abs_e > tol
    return np.where(out.any(axis=1), abs_e.shape[1] - 1 - np.argmax(out[:, ::-1], axis=1), -1)


def _settling_held(abs_e: np.ndarray, tol: float, period: float, confirm: float) -> np.ndarray:
    n = abs_e.shape[1]
    # The error settles at the start of the period after the last one outside the band, and
    # that must lie before the confirmation window.
    last = _last_outside(abs_e, tol)
    ts = (last + 1) * period
    return np.where(last >= n - confirmation_samples(n, confirm), np.inf, ts)


def _settling_points(abs_e: np.ndarray, tol: float, t: np.ndarray, confirm: float) -> np.ndarray:
    n = abs_e.shape[1]
    last = _last_outside(abs_e, tol)
    ts = np.full(abs_e.shape[0], np.inf)
    latest = t[0] + (1.0 - confirm) * (t[-1] - t[0])
    for i, j in enumerate(last):
        if j < 0:
            ts[i] = 0.0
        elif j < n - 1 and t[j + 1] <= latest:
            # Linear interpolation of the band crossing between grid points j and j + 1.
            a, b = abs_e[i, j] - tol, abs_e[i, j + 1] - tol
            ts[i] = t[j] + (t[j + 1] - t[j]) * a / (a - b) if a != b else t[j + 1]
    return ts


def compute_metrics(traj: Trajectory, *, band: float = BAND,
                    confirm: float = CONFIRM) -> Metrics:
    """Metrics of every run of ``traj``.

    Parameters
    ----------
    traj : Trajectory
        From any engine.
    band : float
        Settling band as a fraction of |F_h| (docs/loop.md: 2 %).
    confirm : float
        The confirmation window, a fraction of the horizon at its end over which the error must
        stay in the band for a settling time to count, in (0, 1).

    Raises
    ------
    ParameterError
        If ``band`` or ``confirm`` is not in (0, 1).
    """
    if not 0.0 < band < 1.0:
        raise ParameterError(f"band must lie in (0, 1), got {band!r}")
    if not 0.0 < confirm < 1.0:
        raise ParameterError(f"confirm must lie in (0, 1), got {confirm!r}")
    fh = traj.params.force
    e, t = traj.error, traj.t
    abs_e, sq_e = np.abs(e), e * e
    tol = band * abs(fh)
    if traj.held:
        T = traj.params.period
        k = np.arange(t.size)
        w1 = np.full(t.size, T)                 # int over [t_k, t_k + T) of dt
        wt = T * T * (2 * k + 1) / 2.0          # int over [t_k, t_k + T) of t dt
        # Row-wise sums, not BLAS products, so each run's value is independent of the batch.
        iae, ise = (abs_e * w1).sum(axis=1), (sq_e * w1).sum(axis=1)
        itae, itse = (abs_e * wt).sum(axis=1), (sq_e * wt).sum(axis=1)
        ts = _settling_held(abs_e, tol, T, confirm)
    else:
        iae, ise = trapezoid(abs_e, t, axis=1), trapezoid(sq_e, t, axis=1)
        itae, itse = trapezoid(t * abs_e, t, axis=1), trapezoid(t * sq_e, t, axis=1)
        ts = _settling_points(abs_e, tol, t, confirm)
    overshoot = 100.0 * np.maximum(0.0, traj.force.max(axis=1) - fh) / fh
    peak = (traj.x - traj.params.wall_position).max(axis=1)
    div = traj.diverged
    div_at = np.where(div, t[np.maximum(traj.diverged_index, 0)], np.inf)
    return Metrics(itae=itae, iae=iae, ise=ise, itse=itse, settling_time=ts, overshoot=overshoot,
                   steady_state_error=e[:, -1].copy(), peak_penetration=peak, diverged=div,
                   diverged_at=div_at)


def ripple(traj: Trajectory) -> np.ndarray:
    """Peak-to-peak of the held force over the last quarter of each run, N (inf for a run that
    left the divergence bounds: its signals are held there, which is not a steady wall)."""
    n = traj.t.size
    out = np.ptp(traj.force[:, 3 * n // 4:], axis=1)
    return np.where(traj.diverged, np.inf, out)


def oscillation_growth(traj: Trajectory) -> np.ndarray:
    """Growth factor per sample of each run's oscillation: > 1 growing, < 1 decaying.

    Measured on the sample-to-sample change of F_f, which removes its steady value: the ratio
    of its largest magnitude over the last quarter of the run to that over the quarter before the
    middle, to the power 1 / (samples between them). A run that decays to round-off (below 1e-9
    of its early amplitude) counts as 0, a diverged run as infinity.
    """
    df = np.abs(np.diff(traj.force, axis=1))
    n = df.shape[1]
    w = max(1, n // 4)
    a0 = df[:, :w].max(axis=1)
    a1 = df[:, n // 2 - w: n // 2].max(axis=1)
    a2 = df[:, n - w:].max(axis=1)
    decayed = a2 <= 1e-9 * a0
    with np.errstate(divide="ignore", invalid="ignore"):
        growth = np.where(decayed | (a1 == 0), 0.0, (a2 / a1) ** (1.0 / (n - n // 2)))
    return np.where(traj.diverged, np.inf, growth)
