"""The paper-reproduction report: every number computed by the project when it runs.

:func:`reproduce` evaluates the paper's Table 5 gains on the MuJoCo engine and on the paper's
transfer-function model (first-order Taylor delay), for case 1 (td = 0, Delta = 0) and case 2 (td =
10 ms, Delta = 1); tunes with the certified global search, GA, m-PSO, ZN, DE and CMA-ES on both
cases and robustly over Delta, GA and m-PSO in both variants (:mod:`hapticsim.tuning.tuner`);
traces the case-2 stability map; and runs the misprint experiments. It returns a JSON-ready dict
and the figures as PNG bytes; :func:`render_markdown` writes the report from that dict alone, so
the text cannot state a number the run did not produce.
"""

from __future__ import annotations

import datetime as _dt

import numpy as np

import hapticsim
from hapticsim import Params, compute_metrics, simulate, stability
from hapticsim.analysis.passivity import passive, passive_stiffness_limit
from hapticsim.analysis.stability import stable
from hapticsim.analysis.stability_map import (
    analytic_boundaries,
    compute_map,
    condition_errors,
    trace_boundary,
)
from hapticsim.loop.paper import (
    CASE1,
    CASE2,
    DEFAULT_ITERATIONS,
    TABLE3_STIFFNESS_BOUNDS,
    TABLE4,
    TABLE5,
)
from hapticsim.output.plotting import (
    plot_bars,
    plot_landscape,
    plot_responses,
    plot_stability_map,
)
from hapticsim.reports.paper_markdown import _label, render_markdown
from hapticsim.tuning.bounds import named_bounds, stable_region_exists, wide_bounds
from hapticsim.tuning.objective import Objective, stable_over_delta
from hapticsim.tuning.pareto import pareto_front
from hapticsim.tuning.study import run_study
from hapticsim.tuning.sweep import stiffest_robust
from hapticsim.tuning.tuner import run_method

__all__ = ["reproduce", "render_markdown", "CASES"]

CASES = {"case1": CASE1, "case2": CASE2}
_TF = {"delay_model": "taylor"}


def _evaluate(params: Params, k: float, c: float, duration: float) -> dict:
    g = [[k, c]]
    out = {"stability": stability(params, stiffness=k, damping=c).row()}
    for label, engine, opts in (("mujoco", "mujoco", {}), ("tf_taylor", "tf", _TF),
                                ("tf_lag", "tf", {"delay_model": "lag"})):
        traj = simulate(params, g, engine=engine, duration=duration, options=opts)
        m = compute_metrics(traj).row(0)
        out[label] = {"settling_time": m["settling_time"], "overshoot": m["overshoot"],
                      "itae": m["itae"], "diverged_at": traj.diverged_at(0)}
    out["stable_all_delta"] = bool(stable_over_delta(params, np.array(g))[0])
    return out


def _table5(duration: float) -> dict:
    return {case: {name: {"K": row.gains.damping, "B": row.gains.stiffness,
                          "paper_settling_time": row.settling_time,
                          "paper_overshoot": row.overshoot,
                          **_evaluate(p, row.gains.stiffness, row.gains.damping, duration)}
                   for name, row in TABLE5.items()}
            for case, p in CASES.items()}


#: The methods of the report's tuning section, per variant (global and zn have one).
TUNED = {"improved": ["global", "ga", "mpso", "zn", "de", "cmaes"], "paper": ["ga", "mpso"]}


def _study_rows(objective, methods, variant, seed, population, iterations, budget, progress):
    study = run_study(objective, methods, seed=seed, variant=variant, population=population,
                      iterations=iterations, budget=budget, progress=progress, baselines=False)
    rows = [r.to_dict() for r in study.rows
            if variant == "improved" or r.method != "global"]
    for r in rows:
        r["variant"] = variant if r["method"] in ("ga", "mpso", "de", "cmaes") else "-"
    rec = study.recommended
    return rows, study, (None if rec is None else {"method": rec.method,
                                                   "stiffness": rec.stiffness,
                                                   "damping": rec.damping,
                                                   "objective": rec.objective})


