"""The ``wide`` box holds the scenario's whole stable region, whatever the scenario."""

import numpy as np
import pytest
from hapticsim.tuning.bounds import (
    FALLBACK_BOX,
    MARGIN,
    named_bounds,
    stable_region_exists,
    wide_bounds,
)
from hapticsim.tuning.objective import Objective

from hapticsim import Params
from hapticsim.analysis.stability import STABLE_RADIUS, spectral_radius

SCENARIOS = {
    "case 1 (stable far beyond 1500 N/m)": Params(delay=0.0, uncertainty=0.0),
    "case 2": Params.case(2),
    "T 0.25 ms, td 0.5 ms": Params(period=0.00025, delay=0.0005, uncertainty=-0.3),
    "heavy device, T 2 ms": Params(mass=0.3, device_damping=2.0, period=0.002, delay=0.006,
                                   uncertainty=1.0),
    "true velocity, one-sided": Params(velocity="true", wall="one-sided", delay=0.002,
                                       uncertainty=1.0),
}


def _stable_points(params, k_top, c_top, n=160):
    """Every stable pair of an n x n grid (linear and logarithmic in k) over a box twice as
    large as the one tested: the independent picture of the stable region."""
    k = np.union1d(np.linspace(0, k_top, n), np.geomspace(k_top * 1e-6, k_top, n))
    c = np.linspace(0, c_top, n)
    K, C = np.meshgrid(k, c)
    ok = spectral_radius(params.with_(wall="coupled"), K, C) < STABLE_RADIUS
    return K[ok], C[ok]


@pytest.mark.parametrize("params", [
    pytest.param(p, id=name, marks=[pytest.mark.slow] if name == "case 2" else [])
    for name, p in SCENARIOS.items()])
def test_wide_box_holds_every_stable_pair(params):
    b = wide_bounds(Objective(params))
    assert b.lower.tolist() == [0.0, 0.0]
    k, c = _stable_points(params, 2 * b.upper[0], 2 * b.upper[1])
    assert k.size > 100
    assert k.max() <= b.upper[0] and c.max() <= b.upper[1]
    # And it is the region's extent, not much more: the margin only.
    assert k.max() >= b.upper[0] / MARGIN * 0.97 and c.max() >= b.upper[1] / MARGIN * 0.97


def test_case_1_box_is_beyond_table_1s_old_edge():
    assert wide_bounds(Objective(Params(delay=0.0, uncertainty=0.0))).upper[0] > 6800


@pytest.mark.slow
def test_robust_box_holds_the_pairs_stable_for_every_delta():
    p = Params(delay=0.003, uncertainty=1.0)
    b = wide_bounds(Objective(p, robust="worst"))
    for d in (-1.0, -0.5, 0.0, 0.5, 1.0):
        k, c = _stable_points(p.with_(uncertainty=d), 4 * b.upper[0], 4 * b.upper[1])
        keep = np.ones(k.size, dtype=bool)
        for d2 in (-1.0, -0.5, 0.0, 0.5, 1.0):
            keep &= spectral_radius(p.with_(uncertainty=d2), k, c) < STABLE_RADIUS
        assert k[keep].max() <= b.upper[0] and c[keep].max() <= b.upper[1]


def test_named_boxes():
    obj = Objective(Params.case(2))
    t3 = named_bounds("table3", obj)
    assert t3.lower.tolist() == [300.0, 3.0] and t3.upper.tolist() == [2000.0, 8.0]
    assert not stable_region_exists(obj, t3)
    assert stable_region_exists(obj, named_bounds("wide", obj))
    with pytest.raises(ValueError, match="bounds must be one of"):
        named_bounds("huge", obj)


def test_no_stable_region_falls_back_to_a_fixed_box(monkeypatch):
    import hapticsim.tuning.bounds as tb

    monkeypatch.setattr(tb, "stable_extent", lambda params: (0.0, 0.0))
    b = tb.wide_bounds(Objective(Params.case(2)))
    assert [tuple(x) for x in zip(b.lower, b.upper)] == [tuple(x) for x in FALLBACK_BOX]
