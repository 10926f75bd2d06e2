"""The ask/tell core shared by the paper's optimisers, and the thin loop that drives one.

An optimiser proposes a population with :meth:`AskTell.ask`, is told its objective values with
:meth:`AskTell.tell`, and says when it is :attr:`AskTell.done`. :func:`run` is the loop; Ctrl-C
inside it ends the run cleanly with the best point found so far (``success`` False).
"""

from __future__ import annotations

import numpy as np

from .result import OptimizeResult, as_bounds

__all__ = ["AskTell", "run"]


class AskTell:
    """Bookkeeping common to every population method: bounds, rng, best point, history.

    Subclasses implement ``ask`` and ``_advance(x, f)`` (produce the next population) and set
    ``self._done`` / ``self._message`` when their stopping rule fires.
    """

    method = "ask-tell"

    def __init__(self, bounds, *, max_iterations: int, rng=None, names=None):
        self.bounds = as_bounds(bounds, names)
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise ValueError(f"the iteration count must be a whole number >= 1, got {max_iterations!r}")
        self.max_iterations = int(max_iterations)
        self.rng = np.random.default_rng(rng)  # the one place an rng argument is normalised
        self.nit = 0
        self.nfev = 0
        self.best_x = None
        self.best_f = np.inf
        self.history: list[dict] = []
        self._done = False
        self._message = ""

    @property
    def done(self) -> bool:
        return self._done

    def ask(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _advance(self, x: np.ndarray, f: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def tell(self, x, f) -> None:
        """Report the objective values ``f`` (shape (n,)) of the population ``x`` (shape (n, dim)).

        Non-finite values count as +inf (worse than anything finite).
        """
        if self._done:
            raise RuntimeError(f"{self.method} is done: {self._message}")
        x = np.asarray(x, dtype=float)
        f = np.asarray(f, dtype=float).copy()
        if f.shape != (x.shape[0],):
            raise ValueError(f"expected {x.shape[0]} objective values, got shape {f.shape}")
        f[~np.isfinite(f)] = np.inf
        self.nfev += f.size
        i = int(np.argmin(f))
        if f[i] < self.best_f or self.best_x is None:
            self.best_f, self.best_x = float(f[i]), x[i].copy()
        self.nit += 1
        finite = f[np.isfinite(f)]
        self.history.append({"nit": self.nit, "nfev": self.nfev, "best": self.best_f,
                             "mean": float(finite.mean()) if finite.size else float("inf"),
                             "x": self.best_x.tolist()})
        if self.nit >= self.max_iterations:
            self._done, self._message = True, f"reached {self.max_iterations} iterations"
        self._advance(x, f)

    def result(self, *, interrupted: bool = False) -> OptimizeResult:
        """The best point so far as an :class:`OptimizeResult`."""
        message = "interrupted" if interrupted else (self._message or "not finished")
        x = self.best_x if self.best_x is not None else np.full(self.bounds.dim, np.nan)
        return OptimizeResult(x=np.array(x), fun=self.best_f, nfev=self.nfev, nit=self.nit,
                              success=self._done and not interrupted, message=message,
                              history=list(self.history), method=self.method)


def run(optimizer: AskTell, objective, *, callback=None) -> OptimizeResult:
    """Drive ``optimizer`` on ``objective`` (a function of an (n, dim) array returning (n,)).

    Parameters
    ----------
    optimizer : AskTell
    objective : callable
        Batch objective.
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
            optimizer.tell(x, objective(x))
            if callback is not None:
                callback(optimizer)
    except KeyboardInterrupt:
        return optimizer.result(interrupted=True)
    return optimizer.result()
