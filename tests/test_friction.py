"""The event-driven friction reference and MuJoCo's dry friction.

References independent of the code under test: the closed-form free slide, the rule that a
device held below breakaway never moves, and a sample-by-sample loop written here with its own
law and ``scipy.integrate.solve_ivp`` (event location on v = 0) for the plant.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hapticsim import Params, compute_metrics, simulate
from hapticsim.analysis.regime import classify
from hapticsim.engines.friction import held_segment, phi
from hapticsim.loop.params import ParameterError
from hapticsim.plants.linear import zoh_plant


def free_slide(p: Params, t):
    """x(t) of m x'' + b x' = F_h - f_c from rest (F_h > f_c), closed form."""
    m, b, a = p.plant_mass, p.plant_damping, p.force - p.coulomb
    if b == 0:
        return 0.5 * a / m * t ** 2
    tau = m / b
    return a / b * (t - tau * (1.0 - np.exp(-t / tau)))


DEVICES = [
    pytest.param(Params(coulomb=0.5, delay=0.0, uncertainty=1.0), id="table1-case2"),
    pytest.param(Params(coulomb=2.0, mass=0.3, device_damping=1.5, uncertainty=0.0,
                        force=3.0, delay=0.0), id="heavy-damped"),
    pytest.param(Params(coulomb=0.01, mass=0.05, device_damping=0.0, uncertainty=-0.5,
                        force=1.0, period=0.002, delay=0.0), id="undamped-slow-loop"),
    pytest.param(Params(coulomb=1.0, hand_mass=0.2, hand_damping=0.3, delay=0.0, uncertainty=1.0),
                 id="with-hand"),
]