def _tuned(engine, seed, population, iterations, budget, duration, progress) -> dict:
    """Every case tuned in both variants; gaps against the improved study's global row."""
    out = {}
    cases = {"case1": Objective(CASE1, engine=engine, duration=duration),
             "case2": Objective(CASE2, engine=engine, duration=duration),
             "case2_robust_worst": Objective(CASE2, engine=engine, duration=duration,
                                             robust="worst")}
    for case, obj in cases.items():
        methods = dict(TUNED)
        if case == "case2_robust_worst":
            methods = {"improved": ["global", "mpso"], "paper": ["mpso"]}
        rows, study, rec = _study_rows(obj, methods["improved"], "improved", seed, population,
                                       iterations, budget, progress)
        paper, _, _ = _study_rows(obj, methods["paper"], "paper", seed, population, iterations,
                                  budget, progress)
        ref = study.reference
        for r in paper:       # the paper variant's gaps against the same global row
            r["gap"] = None if ref is None else r["objective"] / ref.objective - 1.0
        out[case] = {"rows": rows + paper, "recommended": rec,
                     "bounds": {"stiffness": study.bounds[0], "damping": study.bounds[1]}}
    return out


def _misprints(seed, population, iterations, duration) -> dict:
    """What the printed forms of eqs. (2), (9) and (13) would change, on the exact model
    (m-PSO as printed otherwise: the paper variant, in the wide box)."""
    obj = Objective(CASE2, engine="discrete", duration=duration)
    box = named_bounds("wide", obj)
    n_it = {**DEFAULT_ITERATIONS, **(iterations or {})}["mpso"]
    runs = {}
    for label, kw in (("corrected", {}), ("printed_inertia", {"inertia": "printed"}),
                      ("printed_initial_positions", {"initial": "printed"})):
        res = run_method("mpso", obj, box, variant="paper", rng=np.random.default_rng([seed, 2]),
                         population=population, iterations={"mpso": n_it}, options=kw)
        runs[label] = {"stiffness": float(res.x[0]), "damping": float(res.x[1]),
                       "itae": float(obj.scores(res.x[None, :])[0]),
                       "exact_stable": stability(CASE2, stiffness=res.x[0],
                                                 damping=res.x[1]).row()["exact_stable"]}
    swapped = {}
    for name, row in TABLE5.items():  # read K as stiffness and B as damping instead
        k, c = row.gains.damping, row.gains.stiffness
        swapped[name] = {case: stability(p, stiffness=k, damping=c).row()["exact_stable"]
                         for case, p in CASES.items()}
    return {"mpso_case2_discrete": runs, "swapped_K_B_exact_stable": swapped,
            "table3_box_has_stable_pair": {
                case: stable_region_exists(Objective(p), named_bounds("table3", Objective(p)))
                for case, p in CASES.items()},
            "mpso_gains_inside_table3_box": bool(3.0 <= TABLE5["mpso"].gains.damping <= 8.0
                                                 and TABLE3_STIFFNESS_BOUNDS[0]
                                                 <= TABLE5["mpso"].gains.stiffness
                                                 <= TABLE3_STIFFNESS_BOUNDS[1])}


