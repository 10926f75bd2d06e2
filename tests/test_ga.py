import numpy as np
import pytest
from conftest import rosenbrock, sphere
from hapticsim.tuning.ga import GA, minimize_ga

BOX = [(-5.0, 5.0), (-5.0, 5.0)]


@pytest.mark.parametrize("fn, opt, xtol, ftol", [
    (sphere, (0.0, 0.0), 2e-2, 1e-4),
    (lambda x: sphere(x, (3.7, -1.2)), (3.7, -1.2), 2e-2, 1e-4),
    (rosenbrock, (1.0, 1.0), 0.5, 0.1),   # GA is coarse along the curved, flat valley
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_finds_the_optimum(fn, opt, xtol, ftol, seed):
    res = minimize_ga(fn, BOX, rng=seed)
    assert np.max(np.abs(res.x - opt)) < xtol and res.fun < ftol
    assert res.success and res.nit <= 150 and res.nfev == 50 * res.nit


def test_elitism_keeps_the_best():
    ga = GA(BOX, rng=0, elite=2)
    x = ga.ask()
    f = sphere(x)
    ga.tell(x, f)
    best_two = x[np.argsort(f)[:2]]
    np.testing.assert_array_equal(ga.ask()[:2], best_two)


def test_children_stay_in_bounds():
    ga = GA([(0.0, 1.0), (10.0, 20.0)], rng=1, mutation_rate=1.0, mutation_scale=2.0)
    for _ in range(10):
        x = ga.ask()
        assert np.all((x >= [0, 10]) & (x <= [1, 20]))
        ga.tell(x, x[:, 0])


def test_stops_on_stall():
    res = minimize_ga(lambda x: np.zeros(len(x)), BOX, rng=0, stall_generations=5)
    assert res.nit == 6 and "stalled" in res.message
    res = minimize_ga(sphere, BOX, rng=0, generations=20, stall_generations=None)
    assert res.nit == 20 and "20 iterations" in res.message


def test_same_seed_same_result_bit_for_bit():
    a = minimize_ga(rosenbrock, BOX, rng=7)
    b = minimize_ga(rosenbrock, BOX, rng=7)
    assert a.x.tobytes() == b.x.tobytes() and a.history == b.history


@pytest.mark.parametrize("kw, word", [({"elite": 50}, "elite"), ({"mutation_rate": 2}, "mutation"),
                                      ({"population": 0}, "population")])
def test_bad_options(kw, word):
    with pytest.raises(ValueError, match=word):
        GA(BOX, **kw)
