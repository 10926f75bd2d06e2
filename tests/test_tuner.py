"""GA and m-PSO reach the certified global optimum on scenarios of every kind, five seeds each;
the paper's variant is the algorithm as printed."""

import functools

import numpy as np
import pytest
from hapticsim.tuning.bounds import wide_bounds
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.problem import feasible
from hapticsim.tuning.result import Status, as_bounds
from hapticsim.tuning.tuner import SEEDED, make_problem, run_method

from hapticsim import Params

#: name: (params, metric, robust, duration, box or None for ``wide``)
SCENARIOS = {
    "case 2": (Params.case(2), "itae", "none", 0.3, None),
    "case 1": (Params(delay=0.0, uncertainty=0.0), "itae", "none", 0.3, None),
    "td 1 ms, Delta 1": (Params(delay=0.001, uncertainty=1.0), "itae", "none", 0.3, None),
    "heavy, T 0.5 ms, td 2 ms": (Params(mass=0.05, device_damping=0.1, period=0.0005,
                                        delay=0.002, uncertainty=1.0), "itae", "none", 0.3, None),
    "td 5 ms, Delta 0.5": (Params(delay=0.005, uncertainty=0.5), "itae", "none", 0.3, None),
    "case 2, 0.5 s": (Params.case(2), "itae", "none", 0.5, None),
    "robust worst": (Params.case(2), "itae", "worst", 0.3, None),
    "robust mean, psi != omega": (Params(psi=0.3, omega=0.7, delay=0.003, uncertainty=1.0), "itae",
                                  "mean", 0.3,
                                  None),
    "stiff device, T 2 ms, Delta -0.5": (Params(mass=0.2, device_damping=1.0, period=0.002,
                                                delay=0.004, uncertainty=-0.5),
                                         "itae", "none", 0.3, None),
    "one-sided, IAE": (Params(delay=0.002, wall="one-sided", uncertainty=1.0), "iae", "none", 0.3,
                       None),
    "ISE, true velocity": (Params(delay=0.003, velocity="true", uncertainty=-1.0), "ise",
                           "none", 0.3, None),
    "ITSE, hand": (Params(delay=0.002, hand_mass=0.01, hand_damping=0.3, hand_stiffness=20.0,
                          uncertainty=1.0),
                   "itse", "none", 0.3, None),
    "a box on a stiffness bound": (Params.case(2), "itae", "none", 0.3, [(0.0, 1.2), (0.0, 3.0)]),
    "deadbeat: true velocity, no delay": (Params(delay=0.0, velocity="true", period=0.00025,
                                                 uncertainty=1.0),
                                          "itae", "none", 0.3, None),
}
FAST = ("case 2", "case 1")


@functools.lru_cache(maxsize=None)
def setup(name):
    params, metric, robust, duration, box = SCENARIOS[name]
    obj = Objective(params, engine="discrete", metric=metric, robust=robust, duration=duration)
    bounds = as_bounds(box) if box else wide_bounds(obj)
    return obj, bounds, run_method("global", obj, bounds)


def _within(name, method, seeds=5):
    obj, bounds, ref = setup(name)
    assert ref.extra["certificate"]["certified"]
    gaps = []
    for seed in range(seeds):
        res = run_method(method, obj, bounds, rng=np.random.default_rng([seed, 7]))
        assert feasible(obj, res.x[None, :])[0]          # every answer exactly stable
        gaps.append(res.fun / ref.fun - 1)
    assert max(gaps) <= 0.02, gaps


@pytest.mark.parametrize("method", ["ga", "mpso"])
@pytest.mark.parametrize("name", FAST)
def test_within_two_percent_of_the_global_optimum(name, method):
    _within(name, method, seeds=3)          # seeds 3 and 4 in the slow tier below


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ga", "mpso"])
@pytest.mark.parametrize("name", FAST)
def test_within_two_percent_more_seeds(name, method):
    obj, bounds, ref = setup(name)
    for seed in (3, 4):
        res = run_method(method, obj, bounds, rng=np.random.default_rng([seed, 7]))
        assert feasible(obj, res.x[None, :])[0] and res.fun / ref.fun - 1 <= 0.02


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ga", "mpso"])
@pytest.mark.parametrize("name", [n for n in SCENARIOS if n not in FAST])
def test_within_two_percent_on_every_kind_of_scenario(name, method):
    _within(name, method)


def test_paper_variant_is_the_printed_algorithm():
    """Linear genes over the box, a uniform first swarm, the additive penalty: the paper's
    m-PSO ends in case 1 at the box's stiff edge, 3x the optimum, as the issue reported."""
    obj = Objective(Params(delay=0.0, uncertainty=0.0), engine="discrete")
    box = as_bounds([(0.0, 1500.0), (0.0, 15.0)])
    res = run_method("mpso", obj, box, variant="paper", rng=np.random.default_rng([0, 2]))
    assert res.extra["encoding"]["kind"] == "linear" and res.extra["variant"] == "paper"
    ref = run_method("global", obj, box)
    assert res.fun > 2.0 * ref.fun
    # The paper's swarm starts uniform in the (k, c) box: its first positions in gains.
    first = res.history[0]
    assert 0 <= first["x"][0] <= 1500 and 0 <= first["x"][1] <= 15


def test_improved_first_population_is_stable_and_seeded():
    obj = Objective(Params.case(2), engine="discrete")
    prob = make_problem(obj, wide_bounds(obj))
    u = prob.sample(50, np.random.default_rng(0), seeded=SEEDED)
    g = prob.encoding.decode(u)
    assert np.all(feasible(obj, g))
    assert np.sum(np.abs(np.log(g[:, 0] / g[:, 1] / (0.033 / 0.015))) < 0.05) >= 10


@pytest.mark.parametrize("method", ["de", "cmaes"])
@pytest.mark.parametrize("variant", ["improved", "paper"])
def test_comparators_run_in_both_variants(method, variant):
    obj = Objective(Params(delay=0.002, uncertainty=1.0), engine="discrete")
    res = run_method(method, obj, wide_bounds(obj), variant=variant, rng=0, budget=300,
                     population=20)
    assert res.nfev <= 300 and np.all(np.isfinite(res.x)) and res.method == method
    assert res.extra["variant"] == variant


def test_public_tune_docstring_example_runs():
    import doctest

    import hapticsim.tuning

    result = doctest.testmod(hapticsim.tuning)
    assert result.attempted >= 5 and result.failed == 0


@pytest.mark.parametrize("method", ["global", "ga", "de"])
def test_every_method_reports_its_progress_as_a_status_in_gains(method):
    obj = Objective(Params(delay=0.002, uncertainty=1.0), engine="discrete")
    box = wide_bounds(obj)
    seen = []
    res = run_method(method, obj, box, rng=0, population=10, iterations={"ga": 4}, budget=60,
                     progress=lambda name, status: seen.append((name, status)))
    assert seen and all(name == method and isinstance(s, Status) for name, s in seen)
    best = [s.best_f for _, s in seen]
    assert all(b >= a for a, b in zip(best[1:], best))           # the best so far never worsens
    assert all(s.nfev <= t.nfev for (_, s), (_, t) in zip(seen, seen[1:]))
    last = seen[-1][1]
    # The reported point is in gains (inside the box), and its value is the objective there.
    assert np.all((last.best_x >= box.lower) & (last.best_x <= box.upper))
    assert last.best_f == pytest.approx(float(obj.scores(last.best_x[None, :])[0]), rel=1e-12)
    assert res.fun <= last.best_f
