"""The tuning problem: the stable set as a constraint, and where the first population starts."""

import numpy as np
import pytest
from hapticsim.tuning.bounds import wide_bounds
from hapticsim.tuning.encoding import Encoding
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.problem import (
    SEED_SPREAD,
    Problem,
    feasible,
    pole_designs,
    pole_ratios,
    violation,
)
from hapticsim.tuning.result import as_bounds

from hapticsim import Params, stability
from hapticsim.analysis.stability import CHECK_DELTAS, STABLE_RADIUS, spectral_radius

RNG = np.random.default_rng(11)
GAINS = np.column_stack([10 ** RNG.uniform(-2, 2.5, 300), RNG.uniform(0, 3, 300)])


@pytest.mark.parametrize("params", [Params.case(2), Params(delay=0.002, uncertainty=-0.4),
                                    Params(mass=0.003, device_damping=0.01, period=0.0005,
                                           delay=0.003, uncertainty=1.0)])
def test_violation_is_zero_exactly_where_the_root_test_says_stable(params):
    obj = Objective(params, engine="discrete")
    st = stability(params, stiffness=GAINS[:, 0], damping=GAINS[:, 1])
    v = violation(obj, GAINS)
    assert 0 < st.exact_stable.sum() < st.exact_stable.size
    np.testing.assert_array_equal(v == 0, st.exact_stable)
    # The grade of an unstable pair is its distance to the stable radius.
    bad = ~st.exact_stable
    np.testing.assert_allclose(v[bad], st.spectral_radius[bad] - STABLE_RADIUS, rtol=1e-9)
    np.testing.assert_array_equal(violation(obj, GAINS, graded=False), bad.astype(float))


def test_robust_feasibility_holds_at_every_checked_delta():
    obj = Objective(Params.case(2), engine="discrete", robust="worst")
    ok = feasible(obj, GAINS)
    ref = np.ones(len(GAINS), dtype=bool)
    worst = np.zeros(len(GAINS))
    for d in CHECK_DELTAS:
        rho = spectral_radius(Params(uncertainty=d), GAINS[:, 0], GAINS[:, 1])
        ref &= rho < STABLE_RADIUS
        worst = np.maximum(worst, rho)
    assert 0 < ref.sum() < ref.size
    np.testing.assert_array_equal(ok, ref)
    v = violation(obj, GAINS)
    np.testing.assert_allclose(v[~ref], worst[~ref] - STABLE_RADIUS, rtol=1e-9)


def test_infeasible_genes_are_never_simulated():
    obj = Objective(Params.case(2), engine="discrete")
    prob = Problem(obj, Encoding(as_bounds([(0.0, 2000.0), (0.0, 15.0)])))
    u = np.random.default_rng(0).random((64, 2))
    f, v = prob.evaluate(u)
    assert np.all(np.isinf(f[v > 0])) and np.all(np.isfinite(f[v == 0]))
    ok = v == 0
    np.testing.assert_allclose(f[ok], obj.scores(prob.encoding.decode(u[ok])), rtol=0)


@pytest.mark.parametrize("params, robust, expected", [
    (Params.case(2), "none", [0.033 / 0.015]),
    (Params(uncertainty=0.0), "none", [2.2]),
    # psi = omega: every Delta has the same b_D / m_D.
    (Params.case(2), "worst", [2.2]),
    (Params(psi=0.2, omega=0.6, uncertainty=0.0), "mean",
     sorted(0.022 * (1 + 0.6 * d) / (0.01 * (1 + 0.2 * d)) for d in (-1, -0.5, 0, 0.5, 1))),
])
def test_pole_ratios_are_the_device_poles(params, robust, expected):
    got = pole_ratios(Objective(params, robust=robust))
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_pole_ratios_with_a_hand_spring_are_the_real_poles():
    p = Params(hand_mass=0.02, hand_damping=1.0, hand_stiffness=5.0, uncertainty=1.0)
    m, b = p.plant_mass, p.plant_damping
    roots = np.roots([m, b, 5.0])
    assert np.all(np.isreal(roots))
    np.testing.assert_allclose(pole_ratios(Objective(p)), np.sort(np.abs(roots.real)))
    # Complex poles (a stiff hand spring): no real pole to cancel.
    assert pole_ratios(Objective(p.with_(hand_stiffness=1e5))).size == 0


@pytest.mark.parametrize("seeded", [0.0, 0.2])
def test_sample_is_feasible_and_seeds_the_pole_line(seeded):
    obj = Objective(Params(delay=0.0, uncertainty=0.0), engine="discrete")
    prob = Problem(obj, Encoding(wide_bounds(obj)))
    u = prob.sample(50, np.random.default_rng(4), seeded=seeded)
    assert u.shape == (50, 2) and np.all((u >= 0) & (u <= 1))
    assert np.all(prob.violation(u) == 0)
    g = prob.encoding.decode(u)
    on_line = np.abs(np.log(g[:, 0] / g[:, 1] / 2.2)) <= np.log1p(SEED_SPREAD) + 1e-12
    assert on_line.sum() >= round(seeded * 50)
    if seeded:
        # Stratified in c: the seeds reach across the damping range.
        c = np.sort(g[on_line, 1])
        assert c.max() - c.min() > 0.6 * prob.encoding.bounds.upper[1]


def test_sample_without_feasible_genes_returns_the_least_infeasible():
    obj = Objective(Params.case(2), engine="discrete")
    prob = Problem(obj, Encoding(as_bounds([(300.0, 2000.0), (3.0, 8.0)])))   # Table 3 box
    u = prob.sample(10, np.random.default_rng(0), tries=3)
    v = prob.violation(u)
    assert u.shape == (10, 2) and np.all(v > 0)
    others = prob.violation(np.random.default_rng(1).random((500, 2)))
    assert v.max() <= np.quantile(others, 0.5)


def test_pole_design_is_the_deadbeat_wall_where_there_is_one():
    # True velocity, no delay: the remaining mode's eigenvalue is 1 - c T / m_D, zero at
    # c = m_D / T (see test_global_search's deadbeat test for the derivation).
    p = Params(delay=0.0, velocity="true", uncertainty=0.5)
    obj = Objective(p)
    prob = Problem(obj, Encoding(wide_bounds(obj)))
    (k, c), = pole_designs(obj, prob.encoding)
    assert c == pytest.approx(p.effective_mass / p.period, rel=1e-6)
    assert k / c == pytest.approx(p.effective_damping / p.effective_mass, rel=1e-12)
    # With the paper's backward difference and delay it is still a stable point on the line.
    obj2 = Objective(Params.case(2))
    designs = pole_designs(obj2, Encoding(wide_bounds(obj2)))
    assert designs.shape == (1, 2) and feasible(obj2, designs).all()
    assert designs[0, 0] / designs[0, 1] == pytest.approx(0.033 / 0.015, rel=1e-12)
    # And the first population of the improved tuners starts from it.
    u = prob.sample(50, np.random.default_rng(0), seeded=0.2)
    np.testing.assert_allclose(prob.encoding.decode(u[:1]), [[k, c]], rtol=1e-9)
