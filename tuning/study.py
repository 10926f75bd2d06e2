"""The paper's study: tune (k, c) with several methods on one engine and cross-check every result.

:func:`run_study` runs the requested methods in order on one
:class:`~hapticsim.tuning.objective.Objective` (the certified ``global`` search first: it is every
other row's reference), adds the paper's Table 5 gains as fixed baseline rows, and assesses every
gain pair the same way (:func:`~hapticsim.tuning.assess.assess_pair`, a
:class:`~hapticsim.tuning.row.Row`): its objective on the tuning engine and its gap to the global
optimum, its stability (exact, eqs. 5-6, passivity, and for every Delta in [-1, 1]) in numbers
and in words, and its ITAE on the other two engines. What it found is a
:class:`~hapticsim.tuning.study_result.Study`: :attr:`Study.recommended` is the best exactly
stable pair of all rows (stable for every Delta in [-1, 1] when the objective is robust) that
comes to rest over the confirmation horizon, or None when no row is; :meth:`Study.boundary` is
the stability boundary at its damping, :meth:`Study.warnings` what makes it unfit to use (a
penetration beyond the device's travel) and :meth:`Study.results` results.json. A Ctrl-C ends
the running method with its best point so far and skips the rest; :attr:`Study.interrupted`
says so. The names of those modules are importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from hapticsim.tuning.assess import assess_pair
from hapticsim.tuning.bounds import BOX_NAMES, named_bounds, stable_region_exists
from hapticsim.tuning.global_search import polish
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.result import OptimizeResult, as_bounds
from hapticsim.tuning.rollout_search import POLISH
from hapticsim.tuning.row import Row, verdict
from hapticsim.tuning.stiffest import stiffest_wall
from hapticsim.tuning.study_result import DEFAULT_TRAVEL, Study, boundary_at
from hapticsim.tuning.study_words import ADVICE, radius_words, rollout_note
from hapticsim.tuning.tuner import METHODS, VARIANTS, make_problem, run_method

from hapticsim.loop.paper import DEFAULT_ITERATIONS, TABLE4, TABLE5
from hapticsim.loop.params import MAX_GAIN, ParameterError

__all__ = ["METHODS", "DEFAULT_METHODS", "BOX_NAMES", "VARIANTS", "Study", "Row", "run_study",
           "StudyOptions",
           "rollout_note", "assess_pair", "verdict", "ADVICE", "DEFAULT_TRAVEL", "boundary_at",
           "radius_words"]

#: What ``tune.py`` runs when no method is named: the paper's study and its reference.
DEFAULT_METHODS = ("global", "ga", "mpso", "zn")
_STREAM = {"ga": 1, "mpso": 2, "de": 3, "cmaes": 4}   # one rng stream per method and seed
_NAMES = ("stiffness bounds", "damping bounds")


@dataclass(frozen=True, kw_only=True)
class StudyOptions:
    """What :func:`run_study` runs besides the objective, as one record (its keywords of the
    same names: :meth:`keywords`). ``iterations``: ``{"mpso": ..., "ga": ...}`` or None for
    Tables 4 and 3."""

    methods: tuple = DEFAULT_METHODS
    bounds: object = "wide"
    seed: int = 0
    variant: str = "improved"
    population: int = TABLE4["population"]
    iterations: dict | None = None
    budget: int | None = None
    baselines: bool = True
    walls: bool = True
    travel: float = DEFAULT_TRAVEL

    def keywords(self) -> dict:
        """The options as :func:`run_study`'s keywords (``methods`` among them)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _with_gaps(rows: list) -> list:
    ref = next((r for r in rows if r.method == "global" and r.feasible), None)
    if ref is None:
        return rows
    return [replace(r, gap=float(r.objective / ref.objective - 1.0)) for r in rows]


