"""The (beta, sigma) plane of Abbott & Okamura and Diolaiti et al.: formulas, regions, the grid
of rollouts, the report and its command."""


import numpy as np
import pytest

from hapticsim import Params
from hapticsim.analysis.regime import STABLE
from hapticsim.loop.params import ParameterError
from hapticsim.studies.friction import (
    REGIONS,
    abbott_okamura_passive,
    beta_sigma,
    diolaiti_region,
    run_grid,
)


@pytest.mark.parametrize("p, k", [(Params(coulomb=0.01, quantization=1e-5, uncertainty=0.0), 44.0),
                                  (Params(coulomb=0.3, quantization=2e-4, mass=0.1,
                                          device_damping=1.0, period=0.002, uncertainty=1.0),
                                   250.0)])
def test_beta_sigma_and_the_passivity_lines(p, k):
    beta, sigma = beta_sigma(p, k)
    assert beta == pytest.approx(p.effective_damping / (k * p.period), rel=1e-15)
    assert sigma == pytest.approx(p.coulomb / (k * p.quantization), rel=1e-15)
    # Abbott & Okamura: K <= 2 b / T and K <= 2 f_c / q, i.e. beta >= 1/2 and sigma >= 1/2.
    k_lim = min(2 * p.effective_damping / p.period, 2 * p.coulomb / p.quantization)
    ks = np.array([0.5, 0.999, 1.001, 2.0]) * k_lim
    assert abbott_okamura_passive(p, ks).tolist() == [True, True, False, False]


def test_no_quantisation_means_sigma_infinite():
    beta, sigma = beta_sigma(Params(coulomb=0.1, uncertainty=1.0), [10.0, 100.0])
    assert np.all(np.isinf(sigma))
    assert abbott_okamura_passive(Params(coulomb=0.1, uncertainty=1.0), [10.0,
                                                                         100.0]).tolist() == [True,
                                                                                              False]


@pytest.mark.parametrize("beta, sigma, tau, region", [
    (2.0, 2.0, 0, "globally stable"), (2.0, 0.1, 0, "limit cycles"),
    (0.2, 2.0, 0, "locally stable"), (0.2, 0.1, 0, "unstable"),
    (1.2, 2.0, 1, "locally stable"), (1.6, 2.0, 1, "globally stable"),
    (1.6, 0.4, 1, "limit cycles"), (0.6, 0.6, 0, "globally stable")])
def test_diolaiti_quadrants(beta, sigma, tau, region):
    assert REGIONS[int(diolaiti_region(beta, sigma, tau))] == region


def test_grid_on_the_exact_engine():
    # Without delay: every wall that meets Abbott & Okamura's conditions comes to rest, and a
    # wall with beta well below 1/2 and sigma below 1/2 does not. Rollouts the first second
    # leaves undecided are extended (up to 8 s) until they are decided.
    k = np.array([10.0, 20.0, 150.0, 400.0])
    g = run_grid(Params(uncertainty=0.0), k, [0.02], [1e-4, 1e-3], [0.0], engine="discrete",
                 duration=1.0)
    assert len(g.points) == 8 and g.undecided() == 0
    for pt in g.points:
        if pt.passive:
            assert pt.regime in STABLE, pt
        if pt.beta < 0.2 and pt.sigma < 0.5:
            assert pt.regime not in STABLE, pt
        # Stuck, the error is at most f_c = 0.02 N, inside the 0.1 N band: no steady error.
        assert pt.regime != "steady-error", pt
    assert any(pt.horizon > 1.0 for pt in g.points)
    ok, total = g.consistent()
    assert total == 8 and ok >= 7
    table = g.table()
    assert sum(sum(v.values()) for v in table.values()) == 8


def test_grid_rejects_bad_grids():
    with pytest.raises(ParameterError, match="stiffness"):
        run_grid(Params.case(2), [], [0.1], [1e-4], [0.0])
    with pytest.raises(ParameterError, match="coulomb values must be > 0"):
        run_grid(Params.case(2), [10.0], [0.0], [1e-4], [0.0])
    with pytest.raises(ParameterError, match="tf engine"):
        run_grid(Params.case(2), [10.0], [0.1], [1e-4], [0.0], engine="tf")
