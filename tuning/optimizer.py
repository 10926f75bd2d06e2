"""The ask/tell core shared by the paper's optimisers, and the thin loop that drives one.

An optimiser proposes a population with :meth:`AskTell.ask`, is told its objective values with
:meth:`AskTell.tell`, and says when it is :attr:`AskTell.done`. :func:`run` is the loop; Ctrl-C
inside it ends the run cleanly with the best point found so far (``success`` False).

Constraints are handled feasibility first (Deb's rules, Deb 2000): ``tell`` may be given a
constraint violation per candidate (0 where feasible), and candidates are then ranked by
(violation, objective) lexicographically: a feasible candidate beats every infeasible one, two
feasible ones compare by objective, two infeasible ones by violation. Without violations every
candidate is feasible and the ranking is the objective's.
"""

from __future__ import annotations

import numpy as np
from hapticsim.tuning.result import OptimizeResult, as_bounds

from hapticsim.loop.params import ParameterError

__all__ = ["AskTell", "run", "better", "ranking"]


def better(f, v, f_ref, v_ref) -> np.ndarray:
    """True where (f, v) beats (f_ref, v_ref) under Deb's rules (element-wise)."""
    return (v < v_ref) | ((v == v_ref) & (f < f_ref))


def ranking(f, v) -> np.ndarray:
    """Indices that sort candidates best first under Deb's rules (stable for ties)."""
    return np.lexsort((f, v))


class AskTell:
    """Bookkeeping common to every population method: bounds, rng, best point, history.

    Subclasses implement ``ask`` and ``_advance(x, f, v)`` (produce the next population from
    objective values and violations) and set
    ``self._done`` / ``self._message`` when their stopping rule fires.
    """

    method = "ask-tell"

    def __init__(self, bounds, *, max_iterations: int, rng=None, names=None):
        self.bounds = as_bounds(bounds, names)
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise ParameterError(f"the iteration count must be a whole number >= 1, "
                                 f"got {max_iterations!r}")
        self.max_iterations = int(max_iterations)
        self.rng = np.random.default_rng(rng)  # the one place an rng argument is normalised
        self.nit = 0
        self.nfev = 0
        self.best_x = None
        self.best_f = np.inf
        self.best_violation = np.inf
        self.history: list[dict] = []
        self._done = False
        self._message = ""

    @property
    def done(self) -> bool:
        return self._done

    def ask(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self, x: np.ndarray, f: np.ndarray,
                 v: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def tell(self, x, f, violation=None) -> None:
        """Report the objective values ``f`` (shape (n,)) of the population ``x`` (shape (n, dim)).

        Non-finite values count as +inf (worse than anything finite). ``violation`` (shape (n,),
        >= 0, 0 where feasible) ranks the candidates feasibility first; None means all feasible.
        """
        if self._done:
            raise RuntimeError(f"{self.method} is done: {self._message}")
        x = np.asarray(x, dtype=float)
        f = np.asarray(f, dtype=float).copy()
        if f.shape != (x.shape[0],):
            raise ValueError(f"expected {x.shape[0]} objective values, got shape {f.shape}")
        v = (np.zeros(f.shape) if violation is None
             else np.asarray(violation, dtype=float).copy())
        if v.shape != f.shape:
            raise ValueError(f"expected {f.size} violations, got shape {v.shape}")
        f[~np.isfinite(f)] = np.inf
        f[v > 0] = np.inf                      # an infeasible candidate has no objective value
        v[~(v >= 0)] = np.inf                  # NaN or negative: as bad as can be
        self.nfev += f.size
        i = int(ranking(f, v)[0])
        if self.best_x is None or better(f[i], v[i], self.best_f, self.best_violation):
            self.best_f, self.best_violation, self.best_x = float(f[i]), float(v[i]), x[i].copy()
        self.nit += 1
        finite = f[np.isfinite(f)]
        self.history.append({"nit": self.nit, "nfev": self.nfev, "best": self.best_f,
                             "mean": float(finite.mean()) if finite.size else float("inf"),
                             "x": self.best_x.tolist()})
        if self.nit >= self.max_iterations:
            self._done, self._message = True, f"reached {self.max_iterations} iterations"
        self._advance(x, f, v)

    def result(self, *, interrupted: bool = False) -> OptimizeResult:
        """The best point so far as an :class:`OptimizeResult`."""
        message = "interrupted" if interrupted else (self._message or "not finished")
        x = self.best_x if self.best_x is not None else np.full(self.bounds.dim, np.nan)
        return OptimizeResult(x=np.array(x), fun=self.best_f, nfev=self.nfev, nit=self.nit,
                              success=self._done and not interrupted, message=message,
                              history=list(self.history), method=self.method,
                              extra={"violation": self.best_violation})


def run(optimizer: AskTell, objective, *, callback=None) -> OptimizeResult:
    """Drive ``optimizer`` on ``objective`` (a function of an (n, dim) array returning (n,)).

    Parameters
    ----------
    optimizer : AskTell
    objective : callable
        Batch objective: an (n,) array of values, or a pair (values, violations) for a
        constrained problem (see :meth:`AskTell.tell`).
    callback : callable, optional
        ``callback(optimizer)`` after every tell (progress lines, checkpoints).

    Returns
    -------
    OptimizeResult
        ``success`` is False and ``message`` "interrupted" if Ctrl-C stopped the loop.
    """
    try:
        while not optimizer.done:
            x = optimizer.ask()
            out = objective(x)
            if isinstance(out, tuple):
                optimizer.tell(x, *out)
            else:
                optimizer.tell(x, out)
            if callback is not None:
                callback(optimizer)
    except KeyboardInterrupt:
        return optimizer.result(interrupted=True)
    return optimizer.result()
