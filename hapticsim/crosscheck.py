"""Whether two engines agree on a run: its objective within 1 % and the same regime.

MuJoCo's rollouts are checked against the exact discrete engine wherever one exists (the shipped
slider, with friction, quantisation or passivity control): :func:`compare` puts both values and
both regimes side by side and says in words where they part.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AGREEMENT", "EXACT", "compare", "has_exact_reference"]

#: Largest relative difference of the objective between two engines that counts as agreement.
AGREEMENT = 0.01
#: The reference engine.
EXACT = "discrete"


def has_exact_reference(engine: str, model=None) -> bool:
    """True when a run on ``engine`` has the exact engine to be checked against: MuJoCo on the
    shipped slider (a device model's discrete engine simulates its linearisation, not the
    device)."""
    return engine == "mujoco" and not model


def compare(engine: str, value: float, regime: str, reference: float, reference_regime: str,
            *, metric: str = "itae") -> dict:
    """``engine``'s ``value`` and ``regime`` against the exact engine's.

    Returns
    -------
    dict
        ``agree`` (the values within :data:`AGREEMENT` and the regimes the same),
        ``objective`` and ``regime`` (``{engine: ..., "discrete": ...}``),
        ``relative_difference`` (value / reference - 1; None where it is not finite) and
        ``why`` (what parts, in words; '' when they agree).
    """
    value, reference = float(value), float(reference)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (value / reference - 1.0 if reference != 0.0 else
               (0.0 if value == 0.0 else np.inf))
    finite = bool(np.isfinite(rel))
    close = (finite and abs(rel) <= AGREEMENT) or (
        not np.isfinite(value) and not np.isfinite(reference))
    same = regime == reference_regime
    why = []
    if not close:
        why.append(f"{metric.upper()} {value:.4g} on {engine} against {reference:.4g} on the "
                   f"exact engine" + (f" ({100 * rel:+.2f} %)" if finite else ""))
    if not same:
        why.append(f"regime {regime} on {engine}, {reference_regime} on the exact engine")
    return {"agree": bool(close and same), "objective": {engine: value, EXACT: reference},
            "relative_difference": float(rel) if finite else None,
            "regime": {engine: regime, EXACT: reference_regime}, "why": "; ".join(why)}