def run_study(objective: Objective, methods=DEFAULT_METHODS, *, bounds="wide", seed: int = 0,
              variant: str = "improved", population: int = TABLE4["population"],
              iterations: dict | None = None,
              budget: int | None = None, evaluator=None, progress=None, baselines: bool = True,
              checkpoint=None, resume: dict | None = None, walls: bool = True,
              travel: float = DEFAULT_TRAVEL) -> Study:
    """Tune with each of ``methods`` and describe every result and the paper's Table 5 pairs.

    Parameters
    ----------
    objective : Objective
        Its ``stability_penalty`` is ignored: the improved variant handles stability as a
        constraint and the paper variant always penalises (see :mod:`hapticsim.tuning.tuner`).
    methods : sequence of str
        From :data:`METHODS`, run in this order; ``global`` is added first when missing, since
        every row's gap is measured against it.
    bounds : str or [(k_lo, k_hi), (c_lo, c_hi)]
        A box name of :data:`BOX_NAMES` (``wide``: derived from the stable region) or the box.
    seed : int
        Every method's rng derives from (seed, method): one method's result does not depend on
        which others run.
    variant : {"improved", "paper"}
        How GA, m-PSO, DE and CMA-ES search (:mod:`hapticsim.tuning.tuner`).
    population : int
        Population of GA, m-PSO, DE and CMA-ES.
    iterations : dict, optional
        ``{"mpso": 50, "ga": 150}`` by default (Tables 4 and 3).
    budget : int, optional
        Evaluations for DE and CMA-ES; by default m-PSO's population x iterations.
    evaluator : optional
        Where batches are evaluated (see :mod:`hapticsim.tuning.evaluators`).
    progress : callable, optional
        ``progress(method, status)`` after every iteration (:class:`hapticsim.tuning.tuner.Status`).
    baselines : bool
        Add the rows ``paper-zn``, ``paper-ga``, ``paper-mpso`` (Table 5 gains).
    checkpoint : callable, optional
        ``checkpoint(state)`` after every GA or m-PSO iteration and after every method, with a
        picklable ``state`` that :func:`run_study` takes back as ``resume``.
    resume : dict, optional
        A state from ``checkpoint``: finished methods are kept, an interrupted GA or m-PSO goes
        on from its last iteration (rng included, so the result is bit-identical to a run that
        was never interrupted), and the others start that method again.
    walls : bool
        Add the row ``stiffest``: the stiffest wall of the box stable for every Delta in
        [-1, 1] that meets the constraints (:func:`hapticsim.tuning.stiffest.stiffest_wall`;
        on rollouts where they decide, at the objective's own Delta values), beside the
        objective's own optimum. It keeps the objective's ``gain_margin`` where one is given,
        else :data:`~hapticsim.tuning.objective.DEFAULT_GAIN_MARGIN`.
    travel : float
        The device's travel, m: the recommendation warns where its steady or peak penetration
        exceeds it (:meth:`Study.warnings`).
    """
    if not (isinstance(travel, (int, float)) and np.isfinite(travel) and travel > 0):
        raise ParameterError(f"travel must be a finite length > 0 m, got {travel!r}")
    for m in methods:
        if m not in METHODS:
            raise ParameterError(f"method must be one of {', '.join(METHODS)}; got {m!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a whole number >= 0 (NumPy's seeds are), got "
                             f"{seed!r}")
    on_rollouts = objective.params.rollouts_decide
    # Every gap is measured against the global row: the certified search, or where the rollout
    # decides (friction, passivity control) the lattice search on rollouts, not certified.
    methods = ["global"] + [m for m in dict.fromkeys(methods) if m != "global"]
    b = named_bounds(bounds, objective) if isinstance(bounds, str) else as_bounds(bounds, _NAMES)
    if np.any(b.lower < 0):
        raise ParameterError("stiffness and damping bounds must be >= 0")
    if np.any(b.upper > MAX_GAIN):
        raise ParameterError(f"stiffness and damping bounds must be <= {MAX_GAIN:g} (N/m, N s/m: "
                             f"hapticsim.loop.params.MAX_GAIN), got upper bounds "
                             f"{b.upper[0]:g}, {b.upper[1]:g}")
    floor = objective.constraints.min_stiffness
    search = b
    if floor > b.lower[0]:
        # The stiffness floor is a bound of the box: every method then searches only pairs
        # that meet it, and the corner encoding reaches the floor itself from both sides.
        search = (as_bounds([(floor, b.upper[0]), (b.lower[1], b.upper[1])], _NAMES)
                  if floor < b.upper[0] else None)
    iterations = {**DEFAULT_ITERATIONS, **(iterations or {})}
    state = resume or {"rows": [], "next": 0, "optimizer": None}
    rows, interrupted = list(state["rows"]), False
    first_global = None
    for i, method in enumerate(methods):
        if i < state["next"] or search is None:
            continue
        save = (None if checkpoint is None else
                (lambda opt, i=i: checkpoint({"rows": rows, "next": i, "optimizer": opt})))
        res = run_method(method, objective, search, variant=variant,
                         rng=np.random.default_rng([seed, _STREAM.get(method, 0)]),
                         population=population, iterations=iterations, budget=budget,
                         evaluator=evaluator, progress=progress, checkpoint=save,
                         optimizer=state["optimizer"] if i == state["next"] else None)
        if method == "global":
            first_global = res
        if res.x is not None and np.all(np.isfinite(res.x)):
            rows.append(assess_pair(objective, method, res.x, nfev=res.nfev, result=res))
        if res.message == "interrupted":  # its last checkpoint stays, to resume it from there
            interrupted = True
            break
        if checkpoint is not None:
            checkpoint({"rows": rows, "next": i + 1, "optimizer": None})
    # (the stiffness objective's own global row is already that wall when robust, or on rollouts)
    if walls and not interrupted and not (objective.metric == "stiffness" and (
            objective.robust == "worst" or on_rollouts)):
        rows += _stiffest_robust(objective, search, evaluator) if search is not None else []
    if baselines and not interrupted:
        for name, row in TABLE5.items():
            g = row.gains
            rows.append(assess_pair(objective, f"paper-{name}", [g.stiffness, g.damping]))
    if not interrupted and search is not None:
        rows = _reference_holds(objective, search, rows, evaluator, first=first_global)
    if search is None:
        why = (f"the stiffness floor {floor:.6g} N/m ({ADVICE['floor']}) is "
               f"above the box's largest stiffness {b.upper[0]:.6g} N/m"
               + (" (the wide box ends just above the largest stable stiffness)"
                  if bounds == "wide" else ""))
    elif not on_rollouts and not stable_region_exists(objective, search):
        cons = objective.constraints
        why = ("the box holds no exactly stable pair"
               + (f" that meets the constraints ({cons.describe()})" if cons.active else "")
               + " (root test on a grid over it"
               + (", at every Delta in [-1, 1]" if objective.robust != "none" else "")
               + f"): widen {ADVICE['box']}, or use {ADVICE['wide']}"
               + (", or relax the constraints" if cons.active else ""))
    else:
        why = ""
    model, device = objective.engine_options.get("model"), None
    if model:
        from hapticsim.plants.device import describe_device

        device = describe_device(model, objective.params)
    return Study(objective=objective, seed=seed, bounds=tuple(map(tuple, np.column_stack(
        [(search or b).lower, (search or b).upper]).tolist())), rows=_with_gaps(rows),
        stable_region_found=not why, interrupted=interrupted, variant=variant, why=why,
        travel=float(travel), device=device)


