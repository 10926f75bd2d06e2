"""Each MuJoCo run's RK4 steps from MuJoCo's own error, predicted exactly (issue 29, item 11).

References: MuJoCo itself (the prediction must be its run to round-off), the exact ZOH map
(scipy's matrix exponential, which RK4's map approaches as n^-4) and the exact engine (each run
within the tolerance at its steps, and not one rung lower).
"""

import numpy as np
import pytest
from scipy.linalg import expm

from hapticsim import ParameterError, Params, simulate
from hapticsim.engines import rk4_steps
from hapticsim.loop.trajectory import Bounds
from hapticsim.plants.linear import linear_device

STIFF = Params(mass=0.007, device_damping=0.011, motor_mass=0.003, motor_damping=0.011,
               transmission_stiffness=20000.0, transmission_damping=0.2, delay=0.0,
               uncertainty=0.0)
CASES = {
    "amplifier-td10ms": Params(delay=0.01, uncertainty=0.0, amplifier_bandwidth=150.0),
    "transmission-hand": Params(delay=0.002, uncertainty=0.5, hand_mass=0.02, hand_damping=0.1,
                                hand_stiffness=50.0, motor_mass=0.005, motor_damping=0.01,
                                transmission_stiffness=2000.0, transmission_damping=0.05),
    "both-filter": Params(delay=0.0, uncertainty=0.0, amplifier_bandwidth=150.0,
                          motor_mass=0.005, motor_damping=0.01, transmission_stiffness=2000.0,
                          transmission_damping=0.05, velocity_filter="first-order",
                          velocity_cutoff=100.0),
    "stiffest": STIFF,
}
GAINS = np.array([(30.0, 0.3), (300.0, 0.05), (900.0, 0.5), (1347.3, 0.522)])


def scale_gap(a, b):
    return np.max(np.abs(a - b), axis=1) / np.max(np.abs(b), axis=1)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("substeps", [3, 12])
def test_the_prediction_is_mujoco_to_round_off(name, substeps):
    p = CASES[name]
    k, c = GAINS[:, 0], GAINS[:, 1]
    mj = simulate(p, GAINS, engine="mujoco", duration=0.2, options={"substeps": substeps})
    pr = rk4_steps.predicted(p, k, c, duration=0.2, bounds=Bounds.for_params(p),
                             substeps=substeps)
    np.testing.assert_array_equal(mj.diverged_index, pr.diverged_index)
    valid = mj.diverged_index < 0
    # The prediction is MuJoCo's run, not the exact one: it sits a hundred times closer to
    # MuJoCo than MuJoCo's own error at these steps (3e-10 to 1e-1 of the run).
    ex = simulate(p, GAINS, engine="discrete", duration=0.2)
    own = np.max(scale_gap(mj.x, ex.x)[valid])
    names = ["x", "force"] + (["motor_position"] if p.has_transmission else [])
    for name in names:
        off = np.max(scale_gap(getattr(pr, name), getattr(mj, name))[valid])
        assert off < min(1e-11, 1e-2 * own)


@pytest.mark.parametrize("name", ["amplifier-td10ms", "stiffest"])
def test_the_rk4_map_approaches_the_exact_one_as_n_to_the_minus_4(name):
    p = CASES[name]
    exact = linear_device(p)
    ad = expm(exact.a * p.period)
    err = [np.max(np.abs(rk4_steps.rk4_device(p, n).ad - ad)) for n in (40, 80)]
    assert err[0] / err[1] == pytest.approx(16.0, rel=0.1)
    np.testing.assert_allclose(exact.ad, ad, rtol=1e-9, atol=1e-12)


def grid(p, points=5, span=1.3):
    from hapticsim.analysis.stability_map import trace_boundary

    b = trace_boundary(p)
    ks = np.linspace(span * b.max_stable_stiffness / points, span * b.max_stable_stiffness,
                     points)
    cs = np.linspace(b.damping[-1] / points, b.damping[-1], points)
    kk, cc = np.meshgrid(ks, cs)
    return kk.ravel(), cc.ravel()


