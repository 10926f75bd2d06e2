"""The passivity-control report: what TDPA, energy bounding and local damping do, on MuJoCo.

For the paper's Table 5 pairs in case 2 and for stiff pure springs at td = 0, 1 and 10 ms, each
controller's outcome (bounded or not, the regime, the penetration against F_h / k, the force's
peak-to-peak ripple over the last quarter of the run, ITAE), and the largest settling stiffness
from rollouts with each controller beside the plain loop's; then what local damping costs: the
device's free travel before any delayed force can arrive, the rendered impedance against the
coupling's, and the damper's dependence on knowing the mass; and tuning with each controller
on: GA, m-PSO and the global method on rollouts, the ITAE-optimal wall at least as stiff as the
ZN pair and the stiffest wall, both within a ripple bound. :func:`reproduce` computes it,
:func:`render_markdown` writes it up; every number comes from the run.
"""

from __future__ import annotations

import numpy as np

from hapticsim.analysis.crosscheck import EXACT, compare, has_exact_reference, sensitivity
from hapticsim.analysis.metrics import compute_metrics, ripple
from hapticsim.analysis.regime import STABLE, classify
from hapticsim.analysis.stability_map import settling_boundary, trace_boundary
from hapticsim.engines import simulate
from hapticsim.loop.paper import TABLE5
from hapticsim.loop.params import PASSIVITY_CONTROLS, Params
from hapticsim.plants.loop_model import loop_model
from hapticsim.tuning.constraints import Constraints
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.study import run_study

__all__ = ["SPRINGS", "outcome_rows", "outcomes", "reproduce", "render_markdown"]

#: Pure springs (N/m) and delays (s) of the stiff-spring table, on the nominal Table 1 device.
SPRINGS = {"stiffness": (100.0, 300.0, 1000.0, 3000.0), "delays": (0.0, 0.001, 0.01)}
#: Top of the Z-width scans, in multiples of the linear part's largest stable stiffness.
SCAN_TOP = {"local-damping": 40.0}
SCAN_TOP_DEFAULT = 4.0
#: Device-side dampers of the mass-knowledge table, N s/m.
LOCAL_DAMPERS = (5.0, 10.0, 15.0, 20.0, 25.0)
#: The tuning section: the ripple bound (a fraction of F_h), the stiffness floor of the
#: ITAE-optimal wall (N/m, the ZN pair's), the methods and their budget.
TUNE_RIPPLE = 0.2
TUNE_FLOOR = 1000.0
TUNE_METHODS = ("global", "ga", "mpso")
#: The tuning section's box, ((k_lo, k_hi) N/m, (c_lo, c_hi) N s/m): the same for every
#: controller, holding the Table 5 pairs and the local-damping Z-width.
TUNE_BOX = ((0.0, 3000.0), (0.0, 15.0))
TUNE_BUDGET = {"population": 12, "iterations": {"ga": 40, "mpso": 25}}
#: Frequencies of the rendered-impedance table, Hz.
IMPEDANCE_FREQUENCIES = (1.0, 3.0, 10.0, 30.0, 100.0)
#: The controllers whose outcome rows amplify round-off (each such row records its
#: ``roundoff_sensitivity``; the report says so beside their tables).
ROUNDOFF_SENSITIVE = ("tdpa",)
#: The outcome runs' horizon, s: ten tuning horizons (:data:`hapticsim.tuning.confirm.LONG`).
DURATION = 3.0


