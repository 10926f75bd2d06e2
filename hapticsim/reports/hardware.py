"""The hardware report: what the device's sensor, filter, amplifier and transmission cost.

Two parts (docs/hardware.md):

1. the velocity cut-off under encoder quantisation, on rollouts
   (:mod:`hapticsim.studies.velocity_cutoff`): for each cut-off of the first-order and
   Butterworth filters, at two encoder steps, the largest stiffness whose wall settles with a
   force ripple within a bound, confirmed on the exact engine, and whether an ideal cut-off
   (an interior maximum) exists;
2. the root test's Z-width (:func:`hapticsim.analysis.stability_map.trace_boundary`, the
   largest stable stiffness over damping) against the velocity cut-off (both filters), the
   amplifier bandwidth and the transmission stiffness, beside the rigid ideal device's.

The scenario of both: the Table 1 device (m = 0.01 kg, b = 0.022 N s/m, T = 1 ms) at Delta = 0
with one sample of delay (:data:`hapticsim.studies.velocity_cutoff.DELAY`). :func:`reproduce`
computes every number and figure, :func:`render_markdown` writes them up.
"""

from __future__ import annotations

import numpy as np

from hapticsim.analysis.stability_map import trace_boundary
from hapticsim.loop.params import Params
from hapticsim.studies import velocity_cutoff as vc

__all__ = ["ZWIDTH_CUTOFFS", "AMPLIFIER_BANDWIDTHS", "TRANSMISSION_STIFFNESSES", "MOTOR",
           "zwidth_curves", "reproduce", "render_markdown", "FILES"]

#: The root-test grids: cut-offs (Hz, below the 500 Hz Nyquist frequency), amplifier
#: bandwidths (Hz) and transmission stiffnesses (N/m).
ZWIDTH_CUTOFFS = tuple(float(v) for v in np.geomspace(5.0, 450.0, 13))
AMPLIFIER_BANDWIDTHS = tuple(float(v) for v in np.geomspace(10.0, 10000.0, 13))
TRANSMISSION_STIFFNESSES = tuple(float(v) for v in np.geomspace(1e2, 1e7, 21))
#: The flexible transmission's motor side, stated: half the handle's mass, and small motor and
#: transmission dampers (a tenth of the handle's b, and 0.01 N s/m).
MOTOR = {"motor_mass": 0.005, "motor_damping": 0.0022, "transmission_damping": 0.01}
#: The files the report writes (relative to its folder).
FILES = ("hardware.md", "hardware.json", "figures/fig_cutoff_study.png",
         "figures/fig_zwidth_hardware.png")


def _zmax(params: Params) -> float | None:
    k = trace_boundary(params).max_stable_stiffness
    return float(k) if np.isfinite(k) and k > 0 else None


def zwidth_curves(base: Params, *, cutoffs=ZWIDTH_CUTOFFS, bandwidths=AMPLIFIER_BANDWIDTHS,
                  stiffnesses=TRANSMISSION_STIFFNESSES, motor=None) -> dict:
    """The root test's largest stable stiffness (N/m; None where none is stable) of ``base``
    with each velocity filter over ``cutoffs`` (Hz), with an amplifier over ``bandwidths``
    (Hz) and with a flexible transmission over ``stiffnesses`` (N/m; ``motor``: motor_mass,
    motor_damping, transmission_damping, default :data:`MOTOR`), and the rigid ideal device's
    (``rigid``) and that of a rigid device carrying the motor's mass and damping too
    (``rigid_with_motor``, the transmission's stiff limit)."""
    m = dict(MOTOR if motor is None else motor)
    rigid = trace_boundary(base)
    out = {"rigid": rigid.max_stable_stiffness, "rigid_damping": rigid.damping_at_max,
           "cutoff": {}}
    for f in vc.FILTERS:
        out["cutoff"][f] = {"cutoff": list(cutoffs), "stiffness": [
            _zmax(base.with_(velocity_filter=f, velocity_cutoff=fc)) for fc in cutoffs]}
    out["amplifier"] = {"bandwidth": list(bandwidths), "stiffness": [
        _zmax(base.with_(amplifier_bandwidth=fa)) for fa in bandwidths]}
    reduced = m["motor_mass"] * base.plant_mass / (m["motor_mass"] + base.plant_mass)
    both = base.with_(mass=base.mass + m["motor_mass"],
                      device_damping=base.device_damping + m["motor_damping"])
    out["transmission"] = {
        **m, "stiffness_t": list(stiffnesses),
        "stiffness": [_zmax(base.with_(transmission_stiffness=kt, **m)) for kt in stiffnesses],
        # The transmission's own mode sqrt(k_t / m_r) / (2 pi), m_r the reduced mass of the
        # motor side and the handle, and the k_t that puts it at the Nyquist frequency.
        "mode_hz": [float(np.sqrt(kt / reduced) / (2 * np.pi)) for kt in stiffnesses],
        "nyquist_k_t": float(reduced * (2 * np.pi * 0.5 / base.period) ** 2),
        "rigid_with_motor": trace_boundary(both).max_stable_stiffness}
    return out