def _reference_holds(objective: Objective, box, rows: list, evaluator, first=None) -> list:
    """``rows`` with a global row that no other feasible row beats by more than its
    certificate's gap bound.

    Where another row is feasible and better than the global one (by more than the
    certificate's gap bound when it is certified, by anything otherwise), or feasible where the
    global search found no feasible pair (``first``: its result), the reference search goes on
    from that row's pair: a Nelder-Mead on the tuning engine from its genes, whose best point
    (that pair at worst) becomes the global row; its certificate then says so and is not
    certified. So every feasible row has a reference, and no gap is below minus the gap bound
    of a certified reference (a row within that bound may beat it by a little: a gap of
    -1e-4 under a bound of 0.2 %), nor negative against one that is not certified."""

    if objective.metric == "stiffness":
        return rows
    ref = next((r for r in rows if r.method == "global" and r.feasible), None)
    first = ref.result if ref is not None else first
    if first is None:           # resumed after a global search that found nothing feasible
        first = OptimizeResult(x=np.full(2, np.nan), fun=float("inf"), nfev=0, nit=0,
                               success=False, message="no feasible point", method="global")
    cert = first.extra.get("certificate", {})
    slack = float(cert.get("gap_bound") or 0.0) if cert.get("certified") else 0.0
    level = ref.objective * (1.0 - slack) if ref is not None else float("inf")
    rivals = [r for r in rows if r.method != "global" and r.feasible
              and np.isfinite(r.objective) and r.objective < level]
    if not rivals:
        return rows
    best = min(rivals, key=lambda r: r.objective)
    problem = make_problem(objective, box)
    start = problem.encoding.encode(np.array([[best.stiffness, best.damping]]))[0]
    f, genes, used = polish(problem, start, step=1e-3, budget=POLISH, evaluator=evaluator)
    x = problem.encoding.decode(np.asarray(genes)[None, :])[0] if f < best.objective else \
        np.array([best.stiffness, best.damping])
    beaten = (f"which beat its first answer ({best.objective:.6g} against {ref.objective:.6g})"
              if ref is not None else "where its first search found no feasible pair")
    note = (f"the reference search went on from {best.method}'s pair, {beaten}: a Nelder-Mead "
            f"of {used} evaluations on {objective.engine}")
    new_cert = {**cert, "certified": False, "continued_from": best.method, "note": note,
                "first_answer": None if ref is None else {
                    "stiffness": ref.stiffness, "damping": ref.damping,
                    "objective": ref.objective}}
    res = replace(first, x=np.asarray(x, dtype=float), nfev=first.nfev + used,
                  fun=float(min(f, best.objective)), success=True,
                  message=f"{first.message}; continued from {best.method}",
                  extra={**first.extra, "certificate": new_cert})
    row = assess_pair(objective, "global", x, nfev=res.nfev, result=res)
    if ref is None:      # one global row: the continued search's replaces an infeasible first
        return [row] + [r for r in rows if r.method != "global"]
    return [row if r is ref else r for r in rows]