def outcome_rows(params: Params, gains, *, engine: str = "mujoco", duration: float = DURATION
                 ) -> list:
    """One dict per gain pair under ``params``' own controller: bounded, regime, largest |x|
    (m), F_h / k (m), ripple (N, peak to peak over the last quarter; None once diverged),
    ITAE; on MuJoCo also the exact engine's regime and ITAE over the same horizon and whether
    the two agree (:func:`hapticsim.analysis.crosscheck.compare`)."""
    g = np.asarray(gains, dtype=float).reshape(-1, 2)
    tr = simulate(params, g, engine=engine, duration=duration)
    reg, m, rp = classify(tr), compute_metrics(tr), ripple(tr)
    rows = [{"control": params.passivity_control, "stiffness": float(g[i, 0]),
             "damping": float(g[i, 1]), "bounded": not bool(tr.diverged[i]),
             "diverged_at": tr.diverged_at(i), "regime": reg.describe(i),
             "label": str(reg.label[i]),
             "max_penetration": float(np.abs(tr.x[i]).max()),
             "static_penetration": abs(params.force) / float(g[i, 0]),
             "ripple": float(rp[i]) if np.isfinite(rp[i]) else None,
             "itae": float(m.itae[i]), "engines_agree": None} for i in range(g.shape[0])]
    if has_exact_reference(engine):
        ex = simulate(params, g, engine=EXACT, duration=duration)
        ex_reg, ex_itae = classify(ex), compute_metrics(ex).itae
        for i, r in enumerate(rows):
            r["engines_agree"] = compare(
                engine, r["itae"], r["label"], float(ex_itae[i]), str(ex_reg.label[i]),
                sensitivity=lambda i=i: sensitivity(params, g[i, 0], g[i, 1],
                                                    duration=duration))
            r["exact_regime"] = ex_reg.describe(i)
    if params.passivity_control in ROUNDOFF_SENSITIVE:
        # The controller switches on the sign of the observed energy: record how far the
        # exact engine's own ITAE moves with a part in 1e10 of k, the scale on which a rerun
        # on another machine may move this row.
        for i, r in enumerate(rows):
            r["roundoff_sensitivity"] = sensitivity(params, g[i, 0], g[i, 1],
                                                    duration=duration)
    return rows


def outcomes(params: Params, gains, *, engine: str = "mujoco", duration: float = DURATION
             ) -> list:
    """:func:`outcome_rows` of ``gains`` under every controller in turn."""
    return [row for control in PASSIVITY_CONTROLS
            for row in outcome_rows(params.with_control(control), gains, engine=engine,
                                    duration=duration)]


def _zwidth(engine: str, samples: int, points: int) -> list:
    rows = []
    for label, base in (("case 2 (td = 10 ms, Delta = 1)", Params.case(2)),
                        ("td = 2 ms, Delta = 0", Params(delay=0.002, uncertainty=0.0))):
        lin = trace_boundary(base)
        c = np.linspace(float(lin.damping[-1]) / points, float(lin.damping[-1]), points)
        for control in PASSIVITY_CONTROLS:
            top = SCAN_TOP.get(control, SCAN_TOP_DEFAULT) * lin.max_stable_stiffness
            fb = settling_boundary(base.with_control(control), c, top,
                                   engine=engine, samples=samples,
                                   linear_max=lin.max_stable_stiffness)
            with_control = base.with_control(control)
            exact = (None if with_control.rollouts_decide
                     else trace_boundary(with_control).max_stable_stiffness)
            rows.append({"scenario": label, "control": control,
                         "exact_max_stiffness": exact,
                         "max_settling_stiffness": fb.max_settling_stiffness,
                         "damping_at_max": fb.damping_at_max,
                         "linear_max_stiffness": lin.max_stable_stiffness,
                         "scan_top": top,
                         "top_of_scan": fb.max_settling_stiffness >= 0.999 * top,
                         "rollouts": fb.rollouts})
    return rows


def free_travel(params: Params, t: float) -> float:
    """How far the user's step F_h drives the bare device in t seconds, m: the closed-form step
    response of m_D x'' + b_D x' = F_h from rest (the travel before any wall force arrives
    when t = td + T)."""
    m, b, f = params.plant_mass, params.plant_damping, abs(params.force)
    if b == 0.0:
        return f * t * t / (2.0 * m)
    tau = m / b
    return f / b * (t - tau * (1.0 - np.exp(-t / tau)))


