"""Regime classification: hand-made signals with a known answer, and loops whose regime is known
from the root test or from friction's rule that a device stops when friction can hold it."""

import numpy as np
import pytest

from hapticsim import Params, compute_metrics, simulate, stability
from hapticsim.analysis.regime import STABLE, classify, decide, settling_words
from hapticsim.loop.params import ParameterError
from hapticsim.loop.trajectory import Trajectory

K_WALL, X_EQ = 500.0, 0.01          # a wall whose rest is x = F_h / k = 1 cm


def synthetic(x, *, period=0.001, diverged=-1, force=None):
    """A one-run trajectory whose position is ``x`` and whose held force is the spring's,
    F_f = K_WALL x (F_h = 5 N, so e = 0 at rest at X_EQ), or ``force``."""
    x = np.asarray(x, dtype=float)[None, :]
    n = x.shape[1]
    z = np.zeros_like(x)
    f = K_WALL * x if force is None else np.asarray(force, dtype=float)[None, :]
    p = Params(period=period, delay=0.0, uncertainty=1.0)
    return Trajectory(engine="discrete", params=p, stiffness=np.array([K_WALL]),
                      damping=np.array([0.0]), t=np.arange(n) * period, x=x, v=z, command=f,
                      force=f, error=p.force - f, held=True, horizon=n * period,
                      diverged_index=np.array([diverged]))


T = np.arange(2000) * 0.001


@pytest.mark.parametrize("f, a", [(40.0, 1e-3), (113.0, 2e-4), (7.5, 0.3)])
def test_steady_sinusoid_out_of_the_band_is_a_limit_cycle(f, a):
    # Its force swings by K_WALL a = 0.1 .. 150 N, beyond the 0.1 N band.
    r = classify(synthetic(X_EQ + a * np.sin(2 * np.pi * f * T + 0.3)))
    assert r.label[0] == "limit-cycle"
    # The sampled peaks miss the true ones by at most half a sample: a factor cos(pi f T).
    low = a * np.cos(np.pi * f * 0.001)
    assert low * (1 - 1e-9) <= r.amplitude[0] <= a * (1 + 1e-9)
    # Mid-line crossings over a window of 250 samples: within one crossing's worth.
    assert r.frequency[0] == pytest.approx(f, rel=1.0 / (0.25 * f) + 1e-3)
    row = r.row(0)
    assert row["regime"] == "limit-cycle" and row["amplitude"] == r.amplitude[0]


def test_a_ripple_inside_the_band_settles():
    # 40 Hz at 5e-5 m: the force moves by +-0.025 N, inside the 2 % band (0.1 N) throughout.
    r = classify(synthetic(X_EQ + 5e-5 * np.sin(2 * np.pi * 40.0 * T)))
    assert r.label[0] == "settles"


def test_square_stick_slip_wave_is_a_limit_cycle():
    # Stick-slip: the position holds, jumps, holds (a square wave), 25 Hz.
    x = X_EQ + np.where(np.sin(2 * np.pi * 25.0 * T) >= 0, 1e-3, -1e-3)
    r = classify(synthetic(x))
    assert r.label[0] == "limit-cycle" and r.frequency[0] == pytest.approx(25.0, rel=0.05)


@pytest.mark.parametrize("rate, label", [
    (-3.0, "settles"),          # decays into the band long before the last quarter
    (3.0, "diverges"),          # x e^3 over the last half: at least doubles, never falls
    (0.5, "undecided"),         # x 1.65: growing, but it might still level off
    (-0.5, "undecided"),        # converging, still outside the band
    (-0.015, "undecided"),      # a steady trend of 1.5 %: between steady and a trend
    (0.005, "limit-cycle"),     # 0.5 %: steady within the 2 % tolerance
    (-0.005, "limit-cycle"),
])
def test_decay_and_growth_against_the_tolerance(rate, label):
    # exp(rate t) sin(2 pi 60 t) of 1 mm: over the last half (1 s) x exp(rate).
    x = X_EQ + 1e-3 * np.exp(rate * T) * np.sin(2 * np.pi * 60.0 * T)
    r = classify(synthetic(x))
    assert r.label[0] == label
    assert r.decided[0] == (label != "undecided")
    if label == "diverges":
        assert r.row(0)["growing"] and np.isinf(r.diverged_at[0])
        assert r.describe(0).startswith("diverges (growing")


def test_a_device_at_rest_in_the_band_settles_and_outside_it_holds_a_steady_error():
    x = np.concatenate([np.linspace(0.0, X_EQ, 300), np.full(1700, X_EQ)])
    r = classify(synthetic(x))
    assert r.label[0] == "settles" and r.amplitude[0] == 0.0 and r.row(0)["amplitude"] is None
    # Stuck 0.4 mm short of the rest: e = K_WALL 4e-4 = 0.2 N, twice the band.
    x = np.concatenate([np.linspace(0.0, X_EQ - 4e-4, 300), np.full(1700, X_EQ - 4e-4)])
    r = classify(synthetic(x))
    assert r.label[0] == "steady-error"
    assert r.steady_error[0] == pytest.approx(0.2) and r.row(0)["steady_error"] == r.steady_error[0]
    assert r.describe(0) == "steady-error (e = 0.2 N)"


