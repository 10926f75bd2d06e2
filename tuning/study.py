"""The paper's study: tune (k, c) with several methods on one engine and cross-check every result.

:func:`run_study` runs the requested methods in order on one
:class:`~hapticsim.tuning.objective.Objective` (the certified ``global`` search first: it is every
other row's reference), adds the paper's Table 5 gains as fixed baseline rows, and describes every
gain pair the same way: its objective on the tuning engine and its gap to the global optimum, its
stability (exact, eqs. 5-6, passivity, and for every Delta in [-1, 1]) in numbers and in words, and
its ITAE on the other two engines. :attr:`Study.recommended` is the best exactly stable pair of all
rows (stable for every Delta in [-1, 1] when the objective is robust) that comes to rest over the
confirmation horizon, or None when no row is; :meth:`Study.boundary` is the stability boundary at
its damping and :meth:`Study.warnings` what makes it unfit to use (a penetration beyond the
device's travel). A
Ctrl-C ends the running method with its best point so far and skips the rest;
:attr:`Study.interrupted` says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from hapticsim.tuning.bounds import BOX_NAMES, named_bounds, stable_region_exists
from hapticsim.tuning.confirm import Check, check
from hapticsim.tuning.global_search import polish
from hapticsim.tuning.objective import Objective, no_wall_score, stable_over_delta
from hapticsim.tuning.problem import stable_enough
from hapticsim.tuning.result import OptimizeResult, as_bounds
from hapticsim.tuning.rollout_search import POLISH
from hapticsim.tuning.stiffest import stiffest_wall
from hapticsim.tuning.tuner import METHODS, VARIANTS, make_problem, run_method

from hapticsim import ENGINES, compute_metrics, simulate, stability
from hapticsim.analysis.regime import STABLE, classify
from hapticsim.analysis.stability import stable_over_uncertainty
from hapticsim.analysis.stability_map import top_of_feasible
from hapticsim.loop.paper import DEFAULT_ITERATIONS, TABLE4, TABLE5
from hapticsim.loop.params import MAX_GAIN, ParameterError
from hapticsim.output.io import json_ready
from hapticsim.output.scenario import Scenario

__all__ = ["METHODS", "DEFAULT_METHODS", "BOX_NAMES", "VARIANTS", "Study", "Row", "run_study",
           "rollout_note", "assess_pair", "verdict", "ADVICE", "DEFAULT_TRAVEL", "boundary_at",
           "radius_words"]

#: What ``tune.py`` runs when no method is named: the paper's study and its reference.
DEFAULT_METHODS = ("global", "ga", "mpso", "zn")
_STREAM = {"ga": 1, "mpso": 2, "de": 3, "cmaes": 4}   # one rng stream per method and seed
_NAMES = ("stiffness bounds", "damping bounds")
#: The settings a verdict may advise changing, named as :func:`run_study`'s, the objective's and
#: the constraints' keywords; a front end that names them otherwise (the command line: its
#: flags) puts its own words for each phrase.
ADVICE = {
    "robust": "robust='worst'",
    "box": "the box (bounds=)",
    "budget": "population= and iterations=",
    "floor": "Constraints.min_stiffness",
    "wide": "bounds='wide'",
    "penetration": "a steady penetration bound (Constraints.from_penetration)",
    "peak": "a peak penetration bound (Constraints.max_peak_penetration)",
    "stiffness": "the stiffness objective (metric='stiffness')",
}

#: The device's travel a recommended wall's penetration is checked against by default, m: of the
#: order of a desktop device's range along one axis (docs/walls.md, "Penetration and travel").
DEFAULT_TRAVEL = 0.1


def verdict(exact_stable: bool, stable_all_delta: bool, robust: bool) -> str:
    """The stability verdict of a pair, in words."""
    if not exact_stable:
        return "UNSTABLE"
    if robust and not stable_all_delta:
        return "UNSTABLE for some Delta"
    return "stable"


@dataclass(frozen=True)
class Row:
    """One gain pair of the study and what the project computes of it.

    ``objective`` is the objective on the tuning engine (no penalty); ``gap`` is
    ``objective / reference - 1`` against the global row (None without one); ``feasible`` is
    True when the pair is exactly stable at every Delta the objective must hold and meets the
    objective's constraints (``violated`` names those it breaks); ``penetration`` is the steady
    penetration F_h / k, m; ``peak_penetration`` the transient one, max (x - x_w) over the
    rollout, m (the largest over the scored Delta values; a diverged run's is held at the
    position bound, and ``metrics["diverged"]`` says so); ``ripple`` the held force's peak to
    peak over the last quarter of the rollout, N (the largest over the scored Delta values; inf
    once diverged); ``check`` the exact engine's and the long horizon's word on it
    (:func:`hapticsim.tuning.confirm.check`); ``runs`` the rollouts it was scored with.
    """

    method: str
    stiffness: float
    damping: float
    objective: float
    nfev: int
    metrics: dict
    stability: dict
    stable_all_delta: bool
    cross_check: dict
    feasible: bool = False
    verdict: str = ""
    gap: float | None = None
    result: OptimizeResult | None = None
    penetration: float = float("inf")
    violated: tuple = ()
    regime: dict = field(default_factory=dict)
    ripple: float = float("nan")
    check: Check | None = None
    peak_penetration: float = float("nan")
    #: The rollouts the row was scored with at the tuning horizon and the scenario's own Delta,
    #: engine -> Trajectory (the tuning engine's and the cross-checks'); empty for a row read
    #: back from a checkpoint, which keeps only what results.json holds.
    runs: dict = field(default_factory=dict, compare=False, repr=False,
                       metadata={"checkpoint": False})

    @property
    def at_rest(self) -> bool:
        """The wall comes to rest: every run over the confirmation horizon (``settles`` or
        ``steady-error``; under a ripple bound, a limit cycle within it), or without one the
        rollout on the tuning horizon. A wall that limit-cycles, diverges or is undecided there
        is never recommended, whatever the root test says."""
        if self.check is not None:
            return self.check.at_rest
        return self.regime.get("regime") in (None,) + STABLE

    @property
    def confirmed(self) -> bool:
        """Feasible, at rest (:attr:`at_rest`), confirmed over the long horizon, and agreed on
        by the engines (:mod:`hapticsim.tuning.confirm`)."""
        return self.feasible and self.at_rest and (self.check is None or self.check.confirmed)

    def unconfirmed_words(self) -> str:
        """Why a feasible row is not confirmed, in words ('' when it is)."""
        if self.check is not None:
            return self.check.words()
        return "" if self.at_rest else f"its rollout is {_regime_words(self.regime)}"

    def to_dict(self) -> dict:
        out = {"method": self.method, "stiffness": self.stiffness, "damping": self.damping,
               "paper_K": self.damping, "paper_B": self.stiffness,
               "objective": self.objective, "gap": self.gap, "verdict": self.verdict,
               "penetration": self.penetration, "peak_penetration": self.peak_penetration,
               "ripple": self.ripple,
               "violated": list(self.violated),
               "feasible": self.feasible, "nfev": self.nfev, "metrics": self.metrics,
               "stability": self.stability, "stable_all_delta": self.stable_all_delta,
               "cross_check": self.cross_check, **self.regime}
        if self.check is not None:
            out.update(self.check.to_dict())
            out["confirmed"] = self.confirmed
        if self.result is not None:
            out.update(nit=self.result.nit, success=self.result.success,
                       message=self.result.message, method_objective=self.result.fun,
                       **self.result.extra)
        return json_ready(out)


@dataclass(frozen=True)
class Study:
    objective: Objective
    seed: int
    bounds: tuple
    rows: list = field(default_factory=list)
    stable_region_found: bool = True
    interrupted: bool = False
    variant: str = "improved"
    why: str = ""
    travel: float = DEFAULT_TRAVEL
    #: The device block where the objective simulates a device model
    #: (:func:`hapticsim.plants.device.describe_device`), else None.
    device: dict | None = None

    @property
    def reference(self) -> Row | None:
        """The global row, every gap's reference (None if it was not run or found nothing)."""
        for r in self.rows:
            if r.method == "global" and r.feasible:
                return r
        return None

    @property
    def recommended(self) -> Row | None:
        """The best confirmed row (lowest objective): feasible, agreed on by the engines and
        confirmed over the long horizon (:attr:`Row.confirmed`); None when no row is."""
        ok = [r for r in self.rows if r.confirmed and np.isfinite(r.objective)]
        return min(ok, key=lambda r: r.objective) if ok else None

    @property
    def unconfirmed(self) -> list:
        """Feasible rows that do not come to rest, or that the exact engine or the long horizon
        does not confirm."""
        return [r for r in self.rows if r.feasible and not r.confirmed]

    def boundary(self) -> dict | None:
        """The stability boundary at the recommended damping: ``{"stiffness", "damping",
        "gain_margin"}`` (N/m, N s/m, and the boundary's stiffness over the recommended one),
        the largest exactly stable k there at every Delta the objective holds (the Z-width's
        edge: a limit, never a wall to render); None without a recommendation or where the
        rollout decides (the root test sees only the loop's linear part)."""
        r = self.recommended
        if r is None or self.objective.params.rollouts_decide:
            return None
        k = boundary_at(self.objective, r.damping)
        return {"stiffness": k, "damping": r.damping,
                "gain_margin": float(k / r.stiffness) if r.stiffness > 0 else float("inf")}

    def warnings(self) -> list:
        """What makes the recommended wall unfit to use, as dicts with ``kind`` and ``words``
        (empty when nothing does): ``{"kind": "penetration", "steady", "peak", "travel"}`` (m)
        where its steady penetration F_h / k or its peak penetration exceeds the device's
        :attr:`travel`."""
        r = self.recommended
        if r is None:
            return []
        steady, peak = r.penetration, r.peak_penetration
        over = [name for name, x in (("steady", steady), ("peak", peak))
                if (np.isfinite(x) and x > self.travel) or x == float("inf")]
        if not over:
            return []
        fh = abs(self.objective.params.force)
        o = self.objective
        advice = (f"the stiffest wall this loop keeps stable with a gain margin of {o.margin:g}; "
                  "a shorter period or delay, or more device damping, reach a stiffer one"
                  if o.metric == "stiffness" else
                  f"{ADVICE['penetration']}, {ADVICE['peak']} or {ADVICE['stiffness']} designs a "
                  "wall within it")
        words = (f"a {fh:g} N push sits {_length(steady)} inside the wall (peak "
                 f"{_length(peak)}), beyond the device's travel of {_length(self.travel)}: the "
                 f"hand goes through it, a wall of no use; {advice}")
        return [{"kind": "penetration", "steady": steady, "peak": peak, "travel": self.travel,
                 "exceeded": over, "words": words}]

    def verdict(self, *, advice: dict | None = None) -> str:
        """The study's verdict in one line: the recommended pair, its stability, objective and
        gap, and whether the global optimum was certified; or that no stable pair was found, and
        why (``advice``: as :meth:`results`)."""
        text = self._verdict()
        for key, words in ADVICE.items():
            if advice is not None and key in advice:
                text = text.replace(words, advice[key])
        return text

    def _verdict(self) -> str:
        r = self.recommended
        o = self.objective
        if r is not None and o.params.rollouts_decide:
            none = no_wall_score(o.params, o.metric, o.duration)
            score = ("the stiffest wall found" if o.metric == "stiffness" else
                     f"{o.metric.upper()} {r.objective:.6g} against {none:.6g} with no wall")
            return (f"recommended: k = {r.stiffness:.6g} N/m, c = {r.damping:.6g} N s/m "
                    f"({r.method}): {r.verdict} on {o.engine} with {o.params.rollout_reason} "
                    f"({rollout_note(o.params)}); {_confirmed_words(r)}; {score}; "
                    f"{_penetration_words(r)}" + self._warning_words())
        if r is None and self.unconfirmed:
            bad = "; ".join(f"{u.method}: {u.unconfirmed_words()}" for u in self.unconfirmed)
            return (f"no pair recommended: every feasible row fails its confirmation: it does "
                    f"not come to rest, or the exact engine or the long horizon does not "
                    f"confirm it ({bad})")
        if r is None and o.params.rollouts_decide and not self.why:
            cons = o.constraints
            goal = ("comes to rest or stays within the ripple bound"
                    if cons.max_ripple is not None else "comes to rest (settles or holds a "
                    "steady error)")
            return (f"no pair found that {goal} on {o.engine} with "
                    f"{o.params.rollout_reason} (every row's rollout keeps oscillating or "
                    "diverges" + (f", or breaks the constraints ({cons.describe()})"
                                  if cons.active else "")
                    + f"; widen {ADVICE['box']}, or raise {ADVICE['budget']}"
                    + (", or relax the constraints" if cons.active else "")
                    + ")")
        if r is None:
            why = self.why or "the box holds feasible pairs, but no method ended on one"
            return (f"no {'feasible' if o.constraints.active else 'stable'} pair found: "
                    f"{why}")
        st = r.stability
        held = ("stable for every Delta in [-1, 1]" if r.stable_all_delta else
                f"not stable for every Delta in [-1, 1] ({ADVICE['robust']} tunes for that)")
        cert = ""
        ref = self.reference
        if ref is not None and ref.result is not None and "certificate" in ref.result.extra:
            c = ref.result.extra["certificate"]
            cert = (f"; global optimum certified within {100 * c['gap_bound']:.2g}%"
                    if c["certified"] else "; global optimum not certified")
        if o.metric == "stiffness":
            score = "the stiffest wall found" + (f" with a gain margin of {o.margin:g}"
                                                 if o.margin > 1 else " (no gain margin)")
        else:
            none = no_wall_score(o.params, o.metric, o.duration)
            useless = "" if r.objective < none else " (no better than no wall at all)"
            score = (f"{o.metric.upper()} {r.objective:.6g} against {none:.6g} with no wall"
                     f"{useless}")
        cons = (f"; meets {o.constraints.describe()}" if o.constraints.active else "")
        agreed = f"; {_confirmed_words(r)}" if r.check is not None and r.check.long else ""
        edge = self.boundary()
        ratio = edge["gain_margin"]
        edge_words = (f"; the boundary (the Z-width's edge, never a wall to render) at c = "
                      f"{edge['damping']:.6g} N s/m is k = {edge['stiffness']:.6g} N/m, "
                      f"{ratio:.4g} x the recommended" if np.isfinite(edge["stiffness"]) else "")
        return (f"recommended: k = {r.stiffness:.6g} N/m, c = {r.damping:.6g} N s/m "
                f"({r.method}): exactly stable (spectral radius "
                f"{radius_words(st['spectral_radius'])}), {held}, "
                f"{'passive' if st['passive'] else 'not passive'}{cons}{agreed}; {score}"
                + ("" if r.gap is None else f", gap {100 * r.gap:+.2f}%") + cert
                + f"; {_penetration_words(r)}{edge_words}" + self._warning_words())

    def _warning_words(self) -> str:
        """The recommendation's warnings, to append to its line ('' without any)."""
        return "".join(f"; WARNING: {w['words']}" for w in self.warnings())

    def rollouts(self) -> dict:
        """Each row's rollout on the tuning engine at the tuning horizon, method -> Trajectory:
        the one it was scored with (:attr:`Row.runs`), simulated here only for a row that has
        none (read back from a checkpoint)."""
        o = self.objective
        return {r.method: r.runs.get(o.engine) or simulate(
                    o.params, [[r.stiffness, r.damping]], engine=o.engine, duration=o.duration,
                    **o.engine_options) for r in self.rows}

    def results(self, *, advice: dict | None = None) -> dict:
        """The study as results.json holds it (docs/outputs.md), JSON-ready.

        Parameters
        ----------
        advice : dict, optional
            A front end's words for each setting of :data:`ADVICE` the verdict may advise
            changing (the command line: its flags); the library's words by default.
        """
        o, params = self.objective, self.objective.params
        rec, ref = self.recommended, self.reference
        doc = {
            "params": params.to_dict(),
            "scenario": Scenario.of(params, engine=o.engine, duration=o.duration,
                                    engine_options={k: v for k, v in o.engine_options.items()
                                                    if k != "model"},
                                    model=o.engine_options.get("model")).to_dict(),
            "seed": self.seed, "engine": o.engine,
            "objective": o.metric, "robust": o.robust,
            "duration": o.duration, "variant": self.variant,
            "bounds": {"stiffness": self.bounds[0], "damping": self.bounds[1]},
            "stable_region_found": self.stable_region_found, "interrupted": self.interrupted,
            "reference": None if ref is None else {"method": ref.method,
                                                   "objective": ref.objective},
            "methods": [r.to_dict() for r in self.rows],
            "recommended": None if rec is None else {**rec.to_dict(),
                                                     "warnings": self.warnings()},
            "boundary": self.boundary(),
            "gain_margin": o.margin,
            "travel": self.travel,
            "verdict": self.verdict(advice=advice),
        }
        if params.rollouts_decide:
            doc["linear_checks"] = {"applies": False, "why": rollout_note(params)}
        if self.device is not None:
            doc["device"] = {**self.device, "note": (
                "the root test, eqs. (5)-(6), passivity, the global search's certificate and "
                "the discrete and tf cross-checks are of the linearisation along the wall "
                "normal; the MuJoCo rows simulate the device")}
        return json_ready(doc)


