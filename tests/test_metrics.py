"""Metrics against closed-form integrals of simple error signals."""

import numpy as np
import pytest

from hapticsim import Params, compute_metrics
from hapticsim.loop.trajectory import Trajectory


def make(error, *, held=True, t=None, params=Params.case(2), diverged=-1):
    error = np.atleast_2d(np.asarray(error, float))
    n = error.shape[1]
    if t is None:
        t = np.arange(n) * params.period
    horizon = n * params.period if held else float(t[-1])
    zeros = np.zeros_like(error)
    return Trajectory(engine="test", params=params, stiffness=np.zeros(1), damping=np.zeros(1),
                      t=t, x=zeros, v=zeros, command=zeros, force=params.force - error,
                      error=error, held=held, horizon=horizon,
                      diverged_index=np.array([diverged]))


@pytest.mark.parametrize("n", [1, 10, 237])
@pytest.mark.parametrize("level", [5.0, -2.0])
def test_constant_held_error(n, level):
    m = compute_metrics(make(np.full(n, level))).row()
    te = n * 0.001
    assert m["iae"] == pytest.approx(abs(level) * te, rel=1e-12)
    assert m["ise"] == pytest.approx(level ** 2 * te, rel=1e-12)
    assert m["itae"] == pytest.approx(abs(level) * te ** 2 / 2, rel=1e-12)
    assert m["itse"] == pytest.approx(level ** 2 * te ** 2 / 2, rel=1e-12)
    assert m["settling_time"] is None          # never within 2 % of F_h


def test_held_sums_are_exact_per_period():
    # e_k = k on [kT, (k+1)T): ITAE = sum_k k T^2 (2k+1)/2, written out term by term.
    T, n = 0.001, 50
    e = np.arange(n, dtype=float)
    m = compute_metrics(make(e)).row()
    itae = sum(k * ((k + 1) ** 2 - k ** 2) * T ** 2 / 2 for k in range(n))
    itse = sum(k * k * ((k + 1) ** 2 - k ** 2) * T ** 2 / 2 for k in range(n))
    assert m["itae"] == pytest.approx(itae, rel=1e-12)
    assert m["itse"] == pytest.approx(itse, rel=1e-12)


def test_settling_time_of_a_held_signal():
    # Out of the 2 % band (0.1 N) up to sample 29, inside from sample 30: t_s = 30 T, confirmed
    # by the band holding over the last quarter (13 of the 50 samples).
    e = np.r_[np.full(30, 1.0), np.full(20, 0.05)]
    assert compute_metrics(make(e)).row()["settling_time"] == pytest.approx(0.030)
    # A later excursion resets it, while the band still holds over the last quarter after it.
    e[36] = -0.2
    assert compute_metrics(make(e)).row()["settling_time"] == pytest.approx(0.037)
    # One inside the confirmation window leaves nothing to confirm: no settling time.
    e[37] = -0.2
    assert compute_metrics(make(e)).row()["settling_time"] is None
    e[37] = 0.05
    assert compute_metrics(make(e), confirm=0.2).row()["settling_time"] == pytest.approx(0.037)
    # Inside from the start.
    assert compute_metrics(make(np.full(10, 0.01))).row()["settling_time"] == 0.0


def test_continuous_exponential_error():
    # e = F_h exp(-t/tau): IAE = F_h tau (1 - exp(-t_e/tau)), ITAE and settling in closed form.
    tau, te, fh = 0.01, 0.1, 5.0
    t = np.linspace(0.0, te, 20001)
    e = fh * np.exp(-t / tau)
    m = compute_metrics(make(e, held=False, t=t)).row()
    x = te / tau
    assert m["iae"] == pytest.approx(fh * tau * (1 - np.exp(-x)), rel=1e-6)
    assert m["itae"] == pytest.approx(fh * tau ** 2 * (1 - (1 + x) * np.exp(-x)), rel=1e-6)
    assert m["ise"] == pytest.approx(fh ** 2 * tau / 2 * (1 - np.exp(-2 * x)), rel=1e-6)
    assert m["settling_time"] == pytest.approx(tau * np.log(1 / 0.02), rel=1e-6)


