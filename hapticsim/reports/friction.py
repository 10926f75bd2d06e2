"""The friction report: MuJoCo's dry friction against the exact reference, the (beta, sigma)
plane of Abbott & Okamura and Diolaiti et al., and the Z-width that friction buys.

:func:`reproduce` computes every number and figure, :func:`render_markdown` writes them up; the
text states only what the run measured (``hapticsim friction`` writes
``reports/friction_reproduction.md``).
"""

from __future__ import annotations

import numpy as np

from hapticsim.analysis.metrics import compute_metrics
from hapticsim.analysis.regime import REGIMES as LABELS
from hapticsim.analysis.regime import STABLE, classify
from hapticsim.analysis.stability_map import boundary_stiffness, settling_boundary, trace_boundary
from hapticsim.engines import simulate
from hapticsim.loop.params import Params
from hapticsim.studies.friction import CAP, REGIONS, run_grid

__all__ = ["MATCH_CASES", "GRID", "ZWIDTH_FRICTION", "match_engines", "reproduce",
           "render_markdown"]

#: Scenarios of the engine match: (label, params, [(k, c), ...]).
MATCH_CASES = (
    ("free sliding (no wall), f_c = 0.5 N", Params(coulomb=0.5, delay=0.0, uncertainty=1.0),
     [(0.0, 0.0)]),
    ("breakaway: f_c = 4 N > F_h = 3 N", Params.case(2, coulomb=4.0, force=3.0), [(50.0, 0.3)]),
    ("wall, td = 10 ms, Delta = 0, f_c = 0.5 N", Params(coulomb=0.5, uncertainty=0.0),
     [(50.0, 0.3), (20.0, 0.5), (100.0, 0.8)]),
    ("wall, case 2, f_c = 2 N", Params.case(2, coulomb=2.0),
     [(50.0, 0.3), (20.0, 0.5), (200.0, 1.0)]),
    ("wall, td = 2 ms, f_c = 1 N, linearly unstable", Params(coulomb=1.0, delay=0.002,
                                                             uncertainty=0.0), [(300.0, 0.3)]),
    ("wall, td = 2 ms, q = 1 mm, f_c = 0.2 N", Params(coulomb=0.2, quantization=1e-3,
                                                      delay=0.002, uncertainty=1.0),
     [(300.0, 0.5)]),
    ("high coupling damping, 50 g device, td = 2 ms, f_c = 0.2 N",
     Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2),
     [(1059.84, 10.0078), (1000.0, 12.0), (3363.4, 14.7)]),
)
#: The MuJoCo forms of the engine match: (label, friction form, RK4 steps per period or None
#: for the engine's default).
MATCH_FORMS = (("events", "events", None), ("constraint, 10 steps", "constraint", 10),
               ("constraint, 100 steps", "constraint", 100))
#: The (beta, sigma) grid: K (N/m), f_c (N), q (m), td (s), on the nominal Table 1 device.
GRID = {"stiffness": tuple(np.geomspace(8.0, 400.0, 10)), "coulomb": (0.005, 0.02, 0.08),
        "quantization": (1e-5, 1e-4, 1e-3), "delays": (0.0, 0.001)}
#: Coulomb friction levels of the Z-width comparison, N.
ZWIDTH_FRICTION = (0.1, 0.5, 1.0, 2.0)


def match_engines(*, forms=MATCH_FORMS, duration: float = 0.3) -> list[dict]:
    """MuJoCo against the exact reference on each case of :data:`MATCH_CASES`, in each of
    ``forms``: the largest |x_mujoco - x_exact| / max |x_exact| (absolute, m, where the reference
    never moves), the largest relative ITAE difference and whether every regime is the same;
    with the share of periods stuck."""

    out = []
    for label, p, gains in MATCH_CASES:
        ref = simulate(p, gains, engine="discrete", duration=duration)
        scale = np.maximum(np.abs(ref.x).max(axis=1), 1e-12)
        ref_itae, ref_reg = compute_metrics(ref).itae, classify(ref).label
        row = {"case": label, "stuck_share": float((ref.x[:, 1:] == ref.x[:, :-1]).mean()),
               "absolute_scale": bool(np.all(np.abs(ref.x).max(axis=1) == 0)), "errors": {},
               "itae_errors": {}, "same_regime": {}}
        for name, form, sub in forms:
            tr = simulate(p, gains, engine="mujoco", duration=duration,
                          options={"substeps": sub, "friction": form})
            err = np.abs(tr.x - ref.x).max(axis=1)
            rel = err if row["absolute_scale"] else err / scale
            row["errors"][name] = float(rel.max())
            with np.errstate(divide="ignore", invalid="ignore"):
                di = np.abs(compute_metrics(tr).itae / ref_itae - 1.0)
            row["itae_errors"][name] = float(np.nanmax(di))
            row["same_regime"][name] = bool(np.all(classify(tr).label == ref_reg))
        out.append(row)
    return out


