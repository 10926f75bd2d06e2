"""The paper's genetic algorithm (section 4.1, Table 3), real-coded and vectorised.

The paper cites an "improved GA" (Ohri et al., 2014) without its population size, selection,
crossover or mutation settings (docs/loop.md, misprint 7). This implementation follows section 4.1's
steps with these documented choices, all exposed as options:

- real-coded genes, initial population uniform in the bounds (step 1);
- tournament selection of size 3 (step 4, "probabilistic reproduction");
- blend crossover BLX-alpha with alpha = 0.5 applied with probability 0.9 per pair (step 5);
- Gaussian mutation of each gene with probability 0.1 and standard deviation 0.1 of its span
  (step 6), children clipped to the bounds; with ``mutation_decay`` b > 0 the deviation shrinks
  as (1 - generation / generations)^b, so that late generations refine what early ones found
  (Michalewicz's non-uniform mutation, in Gaussian form);
- elitism: the 2 best individuals pass unchanged;
- stop after 150 generations (Table 3) or when the best value has not improved by more than
  ``stall_tol`` (relative) for ``stall_generations`` generations (step 7).

Population 50 matches Table 4's swarm, so both methods spend 50 evaluations per iteration.
Selection and elitism rank by Deb's feasibility rules when the objective reports constraint
violations (:mod:`hapticsim.tuning.optimizer`); the initial population may be given.
"""

from __future__ import annotations

import numpy as np
from hapticsim.tuning.optimizer import AskTell, better, ranking, run
from hapticsim.tuning.pso import _initial_array
from hapticsim.tuning.result import OptimizeResult

from hapticsim.loop.paper import TABLE3_GENERATIONS, TABLE4
from hapticsim.loop.params import ParameterError

__all__ = ["GA", "minimize_ga"]


class GA(AskTell):
    """Ask/tell real-coded GA over a box.

    Parameters
    ----------
    bounds : sequence of (lower, upper)
    population : int
        Individuals per generation (50).
    generations : int
        At most this many generations (Table 3: 150).
    crossover_rate : float
        Probability that a selected pair is recombined (0.9).
    blend_alpha : float
        BLX-alpha extension (0.5).
    mutation_rate : float
        Per-gene mutation probability (0.1).
    mutation_scale : float
        Mutation standard deviation as a fraction of the gene's span (0.1).
    mutation_decay : float
        Exponent b of the shrinking deviation (0: constant).
    tournament : int
        Tournament size (3).
    elite : int
        Individuals copied unchanged into the next generation (2).
    stall_generations : int or None
        Stop after this many generations without improvement (40); None never stalls.
    stall_tol : float
        Relative improvement below which a generation counts as no improvement (1e-9).
    initial : array_like, shape (population, dim), optional
        The first generation (inside the bounds); by default uniform in the bounds.
    rng : int, Generator or None
    """

    method = "ga"

    def __init__(self, bounds, *, population: int = TABLE4["population"],
                 generations: int = TABLE3_GENERATIONS,
                 crossover_rate: float = 0.9, blend_alpha: float = 0.5,
                 mutation_rate: float = 0.1, mutation_scale: float = 0.1,
                 mutation_decay: float = 0.0, tournament: int = 3,
                 elite: int = 2, stall_generations: int | None = 40, stall_tol: float = 1e-9,
                 initial=None, rng=None, names=None):
        super().__init__(bounds, max_iterations=generations, rng=rng, names=names)
        if int(population) != population or population < 2:
            raise ParameterError(f"population must be a whole number >= 2, got {population!r}")
        if not 0 <= elite < population:
            raise ParameterError(f"elite must lie in [0, population), got {elite!r}")
        if tournament < 1:
            raise ParameterError(f"tournament must be >= 1, got {tournament!r}")
        for name, value in (("crossover_rate", crossover_rate), ("mutation_rate", mutation_rate)):
            if not 0.0 <= value <= 1.0:
                raise ParameterError(f"{name} must lie in [0, 1], got {value!r}")
        self.population, self.elite, self.tournament = int(population), int(elite), int(tournament)
        self.crossover_rate, self.blend_alpha = float(crossover_rate), float(blend_alpha)
        if not mutation_decay >= 0:
            raise ParameterError(f"mutation_decay must be >= 0, got {mutation_decay!r}")
        self.mutation_rate, self.mutation_scale = float(mutation_rate), float(mutation_scale)
        self.mutation_decay = float(mutation_decay)
        self.stall_generations, self.stall_tol = stall_generations, float(stall_tol)
        self._since_improvement = 0
        self._last_best = (np.inf, np.inf)          # (objective, violation)
        lo, span = self.bounds.lower, self.bounds.span
        shape = (self.population, self.bounds.dim)
        self.x = (lo + span * self.rng.random(shape) if initial is None
                  else _initial_array(initial, shape, self.bounds))

    def ask(self) -> np.ndarray:
        return self.x.copy()

    def _select(self, rank: np.ndarray, count: int) -> np.ndarray:
        entrants = self.rng.integers(0, rank.size, size=(count, self.tournament))
        return entrants[np.arange(count), np.argmin(rank[entrants], axis=1)]

    def _improved(self) -> bool:
        last_f, last_v = self._last_best
        if self.best_violation < last_v:
            return True
        return (self.best_violation == last_v
                and (not np.isfinite(last_f)
                     or self.best_f < last_f - self.stall_tol * max(1.0, abs(last_f))))

    def _advance(self, x: np.ndarray, f: np.ndarray, v: np.ndarray) -> None:
        if self._improved():
            self._since_improvement = 0
        else:
            self._since_improvement += 1
        if better(self.best_f, self.best_violation, *self._last_best):
            self._last_best = (self.best_f, self.best_violation)
        if (not self._done and self.stall_generations is not None
                and self._since_improvement >= self.stall_generations):
            self._done = True
            self._message = f"stalled for {self.stall_generations} generations"
        if self._done:
            return
        n, dim = self.population, self.bounds.dim
        lo, hi, span = self.bounds.lower, self.bounds.upper, self.bounds.span
        order = ranking(f, v)
        rank = np.empty(n, dtype=int)
        rank[order] = np.arange(n)
        elites = x[order[: self.elite]]
        n_child = n - self.elite
        n_pairs = (n_child + 1) // 2
        p1 = x[self._select(rank, n_pairs)]
        p2 = x[self._select(rank, n_pairs)]
        # BLX-alpha: each gene uniform on the parents' interval widened by alpha on both sides.
        u = self.rng.random((n_pairs, dim)) * (1 + 2 * self.blend_alpha) - self.blend_alpha
        c1 = p1 + u * (p2 - p1)
        c2 = p2 + u * (p1 - p2)
        cross = self.rng.random(n_pairs) < self.crossover_rate
        c1 = np.where(cross[:, None], c1, p1)
        c2 = np.where(cross[:, None], c2, p2)
        children = np.concatenate([c1, c2])[:n_child]
        mutate = self.rng.random(children.shape) < self.mutation_rate
        scale = self.mutation_scale * (1.0 - self.nit / self.max_iterations) ** self.mutation_decay
        noise = self.rng.standard_normal(children.shape) * scale * span
        children = np.clip(children + mutate * noise, lo, hi)
        self.x = np.concatenate([elites, children])


def minimize_ga(objective, bounds, *, callback=None, **options) -> OptimizeResult:
    """Run :class:`GA` on a batch objective; ``options`` are GA's keyword arguments."""
    return run(GA(bounds, **options), objective, callback=callback)