def reproduce(*, engine: str = "mujoco", duration: float = vc.DURATION, points: int = 7,
              dampings: int = 5, filters=vc.FILTERS, quantizations=None, progress=None
              ) -> tuple[dict, dict]:
    """Every number and figure of the report: (data, {file name: PNG bytes}).

    Parameters
    ----------
    engine : str
        The rollouts' engine.
    duration : float
        The rollouts' horizon, s; the exact engine confirms over
        :data:`hapticsim.studies.velocity_cutoff.LONG` times it.
    points : int
        Cut-offs of the study's grid (:func:`hapticsim.studies.velocity_cutoff.cutoff_grid`).
    dampings : int
        Dampings of the study's grid.
    filters : sequence of str
        The study's filters.
    quantizations : sequence of float, optional
        The study's encoder steps, m (default
        :data:`hapticsim.studies.velocity_cutoff.QUANTIZATIONS`).
    """
    from hapticsim.output.plot_hardware import plot_cutoff_study, plot_zwidth_hardware

    say = progress or (lambda text: None)
    study = vc.run_study(quantizations=tuple(quantizations or vc.QUANTIZATIONS),
                         filters=tuple(filters), cutoffs=vc.cutoff_grid(points),
                         dampings=dampings, engine=engine, duration=duration, progress=say)
    say("Z-width against cut-off, amplifier bandwidth and transmission stiffness (root test)")
    base = vc.scenario(0.0)
    zw = zwidth_curves(base, cutoffs=ZWIDTH_CUTOFFS, bandwidths=AMPLIFIER_BANDWIDTHS,
                       stiffnesses=TRANSMISSION_STIFFNESSES)
    data = {"scenario": {"mass": base.mass, "device_damping": base.device_damping,
                         "period": base.period, "delay": base.delay,
                         "uncertainty": base.uncertainty, "force": base.force},
            "study": study.to_dict(), "zwidth": zw}
    curves = data["study"]["curves"]
    figures = {
        "fig_cutoff_study.png": plot_cutoff_study(
            curves, rigid=study.rigid_max_stiffness,
            title=f"largest wall that settles with ripple <= {100 * study.ripple_bound:g} % of "
                  f"F_h on {engine} ({duration:g} s rollouts): Table 1 device, td = "
                  f"{base.delay * 1e3:g} ms, Delta = 0"),
        "fig_zwidth_hardware.png": plot_zwidth_hardware(
            zw, title=f"root test, Table 1 device, td = {base.delay * 1e3:g} ms, Delta = 0")}
    return data, figures


def _k(v) -> str:
    return "none" if v is None or not np.isfinite(v) or v <= 0 else f"{v:.4g}"


def _verdict(row) -> str:
    if row is None:
        return "-"
    rp = "-" if row["ripple"] is None else f"{row['ripple']:.3g} N"
    return f"{'held' if row['held'] else 'not held'} ({row['regime']}, ripple {rp})"


