"""The root test against an independent characteristic polynomial, and the analytic conditions
against values computed by hand."""

import numpy as np
import pytest
from scipy import signal

from hapticsim import Gains, Params, stability
from hapticsim.analysis.stability import closed_loop_matrix
from hapticsim.loop.paper import CASE1, CASE2, paper_gains


def polynomial_radius(params, k, c):
    """max |root| of Dg(z) z^{d+1} + Ng(z) ((k + c/T) z - c/T), from scipy's ZOH tf."""
    T, d = params.period, params.delay_samples
    num, den, _ = signal.cont2discrete(
        ([1.0], [params.effective_mass, params.effective_damping, 0.0]), T, method="zoh")
    num = np.trim_zeros(np.ravel(num), "f")
    char = np.polyadd(np.polymul(den, np.r_[1.0, np.zeros(d + 1)]),
                      np.polymul(num, [k + c / T, -c / T]))
    return np.max(np.abs(np.roots(char)))


@pytest.mark.parametrize("params", [CASE1, CASE2, Params(delay=0.003, uncertainty=-0.5),
                                    Params(period=0.0005, delay=0.002, uncertainty=1.0)])
@pytest.mark.parametrize("k, c", [(1000.0, 12.0), (30.0, 0.8), (300.0, 2.0), (5.0, 0.0)])
def test_spectral_radius_is_the_characteristic_polynomial_root(params, k, c):
    rho = stability(params, stiffness=k, damping=c).spectral_radius
    assert float(rho) == pytest.approx(polynomial_radius(params, k, c), rel=1e-8)


def test_true_velocity_loop_matrix():
    # u_k = k x_k + c v_k with d = 0: A_cl = Ad - Bd [k, c] on (x, v); x_{k-1} is unused.
    p = Params(delay=0.0, velocity="true", uncertainty=1.0)
    a = closed_loop_matrix(p, 100.0, 2.0)
    from hapticsim.plants.linear import plant_matrices

    ad, bd = plant_matrices(p)
    np.testing.assert_allclose(a[:2, :2], ad - np.outer(bd, [100.0, 2.0]))
    np.testing.assert_allclose(a[:2, 2], 0.0)


def test_no_wall_is_marginal_not_stable():
    s = stability(Params.case(2), stiffness=0.0, damping=1.0)
    assert not s.exact_stable and float(s.spectral_radius) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("name, c5, c6, passive", [
    # Table 1 case 2: b_D = 0.033, T/2 + td = 0.0105 s.
    # zn: (0.033 + 12)/0.0105 = 1146.0 > 1000; 12.033 > 0.5; 0.033 < 0.5 + 12.
    ("zn", True, True, False),
    # ga: (0.033 + 4.26)/0.0105 = 408.9 < 810.3.
    ("ga", False, True, False),
    # mpso: (0.033 + 10.04)/0.0105 = 959.3 < 1245.7.
    ("mpso", False, True, False),
])
def test_conditions_on_table5_gains(name, c5, c6, passive):
    row = stability(Params.case(2), paper_gains(name)).row()
    assert (row["condition5"], row["condition6"], row["passive"]) == (c5, c6, passive)


@pytest.mark.parametrize("k, c, c5, c6, passive", [
    # b = 0.022 (Delta = 0), T = 1 ms, td = 1 ms: T/2 + td = 0.0015 s. Passivity with d = 1
    # delayed samples: a pure spring needs b > (2d + 1) k T / 2 = 3 k T / 2.
    (10.0, 0.0, True, True, True),      # 10 < 14.67; 0.022 > 0.005; 0.022 > 0.015
    (20.0, 0.0, False, True, False),    # 20 > 14.67; 0.022 > 0.01;  0.022 < 0.03
    (50.0, 0.0, False, False, False),   # 0.022 < 0.025
    (100.0, 0.2, True, True, False),    # 100 < 148; 0.222 > 0.05; 0.022 < 0.05 + 0.2
])
def test_conditions_by_hand(k, c, c5, c6, passive):
    p = Params(delay=0.001, uncertainty=0.0)
    row = stability(p, stiffness=k, damping=c).row()
    assert (row["condition5"], row["condition6"], row["passive"]) == (c5, c6, passive)


def test_grid_shapes_broadcast():
    k, c = np.meshgrid(np.linspace(1, 100, 7), np.linspace(0, 2, 5))
    s = stability(CASE2, stiffness=k, damping=c)
    assert s.spectral_radius.shape == (5, 7) and s.exact_stable.shape == (5, 7)
    flat = stability(CASE2, np.column_stack([k.ravel(), c.ravel()]))
    np.testing.assert_allclose(flat.spectral_radius, s.spectral_radius.ravel())