def _zwidth(engine: str, samples: int, points: int) -> tuple[list[dict], list]:
    """Largest settling stiffness with friction against the linear part's, case 2 at Delta = 0
    with td = 2 ms (a device whose linear Z-width is wide enough to compare)."""
    base = Params(uncertainty=0.0, delay=0.002)
    lin = trace_boundary(base)
    c = np.linspace(float(lin.damping[-1]) / points, float(lin.damping[-1]), points)
    k_lin = boundary_stiffness(base, c)
    rows, curves = [], [("linear part (root test)", lin.damping, lin.stiffness)]
    for fc in ZWIDTH_FRICTION:
        fb = settling_boundary(base.with_(coulomb=fc), c, 4.0 * lin.max_stable_stiffness,
                               engine=engine, samples=samples,
                               linear_max=lin.max_stable_stiffness)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = fb.stiffness / k_lin
        both = np.isfinite(ratio)
        rows.append({"coulomb": fc, "max_settling_stiffness": fb.max_settling_stiffness,
                     "damping": c.tolist(), "settling_stiffness": fb.stiffness.tolist(),
                     "linear_stiffness": k_lin.tolist(),
                     "ratio_median": float(np.median(ratio[both])) if both.any() else None,
                     "ratio_max": float(ratio[both].max()) if both.any() else None,
                     "damping_at_ratio_max": (float(c[both][np.argmax(ratio[both])])
                                              if both.any() else None),
                     "damping_at_max": fb.damping_at_max,
                     "linear_max_stiffness": lin.max_stable_stiffness,
                     "gain": fb.max_settling_stiffness / lin.max_stable_stiffness,
                     "rollouts": fb.rollouts})
        curves.append((f"f_c = {fc:g} N ({engine} rollouts)", fb.damping, fb.stiffness))
    return rows, curves


def reproduce(*, engine: str = "mujoco", duration: float = 1.0, samples: int = 1500,
              points: int = 8, progress=None) -> tuple[dict, dict]:
    """Every number and figure of the report: (data, {file name: PNG bytes})."""
    from hapticsim.output.plotting import plot_beta_sigma, plot_zwidth_friction

    say = progress or (lambda text: None)
    say("engine match")
    match = match_engines()
    say("(beta, sigma) grid")
    grid = run_grid(Params(uncertainty=0.0), GRID["stiffness"], GRID["coulomb"],
                    GRID["quantization"], GRID["delays"], engine=engine, duration=duration)
    say("Z-width with friction")
    zrows, curves = _zwidth(engine, samples, points)
    data = {"engine": engine, "duration": duration, "samples": samples, "match": match,
            "grid": {"axes": {k: list(v) for k, v in GRID.items()},
                     "points": [p.to_dict() for p in grid.points], "table": grid.table(),
                     "consistent": grid.consistent(), "passive_settle": grid.passive_settle(),
                     "nonpassive_settle": grid.nonpassive_settle(),
                     "undecided": grid.undecided(), "cap": grid.cap},
            "zwidth": zrows}
    figures = {"fig_beta_sigma.png": plot_beta_sigma(
        grid.points, title=f"pure-spring walls on {engine}, Table 1 device (Delta = 0), "
                           f"F_h step, {duration:g} s rollouts"),
               "fig_zwidth_friction.png": plot_zwidth_friction(
        curves, title="largest settling stiffness: case 2 device, Delta = 0, td = 2 ms")}
    return data, figures


def _nonpassive_settles(p: dict) -> bool:
    return not p["passive"] and p["regime"] in STABLE


def _pct(a: int, b: int) -> str:
    return f"{a} of {b}" + (f" ({100 * a / b:.0f} %)" if b else "")


