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
    TABLE3_DAMPING_BOUNDS,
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
from hapticsim.tuning.bounds import named_bounds, stable_region_exists, wide_bounds
from hapticsim.tuning.objective import Objective, stable_over_delta
from hapticsim.tuning.pareto import pareto_front
from hapticsim.tuning.study import run_study
from hapticsim.tuning.sweep import stiffest_robust
from hapticsim.tuning.tuner import run_method

__all__ = ["reproduce", "render_markdown", "CASES"]

CASES = {"case1": CASE1, "case2": CASE2}
_TF = {"delay_model": "taylor"}


def _agreement_words(ag: dict) -> str:
    """A map's rollouts against the root test, for the report's table."""
    rest = [f"{ag['disagree']} disagree"] if ag["disagree"] else []
    rest += [f"{ag['undecided']} undecided"] if ag["undecided"] else []
    return f"{ag['agree']} of {ag['total']}" + (f" ({', '.join(rest)})" if rest else "")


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


def _label(r: dict) -> str:
    """A tuned row's name: the method, and "(paper)" for the paper variant."""
    return r["method"] + (" (paper)" if r.get("variant") == "paper" else "")


def _ts(v):
    return "never" if v is None else f"{v:.3f}"


def _yn(v):
    return "yes" if v else "no"


