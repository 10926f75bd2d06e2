"""Well-kept general optimisers on the same objective and evaluation budget as the paper's methods:
``scipy.optimize.differential_evolution`` and CMA-ES (``cma``).

Both see the same batch objective; a :class:`_Tracker` counts evaluations, records the best value
after every batch (one batch = one generation) and stops the method when the budget is spent, so
every method reports the same :class:`~hapticsim.tuning.result.OptimizeResult`.
"""

from __future__ import annotations

import numpy as np
from hapticsim.tuning.result import OptimizeResult, as_bounds
from scipy.optimize import differential_evolution

from hapticsim.loop.extras import require
from hapticsim.loop.paper import TABLE4

__all__ = ["minimize_de", "minimize_cmaes"]

#: m-PSO's budget and population (Table 4), so that every method gets the same evaluations.
_POPULATION = TABLE4["population"]
_BUDGET = TABLE4["population"] * TABLE4["iterations"]


class _BudgetSpent(Exception):
    pass


class _Tracker:
    def __init__(self, objective, budget: int, callback=None):
        self.objective, self.budget, self.callback = objective, int(budget), callback
        self.nfev, self.nit = 0, 0
        self.best_f, self.best_x = np.inf, None
        self.done = False                       # the budget ends the run by an exception
        self.history: list[dict] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        if self.nfev + x.shape[0] > self.budget:  # a whole generation or none
            raise _BudgetSpent
        f = np.asarray(self.objective(x), dtype=float)
        f = np.where(np.isfinite(f), f, np.inf)
        self.nfev += f.size
        self.nit += 1
        i = int(np.argmin(f))
        if f[i] < self.best_f or self.best_x is None:
            self.best_f, self.best_x = float(f[i]), x[i].copy()
        self.history.append({"nit": self.nit, "nfev": self.nfev, "best": self.best_f,
                             "mean": float(np.mean(f[np.isfinite(f)])) if np.isfinite(f).any()
                             else float("inf"), "x": self.best_x.tolist()})
        if self.callback is not None:
            self.callback(self)
        return f

    def result(self, method: str, message: str, success: bool) -> OptimizeResult:
        return OptimizeResult(x=np.array(self.best_x), fun=self.best_f, nfev=self.nfev,
                              nit=self.nit, success=success, message=message,
                              history=self.history, method=method)


def minimize_de(objective, bounds, *, budget: int = _BUDGET, population: int = _POPULATION,
                rng=None,
                callback=None, names=None) -> OptimizeResult:
    """Differential evolution (best1bin, deferred updating so each generation is one batch).

    ``population`` is the total number of individuals (scipy's popsize times the dimension).
    """
    b = as_bounds(bounds, names)
    seed = np.random.default_rng(rng).integers(2**32)
    tracker = _Tracker(objective, budget, callback)
    popsize = max(1, int(round(population / b.dim)))
    maxiter = max(1, budget // (popsize * b.dim))
    message, success = "budget spent", True
    try:
        differential_evolution(lambda x: tracker(x.T), list(zip(b.lower, b.upper)),
                               vectorized=True, updating="deferred", popsize=popsize,
                               maxiter=maxiter, tol=0.0, polish=False, rng=int(seed))
        message = f"reached {maxiter} generations"
    except _BudgetSpent:
        pass
    except KeyboardInterrupt:
        message, success = "interrupted", False
    return tracker.result("de", message, success)


def minimize_cmaes(objective, bounds, *, budget: int = _BUDGET, population: int = _POPULATION,
                   rng=None,
                   callback=None, names=None) -> OptimizeResult:
    """CMA-ES (``cma``) in coordinates normalised to the unit box, so k (N/m) and c (N s/m),
    three orders of magnitude apart, get the same initial step (sigma0 = 0.3 of the span)."""
    cma = require("cma", "cmaes", "CMA-ES")
    b = as_bounds(bounds, names)
    seed = int(np.random.default_rng(rng).integers(1, 2**31 - 1))
    tracker = _Tracker(lambda u: objective(b.lower + np.asarray(u) * b.span), budget, callback)
    es = cma.CMAEvolutionStrategy(
        np.full(b.dim, 0.5), 0.3,
        {"bounds": [0.0, 1.0], "popsize": int(population), "seed": seed, "verbose": -9,
         "maxfevals": budget, "tolfun": 0.0, "tolx": 1e-12, "tolflatfitness": 10**6},
    )
    message, success = "budget spent", True
    try:
        while not es.stop() and tracker.nfev < budget:
            u = np.array(es.ask())
            f = tracker(u)
            es.tell(list(u), f.tolist())
        if tracker.nfev < budget:
            message = "cma stopped: " + ", ".join(f"{k}" for k in es.stop())
    except _BudgetSpent:
        pass
    except KeyboardInterrupt:
        message, success = "interrupted", False
    res = tracker.result("cmaes", message, success)
    return OptimizeResult(x=b.lower + res.x * b.span, fun=res.fun, nfev=res.nfev, nit=res.nit,
                          success=res.success, message=res.message,
                          history=[{**h, "x": (b.lower + np.array(h["x"]) * b.span).tolist()}
                                   for h in res.history], method="cmaes")
