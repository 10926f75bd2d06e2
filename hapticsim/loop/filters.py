"""The discrete filters of the loop: the velocity filter and the local-damping low-pass.

Both act at the sample instants on sampled signals (docs/loop.md, "Device effects"):

- ``first-order``: v_f[k] = a v_f[k-1] + (1 - a) v_k with a = exp(-2 pi f_v T), the ZOH-exact
  discretisation of 1 / (1 + s / (2 pi f_v)) (a unit gain at rest);
- ``butterworth2``: the second-order Butterworth low-pass ``scipy.signal.butter(2, f_v,
  fs=1/T)`` (the bilinear design, unit gain at rest).

- ``adaptive-window``: first-order adaptive windowing (Janabi-Sharifi, Hayward and Chen, IEEE
  Trans. Control Systems Technology 8(6), 2000, the end-fit FOAW): at each sample the longest
  window n <= :data:`MAX_WINDOW` whose straight line through y_k and y_{k-n} passes within
  d = q / 2 (half an encoder count) of every sample between, and v_k = (y_k - y_{k-n}) / (n T).
  Fast motion keeps n short (little lag), slow motion lengthens it (the count's noise divided by
  n); n = 1 is the backward difference. It is not linear (:func:`adaptive_window`).

Each linear filter is returned as ``(b, a)`` in powers of z^-1, of equal length r + 1 with
a[0] = 1, the form ``scipy.signal.lfilter`` takes and the root test's polynomials use (multiplied
by z^r, the same lists are the numerator and denominator in powers of z).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import signal

from hapticsim.loop.params import LINEAR_FILTERS, Params

__all__ = ["first_order", "velocity_filter", "low_pass_keep", "adaptive_window", "MAX_WINDOW"]

#: The adaptive window's longest window, samples.
MAX_WINDOW = 16


def low_pass_keep(cutoff: float, period: float) -> float:
    """a = exp(-2 pi f T): the weight a first-order low-pass of cut-off f keeps of its last
    output."""
    return float(np.exp(-2.0 * np.pi * cutoff * period))


def first_order(cutoff: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of y_k = a y_{k-1} + (1 - a) x_k with a = exp(-2 pi f T) (f the cut-off)."""
    keep = low_pass_keep(cutoff, period)
    return np.array([1.0 - keep, 0.0]), np.array([1.0, -keep])


@functools.lru_cache(maxsize=64)
def _design(kind: str, cutoff: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    if kind == "first-order":
        b, a = first_order(cutoff, period)
    else:
        b, a = signal.butter(2, cutoff, fs=1.0 / period)
        b, a = np.asarray(b, float), np.asarray(a, float)
    b.flags.writeable = a.flags.writeable = False
    return b, a


def velocity_filter(params: Params) -> tuple[np.ndarray, np.ndarray] | None:
    """(b, a) of ``params``' linear velocity filter (read-only, shared), or None without one
    (and for the adaptive window, which is not linear: its linear part is the backward
    difference)."""
    if params.velocity_filter not in LINEAR_FILTERS:
        return None
    return _design(params.velocity_filter, params.velocity_cutoff, params.period)


def adaptive_window(history: np.ndarray, band: float, period: float) -> np.ndarray:
    """The end-fit adaptive-window velocity at the newest sample, m/s, for B runs.

    Parameters
    ----------
    history : ndarray, shape (W + 1, B)
        The positions as read, newest first: y_k, y_{k-1}, .., y_{k-W} (W >= 1).
    band : float
        d, m: the line through y_k and y_{k-n} must pass within d of every sample between.
    period : float
        T, s.
    """
    w = history.shape[0] - 1
    n = np.arange(1, w + 1)                                    # candidate windows
    i = np.arange(w + 1)
    slope = (history[0] - history[1:]) / n[:, None]            # (W, B): per sample step
    line = history[0][None, None] - slope[:, None, :] * i[None, :, None]    # (W, W+1, B)
    off = np.abs(history[None] - line) > band * (1.0 + 1e-12)
    inside = i[None, :] < n[:, None]                           # the samples between (and y_k)
    fits = ~np.any(off & inside[..., None], axis=1)            # (W, B); n = 1 always fits
    # The window grows while it fits: the first that fails ends it (the algorithm's loop).
    longest = np.cumprod(fits, axis=0).sum(axis=0)
    return slope[longest - 1, np.arange(history.shape[1])] / period