#: Name of the study's stiffest-robust-wall row.
STIFFEST = "stiffest"


def _stiffest_robust(objective: Objective, box, evaluator) -> list:
    """The row of the stiffest wall in ``box`` stable for every Delta in [-1, 1] (and meeting
    the constraints), described with ``objective``. Where the rollout's regime is the verdict,
    the stiffest whose rollouts settle (or stay within the ripple bound) at the objective's own
    Delta values, on rollouts."""

    walls = replace(objective, metric="stiffness",
                    robust=objective.robust if objective.params.rollouts_decide else "worst")
    res = stiffest_wall(walls, box, evaluator=evaluator)
    if not res.success:
        return []
    row = assess_pair(objective, STIFFEST, res.x, nfev=res.nfev, result=res)
    if row.feasible and not row.confirmed and objective.params.rollouts_decide:
        row = _confirmed_below(objective, row)
    return [row]


#: Where the stiffest wall on rollouts fails its long-horizon confirmation: the step down in k
#: at the same damping, the most steps, and the bisection steps between the last failing and
#: the first confirmed stiffness.
_DOWN, _DOWN_STEPS, _BISECT = 0.95, 40, 6


def _confirmed_below(objective: Objective, row: Row) -> Row:
    """The stiffest confirmed wall at ``row``'s damping below ``row`` (which the long horizon or
    the exact engine does not confirm): steps of 5 % down in k, then a bisection between the
    last failing and the first confirmed stiffness (to about 1 %). ``row`` itself when none is
    found, its verdict saying why."""
    c = row.damping
    fail, good = row.stiffness, None
    k = row.stiffness
    for _ in range(_DOWN_STEPS):
        k *= _DOWN
        cand = assess_pair(objective, STIFFEST, [k, c], nfev=row.nfev, result=row.result)
        if cand.confirmed:
            good = cand
            break
        fail = k
    if good is None:
        return row
    for _ in range(_BISECT):
        mid = float(np.sqrt(good.stiffness * fail))
        cand = assess_pair(objective, STIFFEST, [mid, c], nfev=row.nfev, result=row.result)
        if cand.confirmed:
            good = cand
        else:
            fail = mid
    note = (f"the stiffest wall on the tuning horizon, k = {row.stiffness:.6g} N/m, is not "
            f"confirmed ({row.check.words()}); the stiffest confirmed at its damping is "
            f"{good.stiffness:.6g} N/m")
    res = row.result
    if res is not None:
        cert = {**res.extra.get("certificate", {}), "confirmation": note}
        res = replace(res, x=np.array([good.stiffness, c]), fun=1.0 / good.stiffness,
                      message=f"{res.message}; lowered to its long-horizon confirmation",
                      extra={**res.extra, "certificate": cert})
    return replace(good, result=res)
