"""Time-domain passivity control of the sampled wall: a passivity observer and controller (TDPA).

Hannaford & Ryu (2002), in the sampled-data form of Ryu, Kim & Hannaford (2004). The wall and its
hold meet the device at one port, where the force F_f held over [t_j, t_{j+1}) meets the device's
displacement over that period. The **passivity observer** (PO) is the energy that has flowed from
the device into the wall,

    E(k) = sum_{j < k} F_f,j (x_{j+1} - x_j),

the exact work of every held force over the period it was held (known at sample k; pairing the
force with a velocity estimate of another period instead mis-reports it). A passive wall keeps
E(k) >= 0. The **passivity controller** (PC) acts on the device side of the delay, on the force
about to be held: when E(k) < 0 it adds a damper alpha_k v_k that dissipates the deficit over the
next period at the current velocity,

    alpha_k = -E(k) / (T v_k^2),  F_f,k = u_{k-d} + alpha_k v_k,

with v_k the loop's velocity estimate. Guards (docs/loop.md, "Passivity control"): no damper while
|v_k| < ``velocity_threshold`` (the quotient blows up at rest), and alpha_k <= ``damper_cap``
(default m_D / T: a stiffer damper on the backward difference destabilises the sampled loop
itself). The energy the PC dissipates is accounted in E like any other work at the port.

**Energy bounding** (``eba``; after Kim & Ryu, IJRR 2010): the device's own damping dissipates at
least b_D (x_{j+1} - x_j)^2 / T in each period (Cauchy-Schwarz on the integral of b v^2), and
that is the energy the wall and its hold may generate. The reservoir

    R(k) = sum_{j < k} [F_f,j (x_{j+1} - x_j) + b_D (x_{j+1} - x_j)^2 / T]

must stay >= 0. Since F dx + b_D dx^2 / T >= -F^2 T / (4 b_D) for every displacement dx, holding
|F_f,k| <= 2 sqrt(b_D R(k) / T) keeps it non-negative whatever the device does in the period: the
wall can give back no more energy than it absorbed plus what the device's damping dissipates.
This is the reservoir form of energy bounding written for this loop (the papers' own
implementation details are not reproduced here).
"""

from __future__ import annotations

import numpy as np

from .params import PASSIVITY_CONTROLS, Params

__all__ = ["PASSIVITY_CONTROLS", "TDPA", "EnergyBounding", "controller"]


class TDPA:
    """The sampled passivity observer and controller for B loops (see the module docstring).

    Parameters
    ----------
    params : Params
        The loop (its period and, for the default damper cap, the device mass m_D).
    batch : int
        Number of loops.
    velocity_threshold : float
        |v| below which the PC adds no damper, m/s.
    damper_cap : float, optional
        Largest alpha, N s/m; default m_D / T.
    """

    def __init__(self, params: Params, batch: int, *, velocity_threshold: float = 1e-3,
                 damper_cap: float | None = None):
        self.period = params.period
        self.velocity_threshold = float(velocity_threshold)
        self.damper_cap = (params.plant_mass / params.period if damper_cap is None
                           else float(damper_cap))
        self.energy = np.zeros(batch)            # E(k), J

    def force(self, raw: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the force to hold over the next period, the damper alpha_k) from the law's delayed
        command ``raw`` and the velocity estimate at this sample."""
        short = np.maximum(-self.energy, 0.0)
        moving = np.abs(velocity) >= self.velocity_threshold
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha = np.where(moving & (short > 0), short / (self.period * velocity ** 2), 0.0)
        alpha = np.minimum(alpha, self.damper_cap)
        return raw + alpha * velocity, alpha

    def account(self, held: np.ndarray, displacement: np.ndarray) -> None:
        """Add the work of the force ``held`` over the period just ended (displacement over it)."""
        self.energy += held * displacement


class EnergyBounding:
    """The energy-bounding reservoir for B loops (see the module docstring).

    ``energy`` is the reservoir R(k), J; ``force`` returns the capped force and, as its second
    value, the force the cap took away (0 where it did not act), N.
    """

    def __init__(self, params: Params, batch: int):
        self.period = params.period
        self.damping = params.plant_damping
        self.energy = np.zeros(batch)

    def force(self, raw: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # F dx + b dx^2 / T >= -F^2 T / (4 b) for every displacement dx of the period, so
        # |F| <= 2 sqrt(b R / T) keeps the reservoir non-negative whatever the device does.
        bound = 2.0 * np.sqrt(np.maximum(self.energy, 0.0) * self.damping / self.period)
        capped = np.clip(raw, -bound, bound)
        return capped, raw - capped

    def account(self, held: np.ndarray, displacement: np.ndarray) -> None:
        self.energy += held * displacement + self.damping * displacement ** 2 / self.period


def controller(params: Params, batch: int):
    """The passivity controller ``params.passivity_control`` names, or None."""
    if params.passivity_control == "tdpa":
        return TDPA(params, batch)
    if params.passivity_control == "eba":
        return EnergyBounding(params, batch)
    return None