def _regime_words(regime: dict) -> str:
    """A row's regime dict in words (as :meth:`hapticsim.analysis.regime.Regimes.describe`)."""
    label = regime.get("regime", "?")
    if label == "limit-cycle" and regime.get("amplitude") is not None:
        f = regime.get("frequency")
        return (f"limit-cycle ({regime['amplitude'] * 1e3:.3g} mm"
                + (f" at {f:.3g} Hz)" if f is not None else ")"))
    if label == "undecided" and regime.get("regime_horizon") is not None:
        return f"undecided within {regime['regime_horizon']:.4g} s"
    return label


def _length(x: float) -> str:
    """A length in words, m (``inf`` spelt out for a wall of no stiffness)."""
    return "infinitely far" if x == float("inf") else f"{x:.3g} m"


def _penetration_words(r: Row) -> str:
    """The recommended wall's steady and peak penetration, in words."""
    peak = ("diverged" if r.metrics.get("diverged") else
            f"{r.peak_penetration:.4g} m" if np.isfinite(r.peak_penetration) else "n/a")
    steady = f"{r.penetration:.4g} m" if np.isfinite(r.penetration) else "inf"
    return f"penetration: steady F_h / k = {steady}, peak {peak}"


def radius_words(rho: float) -> str:
    """A spectral radius with the digits that tell it from 1 (``0.9999999988``, not ``1``)."""
    gap = abs(1.0 - float(rho))
    if gap == 0 or gap >= 1e-5 or not np.isfinite(gap):
        return f"{rho:.6g}"
    return f"{rho:.{int(np.ceil(-np.log10(gap))) + 2}f}"