@pytest.mark.parametrize("p", DEVICES)
def test_free_slide_matches_closed_form(p):
    tr = simulate(p, [(0.0, 0.0)], engine="discrete", duration=0.3)
    ref = free_slide(p, tr.t)
    assert np.max(np.abs(tr.x[0] - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("p", DEVICES)
def test_mujoco_free_slide_within_1e6(p):
    tr = simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.3)
    ref = free_slide(p, tr.t)
    assert np.max(np.abs(tr.x[0] - ref)) <= 1e-6 * np.max(np.abs(ref))


@pytest.mark.parametrize("engine", ["discrete", "mujoco"])
@pytest.mark.parametrize("fc, fh", [(5.0, 5.0), (4.0, 3.0), (0.2, 0.01)])
def test_breakaway_no_motion_at_all(engine, fc, fh):
    # f_c >= F_h: the user's push never breaks the device loose, and with the device still the
    # wall's force stays 0, so nothing ever moves.
    p = Params(coulomb=fc, force=fh, uncertainty=1.0)
    tr = simulate(p, [(50.0, 0.3), (0.0, 0.0)], engine=engine, duration=0.3)
    assert np.all(tr.x == 0.0)
    assert np.all(tr.force == 0.0)


def test_held_segment_is_the_zoh_plant_without_friction():
    p = Params(delay=0.0, uncertainty=1.0)
    ad, bd = zoh_plant(p)
    x0, v0, f = 0.01, -0.3, 2.5
    x, v = held_segment(p.plant_mass, p.plant_damping, x0, v0, f, p.period)
    expect = ad @ [x0, v0] + bd * f
    np.testing.assert_allclose([x[0], v[0]], expect, rtol=1e-13, atol=1e-16)


def test_phi_series_and_closed_form_meet():
    u = np.array([1e-12, 1e-6, 0.0099999, 0.0100001, 0.5, 3.0])
    # Reference: phi(u) = sum_{n>=2} (-u)^n / n!, summed until the terms stop mattering.
    ref = np.zeros_like(u)
    for i, x in enumerate(u):
        term, n, total = x * x / 2.0, 2, 0.0
        while abs(term) > 1e-20 * abs(total) or n < 4:
            total += term
            n += 1
            term *= -x / n
        ref[i] = total
    np.testing.assert_allclose(phi(u), ref, rtol=1e-13)


def _reference_loop(p: Params, k: float, c: float, n: int, *, forces: bool = False):
    """The sampled loop sample by sample, with its own law (quantised reads, backward
    difference, delay d) and solve_ivp with a v = 0 event for the plant with friction; the
    positions at the samples, and with ``forces`` the held wall force of each period too."""
    m, b, fc, T, d = p.plant_mass, p.plant_damping, p.coulomb, p.period, p.delay_samples
    q = p.quantization
    read = (lambda x: q * np.round(x / q)) if q > 0 else (lambda x: x)
    x, v = p.initial_position, 0.0
    xs, us, held = np.zeros(n), np.zeros(n), np.zeros(n)
    prev = read(x)
    for i in range(n):
        xs[i] = x
        xq = read(x)
        us[i] = k * (xq - p.wall_position) + c * (xq - prev) / T
        prev = xq
        held[i] = us[i - d] if i >= d else 0.0
        applied = p.force - held[i]
        t, end = 0.0, T
        while t < end:
            if v == 0.0 and abs(applied) <= fc:
                break                                      # stuck for the rest of the period
            s = np.sign(v) if v != 0.0 else np.sign(applied)

            def rhs(_, y, s=s):
                return [y[1], (applied - s * fc - b * y[1]) / m]

            def stop(_, y, s=s):
                return y[1]

            stop.terminal, stop.direction = True, -s
            sol = solve_ivp(rhs, (t, end), [x, v], events=stop, rtol=1e-12, atol=1e-15,
                            method="DOP853")
            x, v = sol.y[0, -1], sol.y[1, -1]
            if sol.status == 1:                            # velocity reached zero
                t, v = sol.t_events[0][0], 0.0
                x = sol.y_events[0][0][0]
            else:
                t = end
    return (xs, held) if forces else xs


STICKING = [
    pytest.param(Params(coulomb=0.5, uncertainty=0.0), 20.0, 0.5, id="td10-stick"),
    pytest.param(Params(coulomb=2.0, uncertainty=1.0), 50.0, 0.3, id="case2-stickslip"),
    pytest.param(Params(coulomb=1.0, delay=0.002, uncertainty=0.0), 300.0, 0.3,
                 id="linearly-unstable-held"),
    pytest.param(Params(coulomb=0.3, delay=0.0, mass=0.1, device_damping=0.5, period=0.002,
                        force=2.0, wall_position=0.01, uncertainty=1.0), 400.0, 2.0,
                 id="other-device"),
]


@pytest.mark.parametrize("p, k, c", STICKING)
def test_event_driven_against_independent_loop(p, k, c):
    n = 300
    tr = simulate(p, [(k, c)], engine="discrete", duration=n * p.period)
    ref = _reference_loop(p, k, c, n)
    # solve_ivp's tolerances set the floor; a stick decision that flipped would be ~1e-2.
    assert np.max(np.abs(tr.x[0] - ref)) <= 1e-7 * np.max(np.abs(ref))
    assert (np.diff(ref) == 0).sum() >= 10          # every case sticks for some periods


@pytest.mark.parametrize("p, k, c", STICKING)
def test_mujoco_with_a_wall_matches_the_exact_engine_over_0p3s(p, k, c):
    ref = simulate(p, [(k, c)], engine="discrete", duration=0.3)
    tr = simulate(p, [(k, c)], engine="mujoco", duration=0.3)
    assert np.max(np.abs(tr.x - ref.x)) <= 1e-7 * np.max(np.abs(ref.x))


USER = dict(mass=0.05, device_damping=0.05, uncertainty=0.0, coulomb=0.2)
#: Where the tuner looks: high coupling damping (the device stops and restarts nearly every
#: sample), walls at the settling boundary, several devices, td from 0 to 3 periods, a quantiser.
WALLS = [
    pytest.param(Params(delay=0.002, **USER), 1059.84, 10.0078, id="user-itae-optimum"),
    pytest.param(Params(delay=0.002, **USER), 3363.4, 14.7, id="user-stiffest-grows"),
    pytest.param(Params(delay=0.0, **USER), 2500.0, 20.0, id="user-td0"),
    pytest.param(Params(delay=0.001, **USER), 1500.0, 14.0, id="user-td1",
                 marks=pytest.mark.slow),
    pytest.param(Params(delay=0.003, **USER), 1500.0, 12.0, id="user-td3"),
    pytest.param(Params(coulomb=0.5, delay=0.003, uncertainty=1.0), 200.0, 1.6, id="table1-td3"),
    pytest.param(Params(coulomb=0.5, delay=0.001, uncertainty=1.0), 500.0, 3.0, id="table1-td1",
                 marks=pytest.mark.slow),
    pytest.param(Params(coulomb=0.3, mass=0.1, device_damping=0.5, uncertainty=0.0,
                        delay=0.002, force=2.0), 400.0, 8.0, id="100g-td2"),
    pytest.param(Params(coulomb=0.05, mass=0.02, device_damping=0.0, uncertainty=0.0,
                        delay=0.001, quantization=2e-5), 1500.0, 6.0, id="undamped-quantised"),
]


@pytest.mark.parametrize("p, k, c", WALLS)
def test_mujoco_against_an_independent_stick_slip_loop(p, k, c):
    # The MuJoCo engine (stick and slip events located on the MuJoCo side) against the loop
    # written above with solve_ivp: positions to the integrator's tolerance, ITAE within 1e-6
    # (the issue asks 1 %), the same regime as the exact engine.
    n = 300
    tr = simulate(p, [(k, c)], engine="mujoco", duration=n * p.period)
    x, held = _reference_loop(p, k, c, n, forces=True)
    assert np.max(np.abs(tr.x[0] - x)) <= 1e-7 * np.max(np.abs(x))
    T, j = p.period, np.arange(n)
    itae = np.sum(np.abs(p.force - held) * T * T * (2 * j + 1) / 2)
    assert compute_metrics(tr).itae[0] == pytest.approx(itae, rel=1e-6)
    dx = np.diff(x)
    assert (dx == 0).sum() + (np.sign(dx[1:]) != np.sign(dx[:-1])).sum() >= 30   # many events
    ex = simulate(p, [(k, c)], engine="discrete", duration=n * p.period)
    assert classify(tr).label[0] == classify(ex).label[0]


def test_mujoco_events_land_on_mujocos_own_velocity_zero():
    # At each located event MuJoCo's own velocity is zero to round-off before it is set to 0:
    # the event is where MuJoCo's integration puts it, not a correction of it.
    from hapticsim.engines.mujoco import MujocoPlant, cached_model
    from hapticsim.engines.mujoco_friction import EventFrictionPlant
    from hapticsim.engines.sampled import run_sampled
    from hapticsim.loop.trajectory import Bounds

    p = Params(delay=0.002, **USER)
    base = MujocoPlant(p, 2, model=cached_model(p, 1, "events"))
    plant = EventFrictionPlant(p, base)
    run_sampled("mujoco", p, [3363.4, 2500.0], [14.7, 20.0], plant, duration=0.3,
                bounds=Bounds.for_params(p))
    assert plant.events >= 30 and plant.event_residual <= 1e-12


def test_mujocos_friction_constraint_is_the_baseline_it_replaces():
    # MuJoCo's own dry-friction constraint (kept to measure against): a stick or slip only at a
    # step, so at high coupling damping its ITAE is percents off, while the events are exact.
    p = Params(delay=0.002, **USER)
    g = [(1059.84, 10.0078)]
    ref = compute_metrics(simulate(p, g, engine="discrete", duration=0.3)).itae[0]
    events = compute_metrics(simulate(p, g, engine="mujoco", duration=0.3)).itae[0]
    constraint = compute_metrics(simulate(p, g, engine="mujoco", duration=0.3,
                                          options={"friction": "constraint"})).itae[0]
    assert events == pytest.approx(ref, rel=1e-8)
    assert abs(constraint / ref - 1.0) > 0.05


def test_quantisation_with_friction_against_independent_loop():
    # A 3 mm encoder with a little friction: a stick-slip limit cycle around the wall.
    p = Params(coulomb=0.05, quantization=3e-3, delay=0.0, uncertainty=0.0)
    n = 200
    tr = simulate(p, [(200.0, 0.3)], engine="discrete", duration=n * p.period)
    ref = _reference_loop(p, 200.0, 0.3, n)
    assert np.max(np.abs(tr.x[0] - ref)) <= 1e-7 * np.max(np.abs(ref))
    mj = simulate(p, [(200.0, 0.3)], engine="mujoco", duration=3.0)
    full = simulate(p, [(200.0, 0.3)], engine="discrete", duration=3.0)
    assert np.max(np.abs(mj.x - full.x)) <= 1e-9 * np.max(np.abs(full.x))
    assert classify(mj).label[0] == classify(full).label[0] == "limit-cycle"


def test_a_stuck_device_holds_exactly_still_on_mujoco():
    # Linearly unstable, held by friction: the reference ends stuck, and so does MuJoCo.
    p = Params(coulomb=1.0, delay=0.002, uncertainty=0.0)
    for engine in ("discrete", "mujoco"):
        tr = simulate(p, [(300.0, 0.3)], engine=engine, duration=0.5)
        tail = tr.x[0, -100:]
        assert np.all(tail == tail[0]), engine


def test_friction_rejects_what_it_cannot_model():
    with pytest.raises(ParameterError, match="coulomb must be >= 0"):
        Params(coulomb=-0.1, uncertainty=1.0)
    with pytest.raises(ParameterError, match="hand_stiffness"):
        Params(coulomb=0.1, hand_stiffness=10.0, uncertainty=1.0)
    with pytest.raises(ParameterError, match="tf engine.*Coulomb"):
        simulate(Params(coulomb=0.1, uncertainty=1.0), [(10.0, 0.1)], engine="tf")


def test_batch_split_bit_identical():
    p = Params(coulomb=0.7, quantization=1e-4, uncertainty=1.0)
    gains = np.column_stack([np.linspace(10, 200, 7), np.linspace(0.1, 1.0, 7)])
    whole = simulate(p, gains, engine="discrete", duration=0.2)
    for i in (0, 3, 6):
        one = simulate(p, gains[i:i + 1], engine="discrete", duration=0.2)
        assert np.array_equal(one.x[0], whole.x[i])