def test_paper_gains_verdicts():
    # Computed, not assumed: case 1 keeps all three stable, case 2 none of them.
    for name in ("zn", "ga", "mpso"):
        assert stability(CASE1, paper_gains(name)).row()["exact_stable"]
        assert not stability(CASE2, paper_gains(name)).row()["exact_stable"]
    assert stability(CASE2, Gains(30.0, 0.8)).row()["exact_stable"]


# --- The Schur-Cohn test on the closed-form characteristic polynomial ----------------------

from hapticsim.analysis.stability import (  # noqa: E402
    STABLE_RADIUS,
    characteristic_polynomial,
    schur_stable,
    spectral_radius,
    stable,
    stable_over_uncertainty,
)

SCHUR_CASES = {
    "case1 d=0": CASE1,
    "case2 d=10": CASE2,
    "d=40": Params(delay=0.04, uncertainty=1.0),
    "T=0.1 ms, d=50": Params(period=0.0001, delay=0.005, uncertainty=1.0),
    "true velocity": Params(velocity="true", delay=0.003, uncertainty=1.0),
    "hand": Params(hand_mass=0.02, hand_damping=0.5, hand_stiffness=200.0, delay=0.002,
                   uncertainty=1.0),
    "heavy, Delta -1": Params(mass=0.3, device_damping=1.5, uncertainty=-1.0, delay=0.006),
}


@pytest.mark.parametrize("params", SCHUR_CASES.values(), ids=SCHUR_CASES.keys())
def test_polynomial_is_the_closed_loop_matrix_determinant(params):
    # Monic, of the matrix's size, and every eigenvalue of A_cl is a root: |p(lambda)| is
    # round-off against the size of its terms, sum |a_i| |lambda|^(n-i).
    for k, c in [(1.0, 0.0), (30.0, 0.8), (500.0, 5.0)]:
        coef = characteristic_polynomial(params, k, c)
        a = closed_loop_matrix(params, k, c)
        assert coef.shape == (a.shape[0] + 1,) and coef[0] == 1.0
        lam = np.linalg.eigvals(a)
        powers = np.abs(lam)[:, None] ** np.arange(coef.size - 1, -1, -1)
        assert np.all(np.abs(np.polyval(coef, lam)) <= 1e-10 * (powers @ np.abs(coef)) + 1e-14)


@pytest.mark.parametrize("params", [
    pytest.param(p, id=name, marks=pytest.mark.slow if name in ("d=40", "T=0.1 ms, d=50") else ())
    for name, p in SCHUR_CASES.items()])     # the two largest matrices in the slow tier
def test_schur_verdict_is_the_eigenvalue_verdict(params):
    rng = np.random.default_rng(7)
    k = 10 ** rng.uniform(-3, 4, 3000)
    c = rng.uniform(0, 30, 3000)
    rho = spectral_radius(params, k, c)
    clear = np.abs(rho - STABLE_RADIUS) > 1e-9          # not on the razor's edge
    fast = stable(params, k, c)
    assert 0 < fast.sum() < fast.size                    # both verdicts occur
    np.testing.assert_array_equal(fast[clear], (rho < STABLE_RADIUS)[clear])


@pytest.mark.parametrize("roots, radius, expected", [
    ([0.5, -0.9, 0.3 + 0.4j, 0.3 - 0.4j], 1.0, True),
    ([0.5, -1.01], 1.0, False),
    ([0.99, 0.2j, -0.2j], 1.0, True),
    ([0.99, 0.2j, -0.2j], 0.98, False),                 # the radius is honoured
    ([1.0, 0.5], 1.0, False),                           # on the circle is not inside
])
def test_schur_stable_on_polynomials_with_known_roots(roots, radius, expected):
    assert bool(schur_stable(np.real(np.poly(roots)), radius=radius)) is expected


def test_stable_over_uncertainty_is_the_intersection_over_delta():
    rng = np.random.default_rng(3)
    k, c = 10 ** rng.uniform(-1, 2.5, 400), rng.uniform(0, 3, 400)
    deltas = (-1.0, -0.3, 0.4, 1.0)
    ref = np.ones(400, dtype=bool)
    for d in deltas:
        ref &= stability(Params(uncertainty=d), stiffness=k, damping=c).exact_stable
    got = stable_over_uncertainty(Params.case(2), k, c, deltas)
    assert 0 < ref.sum() < ref.size
    np.testing.assert_array_equal(got, ref)