def boundary_at(objective: Objective, damping: float, *, rtol: float = 1e-7) -> float:
    """The stability boundary's stiffness at ``damping``, N/m: the largest k exactly stable at
    every Delta the objective must hold (the Z-width's edge there; NaN where even a vanishing
    stiffness is unstable), by the stability map's scan and bisection to ``rtol``."""
    deltas = objective.check_deltas()
    scenarios = objective.check_scenarios()
    # Beyond eq. (6) at every Delta: surely unstable (as the stability map's scan starts).
    k_top = max(4.0 * (p.effective_damping + damping) / p.period + 10.0 for p in scenarios)

    def ok(k, c):
        return stable_over_uncertainty(objective.params, k, c, deltas)

    scan = 192 if objective.params.hardware else 48
    return float(top_of_feasible(ok, np.array([float(damping)]), 1e-6 * k_top, k_top,
                                 rtol=rtol, scan=scan)[0])


def _confirmed_words(r: Row) -> str:
    """How the recommended row was confirmed, in words."""
    c = r.check
    where = ", ".join(f"{c.long_words(e)} on {e}" for e in c.long)
    if c.engines is None:
        return f"over {c.horizon:g} s: {where}"
    diff = c.engines["relative_difference"]
    return (f"over {c.horizon:g} s: {where}; the exact engine agrees"
            + (f" (objective within {100 * abs(diff):.2g} %)" if diff is not None else ""))


