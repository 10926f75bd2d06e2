"""One tuning method on one problem, in the project's variant or as the paper prints it.

Methods: the paper's ``ga`` and ``mpso``, ``zn`` (Ziegler-Nichols), the comparators ``de`` and
``cmaes``, and ``global`` (the certified search of :mod:`hapticsim.tuning.global_search`). Every
method returns an :class:`~hapticsim.tuning.result.OptimizeResult` whose ``x`` and history are
gains (k in N/m, c in N s/m).

Two variants of GA, m-PSO, DE and CMA-ES (``global`` and ``zn`` have one):

- ``improved`` (the default): genes (log10 c, log10 k/c) (:mod:`hapticsim.tuning.encoding`); the
  first population drawn inside the stable set, a fifth of it on the lines where the coupling's
  zero cancels a pole of the device, starting with each line's fastest design
  (:meth:`hapticsim.tuning.problem.Problem.sample`); feasibility first (Deb's rules) instead of a
  penalty, so that an unstable pair is never simulated and never beats a stable one; a GA mutation
  that shrinks over the generations; and a short Nelder-Mead from the best point at the end (at
  most 5 % more evaluations). DE and CMA-ES, which take one number per candidate, see the objective
  where feasible and a value above every sensible stable one where not.

- ``paper``: the algorithms as printed: genes k and c themselves, the first population uniform in
  the box, and the additive penalty of :class:`~hapticsim.tuning.objective.Objective` on unstable
  pairs.

The paper's settings are kept in both: population 50, m-PSO's 50 iterations, c1 = c2 = 2, inertia
0.9 to 0.4 and v_max = 0.1 of the span per gene (eqs. 7-13, Table 4), GA up to 150 generations
(Table 3).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hapticsim.tuning.comparators import minimize_cmaes, minimize_de
from hapticsim.tuning.encoding import Encoding
from hapticsim.tuning.ga import GA
from hapticsim.tuning.global_search import Replay, SearchRecord, global_search, polish
from hapticsim.tuning.objective import no_wall_score
from hapticsim.tuning.optimizer import run
from hapticsim.tuning.problem import Problem
from hapticsim.tuning.pso import MPSO
from hapticsim.tuning.result import OptimizeResult, Status
from hapticsim.tuning.rollout_search import rollout_global
from hapticsim.tuning.stiffest import stiffest_wall
from hapticsim.tuning.zn import ziegler_nichols

from hapticsim.loop.paper import DEFAULT_ITERATIONS, TABLE4
from hapticsim.loop.params import ParameterError

__all__ = ["METHODS", "VARIANTS", "SEEDED", "Status", "make_problem", "run_method"]

METHODS = ("global", "ga", "mpso", "zn", "de", "cmaes")
_POPULATION_METHODS = ("ga", "mpso")
VARIANTS = ("improved", "paper")
#: Share of the improved variant's first population placed on the pole-cancelling lines.
SEEDED = 0.2
#: The improved GA and m-PSO end with a Nelder-Mead from their best point, of at most this share
#: of the evaluations they spent, starting with steps of POLISH_STEP in gene units.
POLISH_SHARE = 0.05
POLISH_STEP = 1e-3
#: Exponent of the improved GA's shrinking mutation (:class:`hapticsim.tuning.ga.GA`).
GA_MUTATION_DECAY = 2.0
#: On an infeasible pair, DE and CMA-ES of the improved variant see this many times the
#: no-wall score, times (1 + violation).
_INFEASIBLE = 1e3
_UNIT = [(0.0, 1.0), (0.0, 1.0)]
_GENE_NAMES = ("gene 1 bounds", "gene 2 bounds")


def make_problem(objective, bounds, variant: str = "improved", *, graded: bool = True) -> Problem:
    """The :class:`~hapticsim.tuning.problem.Problem` a method of ``variant`` searches over
    ``bounds``."""
    if variant not in VARIANTS:
        raise ParameterError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")
    kind = "corner" if variant == "improved" else "linear"
    return Problem(objective, Encoding(bounds, kind), graded=graded)


def _in_gains(res: OptimizeResult, enc: Encoding, **extra) -> OptimizeResult:
    """``res`` with x and every history entry decoded from genes to gains."""
    history = [{**h, "x": enc.decode(h["x"])[0].tolist()} for h in res.history]
    x = enc.decode(res.x)[0] if np.all(np.isfinite(res.x)) else np.full(2, np.nan)
    return replace(res, x=x, history=history, extra={**res.extra, **extra})


def _polished(res: OptimizeResult, problem: Problem, evaluator, *, budget: int
              ) -> OptimizeResult:
    """``res`` after a Nelder-Mead from its best genes inside the feasible set (at most
    ``budget`` evaluations, added to ``nfev``): the swarm and the population locate the basin,
    the simplex the bottom of a valley narrower than their last steps."""
    if not (np.isfinite(res.fun) and res.extra.get("violation", 0.0) == 0.0) or budget < 3:
        return res
    try:
        f, x, used = polish(problem, res.x, step=POLISH_STEP, budget=budget,
                            evaluator=evaluator)
    except KeyboardInterrupt:
        return replace(res, success=False, message="interrupted")
    nfev = res.nfev + used
    if not f < res.fun:
        f, x = res.fun, res.x
    entry = {"nit": res.nit + 1, "nfev": nfev, "best": f, "mean": float("nan"),
             "x": np.asarray(x).tolist()}
    return replace(res, x=np.asarray(x), fun=float(f), nfev=nfev,
                   history=res.history + [entry],
                   extra={**res.extra, "polish_evaluations": used})


def _scalar(problem: Problem, evaluator):
    """One number per gene row for DE and CMA-ES: the objective where feasible, above every
    sensible stable value where not."""
    o = problem.objective
    big = _INFEASIBLE * no_wall_score(o.params, o.metric, o.duration)

    if o.metric == "stiffness":
        big = _INFEASIBLE / problem.encoding.k_floor

    def fn(genes):
        f, v = problem.evaluate(genes, evaluator=evaluator)
        return np.where(v == 0, f, big * (1.0 + v))

    return fn


def _penalised(problem: Problem, evaluator):
    """The paper variant's objective on genes: the additive penalty on unstable pairs."""
    objective = replace(problem.objective, stability_penalty=True)
    return lambda genes: objective(problem.encoding.decode(genes), evaluator=evaluator)