@pytest.mark.parametrize("name", ["amplifier-td10ms", "stiffest"])
def test_each_run_takes_the_fewest_steps_that_hold_the_tolerance(name):
    p = CASES[name].with_(delay=0.0)
    k, c = grid(p)
    bounds = Bounds.for_params(p)
    steps = rk4_steps.run_substeps(p, k, c, duration=0.5, bounds=bounds, ceiling=10_000)
    target = rk4_steps.RK4_MARGIN * rk4_steps.RK4_TOLERANCE
    gap = rk4_steps.predicted_gap(p, k, c, duration=0.5, substeps=steps, bounds=bounds)
    assert np.all(gap <= target)
    # A run above the first rung misses the target one rung lower.
    first = rk4_steps.fewest_substeps(p)
    assert first == int(np.ceil(rk4_steps.fastest_rate(p) * p.period / 0.5))
    above = steps > first
    assert above.sum() >= 3 and np.unique(steps).size >= 3     # the runs differ
    rung = np.round(np.log(steps[above] / first) / np.log(rk4_steps.LADDER))
    lower = np.ceil(first * rk4_steps.LADDER ** (rung - 1) - 1e-9).astype(int)
    assert np.all(lower < steps[above])
    missed = rk4_steps.predicted_gap(p, k[above], c[above], duration=0.5, substeps=lower,
                                     bounds=bounds)
    assert np.all(missed > target)
    # A run's steps are its own: alone, it gets the same count.
    for i in (0, int(np.argmax(steps))):
        alone = rk4_steps.run_substeps(p, k[i:i + 1], c[i:i + 1], duration=0.5, bounds=bounds,
                                       ceiling=10_000)
        assert alone[0] == steps[i]


def test_runs_of_several_step_counts_in_one_batch_are_each_run_alone():
    # The default steps give the batch's runs different counts (one compiled model each); a run
    # is bit-identical to itself simulated alone, and the whole batch within 1e-6 of exact.
    k, c = grid(STIFF, points=3)
    gains = np.column_stack([k, c])
    steps = rk4_steps.run_substeps(STIFF, k, c, duration=0.3, bounds=Bounds.for_params(STIFF),
                                   ceiling=10_000)
    assert np.unique(steps).size >= 3
    batch = simulate(STIFF, gains, engine="mujoco", duration=0.3)
    ex = simulate(STIFF, gains, engine="discrete", duration=0.3)
    np.testing.assert_array_equal(batch.diverged_index, ex.diverged_index)
    valid = np.where(ex.diverged_index >= 0, ex.diverged_index + 1, ex.t.size)
    for i, j in enumerate(valid):
        for name in ("x", "force", "motor_position"):
            a, b = getattr(batch, name)[i, :j], getattr(ex, name)[i, :j]
            assert np.max(np.abs(a - b)) <= rk4_steps.RK4_TOLERANCE * np.max(np.abs(b))
    # The counts' rollouts side by side on two threads: the same numbers.
    two = simulate(STIFF, gains, engine="mujoco", duration=0.3, options={"threads": 2})
    np.testing.assert_array_equal(two.x, batch.x)
    np.testing.assert_array_equal(two.motor_position, batch.motor_position)
    for i in (0, int(np.argmax(steps)), int(np.argmin(steps))):
        alone = simulate(STIFF, gains[i:i + 1], engine="mujoco", duration=0.3)
        np.testing.assert_array_equal(alone.x[0], batch.x[i])
        np.testing.assert_array_equal(alone.motor_position[0], batch.motor_position[i])
        np.testing.assert_array_equal(alone.force[0], batch.force[i])


def test_the_steps_stay_within_the_ceiling():
    k, c = grid(STIFF, points=3)
    steps = rk4_steps.run_substeps(STIFF, k, c, duration=0.3, bounds=Bounds.for_params(STIFF),
                                   ceiling=20)
    assert steps.max() == 20 and steps.min() >= 7


@pytest.mark.parametrize("call, words", [
    (lambda: rk4_steps.rk4_device(STIFF, 0), "substeps must be a whole number >= 1"),
    (lambda: rk4_steps.rk4_device(STIFF, 2.5), "substeps must be a whole number >= 1"),
    (lambda: rk4_steps.run_substeps(STIFF, np.ones(1), np.ones(1), duration=0.1,
                                    bounds=Bounds.for_params(STIFF), ceiling=10,
                                    tolerance=0.0), "tolerance must be in (0, 1)"),
])
def test_bad_input_names_the_rule(call, words):
    with pytest.raises(ParameterError) as err:
        call()
    assert words in str(err.value) and "\n" not in str(err.value)

