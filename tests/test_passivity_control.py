"""Passivity control of the sampled wall: the observer's energy is the exact work at the port, the
energy-bounding reservoir never goes negative, a wall that never runs short of energy is left
untouched, and the paper's Table 5 pairs stay bounded with energy bounding on both engines."""

import json

import numpy as np
import pytest

from hapticsim import Params, simulate
from hapticsim.loop.paper import TABLE5
from hapticsim.loop.params import ParameterError
from hapticsim.loop.passivity_control import TDPA

TABLE5_GAINS = [(r.gains.stiffness, r.gains.damping) for r in TABLE5.values()]


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
@pytest.mark.parametrize("p", [Params(passivity_control="tdpa", uncertainty=1.0),
                               Params(passivity_control="tdpa", delay=0.002, uncertainty=-0.5,
                                      mass=0.05, device_damping=0.1)], ids=["case2", "other"])
def test_observer_energy_is_the_exact_work_of_the_held_force(engine, p):
    tr = simulate(p, TABLE5_GAINS + [(30.0, 0.8)], engine=engine, duration=0.3)
    # The work of the force held over [t_j, t_j+1) is F_j (x_j+1 - x_j), whatever the motion
    # inside the period: the observer must be its running sum (before the PC's own sample).
    work = np.cumsum(tr.force[:, :-1] * np.diff(tr.x, axis=1), axis=1)
    ok = ~tr.diverged
    np.testing.assert_allclose(tr.energy[ok, 1:], work[ok], rtol=1e-9,
                               atol=1e-12 * np.abs(work[ok]).max())


def test_tdpa_damper_acts_only_on_an_energy_deficit_and_is_capped():
    p = Params(passivity_control="tdpa", uncertainty=1.0)
    tr = simulate(p, TABLE5_GAINS, engine="discrete", duration=0.5)
    acting = tr.pc_damping > 0
    assert acting.any()
    assert np.all(tr.energy[acting] < 0)
    assert tr.pc_damping.max() <= p.plant_mass / p.period * (1 + 1e-12)
    pc = TDPA(p, 2)
    pc.energy[:] = [-1e-3, 1e-3]
    f, alpha = pc.force(np.array([1.0, 1.0]), np.array([0.1, 0.1]), np.zeros(2))
    assert alpha[1] == 0.0 and alpha[0] == pytest.approx(min(1e-3 / (1e-3 * 0.01), 15.0))


@pytest.mark.parametrize("p", [Params(passivity_control="eba", uncertainty=1.0),
                               Params(passivity_control="eba", delay=0.0, uncertainty=0.0),
                               Params(passivity_control="eba", delay=0.004, mass=0.2,
                                      device_damping=0.5, period=0.002, uncertainty=0.5)],
                         ids=["case2", "case1", "heavy"])
