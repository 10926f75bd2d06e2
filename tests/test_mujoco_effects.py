"""MuJoCo with the amplifier lag and the flexible transmission (issue 24).

References are independent of the MuJoCo model: the exact discrete engine (its device-state
plant, the ZOH solution of hapticsim.plants.linear's continuous model), closed forms written
here (the amplifier's step response on a free mass, the transmission's free oscillation) and
the parameter set's own numbers read back from the compiled model by name.
"""

import mujoco
import numpy as np
import pytest

from hapticsim import Gains, ParameterError, Params, simulate, stability
from hapticsim.engines import mujoco as mj_engine
from hapticsim.plants.mjcf import FLEXIBLE, ModelIndex, load_model, model_path

# Agreement required of MuJoCo against the exact ZOH loop, relative to the response's scale.
AGREEMENT = 1e-6

AMPLIFIER = {"amplifier_bandwidth": 150.0}
TRANSMISSION = {"motor_mass": 0.005, "motor_damping": 0.01, "transmission_stiffness": 2000.0,
                "transmission_damping": 0.05}
EFFECTS = {"amplifier": AMPLIFIER, "transmission": TRANSMISSION,
           "both": {**AMPLIFIER, **TRANSMISSION}}
FILTERS = {"no-filter": {}, "first-order": {"velocity_filter": "first-order",
                                            "velocity_cutoff": 100.0}}
#: A stable and an unstable pair for each delay (the root test confirms which is which).
GAINS = {0.0: [(30.0, 0.3), (1000.0, 0.01)], 0.01: [(5.0, 0.1), (300.0, 0.0)]}


def scale_gap(a, b, valid):
    """max |a - b| / max |b| over the samples ``valid`` of each run."""
    return max(np.max(np.abs(a[i, :j] - b[i, :j])) / np.max(np.abs(b[i, :j]))
               for i, j in enumerate(valid))


def compare(params, gains, duration):
    mj = simulate(params, gains, engine="mujoco", duration=duration)
    ex = simulate(params, gains, engine="discrete", duration=duration)
    np.testing.assert_array_equal(mj.diverged_index, ex.diverged_index)
    n = ex.t.size
    valid = np.where(ex.diverged_index >= 0, ex.diverged_index + 1, n)
    assert scale_gap(mj.x, ex.x, valid) <= AGREEMENT
    assert scale_gap(mj.force, ex.force, valid) <= AGREEMENT
    if params.has_transmission:
        # The handle is the trajectory's x, the motor side what the encoder read.
        assert mj.motor_position is not None and ex.motor_position is not None
        assert scale_gap(mj.motor_position, ex.motor_position, valid) <= AGREEMENT
        assert np.max(np.abs(mj.x - mj.motor_position)) > 1e-6     # they differ
    else:
        assert mj.motor_position is None
    return mj, ex


def case(effect, filt, delay):
    return Params(delay=delay, uncertainty=0.0, **EFFECTS[effect], **FILTERS[filt])


def matrix():
    """Every effect, filter and delay; with the filter only "both" in the fast tier (each case
    takes about a second)."""
    for effect in EFFECTS:
        for filt in FILTERS:
            for delay, name in ((0.0, "td0"), (0.01, "td10ms")):
                marks = [pytest.mark.slow] if filt != "no-filter" and effect != "both" else []
                yield pytest.param(effect, filt, delay, marks=marks,
                                   id=f"{effect}-{filt}-{name}")


@pytest.mark.parametrize("effect, filt, delay", list(matrix()))
def test_mujoco_matches_the_exact_engine(effect, filt, delay):
    p = case(effect, filt, delay)
    gains = GAINS[delay]
    verdict = stability(p, stiffness=[g[0] for g in gains],
                        damping=[g[1] for g in gains]).exact_stable
    assert list(verdict) == [True, False]
    # Long enough for the unstable pair to leave the bounds (flagged at the same sample).
    mj, _ = compare(p, gains, 0.4 if delay == 0 else 0.2)
    assert mj.diverged_index[0] == -1 and mj.diverged_index[1] > 0