def _global(objective, bounds, *, evaluator, report, checkpoint=None, record=None):
    """:func:`_certified` (or its counterparts where it does not apply), stopped by Ctrl-C with
    what it found so far: the certified search keeps a :class:`SearchRecord` of its
    evaluations, handed to ``checkpoint(record)`` as it goes and when interrupted, and from
    ``record`` goes on from where a checkpoint ended (the result bit-identical to a run that
    was never interrupted); the others start again."""
    rec = record if isinstance(record, SearchRecord) else SearchRecord()
    replay = Replay(rec, saved=checkpoint)
    try:
        return _certified(objective, bounds, evaluator=evaluator, report=report, replay=replay)
    except KeyboardInterrupt:
        certified = (objective.metric != "stiffness" and not objective.params.rollouts_decide)
        if checkpoint is not None:
            checkpoint(rec if certified else None)
        bf, bx = rec.best() if certified else (float("inf"), None)
        if bx is None:
            return OptimizeResult(x=np.full(2, np.nan), fun=float("inf"), nfev=0, nit=0,
                                  success=False, message="interrupted", method="global")
        enc = make_problem(objective.on_search_engine(), bounds, graded=False).encoding
        res = OptimizeResult(x=bx, fun=bf,
                             nfev=int(np.sum(rec.v == 0)), nit=0, success=False,
                             message="interrupted", method="global",
                             history=[] if bx is None else [
                                 {"nit": 0, "nfev": int(np.sum(rec.v == 0)), "best": bf,
                                  "mean": float("nan"), "x": bx.tolist()}])
        return _in_gains(res, enc)


def _certified(objective, bounds, *, evaluator, report, replay):
    """The certified search (with the pole-cancelling designs as candidates), on the exact
    engine when tuning on MuJoCo (which it matches to 1e-10), then a Nelder-Mead on the tuning
    engine itself from the answer, which the reported score comes from. Where the rollout's
    regime is the verdict (friction, passivity control): the lattice search of
    :mod:`hapticsim.tuning.rollout_search` on the tuning engine, not certified."""
    if objective.metric == "stiffness":
        return stiffest_wall(objective, bounds, evaluator=evaluator)
    if objective.params.rollouts_decide:             # the root test does not apply: lattices
        problem = make_problem(objective, bounds)
        res = rollout_global(problem, evaluator=evaluator, progress=report)
        return _in_gains(res, problem.encoding, search_engine=objective.engine)
    search = objective.on_search_engine()
    search_engine = search.engine
    problem = make_problem(search, bounds, graded=False)
    res = global_search(replay.wrap(problem), evaluator=evaluator,
                        candidates=problem.designs(), progress=report)
    extra = {"search_engine": search_engine}
    if search_engine == objective.engine or not np.isfinite(res.fun):
        return _in_gains(res, problem.encoding, **extra)
    final = replay.wrap(make_problem(objective, bounds, graded=False))
    f0, _ = final.evaluate(res.x[None, :], evaluator=evaluator)
    pf, px, used = polish(final, res.x, step=1e-4, budget=40, evaluator=evaluator)
    fun, x = (pf, px) if pf < f0[0] else (float(f0[0]), res.x)
    extra.update(search_best=res.fun, final_engine=objective.engine,
                 final_evaluations=1 + used)
    out = replace(res, x=x, fun=fun, nfev=res.nfev + 1 + used,
                  history=res.history + [{"nit": res.nit + 2, "nfev": res.nfev + 1 + used,
                                          "best": fun, "mean": float("nan"),
                                          "x": list(map(float, x))}])
    return _in_gains(out, final.encoding, **extra)