def test_the_reservoir_is_never_negative(p):
    k = np.geomspace(10.0, 5000.0, 7)
    gains = np.column_stack([k, np.linspace(0.1, 12.0, 7)])
    tr = simulate(p, gains, engine="discrete", duration=0.5)
    assert tr.energy.min() >= -1e-12
    # And the reservoir is what it says: the port's work plus the damping's lower bound.
    dx = np.diff(tr.x, axis=1)
    ref = np.cumsum(tr.force[:, :-1] * dx + p.plant_damping * dx ** 2 / p.period, axis=1)
    np.testing.assert_allclose(tr.energy[:, 1:], ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("control", ["tdpa", "eba"])
def test_a_wall_that_never_runs_short_is_left_untouched(control):
    # Soft stable walls absorb energy from the first sample on: neither controller acts, and
    # MuJoCo gives the plain loop's bits.
    gains = [(20.0, 0.5), (5.0, 0.8)]
    plain = simulate(Params.case(2), gains, engine="mujoco", duration=0.5)
    tr = simulate(Params(passivity_control=control, uncertainty=1.0), gains, engine="mujoco",
                  duration=0.5)
    assert np.all(tr.pc_damping == 0)
    for name in ("x", "force", "command", "error"):
        assert np.array_equal(getattr(tr, name), getattr(plain, name)), name


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_table5_pairs_bounded_with_energy_bounding(engine):
    plain = simulate(Params.case(2), TABLE5_GAINS, engine=engine, duration=2.0)
    assert plain.diverged.all()
    tr = simulate(Params(passivity_control="eba", uncertainty=1.0), TABLE5_GAINS, engine=engine,
                  duration=2.0)
    assert not tr.diverged.any()
    assert np.abs(tr.x).max() < 0.5 and np.abs(tr.force).max() < 300.0


def test_linear_engine_refuses_passivity_control():
    with pytest.raises(ParameterError, match="passivity_control must be none"):
        simulate(Params(passivity_control="eba", uncertainty=1.0), [(10.0, 0.1)], engine="tf")
    with pytest.raises(ParameterError, match="passivity_control must be one of"):
        Params(passivity_control="pid", uncertainty=1.0)


def test_simulate_cli_energy_outputs(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--paper-gains", "zn", "--passivity-control", "eba",
                           "--engine", "discrete", "--duration", "0.5", "--json", "e.json",
                           "--csv", "e.csv", "--plot", "e.png")
    assert rc == 0, err
    doc = json.loads((tmp_path / "e.json").read_text())
    pa = doc["passivity"]["discrete"]
    assert pa["control"] == "eba" and pa["energy_min"] >= -1e-12 and pa["corrected_samples"] > 0
    assert doc["stability"]["applies"] is False
    head = (tmp_path / "e.csv").read_text().splitlines()[0]
    assert head == "t,x,v,force,error,energy,correction"
    assert (tmp_path / "e_energy.png").read_bytes()[:4] == b"\x89PNG"
    assert "reservoir min" in out


def test_free_travel_is_the_bare_device_on_the_exact_engine():
    from hapticsim.reports.passivity import free_travel

    for p in (Params.case(2), Params(mass=0.05, device_damping=0.0, force=2.0, uncertainty=1.0)):
        tr = simulate(p, [(0.0, 0.0)], engine="discrete", duration=0.02)  # no wall force
        d = p.delay_samples + 1
        assert free_travel(p, d * p.period) == pytest.approx(tr.x[0, d], rel=1e-12)


@pytest.mark.parametrize("p", [Params(passivity_control="local-damping", uncertainty=1.0),
                               Params(passivity_control="local-damping", delay=0.003,
                                      local_damping=4.0, force_cutoff=80.0, uncertainty=1.0)])
def test_law_impedance_is_what_the_controller_does_to_a_sinusoid(p):
    from hapticsim.loop.passivity_control import LocalDamping
    from hapticsim.reports.passivity import law_impedance

    k, c, f, T, d = 1000.0, 12.0, 7.0, p.period, p.delay_samples
    n = 4000
    x = 1e-3 * np.sin(2 * np.pi * f * T * np.arange(n))
    v = np.diff(x, prepend=x[0]) / T
    u = k * x + c * v
    pc, out = LocalDamping(p, 1), np.zeros(n)
    for i in range(n):
        out[i] = pc.force(np.array([u[i - d] if i >= d else 0.0]), v[i:i + 1], x[i:i + 1])[0][0]
    tail = slice(n // 2, n)                 # past the filter's transient: one sinusoid
    basis = np.exp(2j * np.pi * f * T * np.arange(n))[tail]
    got = 2 * np.mean(out[tail] * basis.conj()) / (2 * np.mean(x[tail] * basis.conj()))
    want = law_impedance(p, k, c, f)
    assert abs(got - want) < 2e-3 * abs(want)


# ---- local damping: a linear law, checked against a loop written here from its definition ----

def _local_damping_reference(p: Params, k: float, c: float, n: int) -> np.ndarray:
    """x_0 .. x_{n-1} of the coupled wall under local damping, from docs/loop.md's definition:
    u_j = k x_j + c (x_j - x_{j-1}) / T (0 for j < 0), y_k = a y_{k-1} + (1 - a) u_{k-d},
    F_k = y_k + c_L (x_k - x_{k-1}) / T held over the period; the device m_D x'' + b_D x' =
    F_h - F integrated exactly over each period (scipy's zero-order-hold discretisation)."""
    from scipy.signal import cont2discrete

    m, b, T, d = p.plant_mass, p.plant_damping, p.period, p.delay_samples
    ad, bd, *_ = cont2discrete((np.array([[0.0, 1.0], [0.0, -b / m]]),
                                np.array([[0.0], [1.0 / m]]), np.eye(2), np.zeros((2, 1))),
                               T, method="zoh")
    a = np.exp(-2 * np.pi * p.local_cutoff * T)
    state, y, xs, us = np.array([p.initial_position, 0.0]), 0.0, [], []
    for i in range(n):
        x = state[0]
        prev = xs[-1] if xs else x
        xs.append(x)
        us.append(k * x + c * (x - prev) / T)
        y = a * y + (1 - a) * (us[i - d] if i >= d else 0.0)
        force = y + p.local_damper * (x - prev) / T
        state = ad @ state + bd[:, 0] * (p.force - force)
    return np.array(xs)


LOCAL_CASES = [
    Params(passivity_control="local-damping", uncertainty=1.0),
    Params(passivity_control="local-damping", mass=0.05, device_damping=0.1, period=0.0005,
           delay=0.002, uncertainty=-0.5, force=2.0, local_damping=30.0, force_cutoff=12.0),
    Params(passivity_control="local-damping", delay=0.0, uncertainty=0.0, local_damping=4.0),
]


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
@pytest.mark.parametrize("p", LOCAL_CASES, ids=["case2", "heavy-fast", "no-delay"])
def test_local_damping_matches_its_definition(engine, p):
    gains = TABLE5_GAINS + [(300.0, 0.5)]
    n = 300
    tr = simulate(p, gains, engine=engine, duration=n * p.period)
    tol = 1e-9 if engine == "discrete" else 1e-6   # MuJoCo integrates the same device
    for i, (k, c) in enumerate(gains):
        ref = _local_damping_reference(p, k, c, n)
        scale = np.abs(ref).max()
        np.testing.assert_allclose(tr.x[i, :n], ref, rtol=0, atol=tol * scale)
    # The correction is what the law added to the delayed command.
    assert np.all(np.isfinite(tr.pc_damping)) and np.abs(tr.pc_damping).max() > 0


@pytest.mark.parametrize("ratio, grows", [(1.9, False), (2.1, True)])
def test_a_local_damper_past_2m_over_T_destabilises_the_sampled_loop(ratio, grows):
    # With beta = c_L T / m the damped velocity's characteristic polynomial on a free mass is
    # z^2 - (1 - beta / 2) z + beta / 2: its roots leave the unit circle at beta = 2.
    p = Params(passivity_control="local-damping", device_damping=1e-9, uncertainty=0.0,
               delay=0.0, local_damping=ratio * 0.01 / 0.001)
    tr = simulate(p, [(0.0, 0.0)], engine="discrete", duration=0.4)
    v = np.diff(tr.x[0]) / p.period
    wobble = np.abs(np.diff(v))                      # sample-to-sample velocity alternation
    if grows:                                        # the force runs past 1000 F_h
        assert tr.diverged[0] and wobble[240:260].max() > 20 * wobble[40:60].max()
    else:                                            # |z| = sqrt(beta / 2) per sample
        assert not tr.diverged[0] and wobble[-20:].max() < 1e-3 * wobble[5:25].max()


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
def test_local_damping_holds_the_zn_pair_within_the_goal(engine):
    # The goal of docs/loop.md's "Passivity control": the paper's ZN pair in case 2 bounded,
    # ripple under 20 % of F_h over the last quarter, penetration within 2 F_h / k.
    p = Params(passivity_control="local-damping", uncertainty=1.0)
    k, c = TABLE5["zn"].gains.stiffness, TABLE5["zn"].gains.damping
    tr = simulate(p, [(k, c)], engine=engine, duration=1.0)
    n = tr.t.size
    assert not tr.diverged[0]
    assert np.ptp(tr.force[0, 3 * n // 4:]) < 0.2 * p.force
    assert np.abs(tr.x[0]).max() <= 2 * p.force / k
    assert abs(tr.x[0, -1] - p.force / k) < 1e-6 * p.force / k   # a still wall holds F_h / k


def test_local_damping_on_a_one_sided_wall_never_pulls():
    p = Params(passivity_control="local-damping", wall="one-sided", initial_position=-0.01,
               delay=0.002, uncertainty=0.0)
    tr = simulate(p, [(500.0, 1.0)], engine="discrete", duration=0.5)
    assert tr.force.min() >= 0.0
    outside = tr.x[0] <= p.wall_position
    first = int(np.argmax(~outside))
    assert first > 5 and np.all(tr.force[0, :first] == 0.0)   # no damper before contact
    assert tr.force[0, first:].max() > 0.0


@pytest.mark.parametrize("kw, words", [
    ({"local_damping": 5.0}, "local_damping applies only"),
    ({"force_cutoff": 10.0, "passivity_control": "tdpa"}, "force_cutoff applies only"),
    ({"local_damping": -1.0, "passivity_control": "local-damping"}, "local_damping must be >= 0"),
    ({"force_cutoff": 500.0, "passivity_control": "local-damping"}, "Nyquist"),
])
def test_local_damping_settings_are_validated(kw, words):
    with pytest.raises(ParameterError, match=words):
        Params(**kw)