@pytest.mark.slow
@pytest.mark.parametrize("effect", list(EFFECTS))
def test_mujoco_matches_the_exact_engine_with_uncertainty_and_a_hand(effect):
    p = Params(delay=0.002, uncertainty=0.5, hand_mass=0.02, hand_damping=0.1,
               hand_stiffness=50.0, **EFFECTS[effect])
    compare(p, [(100.0, 0.5), (400.0, 1.0), (2000.0, 0.2)], 0.5)


def test_amplifier_step_response_is_the_first_order_lag():
    # A force u held on the free device from rest, through the lag F' = (u - F) / tau: F(t) =
    # u (1 - exp(-t / tau)), and m x'' + b x' = -F (F pushes out of the wall), so with a = b / m
    # and r = 1 / tau
    #   v(t) = -(u / m) [(1 - e^{-a t}) / a - (e^{-r t} - e^{-a t}) / (a - r)],
    #   x(t) = -(u / m) [t / a - (1 - e^{-a t}) / a^2 - ((1 - e^{-r t}) / r
    #                    - (1 - e^{-a t}) / a) / (a - r)].
    p = Params(delay=0.0, uncertainty=0.0, amplifier_bandwidth=80.0)
    u, n = 2.0, 40
    plant = mj_engine.MujocoPlant(p, 1, substeps=mj_engine.default_substeps(
        p, horizon=n * p.period))
    try:
        xp, v = plant.advance(np.full((n, 1), u), np.zeros(n), np.ones(1, dtype=bool))
        model = plant.model
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, plant._state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        force_end = float(data.act[model.actuator("coupling").actadr[0]])
    finally:
        plant.close()
    m, b = p.plant_mass, p.plant_damping
    a, r = b / m, 2.0 * np.pi * p.amplifier_bandwidth
    t = np.arange(1, n) * p.period                      # samples 1 .. n - 1 (row 0 is x_{-1})
    ea, er = np.exp(-a * t), np.exp(-r * t)
    x = -(u / m) * (t / a - (1 - ea) / a ** 2 - ((1 - er) / r - (1 - ea) / a) / (a - r))
    vel = -(u / m) * ((1 - ea) / a - (er - ea) / (a - r))
    assert np.max(np.abs(xp[2:, 0] - x)) <= 1e-9 * np.max(np.abs(x))
    assert np.max(np.abs(v[1:, 0] - vel)) <= 1e-9 * np.max(np.abs(vel))
    # The activation is MuJoCo's state: the force after n periods is the lag's.
    assert force_end == pytest.approx(u * (1 - np.exp(-r * n * p.period)), rel=1e-9)


def test_transmission_oscillates_at_its_resonance():
    # No damping anywhere, no wall (k = c = 0): the user's force F_h on the handle stretches the
    # spring as s = x_h - x_m = (F_h / m_h) / w^2 (1 - cos w t), w = sqrt(k_t (1/m_m + 1/m_h)).
    p = Params(delay=0.0, uncertainty=0.0, device_damping=0.0, motor_mass=0.004,
               motor_damping=0.0, transmission_stiffness=500.0, transmission_damping=0.0)
    # The stretch is 4e-4 of the run's scale (the free motion), which the engine sizes each
    # run's steps against; held here to 1e-6 of the stretch itself, at the fixed rule's steps.
    traj = simulate(p, Gains(0.0, 0.0), engine="mujoco", duration=0.3,
                    options={"substeps": mj_engine.default_substeps(p, horizon=0.3)})
    s = traj.x[0] - traj.motor_position[0]
    w = np.sqrt(p.transmission_stiffness * (1 / p.motor_mass + 1 / p.plant_mass))
    ref = p.force / p.plant_mass / w ** 2 * (1 - np.cos(w * traj.t))
    assert np.max(np.abs(s - ref)) <= 1e-6 * np.max(ref)
    # The frequency itself, from the upward crossings of the mean (interpolated in time).
    d = s - p.force / p.plant_mass / w ** 2
    up = np.flatnonzero((d[:-1] < 0) & (d[1:] >= 0))
    times = traj.t[up] - d[up] / (d[up + 1] - d[up]) * p.period
    measured = 2 * np.pi / np.mean(np.diff(times))
    assert up.size > 5 and measured == pytest.approx(w, rel=1e-3)
    # The centre of mass moves as F_h on the whole mass: (m_m x_m + m_h x_h) = F_h t^2 / 2.
    com = p.motor_mass * traj.motor_position[0] + p.plant_mass * traj.x[0]
    np.testing.assert_allclose(com, p.force * traj.t ** 2 / 2, rtol=1e-8, atol=1e-15)


