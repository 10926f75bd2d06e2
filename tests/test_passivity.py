"""The exact passivity test of the delayed sampled wall against the closed form without delay,
the pure spring with delay, and a dense frequency sweep of the complex formula itself."""

import numpy as np
import pytest

from hapticsim import Params, stability
from hapticsim.analysis.passivity import (
    colgate_quotient,
    passive,
    passive_stiffness_limit,
    required_damping,
    worst_case_damping,
)

RNG = np.random.default_rng(7)


@pytest.mark.parametrize("period", [0.00025, 0.001, 0.004])
def test_without_delay_is_the_closed_form(period):
    # Colgate and Schenkel: b > k T / 2 + |c|.
    p = Params(period=period, delay=0.0, uncertainty=0.0)
    k, c = RNG.uniform(0, 500, 64), RNG.uniform(-1, 1, 64)
    np.testing.assert_allclose(required_damping(p, k, c), k * period / 2 + np.abs(c),
                               rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("d", [1, 2, 5, 10, 30])
def test_pure_spring_with_delay(d):
    # c = 0: f = k D_d(theta), largest at theta = 0 where D_d = 2d + 1.
    p = Params(delay=d * 0.001, uncertainty=0.0)
    k = RNG.uniform(1, 300, 16)
    np.testing.assert_allclose(required_damping(p, k, 0.0), (2 * d + 1) * k * 0.001 / 2,
                               rtol=1e-12)


@pytest.mark.parametrize("d", [0, 1, 3, 10, 25])
def test_against_a_dense_frequency_sweep(d):
    p = Params(delay=d * 0.001, uncertainty=0.0)
    k, c = RNG.uniform(0, 200, 12), RNG.uniform(-0.05, 0.08, 12)
    exact = required_damping(p, k, c)
    # The complex formula on 100 001 frequencies from wT = 1e-7 (a maximum at w = 0, the 0/0
    # limit, is approached from there) is a lower bound that approaches the maximum.
    theta = np.linspace(1e-7, np.pi, 100001)
    dense = np.array([0.5 * p.period * colgate_quotient(p, kk, cc, theta).max()
                      for kk, cc in zip(k, c)])
    assert np.all(dense <= exact * (1 + 1e-6) + 1e-12)
    np.testing.assert_allclose(exact, dense, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("d", [0, 1, 4, 10])
def test_stiffness_limit_is_the_edge_of_the_test(d):
    p = Params(delay=d * 0.001, uncertainty=0.0)
    c = np.array([0.0, 0.004, 0.01, -0.01, 0.0215])
    k = passive_stiffness_limit(p, c)
    b = p.effective_damping
    assert np.all(passive(p, k * (1 - 1e-6), c))
    assert not np.any(passive(p, k * (1 + 1e-6), c))
    if d == 0:
        np.testing.assert_allclose(k, 2 * (b - np.abs(c)) / p.period, rtol=1e-9)
    # Brute force: the largest passive k of a fine scan.
    scan = np.linspace(0, 2 * (b + 0.03) / p.period / (2 * d + 1), 1001)
    for ci, ki in zip(c, k):
        ok = passive(p, scan, ci)
        assert scan[ok].max() <= ki and scan[ok].max() >= ki - (scan[1] - scan[0])


def test_no_passive_stiffness_once_the_damper_exceeds_the_device():
    p = Params(delay=0.002, uncertainty=0.0)
    assert np.isnan(passive_stiffness_limit(p, [0.022, 0.05])).all()
    assert not passive(p, 0.0, 0.023)


def test_robust_is_the_smallest_damping():
    p = Params(uncertainty=1.0)          # b_D = 0.033, the smallest over Delta 0.011
    assert worst_case_damping(p) == pytest.approx(0.011)
    k = np.array([0.5, 1.0, 1.4])        # pure springs at d = 10: need 10.5 k T
    need = 10.5 * k * 1e-3
    assert list(passive(p, k, 0.0)) == list(0.033 > need)
    assert list(passive(p, k, 0.0, robust=True)) == list(0.011 > need)


def test_true_velocity_is_not_applicable():
    p = Params(velocity="true", uncertainty=1.0)
    assert np.isnan(required_damping(p, 10.0, 0.1))
    assert not passive(p, 10.0, 0.1)


def test_stability_rows_carry_the_exact_verdict():
    p = Params(delay=0.003, uncertainty=0.0)
    s = stability(p, stiffness=[3.0, 8.0], damping=[0.0, 0.0])
    # d = 3: pure spring passive below 2 b / (7 T) = 6.29 N/m.
    assert list(s.passive) == [True, False]
    np.testing.assert_allclose(s.required_damping, [7 * 3e-3 / 2, 7 * 8e-3 / 2])


def _dense_required(p, k, c, h):
    """(T/2) max of Re{(1 - z^-1) H} / (1 - cos theta) on a dense grid, H(z) written here."""
    theta = np.linspace(1e-5, np.pi, 400001)
    z = np.exp(1j * theta)
    back = 1 - 1 / z
    return 0.5 * p.period * np.max(np.real(back * h(z)) / (1 - np.cos(theta)))


def _filtered_law(p, k, c):
    from scipy import signal

    T, d = p.period, p.delay_samples
    if p.velocity_filter == "first-order":
        a = np.exp(-2 * np.pi * p.velocity_cutoff * T)
        filt = lambda z: (1 - a) / (1 - a / z)                   # noqa: E731
    elif p.velocity_filter == "butterworth2":
        b2, a2 = signal.butter(2, p.velocity_cutoff, fs=1 / T)
        filt = lambda z: np.polyval(b2[::-1], 1 / z) / np.polyval(a2[::-1], 1 / z)  # noqa: E731
    else:
        filt = lambda z: 1.0                                      # noqa: E731

    def h(z):
        v = filt(z) * (1 - 1 / z) / T
        law = z ** -d * (k + c * v)
        if p.passivity_control == "local-damping":
            keep = np.exp(-2 * np.pi * p.local_cutoff * T)
            law = (1 - keep) / (1 - keep / z) * law + p.local_damper * v
        return law
    return h


@pytest.mark.parametrize("kw", [
    dict(velocity_filter="first-order", velocity_cutoff=50.0, delay=0.002),
    dict(velocity_filter="butterworth2", velocity_cutoff=120.0, delay=0.0),
    dict(passivity_control="local-damping", local_damping=0.01, delay=0.003),
    dict(passivity_control="local-damping", delay=0.01),
    dict(velocity_filter="first-order", velocity_cutoff=200.0, passivity_control="local-damping",
         local_damping=0.005, force_cutoff=60.0, delay=0.001),
])
@pytest.mark.parametrize("k, c", [(20.0, 0.0), (100.0, 0.01), (3.0, 0.5)])
def test_any_linear_law_against_a_dense_sweep_of_its_own_response(kw, k, c):
    p = Params(uncertainty=1.0, **kw)
    need = float(required_damping(p, k, c))
    assert need == pytest.approx(_dense_required(p, k, c, _filtered_law(p, k, c)), rel=1e-6)


def test_a_damper_on_the_backward_difference_needs_more_device_damping_than_itself():
    # the local damper's part of f peaks at theta = pi, 2 c_L / T: b_req(0, 0) = c_L
    for cl in (0.5, 2.0, 15.0):
        p = Params(passivity_control="local-damping", local_damping=cl, delay=0.002,
                   uncertainty=1.0)
        assert float(required_damping(p, 0.0, 0.0)) == pytest.approx(cl, rel=1e-9)
    p = Params(passivity_control="local-damping",
               uncertainty=1.0)               # c_L = m_D / T = 15 N s/m
    assert np.isnan(passive_stiffness_limit(p, 1.0))


@pytest.mark.parametrize("kw", [dict(velocity_filter="first-order", velocity_cutoff=80.0),
                                dict(passivity_control="local-damping", local_damping=0.005)])
def test_the_general_limit_is_the_edge_of_the_test(kw):
    p = Params(delay=0.002, uncertainty=0.0, **kw)
    c = np.array([0.0, 0.005, 0.01])
    kp = passive_stiffness_limit(p, c)
    b = p.effective_damping
    assert np.all(np.isfinite(kp)) and np.all(kp > 0)
    assert np.all(required_damping(p, kp * (1 - 1e-6), c) < b)
    assert np.all(required_damping(p, kp * (1 + 1e-6), c) > b)


@pytest.mark.parametrize("kw", [dict(amplifier_bandwidth=200.0),
                                dict(motor_mass=0.005, transmission_stiffness=5e3)])
def test_not_applicable_between_the_hold_and_a_rigid_handle(kw):
    p = Params(uncertainty=1.0, **kw)
    assert np.isnan(required_damping(p, 10.0, 0.1)) and np.isnan(passive_stiffness_limit(p, 0.01))
    assert not stability(p, stiffness=10.0, damping=0.1).passive
