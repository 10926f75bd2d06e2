"""The paper's study: tune (k, c) with several methods on one engine and cross-check every result.

:func:`run_study` runs the requested methods in order on one :class:`~tuning.objective.Objective`,
adds the paper's Table 5 gains as fixed baseline rows, and describes every gain pair the same way:
its metrics on the tuning engine, its stability (exact, eqs. 5-6, passivity, and for every Delta
in [-1, 1]) and its ITAE on the other two engines. A Ctrl-C ends the running method with its best
point so far and skips the rest; :attr:`Study.interrupted` says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hapticsim import ENGINES, Params, compute_metrics, simulate, stability
from hapticsim.paper import TABLE3_DAMPING_BOUNDS, TABLE3_STIFFNESS_BOUNDS, TABLE5

from .comparators import minimize_cmaes, minimize_de
from .ga import GA
from .objective import Objective, stable_over_delta
from .optimizer import run
from .pso import MPSO
from .result import OptimizeResult, as_bounds
from .zn import ziegler_nichols

__all__ = ["METHODS", "BOUNDS", "Study", "Row", "run_study", "describe", "stable_region_exists"]

METHODS = ("ga", "mpso", "zn", "de", "cmaes")
#: Named search boxes [(k_lo, k_hi) N/m, (c_lo, c_hi) N s/m]. ``wide`` holds every Table 5 pair
#: and the whole stable region of the paper's device; ``table3`` is the GA box of Table 3.
BOUNDS = {
    "wide": ((0.0, 1500.0), (0.0, 15.0)),
    "table3": (TABLE3_STIFFNESS_BOUNDS, TABLE3_DAMPING_BOUNDS),
}
_STREAM = {"ga": 1, "mpso": 2, "de": 3, "cmaes": 4}   # one rng stream per method and seed
_NAMES = ("stiffness bounds", "damping bounds")


@dataclass(frozen=True)
class Row:
    """One gain pair of the study and what the project computes of it."""

    method: str
    stiffness: float
    damping: float
    objective: float
    nfev: int
    metrics: dict
    stability: dict
    stable_all_delta: bool
    cross_check: dict
    result: OptimizeResult | None = None

    def to_dict(self) -> dict:
        out = {"method": self.method, "stiffness": self.stiffness, "damping": self.damping,
               "paper_K": self.damping, "paper_B": self.stiffness,
               "objective": self.objective, "nfev": self.nfev, "metrics": self.metrics,
               "stability": self.stability, "stable_all_delta": self.stable_all_delta,
               "cross_check": self.cross_check}
        if self.result is not None:
            out.update(nit=self.result.nit, success=self.result.success,
                       message=self.result.message, **self.result.extra)
        return out


@dataclass(frozen=True)
class Study:
    objective: Objective
    seed: int
    bounds: tuple
    rows: list = field(default_factory=list)
    stable_region_found: bool = True
    interrupted: bool = False


def stable_region_exists(params: Params, bounds, *, grid: int = 120) -> bool:
    """True if the exact root test finds a stable pair on a grid over the box."""
    b = as_bounds(bounds, _NAMES)
    k, c = np.meshgrid(np.linspace(b.lower[0], b.upper[0], grid),
                       np.linspace(b.lower[1], b.upper[1], grid))
    return bool(stability(params, stiffness=k, damping=c).exact_stable.any())


def describe(objective: Objective, method: str, x, *, fun=None, nfev=0, result=None) -> Row:
    """Metrics, stability and cross-engine ITAE of the gains ``x = (k, c)``."""
    p = objective.params
    x = np.asarray(x, dtype=float)
    gains = x[None, :]
    traj = simulate(p, gains, duration=objective.duration, engine=objective.engine,
                    **objective.engine_options)
    metrics = compute_metrics(traj).row(0)
    metrics["diverged_at"] = traj.diverged_at(0)
    cross = {}
    for engine in ENGINES:
        if engine != objective.engine:
            other = simulate(p, gains, duration=objective.duration, engine=engine)
            cross[engine] = float(compute_metrics(other).itae[0])
    fun = float(objective(gains)[0]) if fun is None else float(fun)
    return Row(method=method, stiffness=float(x[0]), damping=float(x[1]), objective=fun,
               nfev=int(nfev), metrics=metrics, stability=stability(p, gains).row(0),
               stable_all_delta=bool(stable_over_delta(p, gains)[0]), cross_check=cross,
               result=result)


def _tune(method, objective, bounds, *, seed, population, iterations, budget, evaluator,
          progress, optimizer=None, checkpoint=None):
    rng = np.random.default_rng([seed, _STREAM.get(method, 0)])
    fn = objective.bind(evaluator)

    def cb(opt):
        if progress:
            progress(method, opt)
        if checkpoint and isinstance(opt, (MPSO, GA)):
            checkpoint(opt)

    if method == "zn":
        try:
            return ziegler_nichols(objective.params, engine=objective.engine, objective=fn)
        except ValueError as exc:  # no ultimate gain: a result, not a crash
            return OptimizeResult(x=np.full(2, np.nan), fun=float("inf"), nfev=0, nit=0,
                                  success=False, message=str(exc), method="zn")
    if method == "mpso":
        return run(optimizer or MPSO(bounds, population=population,
                                     iterations=iterations["mpso"], rng=rng, names=_NAMES),
                   fn, callback=cb)
    if method == "ga":
        return run(optimizer or GA(bounds, population=population, generations=iterations["ga"],
                                   rng=rng, names=_NAMES), fn, callback=cb)
    if method == "de":
        return minimize_de(fn, bounds, budget=budget, population=population, rng=rng,
                           callback=cb, names=_NAMES)
    if method == "cmaes":
        return minimize_cmaes(fn, bounds, budget=budget, population=population, rng=rng,
                              callback=cb, names=_NAMES)
    raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")


def run_study(objective: Objective, methods, *, bounds=BOUNDS["wide"], seed: int = 0,
              population: int = 50, iterations: dict | None = None, budget: int | None = None,
              evaluator=None, progress=None, baselines: bool = True, checkpoint=None,
              resume: dict | None = None) -> Study:
    """Tune with each of ``methods`` and describe every result and the paper's Table 5 pairs.

    Parameters
    ----------
    objective : Objective
    methods : sequence of str
        From :data:`METHODS`, run in this order.
    bounds : [(k_lo, k_hi), (c_lo, c_hi)]
    seed : int
        Every method's rng derives from (seed, method): one method's result does not depend on
        which others run.
    population : int
        Population of GA, m-PSO, DE and CMA-ES.
    iterations : dict, optional
        ``{"mpso": 50, "ga": 150}`` by default (Tables 4 and 3).
    budget : int, optional
        Evaluations for DE and CMA-ES; by default m-PSO's population x iterations.
    evaluator : optional
        Where batches are evaluated (see :mod:`tuning.evaluators`).
    progress : callable, optional
        ``progress(method, optimizer_or_tracker)`` after every iteration.
    baselines : bool
        Add the rows ``paper-zn``, ``paper-ga``, ``paper-mpso`` (Table 5 gains).
    checkpoint : callable, optional
        ``checkpoint(state)`` after every GA or m-PSO iteration and after every method, with a
        picklable ``state`` that :func:`run_study` takes back as ``resume``.
    resume : dict, optional
        A state from ``checkpoint``: finished methods are kept, an interrupted GA or m-PSO goes
        on from its last iteration (rng included, so the result is bit-identical to a run that
        was never interrupted), and ZN, DE or CMA-ES start that method again.
    """
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; got {m!r}")
    b = as_bounds(bounds, _NAMES)
    if np.any(b.lower < 0):
        raise ValueError("stiffness and damping bounds must be >= 0")
    iterations = {"mpso": 50, "ga": 150, **(iterations or {})}
    budget = budget or population * iterations["mpso"]
    state = resume or {"rows": [], "next": 0, "optimizer": None}
    rows, interrupted = list(state["rows"]), False
    for i, method in enumerate(methods):
        if i < state["next"]:
            continue
        save = (None if checkpoint is None else
                (lambda opt, i=i: checkpoint({"rows": rows, "next": i, "optimizer": opt})))
        res = _tune(method, objective, b, seed=seed, population=population,
                    iterations=iterations, budget=budget, evaluator=evaluator,
                    progress=progress, checkpoint=save,
                    optimizer=state["optimizer"] if i == state["next"] else None)
        if res.x is not None and np.all(np.isfinite(res.x)):
            rows.append(describe(objective, method, res.x, fun=res.fun, nfev=res.nfev,
                                 result=res))
        if res.message == "interrupted":  # its last checkpoint stays, to resume it from there
            interrupted = True
            break
        if checkpoint is not None:
            checkpoint({"rows": rows, "next": i + 1, "optimizer": None})
    if baselines and not interrupted:
        for name, row in TABLE5.items():
            g = row.gains
            rows.append(describe(objective, f"paper-{name}", [g.stiffness, g.damping]))
    return Study(objective=objective, seed=seed, bounds=tuple(map(tuple, np.column_stack(
        [b.lower, b.upper]).tolist())), rows=rows,
        stable_region_found=stable_region_exists(objective.params, b), interrupted=interrupted)
