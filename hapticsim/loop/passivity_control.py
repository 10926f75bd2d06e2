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
(default m_D / T, half the 2 m_D / T past which a damper on the backward-difference velocity
destabilises the sampled loop on its own: with beta = alpha T / m_D the damped velocity's
characteristic polynomial is z^2 - (1 - beta / 2) z + beta / 2). The energy the PC dissipates
is accounted in E like any other work at the port.

**Energy bounding** (``eba``; after Kim & Ryu, IJRR 2010): the device's own damping dissipates at
least b_D (x_{j+1} - x_j)^2 / T in each period (Cauchy-Schwarz on the integral of b v^2), and
that is the energy the wall and its hold may generate. The reservoir

    R(k) = sum_{j < k} [F_f,j (x_{j+1} - x_j) + b_D (x_{j+1} - x_j)^2 / T]

must stay >= 0. Since F dx + b_D dx^2 / T >= -F^2 T / (4 b_D) for every displacement dx, holding
|F_f,k| <= 2 sqrt(b_D R(k) / T) keeps it non-negative whatever the device does in the period: the
wall can give back no more energy than it absorbed plus what the device's damping dissipates.
This is the reservoir form of energy bounding written for this loop (the papers' own
implementation details are not reproduced here).

**Local damping** (``local-damping``): neither controller above can hold a stiff wall still on a
light device behind a long delay. Whatever acts only on the delayed force acts too late: the
first force reaches the device at t = td + T, after the user's push alone has driven it in (20 mm
for the Table 1 device in case 2, four times F_h / k of the paper's ZN pair). And an energy
budget set by the device's own damping b_D admits at most a 2 b_D / T spring in motion. This
controller acts on the device side of the delay instead, where the sample is fresh:

    y_k = a y_{k-1} + (1 - a) u_{k-d},   a = exp(-2 pi f_L T),
    F_f,k = y_k + c_L v_k,

a first-order low-pass of the delayed command (unit gain at rest, so a still wall holds
F_h / k exactly, and the delayed damper's high-frequency action, which is what destabilises the
delayed loop, is filtered out) plus a damper c_L on the current velocity estimate (passive by
itself, and not delayed). c_L defaults to m_D / T, half the 2 m_D / T at which such a damper
destabilises the sampled loop on its own (see the TDPA cap above); it must also be large enough
to dominate the delayed damping, so the window depends on the mass the loop really moves. On a
one-sided wall the damper acts only while the handle is past x_w and the sum never pulls. It is
a linear loop: its cost is transparency (the wall feels like the damper c_L and a softened
spring in fast motion), measured in the passivity report.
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