def _figures(table5: dict, tuned: dict, duration: float, smap) -> dict:
    figs = {}

    def runs(params, pairs, engine="mujoco", options=None):
        return {lbl: simulate(params, [[k, c]], engine=engine, duration=duration, options=options)
                for lbl, k, c in pairs}

    zn = TABLE5["zn"].gains
    ga = TABLE5["ga"].gains
    figs["fig_zn_case1_case2.png"] = plot_responses(
        {f"{case} MuJoCo": simulate(p, [[zn.stiffness, zn.damping]], engine="mujoco",
                                    duration=duration) for case, p in CASES.items()},
        title="Paper's ZN gains (k = 1000 N/m, c = 12 N s/m): case 1 against case 2 (figs. 4-6)")
    figs["fig_ga_case2.png"] = plot_responses(
        {"MuJoCo": simulate(CASE2, [[ga.stiffness, ga.damping]], engine="mujoco",
                            duration=duration),
         "tf, Taylor delay": simulate(CASE2, [[ga.stiffness, ga.damping]], engine="tf",
                                      duration=duration, options=_TF)},
        title="Paper's GA gains (k = 810.3 N/m, c = 4.26 N s/m), case 2 (figs. 8-10)")
    paper = [(name, r.gains.stiffness, r.gains.damping) for name, r in TABLE5.items()]
    figs["fig_table5_case1_mujoco.png"] = plot_responses(
        runs(CASE1, paper), title="Table 5 gains on MuJoCo, case 1 (figs. 12-14, ideal system)")
    figs["fig_table5_case2_tf.png"] = plot_responses(
        runs(CASE2, paper, engine="tf", options=_TF),
        title="Table 5 gains on the tf model with Taylor delay, case 2 (figs. 12-14)")
    own = [(_label(r), r["stiffness"], r["damping"]) for r in tuned["case2"]["rows"]]
    figs["fig_tuned_case2_mujoco.png"] = plot_responses(
        runs(CASE2, own), title="The project's tuned gains on MuJoCo, case 2")
    c1 = [(name, table5["case1"][name]["mujoco"]) for name in TABLE5]
    figs["fig_bars_case1.png"] = plot_bars(
        [f"{n} paper" for n in TABLE5] + [f"{n} MuJoCo" for n, _ in c1],
        [r.settling_time for r in TABLE5.values()] + [m["settling_time"] for _, m in c1],
        [r.overshoot for r in TABLE5.values()] + [m["overshoot"] for _, m in c1],
        horizon=duration)
    figs["fig_landscape_case1.png"] = _landscape(CASE1, tuned["case1"], duration)
    figs["fig_stability_map_case2.png"] = stability_map_figure(tuned, smap)
    return figs


def stability_map_figure(tuned: dict, smap) -> bytes:
    """The case-2 map (``fig_stability_map_case2.png``): the spectral radius, the exact and
    analytic boundaries, the rollouts and every gain pair: the Table 5 pairs as printed, the
    tuned rows of ``tuned`` (the report's ``tuned`` block) and the robust ones."""
    b = smap.boundaries[0]
    c_line = np.linspace(*smap.damping_range, 200)
    an = analytic_boundaries(CASE2, c_line)

    def name(r):
        # "paper" names both the printed Table 5 pairs and the tuner runs with the paper's
        # settings: the labels tell them apart.
        return r["method"] + (" (paper's settings)" if r.get("variant") == "paper" else "")

    pts = ([(f"Table 5 {n}", r.gains.stiffness, r.gains.damping) for n, r in TABLE5.items()]
           + [(name(r), r["stiffness"], r["damping"]) for r in tuned["case2"]["rows"]]
           + [(f"robust {name(r)}", r["stiffness"], r["damping"])
              for r in tuned["case2_robust_worst"]["rows"]])
    return plot_stability_map(
        [("td = 10 ms, Delta = 1", b.damping, b.stiffness)], field=smap.field,
        analytic={n: (c_line, an[n]) for n in an}, empirical=smap.empirical, points=pts,
        xlim=smap.stiffness_range, ylim=smap.damping_range, log=True,
        title="Case 2: spectral radius, exact and analytic boundaries, every gain pair")


def _landscape(params: Params, block: dict, duration: float, n: int = 160) -> bytes:
    """ITAE over the case's box on the exact engine, with where every tuned row ended."""
    k_hi, c_hi = block["bounds"]["stiffness"][1], block["bounds"]["damping"][1]
    K, C = np.meshgrid(np.geomspace(k_hi * 1e-4, k_hi, n), np.linspace(c_hi / n, c_hi, n))
    gains = np.column_stack([K.ravel(), C.ravel()])
    ok = stable(params, K.ravel(), C.ravel())
    f = np.full(gains.shape[0], np.inf)
    f[ok] = Objective(params, engine="discrete", duration=duration,
                      stability_penalty=False).scores(gains[ok])
    marks = {"global": "*", "improved": "o", "paper": "s", "-": "^"}
    pts = [(_label(r), r["stiffness"], r["damping"], marks.get(r["variant"], "o"))
           for r in block["rows"] if r["method"] in ("global", "ga", "mpso")]
    pts = [(lbl, k, c, "*" if lbl == "global" else m) for lbl, k, c, m in pts]
    return plot_landscape(K, C, f.reshape(K.shape), points=pts,
                          line=("k/c = b_D/m_D (the coupling's zero on the device's pole)",
                                params.effective_damping / params.effective_mass),
                          title="Case 1: ITAE over the wide box, and where each method ended")


