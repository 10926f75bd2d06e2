"""What each N/m of stiffness costs in transparency: the stiffness-metric Pareto front.

An epsilon-constraint sweep of the global method: for stiffness floors K_1 < ... < K_n spread
geometrically from the stiffness of the objective's own optimum to the stiffest feasible wall,
the global search (:func:`hapticsim.tuning.tuner.run_method`, ``"global"``) minimises the
objective over the box with k >= K_i (the floor as the box's lower stiffness bound, so the search
reaches it exactly). The stiffest wall itself (:func:`hapticsim.tuning.stiffest.stiffest_wall`)
closes the front. Every point is checked to be exactly stable (and to meet the objective's
constraints) and the dominated ones are dropped: a point stays when no other is at least as stiff
with a metric at least as low.

On ``engine="mujoco"`` the sweep runs on the exact engine, which matches MuJoCo to 1e-10, and the
front's metrics are then scored by MuJoCo rollouts in one batch.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from hapticsim.tuning.problem import feasible, require_root_test
from hapticsim.tuning.result import as_bounds
from hapticsim.tuning.stiffest import stiffest_wall

from hapticsim.analysis.passivity import passive
from hapticsim.analysis.stability import spectral_radius
from hapticsim.loop.params import ParameterError

__all__ = ["ParetoFront", "pareto_front", "non_dominated"]


@dataclass(frozen=True)
class ParetoFront:
    """The front, stiffest last.

    Attributes
    ----------
    stiffness, damping : ndarray
        N/m and N s/m of each point.
    metric : ndarray
        The objective's metric of each point on the tuning engine.
    spectral_radius : ndarray
        Largest over the Delta values the objective must hold.
    passive : ndarray of bool
        Exact passivity test (for every Delta in [-1, 1] when the objective is robust).
    floors : ndarray
        The stiffness floor each point was found under, N/m (the last: the stiffest wall's k).
    metric_name : str
    dropped : int
        Sweep points removed as dominated.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    metric: np.ndarray
    spectral_radius: np.ndarray
    passive: np.ndarray
    floors: np.ndarray
    metric_name: str
    dropped: int

    def csv(self) -> str:
        """The front as CSV text (stiffness, damping, metric, spectral radius, passive, floor)."""
        lines = [f"stiffness,damping,{self.metric_name},spectral_radius,passive,floor"]
        for row in zip(self.stiffness, self.damping, self.metric, self.spectral_radius,
                       self.passive, self.floors):
            k, c, m, r, p, f = (float(v) for v in row)
            lines.append(f"{k!r},{c!r},{m!r},{r!r},{str(bool(p)).lower()},{f!r}")
        return "\n".join(lines) + "\n"


def non_dominated(stiffness, metric, *, rtol: float = 1e-5) -> np.ndarray:
    """True for each point that no other point dominates: at least as stiff and at least as
    low a metric, better in one. Stiffnesses within ``rtol`` of each other count as equal (the
    sweep finds the same optimum under several floors); of such a group, the lowest metric
    stays (the first of equals)."""
    k, m = np.asarray(stiffness, float), np.asarray(metric, float)
    keep = np.ones(k.size, dtype=bool)
    for i in range(k.size):
        as_stiff = k >= k[i] * (1 - rtol)
        same = np.abs(k - k[i]) <= rtol * k[i]
        better = as_stiff & (m <= m[i]) & (~same | (m < m[i]))
        tie = same & (m == m[i]) & (np.arange(k.size) < i)
        keep[i] = not (better.any() or tie.any())
    return keep


def pareto_front(objective, bounds, *, points: int = 16, evaluator=None, progress=None
                 ) -> ParetoFront:
    """The stiffness-metric front of ``objective`` over ``bounds`` (see the module docstring).

    Parameters
    ----------
    objective : Objective
        A transparency metric (not ``"stiffness"``), its robust mode and constraints.
    bounds : SearchBounds
    points : int
        Stiffness floors of the sweep (>= 2), the stiffest wall besides.
    progress : callable, optional
        ``progress(i, n, k, metric)`` after each point.
    """
    from hapticsim.tuning.tuner import run_method  # the tuner imports this module's neighbours

    if objective.metric == "stiffness":
        raise ParameterError("the Pareto front needs a transparency metric as objective, "
                             "not stiffness")
    if int(points) < 2:
        raise ParameterError(f"pareto points must be >= 2, got {points!r}")
    require_root_test(objective, "the Pareto front")
    search = objective.on_search_engine()
    bounds = as_bounds(bounds)
    # The front's stiff end keeps the objective's own gain margin, as every point of it does.
    top = stiffest_wall(replace(search, metric="stiffness", gain_margin=search.margin), bounds,
                        evaluator=evaluator)
    if not top.success:
        raise ParameterError("no feasible wall in the box: the Pareto front is empty")
    k_top = float(top.x[0])
    free = run_method("global", search, bounds, evaluator=evaluator)
    k_free = float(free.x[0]) if np.all(np.isfinite(free.x)) else bounds.lower[0]
    k_free = max(k_free, bounds.lower[0], 1e-6 * k_top)
    floors = np.geomspace(k_free, k_top, int(points))[:-1] if k_free < k_top else np.array([])
    xs, used = [], []
    for i, floor in enumerate(floors):
        if i == 0:
            res = free
        else:
            box = as_bounds([(floor, bounds.upper[0]), (bounds.lower[1], bounds.upper[1])])
            cons = replace(search.constraints,
                           min_stiffness=max(floor, search.constraints.min_stiffness))
            res = run_method("global", replace(search, constraints=cons), box,
                             evaluator=evaluator)
        if np.all(np.isfinite(res.x)):
            xs.append(res.x)
            used.append(floor)
            if progress is not None:
                progress(i + 1, floors.size + 1, float(res.x[0]), float(res.fun))
    xs.append(top.x)
    used.append(k_top)
    gains = np.array(xs)
    ok = feasible(search, gains)
    gains, used = gains[ok], np.array(used)[ok]
    metric = objective(gains, evaluator=evaluator)
    robust = objective.robust != "none"
    rho = np.max([spectral_radius(p, gains[:, 0], gains[:, 1])
                  for p in objective.check_scenarios()], axis=0)
    pas = passive(objective.params, gains[:, 0], gains[:, 1], robust=robust)
    keep = non_dominated(gains[:, 0], metric)
    order = np.argsort(gains[keep, 0])
    pick = np.flatnonzero(keep)[order]
    if progress is not None:
        progress(floors.size + 1, floors.size + 1, k_top, float(metric[-1]))
    return ParetoFront(stiffness=gains[pick, 0], damping=gains[pick, 1], metric=metric[pick],
                       spectral_radius=rho[pick], passive=pas[pick], floors=used[pick],
                       metric_name=objective.metric, dropped=int((~keep).sum()))
