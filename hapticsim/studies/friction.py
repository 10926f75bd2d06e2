"""Pure-spring walls with Coulomb friction and quantisation on the (beta, sigma) plane.

Two results of the haptics literature that a linear model cannot check:

- Abbott & Okamura (IEEE Trans. Robotics 21(5), 2005): a pure-spring wall K on a device with
  viscous damping b, Coulomb friction f_c and encoder resolution q, sampled at T, is passive when
  K <= 2 b / T and K <= 2 f_c / q;
- Diolaiti, Niemeyer, Barbagli & Salisbury (IEEE Trans. Robotics 22(2), 2006): in the
  dimensionless plane beta = b / (K T), sigma = f_c / (K q), with the delay tau = td / T, the
  loop falls into globally stable, limit-cycle, locally stable and unstable regions, and many
  devices run stably while violating passivity.

:func:`run_grid` simulates a pure-spring wall (c = 0, the coupled wall, the user's step force) over
a grid of K, f_c, q and td on an engine, classifies every rollout (:mod:`hapticsim.analysis.regime`)
and places it on the plane. :func:`diolaiti_region` is the region the two lines give, read as the
quadrants of beta* = 1/2 + tau (the viscous condition b > K (T/2 + td), Colgate's with the delay)
and sigma* = 1/2 (friction able to hold the force of half a quantum, K q / 2): globally stable
(beta > beta*, sigma > sigma*), limit cycles (beta > beta*, sigma < sigma*), locally stable
(beta < beta*, sigma > sigma*) and unstable (beta < beta*, sigma < sigma*). The published
boundaries between those regions are curves from a describing-function analysis; the quadrants are
the straight-line reading of them that the rollouts are compared with here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from hapticsim.analysis.regime import REGIMES as LABELS
from hapticsim.analysis.regime import STABLE, decide
from hapticsim.engines import simulate
from hapticsim.loop.params import ParameterError, Params

__all__ = ["GridPoint", "FrictionGrid", "beta_sigma", "abbott_okamura_passive",
           "diolaiti_region", "REGIONS", "EXPECTED", "run_grid"]

#: Diolaiti et al.'s regions, in the order of :func:`diolaiti_region`'s codes.
REGIONS = ("globally stable", "limit cycles", "locally stable", "unstable")
#: The regime a step-force rollout is expected to show in each region: a device stuck by
#: friction off the band (``steady-error``) has come to rest as one that settles has. A locally
#: stable loop comes to rest from small motions but not from large ones, so any verdict is
#: consistent there; ``undecided`` (the horizon's cap too short) is consistent nowhere.
EXPECTED = {"globally stable": STABLE, "limit cycles": ("limit-cycle",) + STABLE,
            "locally stable": STABLE + ("diverges", "limit-cycle"),
            "unstable": ("diverges", "limit-cycle")}
#: A rollout still undecided at its horizon is extended up to this many horizons (a lightly
#: damped pure spring can take several seconds for friction to stop it).
CAP = 16


def beta_sigma(params: Params, stiffness) -> tuple[np.ndarray, np.ndarray]:
    """beta = b_D / (K T) and sigma = f_c / (K q) of a pure spring K (N/m); sigma is inf
    without quantisation."""
    k = np.asarray(stiffness, dtype=float)
    with np.errstate(divide="ignore"):
        beta = params.plant_damping / (k * params.period)
        sigma = (params.coulomb / (k * params.quantization) if params.quantization > 0
                 else np.full(k.shape, np.inf))
    return beta, sigma


def abbott_okamura_passive(params: Params, stiffness) -> np.ndarray:
    """Abbott & Okamura's passivity condition for a pure spring: K <= 2 b / T and
    K <= 2 f_c / q (the second holds trivially without quantisation)."""
    beta, sigma = beta_sigma(params, stiffness)
    return (beta >= 0.5) & (sigma >= 0.5)


def diolaiti_region(beta, sigma, tau) -> np.ndarray:
    """The region (index into :data:`REGIONS`) of each (beta, sigma) at delay tau = td / T, as
    the quadrants of beta* = 1/2 + tau and sigma* = 1/2 (see the module docstring)."""
    beta, sigma, tau = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                             for a in (beta, sigma, tau)))
    viscous = beta > 0.5 + tau
    dry = sigma > 0.5
    return np.where(viscous, np.where(dry, 0, 1), np.where(dry, 2, 3))


@dataclass(frozen=True)
class GridPoint:
    """One rollout of the grid: the wall and device, where it sits, and what it did."""

    stiffness: float
    coulomb: float
    quantization: float
    delay: float
    tau: int
    beta: float
    sigma: float
    region: str
    passive: bool
    regime: str
    amplitude: float | None
    frequency: float | None
    steady_error: float | None = None
    horizon: float | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class FrictionGrid:
    """The classified grid and its comparison with the two papers."""

    base: Params
    engine: str
    duration: float
    points: tuple
    cap: float | None = None

    def table(self) -> dict:
        """{region: {regime: count}} over the grid."""
        out = {r: {label: 0 for label in LABELS} for r in REGIONS}
        for p in self.points:
            out[p.region][p.regime] += 1
        return out

    def consistent(self) -> tuple[int, int]:
        """(points whose regime is one :data:`EXPECTED` allows in their region, points)."""
        ok = sum(p.regime in EXPECTED[p.region] for p in self.points)
        return ok, len(self.points)

    def passive_settle(self) -> tuple[int, int]:
        """(passive points that come to rest, passive points): Abbott & Okamura's claim."""
        sel = [p for p in self.points if p.passive]
        return sum(p.regime in STABLE for p in sel), len(sel)

    def nonpassive_settle(self) -> tuple[int, int]:
        """(non-passive points that come to rest, non-passive points): Diolaiti et al.'s point
        that devices run stably in violation of passivity."""
        sel = [p for p in self.points if not p.passive]
        return sum(p.regime in STABLE for p in sel), len(sel)

    def undecided(self) -> int:
        """Points still undecided at the horizon's cap."""
        return sum(p.regime == "undecided" for p in self.points)