def test_stuck_in_the_band_too_late_to_confirm_is_undecided():
    # Comes to rest in the band 1.8 s into 2 s: inside the confirmation window (the last 0.5 s).
    x = np.concatenate([X_EQ + 1e-3 * np.sin(2 * np.pi * 30 * T[:1800]), np.full(200, X_EQ)])
    r = classify(synthetic(x))
    assert r.label[0] == "undecided" and r.describe(0) == "undecided within 2 s"


def test_an_irregular_oscillation_is_undecided_not_divergent():
    # Amplitude that wanders up and down from window to window, ending 50 % above where the
    # last half began, but not steadily: neither a steady orbit nor growth.
    env = np.repeat([1.0, 1.2, 0.9, 1.1, 1.0, 1.3, 1.1, 1.5], 250)
    x = X_EQ + 1e-3 * env * np.sin(2 * np.pi * 80.0 * T)
    r = classify(synthetic(x))
    assert r.label[0] == "undecided"


def test_left_the_bounds_diverges_with_its_time():
    x = X_EQ + 1e-3 * np.sin(2 * np.pi * 50.0 * T)
    r = classify(synthetic(x, diverged=1500))
    assert r.label[0] == "diverges" and r.amplitude[0] == np.inf
    assert r.diverged_at[0] == pytest.approx(1.5) and r.describe(0) == "diverges at 1.5 s"
    assert not r.row(0)["growing"]


@pytest.mark.parametrize("last", [3, 499, 500])
def test_settling_time_needs_the_confirmation_window(last):
    # In the band from sample 2000 - last on: a settling time only when the band holds over
    # the whole last quarter (500 samples), and the regime agrees.
    n = 2000
    x = np.full(n, X_EQ - 1e-2)                  # e = 5 N: far outside the band
    x[n - last:] = X_EQ
    tr = synthetic(x)
    ts = compute_metrics(tr).settling_time[0]
    r = classify(tr)
    if last >= 500:
        assert ts == pytest.approx((n - last) * 0.001) and r.label[0] == "settles"
    else:
        assert np.isinf(ts) and r.label[0] == "undecided"


