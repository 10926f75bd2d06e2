"""The exact discrete engine's two methods: the closed-loop recurrence and the block loop.

The block loop runs the law through :class:`hapticsim.loop.coupling.Coupling` period by period (and
is checked against MuJoCo and against dlsim in test_engines.py); the closed-loop method advances the
linear loop ~32 samples per product. Here they are held to each other, to round-off, over the
cases the closed-loop method takes, and its results to the same bits whatever the batch.
"""

import numpy as np
import pytest

from hapticsim import Params, stability
from hapticsim.engines import discrete
from hapticsim.loop.coupling import Coupling, linear_law
from hapticsim.loop.params import ParameterError
from hapticsim.loop.trajectory import Bounds

CASES = [
    pytest.param({"uncertainty": 1.0}, id="case2-td10ms"),
    pytest.param({"delay": 0.0, "uncertainty": 0.0}, id="td0"),
    pytest.param({"delay": 0.001, "uncertainty": 1.0}, id="td1ms"),
    pytest.param({"delay": 0.003, "uncertainty": 1.0}, id="td3ms"),
    pytest.param({"delay": 0.008, "uncertainty": 1.0}, id="td8ms"),
    pytest.param({"velocity": "true", "delay": 0.002, "uncertainty": 1.0}, id="true-velocity"),
    pytest.param({"wall_position": 0.01, "initial_position": -0.02, "uncertainty": 1.0},
                 id="wall-offset"),
    pytest.param({"hand_mass": 0.2, "hand_damping": 1.0, "hand_stiffness": 50.0, "delay": 0.004,
                  "uncertainty": 1.0},
                 id="hand"),
    pytest.param({"uncertainty": -1.0, "period": 0.0005, "delay": 0.002}, id="delta-1-T0.5ms"),
]


def gains_for(params, n=16, seed=0):
    """Stable pairs of the root test, then two unstable ones and free motion."""
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(0, 400, 40 * n), rng.uniform(0, 4, 40 * n)])
    g = g[stability(params, g).exact_stable][:n]
    wide = np.column_stack([np.geomspace(10, 1e6, 200), np.geomspace(50, 0.01, 200)])
    unstable = wide[stability(params, wide).spectral_radius > 1.02][::40][:3]
    return np.vstack([g, unstable, [[0.0, 0.0]]])


def both(params, g, duration=0.3):
    b = Bounds.for_params(params)
    return [discrete.simulate(params, g[:, 0], g[:, 1], duration=duration, bounds=b,
                              recurrence=method) for method in (True, False)]


@pytest.mark.parametrize("kw", CASES)
def test_closed_loop_matches_block_loop(kw):
    params = Params(**kw)
    g = gains_for(params)
    fast, loop = both(params, g)
    np.testing.assert_array_equal(fast.diverged_index, loop.diverged_index)
    st = loop.diverged_index < 0
    assert st.sum() >= 10 and (~st).sum() >= 1
    # Round-off of two orders of summation over a 13-state loop: x to ~1e-15 of its range;
    # F carries (k + c/T) x - (c/T) x_{k-1}, whose terms are up to ~100x F itself.
    assert np.abs(fast.x[st] - loop.x[st]).max() <= 1e-12 * np.abs(loop.x[st]).max()
    assert np.abs(fast.force[st] - loop.force[st]).max() <= 1e-10 * params.force
    assert np.abs(fast.v[st] - loop.v[st]).max() <= 1e-10 * np.abs(loop.v[st]).max()
    np.testing.assert_allclose(fast.t, loop.t)


@pytest.mark.parametrize("kw", [CASES[0], CASES[1], CASES[5]])
def test_closed_loop_is_bit_identical_across_batches(kw):
    params = Params(**kw)
    g = gains_for(params, n=30)
    full = discrete.simulate(params, g[:, 0], g[:, 1], duration=0.2,
                             bounds=Bounds.for_params(params))
    for parts in (2, 5, g.shape[0]):
        for i in range(parts):
            idx = np.arange(i, g.shape[0], parts)
            sub = discrete.simulate(params, g[idx, 0], g[idx, 1], duration=0.2,
                                    bounds=Bounds.for_params(params))
            for name in ("x", "v", "command", "force"):
                assert getattr(sub, name).tobytes() == getattr(full, name)[idx].tobytes()


@pytest.mark.parametrize("kw", [{"wall": "one-sided"}, {"quantization": 1e-5},
                                {"force_limit": 3.0}, {"force_profile": "ramp"},
                                {"delay": 0.011}])
def test_closed_loop_refuses_what_is_not_linear(kw):
    params = Params(**kw)
    with pytest.raises(ParameterError, match="closed-loop"):
        discrete.simulate(params, [10.0], [0.5], duration=0.05,
                          bounds=Bounds.for_params(params), recurrence=True)
    # ... and the default takes the block loop there instead.
    traj = discrete.simulate(params, [10.0], [0.5], duration=0.05,
                             bounds=Bounds.for_params(params))
    assert np.isfinite(traj.x).all()


@pytest.mark.parametrize("kw", [{}, {"velocity": "true"}, {"wall_position": 0.02}])
def test_linear_law_is_the_coupling_law(kw):
    """u from the coefficients of linear_law equals Coupling.observe_rows on random samples."""
    params = Params(**kw)
    rng = np.random.default_rng(1)
    k, c = rng.uniform(0, 500, 7), rng.uniform(0, 5, 7)
    rows = rng.normal(0, 0.01, (6, 7))                   # x_{-1}, then 5 samples
    v = rng.normal(0, 0.1, (5, 7))
    cp = Coupling(params, k, c, samples=5)
    _, u = cp.observe_rows(rows, v)
    law = linear_law(params, k, c)
    expect = (law.position * rows[1:] + law.previous * rows[:-1] + law.velocity * v
              + law.offset)
    np.testing.assert_allclose(u, expect, rtol=0, atol=1e-12 * np.abs(expect).max())
