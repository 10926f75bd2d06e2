"""Passivity control of the sampled wall, on the device side of the delay: the time-domain
passivity observer and controller (``tdpa``; Hannaford & Ryu 2002, in the sampled form of Ryu,
Kim & Hannaford 2004), energy bounding (``eba``; after Kim & Ryu 2010) and local damping
(``local-damping``: a low-pass on the delayed command plus an undelayed damper).

Each reads the energy at the port, E(k) = sum_{j < k} F_f,j (x_{j+1} - x_j), the exact work of
every held force over its period. docs/loop.md, "Passivity control", gives the laws, their
guards and defaults, and why local damping holds a wall the other two cannot.
"""

from __future__ import annotations

import numpy as np

from hapticsim.loop.filters import low_pass_keep
from hapticsim.loop.params import PASSIVITY_CONTROLS, Params

__all__ = ["PASSIVITY_CONTROLS", "TDPA", "EnergyBounding", "LocalDamping", "controller"]


class _PortEnergy:
    """The energy E(k) that has flowed from the device into the wall, J, for B loops: the
    passivity observer of TDPA, and the port energy local damping reports."""

    def __init__(self, batch: int):
        self.energy = np.zeros(batch)

    def account(self, held: np.ndarray, displacement: np.ndarray) -> None:
        """Add the work of the force ``held`` over the period just ended (displacement over it)."""
        self.energy += held * displacement


class TDPA(_PortEnergy):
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
        super().__init__(batch)
        self.period = params.period
        self.velocity_threshold = float(velocity_threshold)
        self.damper_cap = (params.plant_mass / params.period if damper_cap is None
                           else float(damper_cap))

    def force(self, raw: np.ndarray, velocity: np.ndarray, position: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """(the force to hold over the next period, the damper alpha_k) from the law's delayed
        command ``raw``, the velocity estimate and the position read at this sample."""
        short = np.maximum(-self.energy, 0.0)
        moving = np.abs(velocity) >= self.velocity_threshold
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha = np.where(moving & (short > 0), short / (self.period * velocity ** 2), 0.0)
        alpha = np.minimum(alpha, self.damper_cap)
        return raw + alpha * velocity, alpha


class EnergyBounding:
    """The energy-bounding reservoir for B loops (see the module docstring).

    ``energy`` is the reservoir R(k), J; ``force`` returns the capped force and, as its second
    value, the force the cap took away (0 where it did not act), N.
    """

    def __init__(self, params: Params, batch: int):
        self.period = params.period
        self.damping = params.plant_damping
        self.energy = np.zeros(batch)

    def force(self, raw: np.ndarray, velocity: np.ndarray, position: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        # F dx + b dx^2 / T >= -F^2 T / (4 b) for every displacement dx of the period, so
        # |F| <= 2 sqrt(b R / T) keeps the reservoir non-negative whatever the device does.
        bound = 2.0 * np.sqrt(np.maximum(self.energy, 0.0) * self.damping / self.period)
        capped = np.clip(raw, -bound, bound)
        return capped, raw - capped

    def account(self, held: np.ndarray, displacement: np.ndarray) -> None:
        self.energy += held * displacement + self.damping * displacement ** 2 / self.period


class LocalDamping(_PortEnergy):
    """The device-side damper and the low-passed delayed force for B loops (module docstring).

    ``energy`` is the energy at the port, E(k), J, as for TDPA; ``force`` returns the force to
    hold and, as its second value, what the controller changed: F_f,k - u_{k-d}, N.
    """

    def __init__(self, params: Params, batch: int):
        super().__init__(batch)
        self.damper = params.local_damper
        self.keep = low_pass_keep(params.local_cutoff, params.period)
        self.one_sided = params.wall == "one-sided"
        self.wall_position = params.wall_position
        self.filtered = np.zeros(batch)          # y_{k-1}, N (the wall starts relaxed)

    def force(self, raw: np.ndarray, velocity: np.ndarray, position: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        self.filtered = self.keep * self.filtered + (1.0 - self.keep) * raw
        damper = self.damper * velocity
        if self.one_sided:                       # in contact only, and never pulling
            out = np.maximum(self.filtered + np.where(position > self.wall_position, damper,
                                                      0.0), 0.0)
        else:
            out = self.filtered + damper
        return out, out - raw


def controller(params: Params, batch: int):
    """The passivity controller ``params.passivity_control`` names, or None."""
    if params.passivity_control == "local-damping":
        return LocalDamping(params, batch)
    if params.passivity_control == "tdpa":
        return TDPA(params, batch)
    if params.passivity_control == "eba":
        return EnergyBounding(params, batch)
    return None
