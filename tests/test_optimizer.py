"""Deb's feasibility rules in the ask/tell core, the swarm and the GA."""

import numpy as np
import pytest
from hapticsim.tuning.ga import GA
from hapticsim.tuning.optimizer import better, ranking, run
from hapticsim.tuning.pso import MPSO


def test_rules_feasible_first_then_objective_then_violation():
    f = np.array([5.0, 1.0, np.inf, np.inf, 2.0])
    v = np.array([0.0, 0.3, 0.1, 0.5, 0.0])
    assert list(ranking(f, v)) == [4, 0, 2, 1, 3]
    assert better(5.0, 0.0, 1.0, 0.3)           # feasible beats a better infeasible value
    assert better(1.0, 0.0, 2.0, 0.0) and not better(2.0, 0.0, 1.0, 0.0)
    assert better(9.0, 0.1, 1.0, 0.2)           # both infeasible: the smaller violation


def _constrained(x):
    """Minimum of x0 + x1 on the disc |x - (2, 2)| <= 1: at 2 - 1/sqrt 2 on both axes.
    Outside the disc the objective is lower still, so a penalty-free search must respect
    the violation to find it."""
    v = np.maximum(0.0, np.hypot(x[:, 0] - 2, x[:, 1] - 2) - 1.0)
    return x.sum(axis=1), v


@pytest.mark.parametrize("make", [
    lambda rng: MPSO([(-5, 5), (-5, 5)], population=40, iterations=80, rng=rng),
    lambda rng: GA([(-5, 5), (-5, 5)], population=40, generations=150, rng=rng,
                   mutation_decay=2.0),
], ids=["mpso", "ga"])
@pytest.mark.parametrize("seed", [0, 1])
def test_constrained_minimum_is_found_and_feasible(make, seed):
    res = run(make(np.random.default_rng(seed)), _constrained)
    target = 2 - 1 / np.sqrt(2)
    assert res.extra["violation"] == 0.0
    np.testing.assert_allclose(res.x, [target, target], atol=0.05)
    assert res.fun == pytest.approx(2 * target, abs=0.02)


def test_an_infeasible_candidate_never_becomes_the_best():
    opt = MPSO([(0, 1), (0, 1)], population=4, iterations=3, rng=0)
    x = opt.ask()
    opt.tell(x, np.array([0.1, 0.2, 0.3, 0.4]), np.array([1.0, 0.0, 2.0, 0.0]))
    assert opt.best_f == 0.2 and opt.best_violation == 0.0
    np.testing.assert_array_equal(opt.best_x, x[1])
    opt.tell(opt.ask(), np.full(4, -1.0), np.full(4, 0.5))   # better values, all infeasible
    assert opt.best_f == 0.2


def test_initial_population_is_used_and_checked():
    start = np.random.default_rng(0).random((6, 2))
    for opt in (MPSO([(0, 1), (0, 1)], population=6, iterations=2, initial=start),
                GA([(0, 1), (0, 1)], population=6, generations=2, initial=start)):
        np.testing.assert_array_equal(opt.ask(), start)
    with pytest.raises(ValueError, match="inside the bounds"):
        MPSO([(0, 1), (0, 1)], population=6, initial=start + 1.0)
    with pytest.raises(ValueError, match="shape"):
        GA([(0, 1), (0, 1)], population=5, initial=start)


def test_ga_mutation_shrinks_with_decay():
    def spread(decay):
        ga = GA([(0, 1), (0, 1)], population=200, generations=10, rng=0, crossover_rate=0.0,
                mutation_rate=1.0, mutation_decay=decay, elite=0, tournament=1)
        x = np.full((200, 2), 0.5)
        for _ in range(9):
            ga.tell(ga.ask() * 0 + x, np.zeros(200))
        return np.std(ga.ask() - 0.5)
    assert spread(2.0) < 0.1 * spread(0.0)