def run_grid(base: Params, stiffness, coulomb, quantization, delays, *, engine: str = "mujoco",
             duration: float = 1.0, cap: float | None = None, progress=None) -> FrictionGrid:
    """Roll out a pure-spring wall (c = 0) at every combination of the grids and classify it,
    extending the rollouts the horizon leaves undecided (:func:`hapticsim.analysis.regime.decide`).

    Parameters
    ----------
    base : Params
        The device and the user's force; its coulomb, quantization and delay are replaced.
    stiffness, coulomb, quantization, delays : sequence of float
        K (N/m, > 0), f_c (N, > 0), q (m, > 0) and td (s, whole periods).
    engine : {"mujoco", "discrete"}
    duration : float
        Horizon of each rollout, s (long enough for several periods of the slowest mode).
    cap : float, optional
        The longest horizon an undecided rollout is extended to, s (default :data:`CAP`
        horizons).
    progress : callable, optional
        ``progress(done, total)`` after each scenario (one batch of every K).

    Raises
    ------
    ParameterError
        If a grid is empty or holds a value out of its range.
    """
    k = np.asarray(stiffness, dtype=float)
    grids = {"stiffness": k, "coulomb": np.asarray(coulomb, float),
             "quantization": np.asarray(quantization, float), "delays": np.asarray(delays, float)}
    for name, g in grids.items():
        if g.size == 0 or not np.all(np.isfinite(g)):
            raise ParameterError(f"{name} must be a non-empty grid of finite values")
        if name != "delays" and np.any(g <= 0):
            raise ParameterError(f"{name} values must be > 0")
    if engine not in ("mujoco", "discrete"):
        raise ParameterError(f"engine must be mujoco or discrete (the tf engine has no "
                             f"friction); got {engine!r}")
    cap = CAP * float(duration) if cap is None else float(cap)
    combos = list(itertools.product(grids["coulomb"], grids["quantization"], grids["delays"]))
    points = []
    gains = np.column_stack([k, np.zeros(k.size)])
    for i, (fc, q, td) in enumerate(combos):
        p = base.with_(coulomb=float(fc), quantization=float(q), delay=float(td))
        reg, _ = decide(lambda idx, d, p=p: simulate(p, gains if idx is None else gains[idx],
                                                    engine=engine, duration=d),
                        duration, cap=cap)
        beta, sigma = beta_sigma(p, k)
        region = diolaiti_region(beta, sigma, p.delay_samples)
        passive = abbott_okamura_passive(p, k)
        for j in range(k.size):
            row = reg.row(j)
            points.append(GridPoint(
                stiffness=float(k[j]), coulomb=float(fc), quantization=float(q),
                delay=float(td), tau=p.delay_samples, beta=float(beta[j]), sigma=float(sigma[j]),
                region=REGIONS[int(region[j])], passive=bool(passive[j]), regime=row["regime"],
                amplitude=row["amplitude"], frequency=row["frequency"],
                steady_error=row["steady_error"], horizon=row["regime_horizon"]))
        if progress is not None:
            progress(i + 1, len(combos))
    return FrictionGrid(base=base, engine=engine, duration=float(duration), points=tuple(points),
                        cap=cap)
