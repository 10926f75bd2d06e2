import numpy as np
import pytest
from conftest import rosenbrock
from hapticsim.tuning.comparators import minimize_cmaes, minimize_de


@pytest.mark.parametrize("minimize", [minimize_de, minimize_cmaes])
def test_same_budget_and_result(minimize):
    res = minimize(rosenbrock, [(-5, 5), (-5, 5)], budget=2500, rng=0)
    assert res.nfev <= 2500
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-3)
    again = minimize(rosenbrock, [(-5, 5), (-5, 5)], budget=2500, rng=0)
    assert again.x.tobytes() == res.x.tobytes()


@pytest.mark.parametrize("minimize", [minimize_de, minimize_cmaes])
def test_budget_is_a_hard_limit(minimize):
    calls = []

    def f(x):
        calls.append(len(x))
        return np.sum(x ** 2, axis=1)

    res = minimize(f, [(-1, 1), (-1, 1)], budget=130, population=50, rng=0)
    assert sum(calls) == res.nfev <= 130
