"""The device between two samples: the exact zero-order-hold discretisation of eq. (1).

Between samples the force is constant, so the plant m x'' + b x' + k_h x = F (the device's m_D
and b_D of eq. (4), plus a hand's mass, damping and spring when one is modelled) advances
exactly by (Ad, Bd), computed once per parameter set by ``scipy.signal.cont2discrete``. The
discrete engine integrates with it and the root test of :mod:`hapticsim.analysis.stability` builds
its characteristic polynomial and closed-loop matrix from it, so both work on one plant.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import signal

from hapticsim.loop.params import Params

__all__ = ["plant_matrices", "zoh_plant"]


@functools.lru_cache(maxsize=64)
def zoh_plant(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of ``params``, cached and shared: read them, never write them (see
    :func:`plant_matrices` for copies)."""
    m, b, kh = params.plant_mass, params.plant_damping, params.hand_stiffness
    a = np.array([[0.0, 1.0], [-kh / m, -b / m]])
    bvec = np.array([[0.0], [1.0 / m]])
    ad, bd, *_ = signal.cont2discrete((a, bvec, np.eye(2), np.zeros((2, 1))), params.period,
                                      method="zoh")
    ad, bd = ad, bd[:, 0]
    ad.flags.writeable = bd.flags.writeable = False
    return ad, bd


def plant_matrices(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the exact ZOH discretisation of m x'' + b x' + k_h x = F, state (x, v), period T.

    m and b are the device's m_D and b_D plus the hand's, k_h the hand's spring (0 without one).
    """
    ad, bd = zoh_plant(params)
    return ad.copy(), bd.copy()