def run_method(method: str, objective, bounds, *, variant: str = "improved", rng=None,
               population: int = TABLE4["population"], iterations: dict | None = None,
               budget: int | None = None,
               evaluator=None, progress=None, checkpoint=None, optimizer=None,
               options: dict | None = None) -> OptimizeResult:
    """Run one method and return its result in gains.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    objective : Objective
    bounds : SearchBounds
        The gain box.
    variant : {"improved", "paper"}
        See the module docstring (GA, m-PSO, DE and CMA-ES).
    rng : int, Generator or None
    population : int
        Population of GA, m-PSO, DE and CMA-ES.
    iterations : dict, optional
        ``{"mpso": 50, "ga": 150}`` by default.
    budget : int, optional
        Evaluations of DE and CMA-ES (default: m-PSO's population x iterations).
    evaluator : optional
        Where batches are evaluated.
    progress : callable, optional
        ``progress(method, Status)`` after every iteration.
    checkpoint : callable, optional
        ``checkpoint(optimizer)`` after every GA or m-PSO iteration.
    optimizer : GA or MPSO, optional
        A checkpointed optimizer to go on with.
    options : dict, optional
        More keyword arguments of :class:`~hapticsim.tuning.pso.MPSO` or
        :class:`~hapticsim.tuning.ga.GA` (for example m-PSO's printed inertia schedule).
    """
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    iterations = {**DEFAULT_ITERATIONS, **(iterations or {})}
    budget = budget or population * iterations["mpso"]
    rng = np.random.default_rng(rng)
    problem = make_problem(objective, bounds, variant)
    enc = problem.encoding

    def report(opt):
        """``opt``: anything with the attributes of a Status (an optimiser, or the Status of a
        search), its point in genes."""
        if progress is None:
            return
        best = enc.decode(opt.best_x)[0] if opt.best_x is not None else np.full(2, np.nan)
        progress(method, Status(opt.nit, opt.nfev, opt.best_f, best, bool(opt.done)))

    def cb(opt):
        report(opt)
        if checkpoint is not None and isinstance(opt, (MPSO, GA)):
            checkpoint(opt)

    if method == "global":
        return _global(objective, bounds, evaluator=evaluator, report=report,
                       checkpoint=checkpoint, record=optimizer)
    if method == "zn":
        fn = objective.bind(evaluator)
        try:
            return ziegler_nichols(objective.params, engine=objective.engine, objective=fn)
        except ValueError as exc:  # no ultimate gain: a result, not a crash
            return OptimizeResult(x=np.full(2, np.nan), fun=float("inf"), nfev=0, nit=0,
                                  success=False, message=str(exc), method="zn")
    fn = problem.bind(evaluator) if variant == "improved" else _penalised(problem, evaluator)
    extra = {"variant": variant, "encoding": enc.to_dict()}
    if method in _POPULATION_METHODS:
        if optimizer is None:
            initial = (problem.sample(population, rng, seeded=SEEDED)
                       if variant == "improved" else None)
            if method == "mpso":
                kw = {"initial": "bounds" if initial is None else initial, **(options or {})}
                optimizer = MPSO(_UNIT, population=population, iterations=iterations["mpso"],
                                 rng=rng, names=_GENE_NAMES, **kw)
            else:
                kw = {"initial": initial, "mutation_decay": GA_MUTATION_DECAY
                      if variant == "improved" else 0.0, **(options or {})}
                optimizer = GA(_UNIT, population=population, generations=iterations["ga"],
                               rng=rng, names=_GENE_NAMES, **kw)
        res = run(optimizer, fn, callback=cb)
        if variant == "improved" and res.message != "interrupted":
            res = _polished(res, problem, evaluator, budget=int(POLISH_SHARE * optimizer.nfev))
        return _in_gains(res, enc, **extra)
    scalar = _scalar(problem, evaluator) if variant == "improved" else fn
    minimize = minimize_de if method == "de" else minimize_cmaes
    res = minimize(scalar, _UNIT, budget=budget, population=population, rng=rng, callback=cb,
                   names=_GENE_NAMES)
    return _in_gains(res, enc, **extra)