def render_markdown(data: dict, *, figures_dir: str = "figures") -> str:
    """The report as Markdown, from the data of :func:`reproduce` only."""
    s = data["settings"]
    t5, tuned, maps, mis = data["table5"], data["tuned"], data["maps"], data["misprints"]
    L = []
    a = L.append
    a("# Reproducing *Optimal interface controller design for haptic system*")
    a("")
    a(f"Generated by `scripts/report.py` on {data['generated']} (hapticsim "
      f"{data['versions']['hapticsim']}, MuJoCo {data['versions']['mujoco']}). Every number "
      f"below was computed by that run; the paper's own values are quoted from Table 5 and "
      f"marked *paper*. Tuning engine: {s['engine']}, seed {s['seed']}, population "
      f"{s['population']}, m-PSO {s['iterations']['mpso']} iterations, GA up to "
      f"{s['iterations']['ga']} generations, DE and CMA-ES {s['budget']} evaluations; horizon "
      f"{s['duration']} s; F_h = 5 N step.")
    a("")
    a("Gains are named as in [docs/loop.md](../docs/loop.md): stiffness k (N/m) is the paper's "
      "B, damping c (N s/m) is "
      "its K. Case 1 is the ideal device (td = 0, Delta = 0), case 2 the paper's study case "
      "(td = 10 ms, Delta = 1, so m_D = 0.015 kg and b_D = 0.033 N s/m).")
    a("")
    a("## 1. Table 5, recomputed")
    a("")
    for case in ("case1", "case2"):
        a(f"### {case.replace('case', 'Case ')}")
        a("")
        a("| method | K = c | B = k | t_s paper | M_p paper % | t_s MuJoCo | M_p MuJoCo % "
          "| t_s tf Taylor | M_p tf Taylor % | exact stable (rho) | eq. (5) | eq. (6) | passive "
          "| stable all Delta |")
        a("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for name, r in t5[case].items():
            st, mj, tf = r["stability"], r["mujoco"], r["tf_taylor"]
            a(f"| {name} | {r['K']:g} | {r['B']:g} | {r['paper_settling_time']:.3f} | "
              f"{r['paper_overshoot']:g} | {_ts(mj['settling_time'])} | {mj['overshoot']:.3g} | "
              f"{_ts(tf['settling_time'])} | {tf['overshoot']:.3g} | "
              f"{_yn(st['exact_stable'])} ({st['spectral_radius']:.4f}) | "
              f"{_yn(st['condition5'])} | {_yn(st['condition6'])} | {_yn(st['passive'])} | "
              f"{_yn(r['stable_all_delta'])} |")
        a("")
        div = [f"{n} at {r['mujoco']['diverged_at'] * 1e3:.0f} ms" for n, r in t5[case].items()
               if r["mujoco"]["diverged_at"] is not None]
        if div:
            a(f"On MuJoCo the force diverged (|F_f| > 1000 F_h): {', '.join(div)}. A diverged "
              "run's overshoot is measured at the divergence bound.")
            a("")
    a(f"![ZN, case 1 against case 2]({figures_dir}/fig_zn_case1_case2.png)")
    a(f"![GA gains, case 2]({figures_dir}/fig_ga_case2.png)")
    a(f"![Table 5 gains, case 1, MuJoCo]({figures_dir}/fig_table5_case1_mujoco.png)")
    a(f"![Table 5 gains, case 2, tf]({figures_dir}/fig_table5_case2_tf.png)")
    a(f"![settling time and overshoot, case 1]({figures_dir}/fig_bars_case1.png)")
    a("")
    a("## 2. The project's own tuning")
    a("")
    a("Every case is tuned twice. The *improved* variant is the project's: GA, m-PSO, DE and "
      "CMA-ES search genes (log10 c, log10 k/c), start inside the stable set (a fifth of the "
      "population on the line k/c = b_D/m_D, where the coupling's zero cancels the device's "
      "pole) and rank feasibility first. The *paper* variant runs GA and m-PSO as printed: "
      "genes k and c, a uniform start, an additive penalty on unstable pairs. Both search the "
      "same box, derived from the stable region, and keep the paper's population, iterations, "
      "acceleration and inertia. `global` is the certified search of the whole box (its "
      "certificate below each table); every gap is an objective relative to it.")
    a("")
    for case, title in (("case1", "Case 1"), ("case2", "Case 2"),
                        ("case2_robust_worst", "Case 2, robust (worst ITAE over Delta in "
                                               "{-1, -0.5, 0, 0.5, 1})")):
        block = tuned[case]
        bx = block["bounds"]
        a(f"### {title}")
        a("")
        a(f"Box: k in [{bx['stiffness'][0]:g}, {bx['stiffness'][1]:.5g}] N/m, c in "
          f"[{bx['damping'][0]:g}, {bx['damping'][1]:.4g}] N s/m.")
        a("")
        a("| method | variant | k (N/m) | c (N s/m) | objective | gap | evaluations | t_s (s) "
          "| M_p (%) | exact stable (rho) | stable all Delta | verdict | ITAE discrete | ITAE tf |")
        a("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in block["rows"]:
            m, st, cc = r["metrics"], r["stability"], r["cross_check"]
            gap = "-" if r["gap"] is None else f"{100 * r['gap']:+.2f} %"
            a(f"| {r['method']} | {r['variant']} | {r['stiffness']:.4g} | {r['damping']:.4g} | "
              f"{r['objective']:.5g} | {gap} | {r['nfev']} | {_ts(m['settling_time'])} | "
              f"{m['overshoot']:.3g} | {_yn(st['exact_stable'])} ({st['spectral_radius']:.4f}) | "
              f"{_yn(r['stable_all_delta'])} | {r['verdict']} | "
              f"{cc.get('discrete', float('nan')):.5g} | {cc.get('tf', float('nan')):.4g} |")
        a("")
        cert = next((r.get("certificate") for r in block["rows"] if r["method"] == "global"),
                    None)
        if cert:
            a(f"Global search: {cert['evaluations']} evaluations on the {cert['grid']} x "
              f"{cert['grid']} grid and its refinement, "
              + (f"certified within {100 * cert['gap_bound']:.2g} % (lower bound "
                 f"{cert['lower_bound']:.5g})" if cert["certified"] else "not certified")
              + f"; it assumes {cert['assumption']}.")
            a("")
        rec = block["recommended"]
        a("Recommended: " + ("no stable pair found." if rec is None else
                             f"k = {rec['stiffness']:.5g} N/m, c = {rec['damping']:.5g} N s/m "
                             f"({rec['method']}), objective {rec['objective']:.5g}."))
        a("")
    a(f"![case 1 landscape]({figures_dir}/fig_landscape_case1.png)")
    a(f"![tuned gains, case 2]({figures_dir}/fig_tuned_case2_mujoco.png)")
    a("")
    a("## 3. Where the stable region is")
    a("")
    a("| case | largest stable k (N/m) | at c (N s/m) | eq. (5) at that c | eq. (6) at that c "
      "| MuJoCo rollouts agreeing with the root test |")
    a("|---|---|---|---|---|---|")
    for case, mp in maps.items():
        e = mp["condition_errors"]
        ag = mp["empirical_agreement"]
        a(f"| {case} | {mp['max_stable_stiffness']:.5g} | {mp['damping_at_max']:.4g} | "
          f"{e['condition5']['at_damping_of_max_percent']:+.1f} % | "
          f"{e['condition6']['at_damping_of_max_percent']:+.1f} % | "
          f"{'not run' if ag is None else _agreement_words(ag)} |")
    a("")
    a("A positive percentage means the condition admits stiffness that the exact sampled loop "
      "finds unstable (too optimistic).")
    a("")
    a(f"![case 2 stability map]({figures_dir}/fig_stability_map_case2.png)")
    a("")
    a("## 4. What the misprints change")
    a("")
    sw = mis["swapped_K_B_exact_stable"]
    a("1. **Eq. (2), K and B.** Read as [docs/loop.md](../docs/loop.md) does (K damping, "
      "B stiffness). Read the other way (k = K, c = B), the exact test gives: " + "; ".join(
          f"{n}: case 1 {'stable' if v['case1'] else 'unstable'}, case 2 "
          f"{'stable' if v['case2'] else 'unstable'}" for n, v in sw.items()) + ".")
    r = mis["mpso_case2_discrete"]
    a("2. **Eq. (9), inertia.** m-PSO on case 2 (exact discrete engine, same seed): linear "
      f"0.9 to 0.4 reaches ITAE {r['corrected']['itae']:.4g} at k = "
      f"{r['corrected']['stiffness']:.4g}, c = {r['corrected']['damping']:.4g}; the printed "
      f"schedule (0.1 to 0.5) reaches {r['printed_inertia']['itae']:.4g} at k = "
      f"{r['printed_inertia']['stiffness']:.4g}, c = {r['printed_inertia']['damping']:.4g}.")
    a("3. **Eq. (13), initial positions.** Drawn in [v_min, v_max] as printed (clipped into the "
      f"box), m-PSO reaches ITAE {r['printed_initial_positions']['itae']:.4g} at k = "
      f"{r['printed_initial_positions']['stiffness']:.4g}, c = "
      f"{r['printed_initial_positions']['damping']:.4g}.")
    t3 = mis["table3_box_has_stable_pair"]
    (k_lo, k_hi), (c_lo, c_hi) = TABLE3_STIFFNESS_BOUNDS, TABLE3_DAMPING_BOUNDS
    a(f"4. **Bounds.** Table 3's box (c in [{c_lo:g}, {c_hi:g}], k in [{k_lo:g}, {k_hi:g}]) "
      f"holds a stable pair in case 1: "
      f"{_yn(t3['case1'])}; in case 2: {_yn(t3['case2'])}. The m-PSO gains lie inside that box: "
      f"{_yn(mis['mpso_gains_inside_table3_box'])}.")
    a("")
    _render_walls(data, a)
    a("## 6. Conclusion")
    a("")
    for line in _conclusion(data):
        a(f"- {line}")
    a("")
    return "\n".join(L)


def _render_walls(data: dict, a) -> None:
    w = data["walls"]
    a("## 5. What a wall designer gets from the Table 1 device")
    a("")
    a("The paper's ITAE optimum is a soft damper, not a wall: its steady penetration F_h / k is "
      "metres. The designer's question is the stiffest wall the device renders stably at its "
      "loop rate and delay, robust to the parametric uncertainty (m (1 + psi Delta), "
      "b (1 + Omega Delta), psi = Omega = 0.5, every Delta in [-1, 1], root test at 41 values), "
      "and what each N/m costs in transparency. T = 1 ms throughout; nominal is case 2's "
      "Delta = 1.")
    a("")
    a("| td | stiffest stable wall, nominal (c) | stiffest stable for every Delta (c) | "
      "steady penetration F_h/k | passive for every Delta? | stiffest passive for every "
      "Delta (c) | passive limit at c = 0 |")
    a("|---|---|---|---|---|---|---|")
    for td, r in w["stiffest"].items():
        kp = ("none" if r["robust_passive"] is None else
              f"{r['robust_passive']:.4g} N/m ({r['robust_passive_damping']:.3g})")
        a(f"| {td} | {r['nominal']:.5g} N/m ({r['nominal_damping']:.4g}) | "
          f"{r['robust']:.5g} N/m ({r['robust_damping']:.4g}) | {5.0 / r['robust']:.3g} m | "
          f"{_yn(r['robust_is_passive'])} | {kp} | {r['passive_limit_at_c0']:.4g} N/m |")
    a("")
    a("Passivity (the exact Colgate-Schenkel test of the delayed wall, "
      "hapticsim.analysis.passivity) is "
      "far more conservative than stability: it needs |c| < b and, for a pure spring with d "
      "delayed samples, k < 2 b / ((2d + 1) T). The stiffest stable walls are not passive.")
    a("")
    p = w["pareto"]
    a(f"**Pareto front, case 2** ({len(p['stiffness'])} exactly stable, non-dominated points, "
      f"an epsilon-constraint sweep of the global method; figure `fig_pareto_case2.png`):")
    a("")
    a("| k (N/m) | c (N s/m) | F_h/k (m) | ITAE | spectral radius | passive |")
    a("|---|---|---|---|---|---|")
    for k, c, m, r, ps in zip(p["stiffness"], p["damping"], p["itae"], p["spectral_radius"],
                              p["passive"]):
        a(f"| {k:.4g} | {c:.4g} | {5.0 / k:.3g} | {m:.4g} | {r:.6f} | {_yn(ps)} |")
    a("")
    a("![Pareto front](figures/fig_pareto_case2.png)")
    a("")


def _conclusion(data: dict) -> list[str]:
    t5, maps = data["table5"], data["maps"]
    out = []
    for case, label in (("case1", "case 1 (ideal)"), ("case2", "case 2 (td = 10 ms, Delta = 1)")):
        st = {n: r["stability"]["exact_stable"] for n, r in t5[case].items()}
        tf = {n: r["tf_taylor"]["diverged_at"] is None and r["tf_taylor"]["settling_time"]
              is not None for n, r in t5[case].items()}
        c56 = {n: r["stability"]["condition5"] and r["stability"]["condition6"]
               for n, r in t5[case].items()}
        out.append(
            f"In {label}, the exact sampled loop finds stable: "
            f"{', '.join(n for n, v in st.items() if v) or 'none'} of ZN, GA, m-PSO; conditions "
            f"(5) and (6) both hold for: {', '.join(n for n, v in c56.items() if v) or 'none'}; "
            f"on the paper's tf model with Taylor delay the response settles for: "
            f"{', '.join(n for n, v in tf.items() if v) or 'none'}.")
    c2 = t5["case2"]
    sampled = all(c2[n]["stability"]["exact_stable"] for n in TABLE5)
    taylor = all(c2[n]["tf_taylor"]["diverged_at"] is None
                 and c2[n]["tf_taylor"]["settling_time"] is not None for n in TABLE5)
    conds = all(c2[n]["stability"]["condition5"] and c2[n]["stability"]["condition6"]
                for n in TABLE5)
    out.append(
        "The paper's claim that its three pairs are stable for its case-2 device "
        f"{'holds' if sampled else 'does not hold'} under the sampled-data loop (MuJoCo and the "
        f"exact model agree), {'holds' if taylor else 'does not hold'} under its own tf model "
        f"with the Taylor delay, and its check by eqs. (5) and (6) "
        f"{'passes' if conds else 'does not pass'} for all three.")
    out.append(
        f"The largest stable stiffness of the Table 1 device is "
        f"{maps['case1']['max_stable_stiffness']:.4g} N/m in case 1 and "
        f"{maps['case2']['max_stable_stiffness']:.4g} N/m in case 2.")
    tuned = data["tuned"]
    for case in ("case1", "case2", "case2_robust_worst"):
        rows = tuned[case]["rows"]
        gaps = {_label(r): r["gap"] for r in rows if r["method"] in ("ga", "mpso")
                and r["gap"] is not None}
        if gaps:
            out.append(f"Tuning, {case.replace('_', ' ')}: gap to the certified global optimum "
                       + ", ".join(f"{n} {100 * g:+.2f} %" for n, g in gaps.items()) + ".")
    ranks = {case: sorted(TABLE5, key=lambda n: (t5[case][n]["mujoco"]["settling_time"] or 1e9))
             for case in ("case1",)}
    paper_rank = sorted(TABLE5, key=lambda n: TABLE5[n].settling_time)
    out.append(
        f"Ranking by settling time on MuJoCo in case 1: {' < '.join(ranks['case1'])}; the paper "
        f"ranks {' < '.join(paper_rank)}.")
    return out