def test_overshoot_and_steady_state():
    p = Params.case(2)
    e = np.r_[np.full(5, 5.0), np.full(5, -0.39), np.full(5, 0.1)]   # F_f peaks at 5.39 N
    m = compute_metrics(make(e, params=p)).row()
    assert m["overshoot"] == pytest.approx(100 * 0.39 / 5.0)
    assert m["steady_state_error"] == pytest.approx(0.1)
    assert compute_metrics(make(np.full(5, 1.0))).row()["overshoot"] == 0.0


def test_diverged_run_is_flagged_and_finite():
    traj = make(np.r_[np.ones(10), np.full(10, -5e3)], diverged=10)
    m = compute_metrics(traj)
    assert m.diverged[0] and m.diverged_at[0] == pytest.approx(0.010)
    assert np.isfinite([m.itae, m.iae, m.ise, m.itse]).all()


def test_band_is_validated():
    with pytest.raises(ValueError, match="band"):
        compute_metrics(make(np.ones(3)), band=0.0)


def _reference_positions(params, k, c, n):
    """x_k of the coupled loop by its own exact ZOH recursion (docs/loop.md), independent of the
    engines: over each period the force F_h - F_f is constant and the plant
    m_D x'' + b_D x' = F moves in closed form."""
    m, b, T, d = params.effective_mass, params.effective_damping, params.period, \
        params.delay_samples
    a = np.exp(-b * T / m)
    x, v, prev, u = 0.0, 0.0, 0.0, []
    out = []
    for i in range(n):
        out.append(x)
        u.append(k * x + c * (x - prev) / T)         # backward difference, x_{-1} = x_0
        f = params.force - (u[i - d] if i >= d else 0.0)
        prev = x
        x, v = x + (m / b) * (v - f / b) * (1 - a) + f * T / b, v * a + f / b * (1 - a)
    return np.array(out)


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_peak_penetration_is_the_deepest_sample_of_an_independent_recursion(engine):
    from hapticsim import simulate

    p = Params.case(2)
    k, c = 20.0, 0.4                       # underdamped: the peak is 1.5 times F_h / k
    traj = simulate(p, [(k, c)], duration=0.3, engine=engine)
    ref = _reference_positions(p, k, c, traj.t.size)
    peak = compute_metrics(traj).row()["peak_penetration"]
    assert peak == pytest.approx(ref.max(), rel=1e-8)
    assert peak > 1.3 * p.force / k


def test_peak_penetration_without_a_wall_is_the_closed_form_drift():
    from hapticsim import simulate

    p = Params(uncertainty=0.0)
    traj = simulate(p, [(0.0, 0.0)], duration=0.1, engine="discrete")
    t, m, b = traj.t[-1], p.mass, p.device_damping
    x_end = p.force / b * t - m * p.force / b ** 2 * (1 - np.exp(-b * t / m))
    assert compute_metrics(traj).peak_penetration[0] == pytest.approx(x_end, rel=1e-10)


def test_peak_penetration_is_measured_from_the_wall_surface():
    from dataclasses import replace

    p = Params(wall="one-sided", wall_position=0.002, uncertainty=1.0)
    x = np.array([[0.0, 0.001, 0.0035, 0.003, 0.0025]])
    traj = replace(make(np.zeros(5), params=p), x=x)
    assert compute_metrics(traj).peak_penetration[0] == pytest.approx(0.0015, rel=1e-12)


def test_a_diverged_run_has_a_finite_peak_within_the_bound():
    from hapticsim import simulate

    traj = simulate(Params.case(2), [(1000.0, 12.0)], duration=0.3, engine="discrete")
    m = compute_metrics(traj)
    assert m.diverged[0] and np.isfinite(m.peak_penetration[0])
    assert 0.0 < m.peak_penetration[0] <= 1e3
