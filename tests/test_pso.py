import numpy as np
import pytest
from conftest import rosenbrock, sphere
from hapticsim.tuning.pso import MPSO, inertia_weight, minimize_mpso

BOX = [(-5.0, 5.0), (-5.0, 5.0)]


@pytest.mark.parametrize("fn, opt, xtol, ftol", [
    (sphere, (0.0, 0.0), 1e-3, 1e-6),
    (lambda x: sphere(x, (3.7, -1.2)), (3.7, -1.2), 1e-3, 1e-6),   # shifted optimum
    (rosenbrock, (1.0, 1.0), 0.2, 1e-2),                            # curved, flat valley
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_finds_the_optimum(fn, opt, xtol, ftol, seed):
    res = minimize_mpso(fn, BOX, rng=seed)
    assert np.max(np.abs(res.x - opt)) < xtol and res.fun < ftol
    assert res.nfev == 2500 and res.nit == 50 and res.success


def test_linear_inertia_falls_from_0_9_to_0_4():
    w = [inertia_weight(i, 50) for i in range(0, 51)]
    assert w[0] == pytest.approx(0.9) and w[-1] == pytest.approx(0.4)
    assert np.all(np.diff(w) < 0) and np.allclose(np.diff(w), -0.01)


def test_printed_eq9_rises_from_0_1_to_0_5():
    # docs/loop.md, misprint 2: (w_max - w_min) - ((iter_max - iter)/iter_max) w_min.
    assert inertia_weight(0, 50, schedule="printed") == pytest.approx(0.1)
    assert inertia_weight(50, 50, schedule="printed") == pytest.approx(0.5)
    with pytest.raises(ValueError, match="inertia schedule"):
        inertia_weight(1, 50, schedule="cosine")


def test_initial_positions_in_bounds_and_velocities_clamped():
    bounds = [(300.0, 2000.0), (3.0, 8.0)]
    pso = MPSO(bounds, rng=3)
    vmax = 0.1 * np.array([1700.0, 5.0])              # eqs. (10)-(11)
    np.testing.assert_allclose(pso.v_max, vmax)
    assert np.all((pso.x >= [300, 3]) & (pso.x <= [2000, 8]))   # eq. (13) corrected
    assert np.all(np.abs(pso.v) <= vmax)                        # eq. (12)
    # After updates the clamp holds too, even under an objective that flings particles.
    for _ in range(5):
        x = pso.ask()
        pso.tell(x, -np.abs(x[:, 0] - 300.0) * 1e3)
        assert np.all(np.abs(pso.v) <= vmax + 1e-12)


@pytest.mark.parametrize("policy", ["clip", "reflect"])
def test_bounds_policy_keeps_particles_inside(policy):
    pso = MPSO(BOX, population=30, iterations=30, rng=0, boundary=policy)
    while not pso.done:
        x = pso.ask()
        assert np.all((x >= -5) & (x <= 5))
        pso.tell(x, -x[:, 0])        # optimum beyond the upper bound of dimension 0
    assert pso.best_x[0] == pytest.approx(5.0, abs=1e-9 if policy == "clip" else 0.5)


def test_clip_policy_zeroes_the_velocity_at_the_wall():
    pso = MPSO(BOX, population=10, iterations=3, rng=0)
    pso.v[:] = pso.v_max           # everyone rushes to the upper corner
    pso.x[:] = 4.9
    pso.tell(pso.ask(), np.zeros(10))
    at_wall = pso.x >= 5.0
    assert at_wall.any() and np.all(pso.v[at_wall] == 0.0)


def test_same_seed_same_result_bit_for_bit():
    a = minimize_mpso(rosenbrock, BOX, rng=42)
    b = minimize_mpso(rosenbrock, BOX, rng=np.random.default_rng(42))
    assert a.x.tobytes() == b.x.tobytes() and a.history == b.history
    c = minimize_mpso(rosenbrock, BOX, rng=43)
    assert c.x.tobytes() != a.x.tobytes()


def test_history_is_monotone_and_counts_evaluations():
    res = minimize_mpso(sphere, BOX, rng=0, population=20, iterations=10)
    best = [h["best"] for h in res.history]
    assert np.all(np.diff(best) <= 0) and [h["nfev"] for h in res.history] == list(
        range(20, 201, 20))


@pytest.mark.parametrize("kw, word", [({"population": 1}, "population"),
                                      ({"boundary": "wrap"}, "boundary"),
                                      ({"iterations": 0}, "iteration")])
def test_bad_options(kw, word):
    with pytest.raises(ValueError, match=word):
        MPSO(BOX, **kw)


def test_reversed_bounds():
    with pytest.raises(ValueError, match="lower < upper"):
        MPSO([(5.0, -5.0), (0, 1)])
