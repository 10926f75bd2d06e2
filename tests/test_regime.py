"""Regime classification: hand-made signals with a known answer, and loops whose regime is known
from the root test or from friction's rule that a device stops when friction can hold it."""

import numpy as np
import pytest

from hapticsim import Params, simulate, stability
from hapticsim.params import ParameterError
from hapticsim.regime import classify
from hapticsim.trajectory import Trajectory


def synthetic(x, *, period=0.001, diverged=-1):
    """A one-run trajectory whose position is ``x`` (the other signals are unused)."""
    x = np.asarray(x, dtype=float)[None, :]
    n = x.shape[1]
    z = np.zeros_like(x)
    return Trajectory(engine="discrete", params=Params(period=period, delay=0.0),
                      stiffness=np.array([1.0]), damping=np.array([0.0]),
                      t=np.arange(n) * period, x=x, v=z, command=z, force=z, error=z,
                      held=True, horizon=n * period, diverged_index=np.array([diverged]))


T = np.arange(2000) * 0.001


@pytest.mark.parametrize("f, a", [(40.0, 1e-3), (113.0, 2e-5), (7.5, 0.3)])
def test_steady_sinusoid_is_a_limit_cycle_with_its_amplitude_and_frequency(f, a):
    r = classify(synthetic(0.01 + a * np.sin(2 * np.pi * f * T + 0.3)))
    assert r.label[0] == "limit-cycle"
    # The sampled peaks miss the true ones by at most half a sample: a factor cos(pi f T).
    low = a * np.cos(np.pi * f * 0.001)
    assert low * (1 - 1e-9) <= r.amplitude[0] <= a * (1 + 1e-9)
    # Mid-line crossings over a window of 250 samples: within one crossing's worth.
    assert r.frequency[0] == pytest.approx(f, rel=1.0 / (0.25 * f) + 1e-3)
    row = r.row(0)
    assert row["regime"] == "limit-cycle" and row["amplitude"] == r.amplitude[0]


def test_square_stick_slip_wave_is_a_limit_cycle():
    # Stick-slip: the position holds, jumps, holds (a square wave), 25 Hz.
    x = np.where(np.sin(2 * np.pi * 25.0 * T) >= 0, 1e-3, -1e-3)
    r = classify(synthetic(x))
    assert r.label[0] == "limit-cycle" and r.frequency[0] == pytest.approx(25.0, rel=0.05)


@pytest.mark.parametrize("rate, label", [(-3.0, "settles"), (3.0, "diverges"),
                                         (-0.02, "limit-cycle"), (0.02, "limit-cycle")])
def test_decay_and_growth_against_the_tolerance(rate, label):
    # exp(rate t): over the last half (1 s) the amplitude changes by exp(rate); 2 % tolerance.
    x = np.exp(rate * T) * np.sin(2 * np.pi * 60.0 * T)
    assert classify(synthetic(x)).label[0] == label


def test_a_device_at_rest_settles_with_zero_amplitude():
    x = np.concatenate([np.linspace(0.0, 0.02, 300), np.full(1700, 0.02)])
    r = classify(synthetic(x))
    assert r.label[0] == "settles" and r.amplitude[0] == 0.0 and r.row(0)["amplitude"] is None


def test_an_irregular_bounded_oscillation_is_not_called_divergent():
    # Amplitude that wanders up and down from window to window (a coarse quantiser's buzz),
    # ending 50 % above where the last half began, but not steadily.
    env = np.repeat([1.0, 1.2, 0.9, 1.1, 1.0, 1.3, 1.1, 1.5], 250)
    x = env * np.sin(2 * np.pi * 80.0 * T)
    r = classify(synthetic(x))
    assert r.label[0] == "limit-cycle"


def test_left_the_bounds_diverges():
    x = np.sin(2 * np.pi * 50.0 * T)
    r = classify(synthetic(x, diverged=1500))
    assert r.label[0] == "diverges" and r.amplitude[0] == np.inf


@pytest.mark.parametrize("p", [Params(), Params(delay=0.002, uncertainty=0.0),
                               Params(mass=0.2, device_damping=2.0, period=0.002, delay=0.004,
                                      uncertainty=-0.5)], ids=["case2", "td2", "heavy"])
def test_linear_loops_follow_the_root_test(p):
    # Away from the boundary (spectral radius <= 0.995 or >= 1.01) a linear loop settles or
    # diverges as the root test says.
    k = np.geomspace(5.0, 3000.0, 14)
    c = np.geomspace(0.05, 8.0, 14)
    K, C = (a.ravel() for a in np.meshgrid(k, c))
    rho = stability(p, stiffness=K, damping=C).spectral_radius
    keep = (rho <= 0.995) | (rho >= 1.01)
    tr = simulate(p, np.column_stack([K[keep], C[keep]]), engine="discrete", duration=3.0)
    labels = classify(tr).label
    expect = np.where(rho[keep] < 1.0, "settles", "diverges")
    assert np.array_equal(labels, expect)


def test_friction_makes_a_linearly_unstable_wall_settle():
    p = Params(delay=0.002, uncertainty=0.0)
    assert not stability(p, stiffness=300.0, damping=0.3).exact_stable
    lin = classify(simulate(p, [(300.0, 0.3)], engine="discrete", duration=0.5))
    assert lin.label[0] == "diverges"
    for engine in ("discrete", "mujoco"):
        tr = simulate(p.with_(coulomb=1.0), [(300.0, 0.3)], engine=engine, duration=0.5)
        assert classify(tr).label[0] == "settles", engine
        # Settled by sticking: the held force stays within f_c of F_h.
        assert abs(tr.error[0, -1]) <= 1.0 + 1e-9


def test_quantisation_keeps_a_stable_wall_buzzing():
    # Root-test stable, a 3 mm encoder: a persistent oscillation of about a quantum.
    p = Params(delay=0.0, uncertainty=0.0, quantization=3e-3)
    assert stability(p, stiffness=300.0, damping=0.5).exact_stable
    r = classify(simulate(p, [(300.0, 0.5)], engine="discrete", duration=1.0))
    assert r.label[0] == "limit-cycle"
    assert 0.01 * 3e-3 < r.amplitude[0] < 3e-3 and 20.0 < r.frequency[0] < 500.0


def test_classify_rejects_bad_options():
    tr = synthetic(np.zeros(100))
    with pytest.raises(ParameterError, match="tolerance"):
        classify(tr, tolerance=0.0)
    with pytest.raises(ParameterError, match="rest"):
        classify(tr, rest=1.0)
    with pytest.raises(ParameterError, match="16 samples"):
        classify(synthetic(np.zeros(10)))