def test_flexible_model_reads_back_the_parameters_by_name():
    p = Params(uncertainty=0.5, hand_mass=0.03, hand_damping=0.2, hand_stiffness=40.0,
               motor_mass=0.007, motor_damping=0.03, transmission_stiffness=1234.0,
               transmission_damping=0.06, amplifier_bandwidth=321.0)
    model = load_model(p, substeps=3)
    idx = ModelIndex.of(model)
    assert idx.flexible and idx.sensed_qpos == idx.motor_qpos != idx.qpos
    assert model.body("handle").mass[0] == pytest.approx(p.plant_mass, rel=1e-15)
    assert model.body("motor").mass[0] == pytest.approx(0.007, rel=1e-15)
    assert model.dof_damping[model.joint("slider").dofadr[0]] == pytest.approx(p.plant_damping)
    assert model.dof_damping[model.joint("motor_slider").dofadr[0]] == pytest.approx(0.03)
    assert model.jnt_stiffness[model.joint("slider").id] == pytest.approx(40.0)
    ten = model.tendon("transmission").id
    assert model.tendon_stiffness[ten] == pytest.approx(1234.0)
    assert model.tendon_damping[ten] == pytest.approx(0.06)
    np.testing.assert_array_equal(model.tendon_lengthspring[ten], [0.0, 0.0])
    act = model.actuator("coupling")
    assert act.dyntype[0] == mujoco.mjtDyn.mjDYN_FILTER
    assert act.dynprm[0] == pytest.approx(1 / (2 * np.pi * 321.0), rel=1e-15)
    assert model.actuator("coupling").trnid[0] == model.joint("motor_slider").id
    assert model.actuator("hand").trnid[0] == model.joint("slider").id
    assert model.opt.timestep == pytest.approx(p.period / 3)
    # The tendon's passive force is -k_t (x_h - x_m) - b_t (v_h - v_m) on the handle, the
    # opposite on the motor side.
    data = mujoco.MjData(model)
    data.qpos[idx.qpos], data.qpos[idx.motor_qpos] = 0.003, 0.001
    data.qvel[idx.qvel], data.qvel[idx.motor_qvel] = 0.5, 0.2
    mujoco.mj_forward(model, data)
    spring = -1234.0 * 0.002 - 0.06 * 0.3
    assert data.qfrc_passive[idx.motor_qvel] == pytest.approx(-spring - 0.03 * 0.2)
    assert data.qfrc_passive[idx.qvel] == pytest.approx(
        spring - p.plant_damping * 0.5 - 40.0 * 0.003)


