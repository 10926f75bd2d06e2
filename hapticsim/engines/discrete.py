"""The exact discrete-time engine: the plant's zero-order-hold discretisation, batched.

Between samples the force is constant, so the plant m x'' + b x' = F of eq. (1) (with the
uncertainty of eq. 4, and a hand's mass, damping and spring when one is modelled) advances exactly
by its ZOH discretisation (Ad, Bd), computed by ``scipy.signal.cont2discrete``. The coupling law is
the one of :mod:`hapticsim.coupling`, the same code the MuJoCo engine calls.

A block of m periods under known held forces w_0 .. w_{m-1} is one pass over the whole batch:
s_i = Ad^i s_0 + sum_{l<i} Ad^(i-1-l) Bd w_l for i = 0 .. m, with the powers and convolution
coefficients computed once. The pass is written as element-wise multiply-adds (no BLAS call), so
each run's numbers do not depend on how many runs share the batch: results are bit-identical
across batch splits and worker counts.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ..coupling import as_gain_arrays
from ..params import Params
from ..trajectory import Bounds, Trajectory
from .sampled import MAX_BLOCK, run_sampled

__all__ = ["plant_matrices", "DiscretePlant", "simulate"]


def plant_matrices(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the exact ZOH discretisation of m x'' + b x' + k_h x = F, state (x, v), period T.

    m and b are the device's m_D and b_D plus the hand's, k_h the hand's spring (0 without one).
    """
    m, b, kh = params.plant_mass, params.plant_damping, params.hand_stiffness
    a = np.array([[0.0, 1.0], [-kh / m, -b / m]])
    bvec = np.array([[0.0], [1.0 / m]])
    ad, bd, *_ = signal.cont2discrete((a, bvec, np.eye(2), np.zeros((2, 1))), params.period,
                                      method="zoh")
    return ad, bd[:, 0]


class DiscretePlant:
    """B copies of the device, advanced a block of periods at a time by (Ad, Bd)."""

    def __init__(self, params: Params, batch_size: int):
        ad, bd = plant_matrices(params)
        m = max(1, min(params.delay_samples, MAX_BLOCK))
        # powers[i] = Ad^i and conv[i, l] = Ad^(i-1-l) Bd (l < i), for i = 0 .. m.
        self._powers = np.empty((m + 1, 2, 2))
        self._powers[0] = np.eye(2)
        for i in range(1, m + 1):
            self._powers[i] = ad @ self._powers[i - 1]
        self._conv = np.zeros((m + 1, m, 2))
        for i in range(1, m + 1):
            for l in range(i):
                self._conv[i, l] = self._powers[i - 1 - l] @ bd
        self._x = np.full(batch_size, float(params.initial_position))
        self._v = np.zeros(batch_size)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x.copy(), self._v.copy()

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        m = forces.shape[1]
        p, g = self._powers[: m + 1], self._conv[: m + 1, :m]
        w = drive[None, :] - forces                          # (B, m) net held force
        # s[i] for i = 0 .. m, shape (m + 1, 2, B), as element-wise multiply-adds.
        s = p[:, :, 0, None] * self._x + p[:, :, 1, None] * self._v
        for l in range(m):
            s = s + g[:, l, :, None] * w[:, l]
        x, v = s[:m, 0].T, s[:m, 1].T                        # states at the start of each period
        self._x = np.where(active, s[m, 0], self._x)
        self._v = np.where(active, s[m, 1], self._v)
        return np.where(active[:, None], x, self._x[:, None]), np.where(active[:, None], v,
                                                                        self._v[:, None])


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             progress=None) -> Trajectory:
    """Simulate B gain pairs on the exact discrete model; see :func:`hapticsim.simulate`."""
    plant = DiscretePlant(params, as_gain_arrays(stiffness, damping)[0].size)
    return run_sampled("discrete", params, stiffness, damping, plant, duration=duration,
                       bounds=bounds, progress=progress)