def _walls(engine: str, duration: float) -> tuple[dict, bytes]:
    """What a wall designer gets for the Table 1 device: the stiffest walls stable (and
    passive) for every Delta at the paper's delay and at 1 ms and 0, and case 2's Pareto front."""
    from hapticsim.output.plotting import plot_pareto


    out = {"stiffest": {}}
    for td in (0.01, 0.001, 0.0):
        p = CASE2.with_(delay=td)
        nominal = trace_boundary(p, rtol=1e-7)
        k, c = stiffest_robust(p)
        kp, cp = stiffest_robust(p, passive=True)
        out["stiffest"][f"{td * 1e3:g} ms"] = {
            "nominal": nominal.max_stable_stiffness, "nominal_damping": nominal.damping_at_max,
            "robust": k, "robust_damping": c,
            "robust_passive": kp if kp else None, "robust_passive_damping": cp,
            "passive_limit_at_c0": float(passive_stiffness_limit(p, 0.0, robust=True)),
            "robust_is_passive": bool(passive(p, k, c, robust=True)) if c is not None
            else None}
    o = Objective(CASE2, engine=engine, duration=duration)
    front = pareto_front(o, wide_bounds(o), points=12)
    out["pareto"] = {"stiffness": front.stiffness.tolist(), "damping": front.damping.tolist(),
                     "itae": front.metric.tolist(),
                     "spectral_radius": front.spectral_radius.tolist(),
                     "passive": front.passive.tolist()}
    marks = {}
    for name, row in TABLE5.items():
        g = row.gains
        itae = float(o(np.array([[g.stiffness, g.damping]]))[0])
        marks[f"Table 5 {name}"] = (g.stiffness, itae, bool(
            stable_over_delta(CASE2, np.array([[g.stiffness, g.damping]]),
                              (CASE2.uncertainty,))[0]))
    marks["ITAE optimum"] = (float(front.stiffness[0]), float(front.metric[0]), True)
    marks["stiffest stable wall"] = (float(front.stiffness[-1]), float(front.metric[-1]), True)
    png = plot_pareto(front, marks=marks,
                      title=f"Case 2 ({engine}): stiffness against ITAE, every point exactly "
                            f"stable")
    return out, png


def reproduce(*, engine: str = "mujoco", seed: int = 0, population: int = TABLE4["population"],
              iterations: dict | None = None, budget: int | None = None,
              duration: float = 0.3, empirical_points: int = 9, samples: int = 3000,
              progress=None) -> tuple[dict, dict]:
    """Run the whole reproduction; returns (data, figures) with figures as {name: PNG bytes}."""
    table5 = _table5(duration)
    tuned = _tuned(engine, seed, population, iterations, budget, duration, progress)
    maps = {}
    for case, p in CASES.items():
        smap = compute_map([p], empirical_points=empirical_points if case == "case2" else 0,
                           samples=samples, log=True,
                           include=[(r.gains.stiffness, r.gains.damping)
                                    for r in TABLE5.values()])
        b = smap.boundaries[0]
        maps[case] = {"max_stable_stiffness": b.max_stable_stiffness,
                      "damping_at_max": b.damping_at_max, "condition_errors": condition_errors(b),
                      "empirical_agreement": (None if smap.empirical_agreement is None else
                                              {k: v for k, v in smap.empirical_agreement.items()
                                               if k != "points"})}
        if case == "case2":
            case2_map = smap
    import mujoco   # here, for its version: importing this module loads no MuJoCo

    data = {
        "generated": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": {"hapticsim": hapticsim.__version__, "mujoco": mujoco.__version__},
        "settings": {"engine": engine, "seed": seed, "population": population,
                     "iterations": {**DEFAULT_ITERATIONS, **(iterations or {})},
                     "budget": budget or population * {**DEFAULT_ITERATIONS,
                                                       **(iterations or {})}["mpso"],
                     "duration": duration, "empirical_points": empirical_points,
                     "samples": samples},
        "table5": table5, "tuned": tuned, "maps": maps,
        "misprints": _misprints(seed, population, iterations, duration),
    }
    data["walls"], pareto_png = _walls(engine, duration)
    figures = _figures(table5, tuned, duration, case2_map)
    figures["fig_pareto_case2.png"] = pareto_png
    return data, figures
