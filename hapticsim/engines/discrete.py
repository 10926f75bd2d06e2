"""The exact discrete-time engine: the plant's zero-order-hold discretisation, batched.

Between samples the force is constant, so the plant m_D x'' + b_D x' = F of eq. (1) (with the
uncertainty of eq. 4) advances exactly by its ZOH discretisation, computed by
``scipy.signal.cont2discrete``. The coupling law is the one of :mod:`hapticsim.coupling`, the same
code the MuJoCo engine calls, and every array operation runs over the whole batch of gain pairs at
once, so a population of 50 costs one numpy pass per sample.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ..coupling import Coupling
from ..params import Params
from ..trajectory import Bounds, Trajectory
from .sampled import run_sampled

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
    """B copies of the device, advanced one period at a time by (Ad, Bd)."""

    def __init__(self, params: Params, batch_size: int):
        self._ad, self._bd = plant_matrices(params)
        self._z = np.zeros((batch_size, 2))
        self._z[:, 0] = params.initial_position

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._z[:, 0].copy(), self._z[:, 1].copy()

    def advance(self, coupling_force: np.ndarray, hand_force: float,
                active: np.ndarray) -> None:
        # Written out element by element (no BLAS call) so that each run's numbers do not depend
        # on how many runs share the batch: results are bit-identical across batch splits.
        (a00, a01), (a10, a11) = self._ad
        b0, b1 = self._bd
        x, v = self._z[:, 0], self._z[:, 1]
        net = hand_force - coupling_force
        nx = a00 * x + a01 * v + b0 * net
        nv = a10 * x + a11 * v + b1 * net
        self._z = np.where(active[:, None], np.column_stack([nx, nv]), self._z)


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             progress=None) -> Trajectory:
    """Simulate B gain pairs on the exact discrete model; see :func:`hapticsim.simulate`."""
    coupling = Coupling(params, stiffness, damping)
    plant = DiscretePlant(params, coupling.batch_size)
    return run_sampled("discrete", params, coupling, plant, duration=duration, bounds=bounds,
                       progress=progress)
