"""One result type for every tuning method, after scipy's ``OptimizeResult``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hapticsim.loop.params import ParameterError

__all__ = ["OptimizeResult", "Status", "SearchBounds", "as_bounds"]


@dataclass(frozen=True)
class OptimizeResult:
    """The outcome of a tuning method.

    Attributes
    ----------
    x : ndarray, shape (n,)
        Best point found; for the coupling, (k in N/m, c in N s/m).
    fun : float
        Objective at ``x``.
    nfev : int
        Objective evaluations (candidate rollouts) spent.
    nit : int
        Iterations (generations) completed.
    success : bool
        True when the method ran to its stopping rule (not interrupted).
    message : str
        Why it stopped.
    history : list of dict
        One entry per iteration: ``nit``, ``nfev``, ``best`` (best objective so far),
        ``mean`` (mean objective of that iteration's population) and ``x`` (best gains so far).
    method : str
        Which method produced it.
    extra : dict
        Method-specific facts (e.g. Ziegler-Nichols' ultimate gain and period).
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    history: list = field(default_factory=list)
    method: str = ""
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Status:
    """Progress of a running method, what every method's progress callback is given.

    The optimisers (:class:`~hapticsim.tuning.optimizer.AskTell`) carry the same attributes
    themselves.

    Attributes
    ----------
    nit : int
        Iterations (rounds, lattices) completed.
    nfev : int
        Objective evaluations spent.
    best_f : float
        Best objective so far (+inf while nothing feasible was found).
    best_x : ndarray, shape (n,)
        Where it was found: genes from a search, gains from
        :func:`hapticsim.tuning.tuner.run_method`.
    done : bool
        True when the method has met its stopping rule.
    """

    nit: int
    nfev: int
    best_f: float
    best_x: np.ndarray
    done: bool = False


@dataclass(frozen=True)
class SearchBounds:
    """A search box: ``lower`` and ``upper`` arrays of shape (n,)."""

    lower: np.ndarray
    upper: np.ndarray

    @property
    def span(self) -> np.ndarray:
        return self.upper - self.lower

    @property
    def dim(self) -> int:
        return int(self.lower.size)


def as_bounds(bounds, names=None) -> SearchBounds:
    """Validate ``[(lo, hi), ...]`` (one pair per dimension) or pass a SearchBounds through.

    Raises
    ------
    ParameterError
        If a bound is not finite or a pair is reversed or empty.
    """
    if isinstance(bounds, SearchBounds):
        return bounds
    arr = np.asarray(bounds, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise ParameterError(f"bounds must be a list of (lower, upper) pairs, "
                             f"got shape {arr.shape}")
    names = names or [f"bounds of dimension {i}" for i in range(arr.shape[0])]
    for (lo, hi), name in zip(arr, names):
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ParameterError(f"{name} must be finite, got [{lo}, {hi}]")
        if not lo < hi:
            raise ParameterError(f"{name} must satisfy lower < upper, got [{lo}, {hi}]")
    return SearchBounds(lower=arr[:, 0].copy(), upper=arr[:, 1].copy())
