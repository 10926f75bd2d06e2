"""The velocity filters against closed forms, and the coupling's filtered estimate against the
filter run by hand over the backward difference."""

import numpy as np
import pytest
from scipy import signal

from hapticsim import Params
from hapticsim.loop.coupling import Coupling
from hapticsim.loop.filters import first_order, low_pass_keep, velocity_filter


@pytest.mark.parametrize("cutoff, period", [(30.0, 1e-3), (100.0, 1e-3), (400.0, 5e-4)])
def test_first_order_is_the_zoh_discretisation_of_the_analog_low_pass(cutoff, period):
    # step response of 1 / (1 + s / w) sampled exactly: 1 - exp(-w t); the recurrence
    # y_k = a y_{k-1} + (1 - a) x_k with the step from k = 0 gives 1 - a^(k+1)
    b, a = first_order(cutoff, period)
    y = signal.lfilter(b, a, np.ones(50))
    w = 2 * np.pi * cutoff
    np.testing.assert_allclose(y, 1 - np.exp(-w * period * np.arange(1, 51)), rtol=1e-12)
    assert low_pass_keep(cutoff, period) == pytest.approx(np.exp(-w * period), rel=1e-15)


@pytest.mark.parametrize("cutoff", [20.0, 80.0, 300.0])
def test_butterworth2_has_unit_gain_at_rest_and_half_power_at_the_cutoff(cutoff):
    p = Params(velocity_filter="butterworth2", velocity_cutoff=cutoff, uncertainty=1.0)
    b, a = velocity_filter(p)
    w, h = signal.freqz(b, a, worN=[0.0, cutoff], fs=1 / p.period)
    assert abs(h[0]) == pytest.approx(1.0, rel=1e-12)
    assert abs(h[1]) == pytest.approx(1 / np.sqrt(2), rel=1e-9)   # the bilinear design's -3 dB
    assert a[0] == 1.0 and len(a) == len(b) == 3


@pytest.mark.parametrize("kind", ["first-order", "butterworth2"])
def test_the_coupling_filters_the_backward_difference_block_by_block(kind):
    p = Params(velocity_filter=kind, velocity_cutoff=60.0, delay=0.0, uncertainty=0.0)
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(0, 1e-4, size=(40, 2)), axis=0)
    k, c = np.array([100.0, 300.0]), np.array([1.0, 2.0])
    cp = Coupling(p, k, c, samples=40)
    cp.observe_rows(np.vstack([x[:1], x[:13]]))        # blocks of uneven length
    cp.observe_rows(x[12:40])
    raw = np.vstack([np.zeros((1, 2)), np.diff(x, axis=0)]) / p.period   # v_0 = 0
    b, a = velocity_filter(p)
    vf = np.zeros_like(raw)                             # direct form, written out
    for j in range(2):
        xin, yout = [0.0, 0.0], [0.0, 0.0]
        for i in range(40):
            xb = np.r_[raw[i, j], xin]
            y = (b @ xb[:len(b)] - a[1:] @ np.array(yout[:len(a) - 1])) / a[0]
            vf[i, j] = y
            xin, yout = [raw[i, j], xin[0]], [y, yout[0]]
    np.testing.assert_allclose(cp.velocities.T, vf, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cp.commands.T, k * x + c * vf, rtol=1e-12, atol=1e-12)


def _foaw_by_hand(y, band, period, longest):
    """End-fit FOAW written from its definition, one run: grow n while every sample between
    y_k and y_{k-n} lies within ``band`` of their line."""
    out = []
    for k in range(len(y)):
        hist = [y[max(k - i, 0)] for i in range(longest + 1)]   # y_{-j} = y_0
        n = 1
        while n < longest:
            m = n + 1
            slope = (hist[0] - hist[m]) / m
            if all(abs(hist[i] - (hist[0] - slope * i)) <= band * (1 + 1e-12)
                   for i in range(1, m)):
                n = m
            else:
                break
        out.append((hist[0] - hist[n]) / (n * period))
    return np.array(out)


@pytest.mark.parametrize("speed", [0.002, 0.02, 0.3])
def test_the_adaptive_window_is_foaw_and_reads_a_slow_ramp_through_the_counts(speed):
    from hapticsim.loop.filters import MAX_WINDOW

    q, T = 1e-5, 1e-3
    p = Params(velocity_filter="adaptive-window", quantization=q, delay=0.0, uncertainty=0.0)
    t = np.arange(200) * T
    x = (speed * t + 3e-6 * np.sin(2 * np.pi * 7 * t))[:, None]
    cp = Coupling(p, [0.0], [1.0], samples=200)
    cp.observe_rows(np.vstack([x[:1], x[:70]]))
    cp.observe_rows(x[69:200])
    y = q * np.round(x[:, 0] / q)
    np.testing.assert_allclose(cp.velocities[0], _foaw_by_hand(y, q / 2, T, MAX_WINDOW),
                               rtol=1e-12, atol=1e-12)
    # the backward difference of a slow ramp is 0 or q / T: the window sees the speed
    raw = np.diff(y) / T
    tail = cp.velocities[0, 100:]
    assert np.std(tail - speed) < 0.5 * np.std(raw[99:] - speed)


def test_the_adaptive_window_is_refused_without_an_encoder_count():
    from hapticsim.loop.params import ParameterError

    with pytest.raises(ParameterError, match="needs quantization > 0"):
        Params(velocity_filter="adaptive-window", uncertainty=1.0)
    with pytest.raises(ParameterError, match="velocity_cutoff applies only"):
        Params(velocity_filter="adaptive-window", quantization=1e-5, velocity_cutoff=50.0,
               uncertainty=1.0)
    p = Params(velocity_filter="adaptive-window", quantization=1e-5, uncertainty=1.0)
    assert p.rollouts_decide and p.linear_part().velocity_filter == "none"