@pytest.mark.parametrize("p", [Params.case(2), Params(delay=0.002, uncertainty=0.0),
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


def test_friction_makes_a_linearly_unstable_wall_come_to_rest():
    p = Params(delay=0.002, uncertainty=0.0)
    assert not stability(p, stiffness=300.0, damping=0.3).exact_stable
    lin = classify(simulate(p, [(300.0, 0.3)], engine="discrete", duration=0.5))
    assert lin.label[0] == "diverges"
    for engine in ("discrete", "mujoco"):
        tr = simulate(p.with_(coulomb=1.0), [(300.0, 0.3)], engine=engine, duration=0.5)
        r = classify(tr)
        assert r.label[0] in STABLE, engine
        # Stuck: the held force stays within f_c of F_h, and the regime says where.
        e = tr.error[0, -1]
        assert abs(e) <= 1.0 + 1e-9
        assert r.label[0] == ("settles" if abs(e) <= 0.02 * p.force else "steady-error")


def test_quantisation_keeps_a_stable_wall_buzzing():
    # Root-test stable, a 3 mm encoder: a persistent oscillation of about a tenth of a
    # quantum, whose envelope repeats once the start has died out (3 s; within 1 s it is not
    # yet steady, and the classifier says so).
    p = Params(delay=0.0, uncertainty=0.0, quantization=3e-3)
    assert stability(p, stiffness=300.0, damping=0.5).exact_stable
    assert classify(simulate(p, [(300.0, 0.5)], engine="discrete",
                             duration=1.0)).label[0] == "undecided"
    r = classify(simulate(p, [(300.0, 0.5)], engine="discrete", duration=3.0))
    assert r.label[0] == "limit-cycle"
    assert 0.01 * 3e-3 < r.amplitude[0] < 3e-3 and 20.0 < r.frequency[0] < 500.0


# The friction scenario of a new user: a 50 g device, b = 0.05 N s/m, td = 2 ms, f_c = 0.2 N.
USER = Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2)


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_a_wall_that_diverges_late_is_not_called_settled(engine):
    # k = 3363 N/m, c = 14.7 N s/m: a 14 N force ripple that grows slowly, then fast, and
    # leaves the bounds at 1.533 s (checked against an independent integrator in
    # test_friction.py). Within 0.3 s it is undecided, never settles; over 2 s it diverges.
    short = classify(simulate(USER, [(3363.4, 14.7)], engine=engine, duration=0.3))
    assert short.label[0] == "undecided"
    long = classify(simulate(USER, [(3363.4, 14.7)], engine=engine, duration=2.0))
    assert long.label[0] == "diverges" and long.diverged_at[0] == pytest.approx(1.533)


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_a_wall_that_settles_late_is_undecided_then_settles(engine):
    # k = 100 N/m, c = 0.3 N s/m: the error enters the band for good at 0.605 s.
    short = simulate(USER, [(100.0, 0.3)], engine=engine, duration=0.3)
    assert classify(short).label[0] == "undecided"
    assert np.isinf(compute_metrics(short).settling_time[0])
    long = simulate(USER, [(100.0, 0.3)], engine=engine, duration=3.0)
    assert classify(long).label[0] == "settles"
    assert compute_metrics(long).settling_time[0] == pytest.approx(0.605)


def test_a_verdict_on_a_short_horizon_is_the_long_horizons():
    # Over a grid of walls on the friction scenario, every verdict given at 0.3 s holds at
    # 3 s: what the short horizon cannot tell it calls undecided.
    k, c = np.geomspace(100.0, 4000.0, 10), np.geomspace(0.3, 20.0, 10)
    gains = np.column_stack([a.ravel() for a in np.meshgrid(k, c)])
    short = classify(simulate(USER, gains, engine="discrete", duration=0.3))
    long = classify(simulate(USER, gains, engine="discrete", duration=3.0))
    decided = short.decided
    assert decided.sum() >= 60 and (~decided).sum() >= 10
    assert set(long.label) >= {"settles", "steady-error", "diverges"}
    assert np.array_equal(short.label[decided], long.label[decided])
    # The diverged flag and the regime never contradict each other.
    for r in (short, long):
        left = np.isfinite(r.diverged_at)
        assert np.all(r.label[left] == "diverges")


def test_decide_extends_only_the_undecided_runs():
    gains = np.array([[1000.0, 9.78], [3363.4, 14.7], [100.0, 0.3]])
    horizons = []

    def runs(index, duration):
        horizons.append(duration)
        g = gains if index is None else gains[index]
        return simulate(USER, g, engine="discrete", duration=duration)

    r, trajs = decide(runs, 0.3, cap=3.0)
    assert list(r.label) == ["settles", "diverges", "settles"]
    # Doubling from 0.3 s, only while something is undecided, never past the cap.
    assert horizons == [0.3, 0.6, 1.2, 2.4, 3.0][:len(horizons)] and len(horizons) >= 2
    assert r.horizon[0] == pytest.approx(0.3) and r.horizon[1] > 0.3 and r.horizon[2] > 0.6
    assert trajs[2].horizon == pytest.approx(r.horizon[2])
    assert trajs[0].horizon == pytest.approx(0.3)
    with pytest.raises(ParameterError, match="cap"):
        decide(runs, 0.3, cap=0.1)


def test_classify_rejects_bad_options():
    tr = synthetic(np.zeros(100))
    with pytest.raises(ParameterError, match="tolerance"):
        classify(tr, tolerance=0.0)
    with pytest.raises(ParameterError, match="rest"):
        classify(tr, rest=1.0)
    with pytest.raises(ParameterError, match="band"):
        classify(tr, band=1.5)
    with pytest.raises(ParameterError, match="confirm"):
        classify(tr, confirm=0.9)


@pytest.mark.parametrize("samples", [2, 10, 15])
def test_a_run_too_short_to_classify_is_undecided(samples):
    # Fewer samples than the trend's windows need: no verdict, the horizon stated.
    reg = classify(synthetic(np.zeros(samples)))
    assert list(reg.label) == ["undecided"] and reg.describe(0).startswith("undecided within")
    assert reg.horizon[0] == pytest.approx(samples * 1e-3)
    gone = classify(synthetic(np.zeros(samples), diverged=1))   # it left the bounds: a verdict
    assert list(gone.label) == ["diverges"] and gone.diverged_at[0] == pytest.approx(1e-3)


_WINDOW = {"regime_horizon": 0.3, "confirmation_window": 0.075}


@pytest.mark.parametrize("settling, regime, words", [
    (0.066, "settles", "0.066"),
    (None, "diverges", "never"),
    (None, "limit-cycle", "never"),
    (None, "steady-error", "never"),
    (None, "undecided", ">0.225"),       # not in the band to the end: after the window's start
    (0.1955, "undecided", "0.1955?"),    # in the band from 0.1955 s, not shown to stay
])
def test_settling_words_mark_every_undecided_run(settling, regime, words):
    assert settling_words(settling, {"regime": regime, **_WINDOW}) == words


def test_an_undecided_settling_time_is_the_one_a_longer_horizon_confirms():
    # A 40 g device with a filtered velocity and an amplifier: within 0.3 s the force is in the
    # band from 0.1955 s but the slow motion leaves the regime undecided (so the time is marked,
    # not given as a bound it breaks: the bound >0.225 would be false); over 3 s it settles
    # with the same time.
    p = Params(mass=0.04, device_damping=0.03, period=0.0005, delay=0.0015, uncertainty=0.0,
               velocity_filter="first-order", velocity_cutoff=100.0, amplifier_bandwidth=500.0)
    words = []
    for duration in (0.3, 3.0):
        tr = simulate(p, [(246.0, 1.855)], engine="discrete", duration=duration)
        ts = float(compute_metrics(tr).settling_time[0])
        words.append(settling_words(ts, classify(tr).row(0)))
    assert words == ["0.1955?", "0.1955"]