def rollout_note(params) -> str:
    """Why the linear checks are not the verdict where rollouts decide (the tables and JSON say
    it), naming the loop's own elements that decide it."""
    return ("root test, eqs. (5)-(6), passivity and the tf cross-check not applicable: "
            f"{params.rollout_reason} makes the loop nonlinear, and they describe its linear "
            "part only; the verdict is the rollout's regime")


def assess_pair(objective: Objective, method: str, x, *, nfev=0, result=None) -> Row:
    """Simulate the gains ``x = (k, c)`` on every engine and over the long horizon, and score
    and check them: their objective, metrics, stability, regime and cross-engine ITAE, and the
    exact engine's and the long horizon's word on them (:func:`hapticsim.tuning.confirm.check`).

    Each rollout runs once: the tuning engine's at every scored Delta, the other engines' at
    the scenario's own, the long horizon's; the row keeps those at the tuning horizon
    (:attr:`Row.runs`). With Coulomb friction the verdict is the rollout's regime, the stability
    entries describe the linear part only (``stability["applies"]`` is False) and the tf
    cross-check is None. Where the exact engine or the long horizon disagrees, the verdict says
    how.
    """

    p = objective.params
    x = np.asarray(x, dtype=float)
    gains = x[None, :]
    traj = simulate(p, gains, duration=objective.duration, engine=objective.engine,
                    **objective.engine_options)
    # The tuning engine's rollout at every Delta the objective scores (the scenario's own one
    # is ``traj``): the objective, the peak and the engines' comparison read these.
    scored = [traj if s is p or s == p else
              simulate(s, gains, duration=objective.duration, engine=objective.engine,
                       **objective.engine_options) for s in objective.scenarios()]
    metrics = compute_metrics(traj).row(0)
    metrics["diverged_at"] = traj.diverged_at(0)
    regimes = classify(traj)
    cross, others = {}, {}
    for engine in ENGINES:
        if engine == objective.engine:
            continue
        if engine == "tf" and p.rollouts_decide:
            cross[engine] = None                    # the linear model has no friction
            continue
        others[engine] = simulate(p, gains, duration=objective.duration, engine=engine)
        cross[engine] = float(compute_metrics(others[engine]).itae[0])
    st = stability(p, gains).row(0)
    if p.rollouts_decide:
        st["applies"] = False
        st["note"] = rollout_note(p)
    all_delta = bool(stable_over_delta(p, gains)[0])
    resp = replace(objective, stability_penalty=False).responses(gains, runs=scored)
    peak = float(resp.peak_penetration[0])
    if not np.isfinite(peak):
        # The objective scores without rollouts (the stiffness objective): the peak is read off
        # the rollouts of its scenarios all the same.
        peak = float(replace(objective, metric="itae", stability_penalty=False)
                     .responses(gains, runs=scored).peak_penetration[0])
    broken = violated(objective, gains[0], resp)
    stable_ok = bool(stable_enough(objective, gains)[0]) and bool(resp.unsettled[0] == 0)
    word = (regimes.describe(0) if p.rollouts_decide else
            verdict(st["exact_stable"], all_delta, objective.robust != "none"))
    checked = check(objective, x, trajectory=traj,
                    exact_trajectory=None if objective.engine_options else others.get("discrete"),
                    exact_stable=None if p.rollouts_decide else bool(st["exact_stable"]),
                    runs=scored)
    feasible = stable_ok and not broken
    if checked.words(long=feasible):
        word += f"; {checked.words(long=feasible)}"
    return Row(method=method, stiffness=float(x[0]), damping=float(x[1]),
               objective=float(resp.score[0]), nfev=int(nfev), metrics=metrics,
               stability=st, stable_all_delta=all_delta, cross_check=cross,
               feasible=feasible, verdict=word,
               result=result, penetration=penetration(p, x[0]), violated=broken,
               regime=regimes.row(0), ripple=float(resp.ripple[0]), check=checked,
               peak_penetration=peak, runs={objective.engine: traj, **others})