def test_rigid_slider_gets_the_lag_and_the_flexible_file_names_every_element():
    rigid = load_model(Params(amplifier_bandwidth=50.0, uncertainty=1.0))
    assert rigid.actuator("coupling").dyntype[0] == mujoco.mjtDyn.mjDYN_FILTER and rigid.na == 1
    assert load_model(Params.case(2)).na == 0
    plain = mujoco.MjModel.from_xml_path(model_path(FLEXIBLE))
    for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, plain.nbody), (mujoco.mjtObj.mjOBJ_JOINT,
                        plain.njnt), (mujoco.mjtObj.mjOBJ_GEOM, plain.ngeom),
                       (mujoco.mjtObj.mjOBJ_SITE, plain.nsite), (mujoco.mjtObj.mjOBJ_TENDON,
                        plain.ntendon), (mujoco.mjtObj.mjOBJ_ACTUATOR, plain.nu),
                       (mujoco.mjtObj.mjOBJ_SENSOR, plain.nsensor)):
        start = 1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0      # the world
        assert all(mujoco.mj_id2name(plain, obj, i) for i in range(start, count))


def steps_for(rate, period, horizon):
    """RK4 steps per period for (rate h)^4 rate t / 120 <= 1e-6 / 8, written out."""
    largest_step = (120 * 1e-6 / (8 * rate * horizon)) ** 0.25
    return int(np.ceil(period * rate / largest_step - 1e-9))


@pytest.mark.parametrize("horizon", [0.05, 0.3, 3.0])
def test_substeps_follow_the_fastest_mode_and_the_horizon(horizon):
    base = Params(delay=0.0, uncertainty=0.0)
    assert mj_engine.default_substeps(base, horizon=horizon) == 1
    amp = base.with_(amplifier_bandwidth=100.0)
    assert mj_engine.default_substeps(amp, horizon=horizon) == steps_for(
        2 * np.pi * 100.0, 0.001, horizon)
    flex = base.with_(**TRANSMISSION)
    a = np.array([[0, 1, 0, 0], [-2000 / 0.005, -0.06 / 0.005, 2000 / 0.005, 0.05 / 0.005],
                  [0, 0, 0, 1], [2000 / 0.01, 0.05 / 0.01, -2000 / 0.01, -(0.022 + 0.05) / 0.01]])
    fastest = np.max(np.abs(np.linalg.eigvals(a)))
    assert fastest == pytest.approx(np.sqrt(2000 * (1 / 0.005 + 1 / 0.01)), rel=0.05)
    assert mj_engine.fastest_rate(flex) == pytest.approx(fastest, rel=1e-12)
    assert mj_engine.default_substeps(flex, horizon=horizon) == steps_for(fastest, 0.001,
                                                                          horizon)


def test_a_longer_run_takes_a_shorter_step():
    # The error estimate grows as t (|lambda| h)^4: 16 x the horizon, half the step.
    n = [mj_engine.rk4_substeps(3000.0, 0.001, t) for t in (0.2, 3.2)]
    assert n[1] == pytest.approx(2 * n[0], abs=1)
    assert mj_engine.rk4_substeps(3000.0, 0.001, 1e-9) == mj_engine.rk4_substeps(
        3000.0, 0.001, 0.001)                     # a run is at least one period long


#: The stiffest transmission of the tests (the issue's flexible device): resonance 3086 rad/s,
#: 3.1 rad per 1 ms period.
STIFF = Params(mass=0.007, device_damping=0.011, motor_mass=0.003, motor_damping=0.011,
               transmission_stiffness=20000.0, transmission_damping=0.2, delay=0.0,
               uncertainty=0.0)
#: Around the Z-width's top (k* = 1036 N/m at c = 0.522 N s/m): where the loop's slowest mode
#: is the resonance, so that RK4's phase error on it lasts the run (the worst runs measured):
#: stable just below k*, growing slowly just above it, and leaving the bounds at 0.50 s at
#: 1.3 k*.
WORST = [(932.7, 0.522), (1026.0, 0.522), (1046.7, 0.522), (1347.3, 0.522)]


@pytest.mark.parametrize("duration, pairs", [
    (0.6, [1, 3]), pytest.param(3.0, [0, 1, 2, 3], marks=pytest.mark.slow, id="3.0-the-map")])