def law_impedance(params: Params, stiffness: float, damping: float, frequency) -> np.ndarray:
    """The sampled law's frequency response from the position read to the force held, N/m,
    at ``frequency`` (Hz): (k + c (1 - z^-1) / T) z^-d for the plain loop, and with
    ``local-damping`` that through the low-pass (1 - a) / (1 - a z^-1) plus c_L (1 - z^-1) / T
    (z = exp(j 2 pi f T); the backward-difference velocity)."""
    theta = 2.0 * np.pi * np.asarray(frequency, dtype=float) * params.period
    if not params.general_loop:
        z = np.exp(1j * theta)
        return (stiffness + damping * (1.0 - 1.0 / z) / params.period) * z ** -params.delay_samples
    hk, hc, h0 = loop_model(params).law_response(theta)
    return stiffness * hk + damping * hc + h0


def _local_costs(engine: str, duration: float) -> dict:
    """Section 5's numbers for the ZN pair in case 2."""
    base = Params.case(2)
    zn = TABLE5["zn"].gains
    k, c = zn.stiffness, zn.damping
    on = base.with_(passivity_control="local-damping")
    f = np.asarray(IMPEDANCE_FREQUENCIES)
    ideal = k + 2j * np.pi * f * c
    impedance = {"frequency": f.tolist(), "coupling": np.abs(ideal).tolist()}
    for name, p in (("plain", base), ("local-damping", on)):
        zw = law_impedance(p, k, c, f)
        impedance[name] = {"magnitude": np.abs(zw).tolist(),
                           "phase_deg": np.degrees(np.angle(zw)).tolist()}
    mass_rows = []
    for delta in (-1.0, 0.0, 1.0):
        for damper in LOCAL_DAMPERS:
            p = Params.case(2, uncertainty=delta, passivity_control="local-damping",
                            local_damping=damper)
            r = outcome_rows(p, (k, c), engine=engine, duration=duration)[0]
            r.update({"uncertainty": delta, "damper": damper,
                      "bound": 2.0 * p.plant_mass / p.period})
            mass_rows.append(r)
    return {"pair": [k, c], "first_force_at": base.delay + base.period,
            "free_travel": free_travel(base, base.delay + base.period),
            "damper": on.local_damper, "cutoff": on.local_cutoff,
            "impedance": impedance, "mass": mass_rows}


def _tuning(engine: str, progress) -> list:
    """Section 6: for each controller, the ITAE-optimal wall with k >= TUNE_FLOOR and the
    stiffest wall, both with a ripple of at most TUNE_RIPPLE F_h, by GA, m-PSO and the global
    method on rollouts of ``engine`` (case 2); each answer checked by the study on the exact
    engine and over ten tuning horizons (:func:`hapticsim.tuning.confirm.check`)."""

    rows = []
    base = Params.case(2)
    bound = TUNE_RIPPLE * abs(base.force)
    for control in PASSIVITY_CONTROLS:
        for goal in ("itae", "stiffness"):
            progress(f"tuning with {control}: {goal}")
            cons = Constraints(max_ripple=bound,
                               min_stiffness=TUNE_FLOOR if goal == "itae" else 0.0)
            study = run_study(Objective(base.with_control(control), engine=engine, metric=goal,
                                        constraints=cons),
                              methods=TUNE_METHODS, bounds=TUNE_BOX, baselines=False,
                              walls=False, **TUNE_BUDGET)
            for r in study.rows:
                c = r.check
                ex = c.long.get(EXACT)
                rows.append({"control": control, "goal": goal, "method": r.method,
                             "long_horizon": c.horizon,
                             "long_regime": c.long_words(engine),
                             "long_exact_regime": c.long_words(EXACT) if ex else None,
                             "long_ripple": c.long[engine][0]["ripple"],
                             "long_max_penetration": c.long[engine][0]["max_penetration"],
                             "engines_agree": c.engines, "confirmed": r.confirmed,
                             "stiffness": r.stiffness, "damping": r.damping,
                             "itae": r.metrics["itae"], "ripple": r.ripple,
                             "penetration": r.penetration, "verdict": r.verdict,
                             "feasible": r.feasible, "nfev": r.nfev,
                             "certified": bool((r.result.extra.get("certificate") or {})
                                               .get("certified", False))})
            if not study.rows:
                rows.append({"control": control, "goal": goal, "method": None,
                             "verdict": study.verdict()})
    return rows