def penetration(params, stiffness: float) -> float:
    """Steady penetration F_h / k of the wall, m (inf for k = 0)."""
    return float(abs(params.force) / stiffness) if stiffness > 0 else float("inf")


def violated(objective, x, response) -> tuple:
    """Names of the constraints the gains ``x`` break (``response``: the objective's
    :class:`~hapticsim.tuning.objective.Responses` of them, one pair)."""
    c = objective.constraints
    gains = np.asarray(x, dtype=float)[None, :]
    robust = objective.robust != "none"
    out = []
    if not stable_enough(objective, gains)[0] and stable_over_uncertainty(
            objective.params, gains[:, 0], gains[:, 1], objective.check_deltas())[0]:
        # Exactly stable, but not enough: within the spectral radius bound, or not at G k.
        at_k = replace(objective, gain_margin=1.0)
        if c.max_spectral_radius is not None and not stable_enough(at_k, gains)[0]:
            out.append("max_spectral_radius")
        if objective.margin > 1.0 and stable_enough(at_k, gains)[0]:
            out.append("gain_margin")
    if c.min_stiffness > 0 and gains[0, 0] < c.min_stiffness:
        out.append("min_stiffness")
    if c.passive and c.gain_violation(objective.params, gains, robust=robust)[0] > 0:
        out.append("passive")
    if c.overshoot_violation(response.overshoot[0]) > 0:
        out.append("max_overshoot")
    if c.settling_violation(response.settling[0]) > 0:
        out.append("max_settling")
    if c.ripple_violation(response.ripple[0]) > 0:
        out.append("max_ripple")
    if c.peak_penetration_violation(response.peak_penetration[0]) > 0:
        out.append("max_peak_penetration")
    return tuple(out)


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