def test_mujoco_meets_the_promise_on_the_stiffest_transmission(duration, pairs):
    # The fast tier takes the stable run nearest k* and the fastest-growing one; the slow tier
    # all four over the map's horizon of 3000 samples.
    assert mj_engine.fastest_rate(STIFF) == pytest.approx(3086.1, rel=1e-4)
    gains = [WORST[i] for i in pairs]
    verdict = stability(STIFF, stiffness=[k for k, _ in gains],
                        damping=[c for _, c in gains]).exact_stable
    assert list(verdict) == [k < 1036.35 for k, _ in gains]
    mj, _ = compare(STIFF, gains, duration)
    assert mj.diverged_index[-1] > 0


def test_the_stiffest_transmission_is_the_binding_case():
    # A quarter of the steps the engine takes misses 1e-6 on the same runs: the estimate's
    # (|lambda| h)^4 leaves no room to spare there (docs/measurements.md).
    n = mj_engine.default_substeps(STIFF, horizon=0.6) // 4
    gains = [WORST[1], WORST[3]]
    mj = simulate(STIFF, gains, engine="mujoco", duration=0.6, options={"substeps": n})
    ex = simulate(STIFF, gains, engine="discrete", duration=0.6)
    valid = np.where(ex.diverged_index >= 0, ex.diverged_index + 1, ex.t.size)
    assert scale_gap(mj.x, ex.x, valid) > AGREEMENT


@pytest.mark.parametrize("threads", [2, 3])
@pytest.mark.parametrize("smallest", [1, mj_engine.THREADED_STEPS])
def test_rollout_threads_give_the_same_runs(threads, smallest, monkeypatch):
    # Every call spread over the threads (smallest 1), or only the large ones.
    monkeypatch.setattr(mj_engine, "THREADED_STEPS", smallest)
    p = case("both", "first-order", 0.01)
    gains = [(5.0, 0.1), (300.0, 0.0), (50.0, 0.5)]
    one = simulate(p, gains, engine="mujoco", duration=0.05)
    many = simulate(p, gains, engine="mujoco", duration=0.05, options={"threads": threads})
    np.testing.assert_array_equal(one.x, many.x)
    np.testing.assert_array_equal(one.force, many.force)
    np.testing.assert_array_equal(one.motor_position, many.motor_position)


def test_a_block_rolled_out_in_pieces_is_the_same(monkeypatch):
    # A state record over ROLLOUT_BYTES is filled in pieces of whole periods, each starting from
    # the full-physics state (with the amplifier's activation) the last one ended in.
    p = Params(delay=0.01, uncertainty=0.0, **EFFECTS["both"])
    whole = simulate(p, [(10.0, 0.1), (300.0, 1.0)], engine="mujoco", duration=0.05)
    monkeypatch.setattr(mj_engine, "ROLLOUT_BYTES", 1)
    pieces = simulate(p, [(10.0, 0.1), (300.0, 1.0)], engine="mujoco", duration=0.05)
    np.testing.assert_array_equal(whole.x, pieces.x)
    np.testing.assert_array_equal(whole.motor_position, pieces.motor_position)


@pytest.mark.parametrize("extra", [AMPLIFIER, TRANSMISSION], ids=["amplifier", "transmission"])
@pytest.mark.parametrize("engine", ["mujoco", "discrete"])
def test_device_model_refuses_the_effects(engine, extra):
    p = Params(delay=0.001, uncertainty=0.0, **extra)
    with pytest.raises(ParameterError) as err:
        simulate(p, [(100.0, 0.2)], engine=engine, duration=0.01,
                 model=model_path("phantom_premium.xml"))
    msg = str(err.value)
    assert "\n" not in msg and "device model" in msg and next(iter(extra)) in msg


def test_cli_refuses_an_amplifier_with_a_device_model(run_cli):
    rc, _, err = run_cli("simulate.py", "--model", model_path("phantom_premium.xml"),
                         "--amplifier-bandwidth", "100", "--stiffness", "100", "--damping",
                         "0.2")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "amplifier_bandwidth" in err
