"""One gain pair of a study and what the project computes of it (:class:`Row`), and its
stability verdict in words.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hapticsim.tuning.confirm import Check
from hapticsim.tuning.result import OptimizeResult

from hapticsim.analysis.regime import STABLE
from hapticsim.output.io import json_ready

__all__ = ["Row", "verdict"]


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