def _study_rows(s: dict) -> list:
    out = ["| q (mm) | filter | f_v (Hz) | held k (N/m) | at c (N s/m) | next k up, not held "
           "| ripple (N) | root test, q = 0 (N/m) | exact, same horizon: held / next | exact, "
           f"{s['long_duration']:g} s: held / next | flag |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    seen = set()
    for cv in s["curves"]:
        # The unfiltered point, shared by a q's curves, once before its first curve.
        pts = [] if cv["quantization"] in seen else [cv["unfiltered"]] + (
            [cv["adaptive"]] if cv.get("adaptive") else [])
        seen.add(cv["quantization"])
        for p in pts + cv["points"]:
            ex = p["exact"]
            flag = []
            if not p["engines_agree"]:
                flag.append("engines differ")
            if not p["confirmed"]:
                flag.append("not held over the long horizon")
            if p["failing_holds_long"]:
                flag.append("next k holds over the long horizon")
            if p["top_of_scan"] and p["stiffness"] > 0:
                flag.append("top of the scan")
            same = ex.get("same", {})
            lng = ex.get("long", {})
            out.append(
                f"| {p['quantization'] * 1e3:g} | {p['velocity_filter']} | "
                f"{'-' if p['cutoff'] is None else format(p['cutoff'], '.3g')} | "
                f"{_k(p['stiffness'])} | "
                f"{'-' if p['stiffness'] <= 0 else format(p['best_damping'], '.3g')} | "
                f"{_k(p['failing'])} | "
                f"{'-' if p['ripple'] is None else format(p['ripple'], '.3g')} | "
                f"{_k(p['linear_stiffness'])} | {_verdict(same.get('held'))} / "
                f"{_verdict(same.get('failing'))} | {_verdict(lng.get('held'))} / "
                f"{_verdict(lng.get('failing'))} | {'; '.join(flag) or '-'} |")
    return out


def ideal_cutoff_words(cv: dict, rtol: float) -> str:
    """One line on a curve's ideal cut-off: where the stiffness peaks, whether the peak is
    interior and, where not, why (``rtol``: the search's precision)."""
    q = cv["quantization"] * 1e3
    plain = cv["unfiltered"]["stiffness"]
    if cv["best_cutoff"] is None:
        return f"q = {q:g} mm, {cv['velocity_filter']}: no cut-off of the grid holds a wall."
    best = f"f_v = {cv['best_cutoff']:.3g} Hz ({cv['best_stiffness']:.4g} N/m"
    edges = (cv["points"][0]["cutoff"], cv["points"][-1]["cutoff"])
    margin = cv["best_stiffness"] * (1.0 - 2.0 * rtol)
    if cv["interior"]:
        where = (f"an interior maximum at {best}, {cv['best_stiffness'] / plain:.2g} x the "
                 f"unfiltered loop's {plain:.4g} N/m)" if plain > 0 else
                 f"an interior maximum at {best}; the unfiltered loop holds none)")
    elif cv["best_cutoff"] in edges:
        where = (f"no interior maximum: the best cut-off is the grid's edge, {best}); the "
                 f"unfiltered loop holds {plain:.4g} N/m")
    elif plain >= margin:
        where = (f"no interior maximum: the best cut-off of the grid is {best}), but the "
                 f"unfiltered loop holds more, {plain:.4g} N/m")
    else:
        where = (f"no interior maximum: the best cut-off of the grid is {best}), within the "
                 f"search's precision of an end of the grid; the unfiltered loop holds "
                 f"{plain:.4g} N/m")
    return f"q = {q:g} mm, {cv['velocity_filter']}: {where}."


def adaptive_words(cv: dict) -> str:
    """One line on the adaptive-window estimate at a curve's q, beside the unfiltered loop and
    the curve's best cut-off ("" where it was not run)."""
    win = cv.get("adaptive")
    if not win:
        return ""
    q = cv["quantization"] * 1e3
    k = win["stiffness"]
    plain = cv["unfiltered"]["stiffness"]
    held_word = (f"holds {k:.4g} N/m" + ("" if win["confirmed"] and win["engines_agree"]
                                         else " (flagged: see the table)")
                 if k > 0 else "holds no wall")
    return (f"q = {q:g} mm, adaptive window (no cut-off): {held_word}, against "
            f"{plain:.4g} N/m unfiltered.")


def render_markdown(data: dict) -> str:
    """The report's text from :func:`reproduce`'s data."""
    sc, s, zw = data["scenario"], data["study"], data["zwidth"]
    bound = s["ripple_bound"] * abs(sc["force"])
    lines = [
        "# Device effects: velocity filter under quantisation, amplifier, transmission",
        "",
        "Generated by `hapticsim hardware` (`scripts/hardware.py`); every number comes from "
        "that run (docs/hardware.md explains how to read it). Scenario: the paper's Table 1 "
        f"device (m = {sc['mass']:g} kg, b = {sc['device_damping']:g} N s/m, T = "
        f"{sc['period'] * 1e3:g} ms) at Delta = {sc['uncertainty']:g} (the device as "
        f"identified: the report isolates the hardware) with td = {sc['delay'] * 1e3:g} ms (one "
        "sample of transport delay; the paper's case 2, td = 10 ms, leaves a Z-width of about "
        "70 N/m, where the encoder's k q is too small to matter), F_h = "
        f"{sc['force']:g} N step.",
        "",
        "## 1. The velocity cut-off under encoder quantisation (rollouts)",
        "",
        f"Encoder steps q = {', '.join(f'{c * 1e3:g} mm' for c in sorted({cv['quantization'] for cv in s['curves']}))}"  # noqa: E501
        " (1e-5 m is typical of a Phantom-class encoder at the handle, 1e-4 m a coarse one). "
        "Unfiltered, the backward-difference velocity jumps in steps of q / T (the damper "
        "turns them into force steps c q / T) and the held position force jumps by k q; a "
        "filter takes the noise out and puts phase lag in. A wall (k, c) is **held** when its "
        f"{s['duration']:g} s rollout on {s['engine']} settles (`settles`: |e| within 2 % of "
        "F_h over the last quarter, the force's peak to peak there within it too, no growing "
        "oscillation; docs/loop.md, \"Regimes\") and its **ripple**, the held force's peak to "
        "peak over the last quarter of the horizon, is at most "
        f"{100 * s['ripple_bound']:g} % of F_h = {bound:.3g} N. For each cut-off the largest "
        "held stiffness is searched on each damping of the grid "
        + ", ".join(f"{c:.3g}" for c in s["curves"][0]["points"][0]["damping"])
        + f" N s/m (geometric, from 1/32 of the rigid loop's best damping, "
        f"{s['rigid_best_damping']:.3g} N s/m, up to it: quantisation noise allows little "
        f"damping), by a scan up to 1.25 x the filtered loop's root-test boundary at that c and "
        f"bisection to {100 * s['rtol']:g} %; the best over the grid is the point. "
        "Both verdicts a point rests on (that k held, the next k up not) are run again on the "
        "exact engine over the same horizon and over "
        f"{s['long_duration']:g} s; `held` means held within the horizon, so a next k that "
        "holds over the long horizon failed by settling slowly (noted, not a disagreement).",
        "",
        "![held stiffness against cut-off](figures/fig_cutoff_study.png)",
        "",
    ]
    lines += _study_rows(s)
    lines += ["", "**Is there an ideal cut-off?**", ""]
    lines += [f"- {ideal_cutoff_words(cv, s['rtol'])}" for cv in s["curves"]]
    seen = set()
    for cv in s["curves"]:
        words = adaptive_words(cv)
        if words and cv["quantization"] not in seen:
            seen.add(cv["quantization"])
            lines.append(f"- {words}")
    # every filtered point, and once per q the unfiltered and the adaptive-window points
    n_pts = sum(len(cv["points"]) for cv in s["curves"]) + sum(
        1 + bool(cv.get("adaptive")) for cv in
        {cv["quantization"]: cv for cv in s["curves"]}.values())
    slow = sum(bool(p["failing_holds_long"]) for cv in s["curves"] for p in cv["points"])
    lines += ["", f"Exact engine: {s['disagreements']} of {n_pts} points flagged (engines "
              "differing over the same horizon, or the held wall not held over the long one); "
              f"on {slow} of the filtered points the next k up holds over "
              f"{s['long_duration']:g} s (it settles, but later than the rollout's horizon "
              "shows).", ""]
    lines += ["## 2. Z-width against cut-off, amplifier bandwidth and transmission stiffness "
              "(root test)", "",
              "The exact boundary's largest stable stiffness over damping "
              "(`trace_boundary(params).max_stable_stiffness`, no quantisation), against the "
              f"rigid ideal device's {zw['rigid']:.4g} N/m (at c = {zw['rigid_damping']:.3g} N "
              "s/m).", "", "![Z-width against hardware](figures/fig_zwidth_hardware.png)", "",
              "| f_v (Hz) | " + " | ".join(f"{f} (N/m)" for f in zw["cutoff"]) + " |",
              "|---" * (1 + len(zw["cutoff"])) + "|"]
    cut = next(iter(zw["cutoff"].values()))["cutoff"]
    for i, fc in enumerate(cut):
        lines.append(f"| {fc:.3g} | " + " | ".join(_k(cv["stiffness"][i])
                                                    for cv in zw["cutoff"].values()) + " |")
    amp = zw["amplifier"]
    lines += ["", "First-order amplifier F' = (u - F) / tau, tau = 1 / (2 pi f_a):", "",
              "| f_a (Hz) | Z-width (N/m) | of the rigid ideal |", "|---|---|---|"]
    for fa, k in zip(amp["bandwidth"], amp["stiffness"]):
        lines.append(f"| {fa:.3g} | {_k(k)} | {(k or 0) / zw['rigid']:.2f} |")
    tr = zw["transmission"]
    lines += ["", f"Flexible transmission: motor side m_m = {tr['motor_mass']:g} kg (half the "
              f"handle's mass), b_m = {tr['motor_damping']:g} N s/m, transmission damper b_t = "
              f"{tr['transmission_damping']:g} N s/m; the coupling acts and the encoder reads on "
              "the motor side. The transmission's mode sqrt(k_t / m_r) / (2 pi) (m_r the reduced "
              f"mass) reaches the Nyquist frequency at k_t = {tr['nyquist_k_t']:.4g} N/m; the "
              "stiff limit is the rigid device carrying the motor too, "
              f"{tr['rigid_with_motor']:.4g} N/m.", "",
              "| k_t (N/m) | mode (Hz) | Z-width (N/m) | of the rigid ideal |",
              "|---|---|---|---|"]
    for kt, f, k in zip(tr["stiffness_t"], tr["mode_hz"], tr["stiffness"]):
        lines.append(f"| {kt:.3g} | {f:.4g} | {_k(k)} | {(k or 0) / zw['rigid']:.2f} |")
    lines.append("")
    return "\n".join(lines)