def reproduce(*, engine: str = "mujoco", duration: float = DURATION, samples: int = 1500,
              points: int = 6, progress=None) -> dict:
    """Every number of the report."""
    say = progress or (lambda text: None)
    say("Table 5 pairs")
    table5 = outcomes(Params.case(2),
                      [(r.gains.stiffness, r.gains.damping) for r in TABLE5.values()],
                      engine=engine, duration=duration)
    for row, name in zip(table5, list(TABLE5) * len(PASSIVITY_CONTROLS)):
        row["pair"] = f"paper {name}"
    say("stiff pure springs")
    springs = []
    for td in SPRINGS["delays"]:
        rows = outcomes(Params(delay=td, uncertainty=0.0),
                        [(k, 0.0) for k in SPRINGS["stiffness"]], engine=engine,
                        duration=duration)
        for r in rows:
            r["delay"] = td
        springs += rows
    say("Z-width with each controller")
    zwidth = _zwidth(engine, samples, points)
    say("what local damping costs")
    local = _local_costs(engine, duration)
    return {"engine": engine, "duration": duration, "samples": samples, "table5": table5,
            "springs": springs, "zwidth": zwidth, "local": local,
            "tuning": _tuning(engine, say)}


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def _agreement(ag) -> str:
    """The exact engine's cell: - (no exact engine), agrees, agrees within the loop's own
    sensitivity to round-off, or what differs."""
    if ag is None:
        return "-"
    if ag.get("within_sensitivity"):
        return (f"agrees within the loop's sensitivity: ITAE {100 * ag['relative_difference']:+.2g}"
                f" %, the exact engine itself {100 * ag['sensitivity']:.2g} %")
    return "agrees" if ag["agree"] else f"differs: {ag['why']}"


def _outcome_cells(r: dict) -> str:
    """The table cells control .. exact engine of one outcome row of :func:`outcome_rows`."""
    bounded = "yes" if r["bounded"] else f"no (at {r['diverged_at']:g} s)"
    return (f"{r['control']} | {bounded} | {r['regime']} | {r['max_penetration']:.3g} | "
            f"{r['static_penetration']:.3g} | {_fmt(r['ripple'], '.3g')} | "
            f"{_agreement(r.get('engines_agree'))}")


#: Said beside the outcome tables: which of their rows a rerun elsewhere may change, and by how
#: much (tests/test_committed_reports.py compares the committed report so).
ROUNDOFF_NOTE = (
    "**Sensitive to round-off: the `tdpa` rows of sections 1 and 2.** TDPA switches its "
    "damper on the sign of the energy it has observed, so its runs amplify round-off: a part "
    "in 1e10 of k moves the exact engine's own ITAE by up to several percent (each row's "
    "`roundoff_sensitivity` in the JSON; the exact-engine cell states it where MuJoCo and the "
    "exact engine part by more than 1 %). Rerun on another machine (another CPU, compiler or "
    "MuJoCo build), a `tdpa` row's ITAE and its exact-engine cell move within twice that "
    "sensitivity, and the cell may switch between `agrees` and `agrees within the loop's "
    "sensitivity`; the other rows rerun to the digits shown.")