def render_markdown(data: dict) -> str:
    """The report's text from :func:`reproduce`'s data."""
    g = data["grid"]
    pts = g["points"]
    lines = [
        "# Coulomb friction and quantisation: Abbott & Okamura and Diolaiti et al. on "
        f"{data['engine']}",
        "",
        "Generated by `hapticsim friction` (`scripts/friction.py`); every number below "
        "comes from that run. The loop is docs/loop.md's, with Coulomb friction f_c on the "
        "device joint and the exact event-driven reference of the `discrete` engine beside it. "
        "Regimes as docs/loop.md, \"Regimes\", decides them: `settles` (the force error in the "
        "2 % band over the last quarter), `steady-error` (at rest outside the band: stuck by "
        "friction), `limit-cycle`, `diverges`, and `undecided` where the run cannot tell; a "
        "wall that comes to rest is one that settles or holds a steady error.",
        "",
        "## 1. MuJoCo's friction against the exact reference",
        "",
        "Over 0.3 s: the largest |x_MuJoCo - x_exact| as a fraction of max |x_exact| (absolute, "
        "in m, where the reference never moves), the largest relative ITAE difference, and "
        "whether every run has the exact reference's regime. `events` is the engine's default: "
        "the stick and slip events located on the MuJoCo side, MuJoCo integrating the smooth "
        "stretches between them (hapticsim.engines.mujoco_friction). `constraint` is MuJoCo's "
        "own dry friction (the joint's `frictionloss`, soft, with noslip), where a stick or a "
        "slip can begin only at a MuJoCo step, at 10 and 100 RK4 steps per period.",
        "",
        "| case | share of periods stuck | " + " | ".join(
            f"{k}: x, ITAE, regime" for k in data["match"][0]["errors"]) + " |",
        "|---|---|" + "---|" * len(data["match"][0]["errors"]),
    ]
    for row in data["match"]:
        lines.append(f"| {row['case']} | {row['stuck_share']:.2f} | " + " | ".join(
            f"{row['errors'][k]:.1e}, {row['itae_errors'][k]:.1e}, "
            f"{'same' if row['same_regime'][k] else 'DIFFERS'}" for k in row["errors"]) + " |")
    worst = {k: max(r["itae_errors"][k] for r in data["match"]) for k in data["match"][0]["errors"]}
    lines += [
        "",
        "Largest ITAE difference over the cases: " + ", ".join(
            f"{k} {v:.1e}" for k, v in worst.items()) + ". With the events MuJoCo is the exact "
        "reference to round-off; the constraint's error is that of a stick or slip starting at "
        "a MuJoCo step, largest at high coupling damping, where the device stops and restarts "
        "nearly every sample and where tuning finds its optimum. `hapticsim bench` measures "
        "what each costs.",
        "",
        "## 2. Pure-spring walls on the (beta, sigma) plane",
        "",
        f"{len(pts)} rollouts of {data['duration']:g} s on {data['engine']}: K over "
        f"{min(g['axes']['stiffness']):.3g} .. {max(g['axes']['stiffness']):.3g} N/m "
        f"({len(g['axes']['stiffness'])} values), f_c in {g['axes']['coulomb']} N, q in "
        f"{g['axes']['quantization']} m, td in {g['axes']['delays']} s; c = 0, the Table 1 "
        "device at Delta = 0 (b = 0.022 N s/m, T = 1 ms, so 2b/T = 44 N/m), the coupled wall, "
        "the user's 5 N step. beta = b/(K T), sigma = f_c/(K q), tau = td/T. Regions are "
        "Diolaiti et al.'s read as quadrants of beta* = 1/2 + tau and sigma* = 1/2 "
        "(hapticsim.studies.friction): their published boundaries between the regions are curves "
        "from a describing-function analysis, and the quadrants are the straight-line reading "
        "of them compared with here.",
        "",
        "![(beta, sigma) plane](figures/fig_beta_sigma.png)",
        "",
        "| region | " + " | ".join(LABELS) + " |",
        "|---|" + "---|" * len(LABELS),
    ]
    for region in REGIONS:
        t = g["table"][region]
        lines.append(f"| {region} | " + " | ".join(str(t.get(n, 0)) for n in LABELS) + " |")
    ps, pn = g["passive_settle"], g["nonpassive_settle"]
    ao0 = [p for p in pts if p["passive"] and p["tau"] == 0]
    ao0_settle = sum(p["regime"] in STABLE for p in ao0)
    ao1 = [p for p in pts if p["passive"] and p["tau"] > 0]
    ao1_settle = sum(p["regime"] in STABLE for p in ao1)
    ok, total = g["consistent"]

    def count(pred):
        return sum(1 for p in pts if pred(p))

    visc = [p for p in pts if p["tau"] == 0 and p["beta"] < 0.5]
    visc_div = sum(p["regime"] == "diverges" for p in visc)
    delayed = [p for p in pts if p["tau"] > 0 and 0.5 < p["beta"] <= 0.5 + p["tau"]]
    delayed_div = sum(p["regime"] == "diverges" for p in delayed)
    lc_quad = [p for p in pts if p["region"] == "limit cycles"]
    lc_seen = sum(p["regime"] == "limit-cycle" for p in lc_quad)
    lc_rest = sum(p["regime"] in STABLE for p in lc_quad)
    lc_open = sum(p["regime"] == "undecided" for p in lc_quad)
    loc = [p for p in pts if p["region"] == "locally stable"]
    loc_settle = sum(p["regime"] in STABLE for p in loc)
    lines += [
        "",
        "What holds on this device, and what does not:",
        "",
        f"- **Abbott & Okamura's passivity condition, without delay**: of the walls that meet "
        f"K <= 2b/T and K <= 2 f_c/q at td = 0, {_pct(ao0_settle, len(ao0))} come to rest. "
        f"With td = 1 ms, which their condition does not model, {_pct(ao1_settle, len(ao1))} "
        f"of the walls that meet it come to rest (all delays: {_pct(*ps)}).",
        f"- **Stable without passivity (Diolaiti et al.)**: of the walls that break it, "
        f"{_pct(*pn)} still come to rest: "
        f"{count(lambda p: _nonpassive_settles(p) and p['beta'] < 0.5 and p['sigma'] >= 0.5)} "
        "break only K <= 2b/T (friction holding walls stiffer than the viscous limit), "
        f"{count(lambda p: _nonpassive_settles(p) and p['beta'] >= 0.5 and p['sigma'] < 0.5)} "
        "only the quantisation condition K <= 2 f_c/q, and "
        f"{count(lambda p: _nonpassive_settles(p) and p['beta'] < 0.5 and p['sigma'] < 0.5)} "
        "both.",
        f"- **The viscous line decides**: without delay, {_pct(visc_div, len(visc))} of the "
        "walls with beta < 1/2 diverge from the 5 N step, whatever f_c and q.",
        "- **Delay moves it to beta = 1/2 + tau**: with td = 1 ms, "
        f"{_pct(delayed_div, len(delayed))}"
        " of the walls between beta = 1/2 and 3/2 (passive by Abbott & Okamura's line, which has "
        "no delay) diverge.",
        "- **The limit-cycle quadrant** (beta > beta*, sigma < 1/2): "
        f"{_pct(lc_seen, len(lc_quad))} "
        f"of its walls keep a limit cycle, {lc_rest} come to rest (their energy taken by the "
        f"viscous damping b) and {lc_open} {'stays' if lc_open == 1 else 'stay'} undecided.",
        "- **The locally stable quadrant** (beta < beta*, sigma > 1/2): "
        f"{_pct(loc_settle, len(loc))}"
        " come to rest from the 5 N step; the rest grow from it or keep oscillating. A locally "
        "stable loop settles only from small motions, and the step is a large one.",
        f"- In all, {_pct(ok, total)} rollouts show a regime their quadrant allows "
        "(globally stable: at rest; limit cycles: a limit cycle or at rest; unstable: "
        "diverging or a limit cycle; locally stable: any verdict). "
        f"{g.get('undecided', 0)} rollouts stay undecided at the horizon's cap ({CAP} x "
        f"{data['duration']:g} s: each rollout the horizon leaves undecided is extended, "
        "doubling, up to it).",
        "",
        "## 3. Empirical Z-width with friction",
        "",
        "The root test describes only the loop without friction, so the stable region with "
        "friction is drawn from rollouts: at each of a grid of dampings the largest stiffness "
        f"whose {data['samples']}-sample rollout comes to rest (extended up to 4 x where "
        "undecided; scan and bisection, "
        "hapticsim.analysis.stability_map.settling_boundary). Case 2 device at Delta = 0 with "
        "td = 2 ms:",
        "",
        "![Z-width with friction](figures/fig_zwidth_friction.png)",
        "",
        "| f_c (N) | largest k at rest (N/m) | at c (N s/m) | linear part's largest (N/m) | "
        "ratio | k at rest / linear k at each c: median, largest (at c) | rollouts |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in data["zwidth"]:
        per_c = ("-" if r["ratio_median"] is None else
                 f"{r['ratio_median']:.3g}, {r['ratio_max']:.3g} "
                 f"(c = {r['damping_at_ratio_max']:.3g})")
        lines.append(f"| {r['coulomb']:g} | {r['max_settling_stiffness']:.4g} | "
                     f"{r['damping_at_max']:.3g} | {r['linear_max_stiffness']:.4g} | "
                     f"{r['gain']:.3g} | {per_c} | {r['rollouts']} |")
    lines += [
        "",
        "A stiffness at rest above the linear boundary is one the root test calls unstable: "
        "friction stops the growing oscillation, the device sticks, and the wall holds with the "
        "static error friction allows (|F_h - F_f| <= f_c).",
        "",
    ]
    return "\n".join(lines)
