"""The exact discrete-time engine: the plant's zero-order-hold discretisation, batched.

Between samples the force is constant, so the plant m x'' + b x' = F of eq. (1) (with the
uncertainty of eq. 4, and a hand's mass, damping and spring when one is modelled) advances exactly
by its ZOH discretisation (Ad, Bd), computed by ``scipy.signal.cont2discrete``. The coupling law is
the one of :mod:`hapticsim.coupling`, the same code the MuJoCo engine calls.

A block of m periods under known held forces w_0 .. w_{m-1} is one pass over the whole batch:
s_i = Ad^i s_0 + sum_{l<i} Ad^(i-1-l) Bd w_l for i = 0 .. m, with the coefficients computed once.
The pass is a matrix product over the batch in fixed-size chunks (see :data:`CHUNK`), so each
run's numbers do not depend on how many runs share the batch: results are bit-identical across
batch splits and worker counts (tested).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import signal

from ..coupling import as_gain_arrays
from ..params import Params
from ..trajectory import Bounds, Trajectory
from .sampled import run_sampled

__all__ = ["plant_matrices", "DiscretePlant", "simulate"]


@functools.lru_cache(maxsize=64)
def _plant(params: Params) -> tuple[np.ndarray, np.ndarray]:
    m, b, kh = params.plant_mass, params.plant_damping, params.hand_stiffness
    a = np.array([[0.0, 1.0], [-kh / m, -b / m]])
    bvec = np.array([[0.0], [1.0 / m]])
    ad, bd, *_ = signal.cont2discrete((a, bvec, np.eye(2), np.zeros((2, 1))), params.period,
                                      method="zoh")
    return ad, bd[:, 0]


def plant_matrices(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the exact ZOH discretisation of m x'' + b x' + k_h x = F, state (x, v), period T.

    m and b are the device's m_D and b_D plus the hand's, k_h the hand's spring (0 without one).
    """
    ad, bd = _plant(params)
    return ad.copy(), bd.copy()


@functools.lru_cache(maxsize=64)
def _block_coefficients(params: Params, n: int) -> np.ndarray:
    """coef[k] (shape (n + 2, 2 (n + 1))): how s_0 .. s_n depend on the k-th input of a block.

    Inputs are (x_0, v_0, w_0 .. w_{n-1}); s_i = Ad^i s_0 + sum_{l<i} Ad^(i-1-l) Bd w_l.
    Columns 0 .. n are x_0 .. x_n and columns n + 1 .. 2 n + 1 are v_0 .. v_n.
    """
    ad, bd = _plant(params)
    powers = [np.eye(2)]
    for _ in range(n):
        powers.append(ad @ powers[-1])
    c = np.zeros((n + 2, 2 * (n + 1)))
    for i in range(n + 1):
        cols = [i, n + 1 + i]
        c[:2, cols] = powers[i].T
        for l in range(i):
            c[2 + l, cols] = powers[i - 1 - l] @ bd
    return c


#: Rows per matrix product. Every product has exactly this many rows (the batch is cut into
#: chunks and the last one zero-padded), so each run's row goes through the same BLAS kernel
#: whatever the batch size and its place in it: results are bit-identical across batch splits
#: and worker counts (tested; a plain product over the whole batch is not).
CHUNK = 64


class DiscretePlant:
    """B copies of the device, advanced a block of periods at a time by (Ad, Bd)."""

    #: Runs past the divergence bounds are harmless here (held afterwards anyway).
    stop_diverged = False

    def __init__(self, params: Params, batch_size: int):
        self._params = params
        self._coef = {}
        self._b = batch_size
        self._cols = -(-batch_size // CHUNK) * CHUNK
        self._y = {}                       # padded inputs per block length, time-major
        self._xp = np.full((2, batch_size), float(params.initial_position))  # x_{k-1}, x_k
        self._v = np.zeros(batch_size)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._xp.copy(), self._v[None].copy()

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        # Time-major: the block's inputs are the rows of y (x_{-1}, x_0, v_0, w_0 .. w_{n-1}),
        # one column per run, and one product gives the rows of s: x_{-1} (passed through for
        # the backward difference), x_0 .. x_n, v_0 .. v_n.
        n, b = forces.shape
        if n not in self._coef:
            c = _block_coefficients(self._params, n).T
            coef = np.zeros((2 * n + 3, n + 3))
            coef[0, 0] = 1.0
            coef[1:, 1:] = c
            self._coef[n] = coef
            self._y[n] = np.zeros((n + 3, self._cols))
        coef, y = self._coef[n], self._y[n]
        y[0:2, :b] = self._xp
        y[2, :b] = self._v
        np.subtract(drive[:, None], forces, out=y[3:, :b])     # net held force of each period
        if self._cols == CHUNK:
            s = coef @ y
        else:
            s = np.concatenate([coef @ y[:, i:i + CHUNK] for i in range(0, self._cols, CHUNK)],
                               axis=1)
        s = s[:, :b]
        if active is not None and not active.all():
            frozen = ~active
            s[:n + 2, frozen] = self._xp[1, frozen]
            s[n + 2:, frozen] = self._v[frozen]
        self._xp, self._v = s[n:n + 2], s[2 * n + 2]
        return s[:n + 1], s[n + 2:2 * n + 2]


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             progress=None) -> Trajectory:
    """Simulate B gain pairs on the exact discrete model; see :func:`hapticsim.simulate`."""
    plant = DiscretePlant(params, as_gain_arrays(stiffness, damping)[0].size)
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run may overflow: held
        return run_sampled("discrete", params, stiffness, damping, plant, duration=duration,
                       bounds=bounds, progress=progress)