def render_markdown(data: dict) -> str:
    """The report's text from :func:`reproduce`'s data."""
    lines = [
        f"# Passivity control on {data['engine']}: TDPA, energy bounding and local damping",
        "",
        "Generated by `hapticsim passivity` (`scripts/passivity.py`); every number comes "
        "from that run. Controllers as docs/loop.md, \"Passivity control\", defines them: "
        "`tdpa` the sampled passivity observer and controller at the device port, `eba` the "
        "energy-bounding reservoir (the port's energy plus the device damping's dissipation) "
        "with |F_f| <= 2 sqrt(b_D R / T), `local-damping` a damper c_L v_k on the device side "
        "of the delay plus a first-order low-pass on the delayed force (c_L = m_D / T, "
        f"{data['local']['cutoff']:g} Hz unless stated). Runs of "
        f"{data['duration']:g} s, F_h = 5 N; ripple: the held force's peak to peak over the "
        "last quarter; max |x| against the static penetration F_h / k; within the bounds: the "
        "run never left the divergence bounds (|x| < 1 km, |F_f| < 1000 F_h); regime: as "
        "docs/loop.md, \"Regimes\", decides it from the run (confirmed over its last quarter; "
        "`undecided` where the run cannot tell); exact engine: the same run on the exact "
        "discrete engine, which agrees when its ITAE is within 1 % and its regime the same.",
        "",
        "## 1. The paper's Table 5 pairs, case 2 (td = 10 ms, Delta = 1)",
        "",
        "| pair | control | within the bounds | regime | max abs x (m) | F_h/k (m) | ripple (N) "
        "| exact engine | ITAE |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["table5"]:
        lines.append(f"| {r['pair']} | {_outcome_cells(r)} | {r['itae']:.4g} |")
    lines += ["", "## 2. Stiff pure springs (c = 0), Table 1 device at Delta = 0", "",
              "| td (ms) | k (N/m) | control | within the bounds | regime | max abs x (m) | "
              "F_h/k (m) | ripple (N) | exact engine |", "|---|---|---|---|---|---|---|---|---|"]
    for r in data["springs"]:
        lines.append(f"| {r['delay'] * 1e3:g} | {r['stiffness']:g} | {_outcome_cells(r)} |")
    lines += ["", ROUNDOFF_NOTE]
    lines += ["", "## 3. Empirical Z-width with each controller", "",
              f"The largest stiffness whose {data['samples']}-sample rollout comes to rest "
              "(extended up to 4 x where undecided), at each of "
              "a grid of dampings (scan and bisection on rollouts, up to "
              f"{SCAN_TOP_DEFAULT:g} x the linear part's largest stable stiffness; "
              + ", ".join(f"{v:g} x for {c}" for c, v in SCAN_TOP.items()) + "). For the "
              "linear laws (none, local-damping) the root test of the whole loop is the verdict "
              "(`exact`, the largest stable stiffness over c); the rollouts confirm it. For TDPA "
              "and energy bounding only the rollouts decide:", "",
              "| scenario | control | exact (N/m) | largest k at rest (N/m) | at c (N s/m) "
              "| plain loop (N/m) | rollouts |", "|---|---|---|---|---|---|---|"]
    for r in data["zwidth"]:
        top = " (top of the scan)" if r["top_of_scan"] else ""
        lines.append(f"| {r['scenario']} | {r['control']} | "
                     f"{_fmt(r.get('exact_max_stiffness'), '.4g')} | "
                     f"{r['max_settling_stiffness']:.4g}{top} | {_fmt(r['damping_at_max'], '.3g')}"
                     f" | {r['linear_max_stiffness']:.4g} | {r['rollouts']} |")
    zn = {r["control"]: r for r in data["table5"] if r["pair"] == "paper zn"}
    goal = [c for c, r in zn.items() if r["bounded"] and r["ripple"] is not None
            and r["ripple"] < 1.0 and r["max_penetration"] <= 2 * r["static_penetration"]]
    lines += ["", "## 4. The goal: the ZN pair bounded, ripple under 20 % of F_h, penetration "
              "within 2 F_h / k", "",
              ("Reached with: " + ", ".join(goal) + "." if goal else
               "Not reached by either controller in this run: " + "; ".join(
                   f"{c}: {'bounded' if r['bounded'] else 'diverges'}, ripple "
                   f"{_fmt(r['ripple'], '.3g')} N, max |x| {r['max_penetration']:.3g} m"
                   for c, r in zn.items() if c != "none") + "."), "",
              "Not reached: " + ("; ".join(
                  f"{c}: {'bounded' if r['bounded'] else 'diverges'}, ripple "
                  f"{_fmt(r['ripple'], '.3g')} N, max |x| {r['max_penetration']:.3g} m"
                  for c, r in zn.items() if c not in goal) or "none") + ".", ""]
    lines += _render_local(data["local"])
    lines += _render_tuning(data["tuning"], next(
        (r["long_horizon"] for r in data["tuning"] if r.get("long_horizon")), data["duration"]))
    return "\n".join(lines)


def _render_tuning(rows: list, duration: float) -> list:
    bound = TUNE_RIPPLE * abs(Params().force)
    b = TUNE_BUDGET
    out = ["## 6. Tuning with each controller on (case 2)", "",
           "GA, m-PSO and the global method on rollouts (0.3 s each; population "
           f"{b['population']}, "
           f"{b['iterations']['ga']} GA generations, {b['iterations']['mpso']} m-PSO iterations; "
           "with TDPA or energy bounding the global method is the lattice search on rollouts, "
           "not certified; local damping is a linear law, so its global method is the "
           f"certified search on the root test), every pair's ripple at most {bound:g} N "
           f"({100 * TUNE_RIPPLE:g} % of F_h): the ITAE-optimal wall at least as stiff as the "
           f"ZN pair (k >= {TUNE_FLOOR:g} N/m), and the stiffest wall, in the box k in "
           f"[{TUNE_BOX[0][0]:g}, {TUNE_BOX[0][1]:g}] N/m, c in [{TUNE_BOX[1][0]:g}, "
           f"{TUNE_BOX[1][1]:g}] N s/m for every controller. A limit cycle within the ripple "
           "bound counts as feasible; the plain loop's stability is the root test's. Each "
           f"answer is run again over {duration:g} s on MuJoCo and on the exact engine, and is "
           "confirmed when both runs come to rest or hold a limit cycle within the bound and "
           "the engines agree (ITAE within 1 %, the same regime): a wall judged on 0.3 s may "
           "still grow.",
           "",
           "| control | goal | method | k (N/m) | c (N s/m) | ITAE | ripple (N) | verdict "
           f"| feasible | over {duration:g} s: regime | exact engine over {duration:g} s | "
           "ripple (N) | max abs x (m) | F_h/k (m) | confirmed |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        goal = (f"ITAE, k >= {TUNE_FLOOR:g}" if r["goal"] == "itae" else "stiffest")
        if r["method"] is None:
            out.append(f"| {r['control']} | {goal} | - | - | - | - | - | {r['verdict']} | no "
                       "| - | - | - | - | - | no |")
            continue
        out.append(f"| {r['control']} | {goal} | {r['method']} | {r['stiffness']:.5g} | "
                   f"{r['damping']:.4g} | {_fmt(r['itae'], '.4g')} | {_fmt(r['ripple'], '.3g')} | "
                   f"{r['verdict']} | {'yes' if r['feasible'] else 'no'} | {r['long_regime']} | "
                   f"{_fmt(r['long_exact_regime'], 's')} | "
                   f"{_fmt(r['long_ripple'], '.3g')} | {r['long_max_penetration']:.3g} | "
                   f"{_fmt(r['penetration'], '.3g')} | {'yes' if r['confirmed'] else 'no'} |")

    def holds(r):    # feasible, and confirmed on both engines over the long run
        return r["method"] is not None and r["feasible"] and r["confirmed"]

    stiffest = []
    for control in PASSIVITY_CONTROLS:
        ok = [r for r in rows if r["control"] == control and r["goal"] == "stiffness"
              and holds(r)]
        best = max(ok, key=lambda r: r["stiffness"]) if ok else None
        stiffest.append(f"{control} {best['stiffness']:.4g} N/m ({best['method']})" if best
                        else f"{control} none")
    firm = [f"{r['control']} ({r['method']}: k = {r['stiffness']:.4g} N/m, c = "
            f"{r['damping']:.3g} N s/m)" for r in rows if r["goal"] == "itae" and holds(r)
            and r["long_max_penetration"] <= 2 * r["penetration"]]
    out += ["", f"Stiffest wall found within the ripple bound and confirmed over "
            f"{duration:g} s, by controller: " + "; ".join(stiffest) + ".",
            f"A wall with k >= {TUNE_FLOOR:g} N/m confirmed within the ripple bound over "
            f"{duration:g} s and a penetration within 2 F_h / k: "
            + ("; ".join(firm) if firm else "none") + ".", ""]
    return out


def _render_local(d: dict) -> list:
    k, c = d["pair"]
    imp = d["impedance"]
    out = ["## 5. What local damping costs (the ZN pair, case 2)", "",
           f"- **Why a law on the delayed path cannot reach the goal**: the first wall force "
           f"reaches the device at t = td + T = {d['first_force_at'] * 1e3:g} ms; by then the "
           f"user's {Params().force:g} N step has driven the bare device "
           f"{d['free_travel'] * 1e3:.3g} mm in (closed-form step response of m_D x'' + b_D x' "
           f"= F_h), {d['free_travel'] / (2 * Params().force / k):.2g} x the allowed 2 F_h / k = "
           f"{2e3 * Params().force / k:.3g} mm. TDPA's controller acts only after the observer "
           "has seen energy generated, and energy bounding's budget, the device damping b_D, "
           "admits at most a 2 b_D / T spring in motion. Local damping acts from the first "
           f"sample: c_L = {d['damper']:.4g} N s/m, cut-off {d['cutoff']:g} Hz.",
           "- **Transparency**: the law's response from the position read to the force held "
           "(exact for the sampled law, backward-difference velocity), against the coupling "
           "k + c s it is meant to render:", "",
           "| f (Hz) | abs(k + c j w) (N/m) | plain: magnitude (N/m) | plain: phase (deg) | "
           "local-damping: magnitude (N/m) | local-damping: phase (deg) |",
           "|---|---|---|---|---|---|"]
    for i, f in enumerate(imp["frequency"]):
        pl, ld = imp["plain"], imp["local-damping"]
        out.append(f"| {f:g} | {imp['coupling'][i]:.4g} | {pl['magnitude'][i]:.4g} | "
                   f"{pl['phase_deg'][i]:.1f} | {ld['magnitude'][i]:.4g} | "
                   f"{ld['phase_deg'][i]:.1f} |")
    out += ["", "  At rest both give k (a still wall holds F_h / k); in fast motion the local "
            "law feels like the damper c_L beside a softened, lagging spring.",
            "- **It needs the device's mass**: the damper must dominate the delayed damping, "
            "and stay below 2 m_D / T, past which a damper on the backward difference "
            "destabilises the sampled loop on its own (the default m_D / T is half of it). The "
            "ZN pair with fixed dampers on the three devices of eq. (4):",
            "", "| Delta | c_L (N s/m) | 2 m_D / T (N s/m) | within the bounds | regime | "
            "max abs x (m) | F_h/k (m) | ripple (N) | exact engine | ITAE |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in d["mass"]:
        cells = _outcome_cells(r).split(" | ", 1)[1]  # the control is the same on every row
        out.append(f"| {r['uncertainty']:g} | {r['damper']:g} | {r['bound']:.4g} | "
                   f"{cells} | {r['itae']:.4g} |")
    robust = [c for c in LOCAL_DAMPERS
              if all(r["label"] in STABLE for r in d["mass"] if r["damper"] == c)]
    per = []
    for delta in sorted({r["uncertainty"] for r in d["mass"]}):
        ok = [f"{r['damper']:g}" for r in d["mass"]
              if r["uncertainty"] == delta and r["label"] in STABLE]
        default = Params.case(2, uncertainty=delta,
                              passivity_control="local-damping").local_damper
        per.append(f"Delta = {delta:g}: {', '.join(ok) or 'none'} (the default m_D / T = "
                   f"{default:.3g})")
    out += ["", "  Dampers that bring the pair to rest, per device: " + "; ".join(per)
            + ". On all three: " + (", ".join(f"{c:g} N s/m" for c in robust) if robust
                                    else "none of those tried") + ".", ""]
    return out
