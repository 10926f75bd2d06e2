"""Whether two engines agree on a run: its objective within 1 % and the same regime.

MuJoCo's rollouts are checked against the exact discrete engine wherever one exists (the shipped
slider, with friction, quantisation or passivity control): :func:`compare` puts both values and
both regimes side by side and says in words where they part.

Some loops amplify round-off: a switching law (TDPA's controller, a quantiser, friction at the
edge of breakaway) can take another branch on a difference of 1e-12, and from then on the two
runs are different samples of the same chaotic motion. MuJoCo's RK4 and the exact
discretisation differ by about 1e-11 of the motion per period, so on such a loop their
objectives may differ by percents while neither is wrong. :func:`sensitivity` measures it: the
exact engine's own objective when k moves by a part in 1e12 and 1e10. Where the engines'
difference is within twice that, with the same regime, they agree within the loop's
sensitivity, and the verdict says so.
"""

from __future__ import annotations

import numpy as np

from hapticsim.analysis.metrics import compute_metrics
from hapticsim.engines import simulate

__all__ = ["AGREEMENT", "EXACT", "PERTURBATIONS", "compare", "has_exact_reference",
           "sensitivity"]

#: Largest relative difference of the objective between two engines that counts as agreement.
AGREEMENT = 0.01
#: The reference engine.
EXACT = "discrete"
#: Relative changes of k with which :func:`sensitivity` probes a loop.
PERTURBATIONS = (1e-12, -1e-12, 1e-10, -1e-10)


def sensitivity(params, stiffness: float, damping: float, *, duration: float,
                metric: str = "itae") -> float:
    """The largest relative change of ``metric`` on the exact engine when k moves by the
    :data:`PERTURBATIONS`: how much the loop itself amplifies round-off (0 for a loop that
    does not)."""

    k = float(stiffness) * (1.0 + np.array((0.0,) + PERTURBATIONS))
    tr = simulate(params, np.column_stack([k, np.full(k.size, float(damping))]), engine=EXACT,
                  duration=duration)
    values = getattr(compute_metrics(tr), metric)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(values[1:] / values[0] - 1.0)
    return float(np.nanmax(rel)) if np.isfinite(rel).any() else 0.0


def has_exact_reference(engine: str, model=None) -> bool:
    """True when a run on ``engine`` has the exact engine to be checked against: MuJoCo on the
    shipped slider (a device model's discrete engine simulates its linearisation, not the
    device)."""
    return engine == "mujoco" and not model


def compare(engine: str, value: float, regime: str, reference: float, reference_regime: str,
            *, metric: str = "itae", sensitivity=None) -> dict:
    """``engine``'s ``value`` and ``regime`` against the exact engine's.

    ``sensitivity``: None, or a callable returning the loop's own sensitivity
    (:func:`sensitivity`), called only where the values part by more than :data:`AGREEMENT`.

    Returns
    -------
    dict
        ``agree`` (the values within :data:`AGREEMENT`, or within twice the loop's
        sensitivity, and the regimes the same), ``objective`` and ``regime``
        (``{engine: ..., "discrete": ...}``), ``relative_difference`` (value / reference - 1;
        None where it is not finite), ``sensitivity`` (where measured) and ``why`` (what parts,
        or why a difference is the loop's and not an engine's, in words; '' when they agree
        within 1 %).
    """
    value, reference = float(value), float(reference)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (value / reference - 1.0 if reference != 0.0 else
               (0.0 if value == 0.0 else np.inf))
    finite = bool(np.isfinite(rel))
    close = (finite and abs(rel) <= AGREEMENT) or (
        not np.isfinite(value) and not np.isfinite(reference))
    same = regime == reference_regime
    why, sens, chaotic = [], None, False
    if not close and finite and sensitivity is not None:
        sens = float(sensitivity())
        chaotic = same and abs(rel) <= 2.0 * sens
    if not close:
        why.append(f"{metric.upper()} {value:.4g} on {engine} against {reference:.4g} on the "
                   f"exact engine" + (f" ({100 * rel:+.2f} %)" if finite else ""))
        if chaotic:
            why[-1] += (f", within the loop's own sensitivity to round-off (the exact engine "
                        f"moves by {100 * sens:.3g} % when k changes by a part in 1e10)")
    if not same:
        why.append(f"regime {regime} on {engine}, {reference_regime} on the exact engine")
    return {"agree": bool((close or chaotic) and same),
            "objective": {engine: value, EXACT: reference},
            "relative_difference": float(rel) if finite else None,
            "sensitivity": sens, "within_sensitivity": bool(chaotic),
            "regime": {engine: regime, EXACT: reference_regime}, "why": "; ".join(why)}
