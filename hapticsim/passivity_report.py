"""The passivity-control report: what TDPA and energy bounding do, measured on MuJoCo.

For the paper's Table 5 pairs in case 2 and for stiff pure springs at td = 0, 1 and 10 ms, each
controller's outcome (bounded or not, the regime, the penetration against F_h / k, the force's
peak-to-peak ripple over the last quarter of the run, ITAE), and the largest settling stiffness
from rollouts with each controller beside the plain loop's. :func:`reproduce` computes it,
:func:`render_markdown` writes it up; every number comes from the run.
"""

from __future__ import annotations

import numpy as np

from .engines import simulate
from .metrics import compute_metrics
from .paper import TABLE5
from .params import PASSIVITY_CONTROLS, Params
from .regime import classify
from .stability_map import settling_boundary, trace_boundary

__all__ = ["SPRINGS", "outcomes", "reproduce", "render_markdown"]

#: Pure springs (N/m) and delays (s) of the stiff-spring table, on the nominal Table 1 device.
SPRINGS = {"stiffness": (100.0, 300.0, 1000.0, 3000.0), "delays": (0.0, 0.001, 0.01)}


def outcomes(params: Params, gains, *, engine: str = "mujoco", duration: float = 2.0) -> list:
    """One dict per (gain pair, controller): bounded, regime, largest |x| (m), F_h / k (m),
    ripple (N, peak to peak over the last quarter), ITAE."""
    out = []
    g = np.asarray(gains, dtype=float).reshape(-1, 2)
    for control in PASSIVITY_CONTROLS:
        tr = simulate(params.with_(passivity_control=control), g, engine=engine,
                      duration=duration)
        reg = classify(tr)
        m = compute_metrics(tr)
        n = tr.t.size
        ripple = np.ptp(tr.force[:, 3 * n // 4:], axis=1)
        for i in range(g.shape[0]):
            out.append({"control": control, "stiffness": float(g[i, 0]),
                        "damping": float(g[i, 1]), "bounded": not bool(tr.diverged[i]),
                        "diverged_at": tr.diverged_at(i), "regime": reg.describe(i),
                        "max_penetration": float(np.abs(tr.x[i]).max()),
                        "static_penetration": abs(params.force) / float(g[i, 0]),
                        "ripple": float(ripple[i]) if not tr.diverged[i] else None,
                        "itae": float(m.itae[i])})
    return out


def _zwidth(engine: str, samples: int, points: int) -> list:
    rows = []
    for label, base in (("case 2 (td = 10 ms, Delta = 1)", Params()),
                        ("td = 2 ms, Delta = 0", Params(delay=0.002, uncertainty=0.0))):
        lin = trace_boundary(base)
        c = np.linspace(float(lin.damping[-1]) / points, float(lin.damping[-1]), points)
        for control in PASSIVITY_CONTROLS:
            fb = settling_boundary(base.with_(passivity_control=control), c,
                                   4.0 * lin.max_stable_stiffness, engine=engine,
                                   samples=samples, linear_max=lin.max_stable_stiffness)
            rows.append({"scenario": label, "control": control,
                         "max_settling_stiffness": fb.max_settling_stiffness,
                         "damping_at_max": fb.damping_at_max,
                         "linear_max_stiffness": lin.max_stable_stiffness,
                         "top_of_scan": fb.max_settling_stiffness
                         >= 0.999 * 4.0 * lin.max_stable_stiffness,
                         "rollouts": fb.rollouts})
    return rows


def reproduce(*, engine: str = "mujoco", duration: float = 2.0, samples: int = 1500,
              points: int = 6, progress=None) -> dict:
    """Every number of the report."""
    say = progress or (lambda text: None)
    say("Table 5 pairs")
    table5 = outcomes(Params(), [(r.gains.stiffness, r.gains.damping) for r in TABLE5.values()],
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
    return {"engine": engine, "duration": duration, "samples": samples, "table5": table5,
            "springs": springs, "zwidth": _zwidth(engine, samples, points)}


def _fmt(v, spec):
    return "-" if v is None else format(v, spec)


def _outcome_cells(r: dict) -> str:
    """The table cells control .. ripple of one outcome row of :func:`outcomes`."""
    bounded = "yes" if r["bounded"] else f"no (at {r['diverged_at']:g} s)"
    return (f"{r['control']} | {bounded} | {r['regime']} | {r['max_penetration']:.3g} | "
            f"{r['static_penetration']:.3g} | {_fmt(r['ripple'], '.3g')}")


def render_markdown(data: dict) -> str:
    """The report's text from :func:`reproduce`'s data."""
    lines = [
        f"# Passivity control on {data['engine']}: TDPA and energy bounding",
        "",
        "Generated by `hapticsim passivity` (`scripts/passivity_study.py`); every number comes "
        "from that run. Controllers as docs/loop.md, \"Passivity control\", defines them: "
        "`tdpa` the sampled passivity observer and controller at the device port, `eba` the "
        "energy-bounding reservoir (the port's energy plus the device damping's dissipation) "
        "with |F_f| <= 2 sqrt(b_D R / T). Runs of "
        f"{data['duration']:g} s, F_h = 5 N; ripple: the held force's peak to peak over the "
        "last quarter; max |x| against the static penetration F_h / k; within the bounds: the "
        "run never left the divergence bounds (|x| < 1 km, |F_f| < 1000 F_h), the regime says "
        "whether it still grows.",
        "",
        "## 1. The paper's Table 5 pairs, case 2 (td = 10 ms, Delta = 1)",
        "",
        "| pair | control | within the bounds | regime | max abs x (m) | F_h/k (m) | ripple (N) "
        "| ITAE |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in data["table5"]:
        lines.append(f"| {r['pair']} | {_outcome_cells(r)} | {r['itae']:.4g} |")
    lines += ["", "## 2. Stiff pure springs (c = 0), Table 1 device at Delta = 0", "",
              "| td (ms) | k (N/m) | control | within the bounds | regime | max abs x (m) | "
              "F_h/k (m) | ripple (N) |", "|---|---|---|---|---|---|---|---|"]
    for r in data["springs"]:
        lines.append(f"| {r['delay'] * 1e3:g} | {r['stiffness']:g} | {_outcome_cells(r)} |")
    lines += ["", "## 3. Empirical Z-width with each controller", "",
              f"The largest stiffness whose {data['samples']}-sample rollout settles, at each of "
              "a grid of dampings (scan and bisection on rollouts, up to 4 x the linear part's "
              "largest stable stiffness):", "",
              "| scenario | control | largest settling k (N/m) | at c (N s/m) | linear part (N/m) "
              "| rollouts |", "|---|---|---|---|---|---|"]
    for r in data["zwidth"]:
        top = " (top of the scan)" if r["top_of_scan"] else ""
        lines.append(f"| {r['scenario']} | {r['control']} | "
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
                   for c, r in zn.items() if c != "none") + "."), ""]
    return "\n".join(lines)
