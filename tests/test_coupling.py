import numpy as np
import pytest

from hapticsim import ParameterError, Params
from hapticsim.loop.coupling import Coupling, velocity_estimates


def observe(cp, block, previous, velocities=None):
    """Hand the positions ``block`` (B, n) to ``cp.observe_rows`` as the engines' loop does,
    after the sample ``previous`` (B,); the commands (n, B)."""
    rows = np.vstack([np.asarray(previous, float)[None, :], np.asarray(block, float).T])
    return cp.observe_rows(rows, None if velocities is None else np.asarray(velocities).T)[1]


def drive(params, k, c, xs, vs=None):
    """Feed a position sequence to a coupling sample by sample; (velocity, command, force)."""
    xs = np.asarray(xs, float)
    cp = Coupling(params, k, c, samples=len(xs))
    commands, forces = [], []
    for i, x in enumerate(xs):
        u = observe(cp, [[x]], [xs[max(i - 1, 0)]],          # x_{-1} = x_0
                    None if vs is None else [[vs[i]]])
        commands.append(u[0, 0])
        forces.append(cp.forces_rows(i, 1)[0, 0])
    velocity = (np.asarray(vs, float) if params.velocity == "true"
                else velocity_estimates(params, xs[None, :])[0])
    return velocity, np.array(commands), np.array(forces)


@pytest.mark.parametrize("d", [0, 1, 3, 10])
def test_delay_line_holds_u_k_minus_d(d):
    p = Params(delay=d * 0.001, uncertainty=0)
    xs = np.arange(1.0, 16.0) * 1e-3
    _, u, f = drive(p, 100.0, 0.0, xs)
    np.testing.assert_array_equal(u, 100.0 * xs)
    np.testing.assert_array_equal(f[:d], 0.0)            # u_j = 0 for j < 0
    np.testing.assert_array_equal(f[d:], u[: len(xs) - d])


def test_backward_difference_starts_from_x0():
    p = Params(delay=0.0, uncertainty=1.0)
    xs = np.array([0.5, 0.5, 0.7, 0.4])
    v, u, _ = drive(p, 0.0, 2.0, xs)
    np.testing.assert_allclose(v, [0.0, 0.0, 200.0, -300.0])   # (x_k - x_{k-1}) / T, x_{-1} = x_0
    np.testing.assert_allclose(u, 2.0 * v)


def test_true_velocity_option():
    p = Params(delay=0.0, velocity="true", uncertainty=1.0)
    v, u, _ = drive(p, 10.0, 2.0, [0.1, 0.2], vs=[3.0, -1.0])
    np.testing.assert_allclose(v, [3.0, -1.0])
    np.testing.assert_allclose(u, [10 * 0.1 + 2 * 3.0, 10 * 0.2 - 2 * 1.0])


def test_quantisation_rounds_the_sample():
    p = Params(delay=0.0, quantization=1e-3, uncertainty=1.0)
    v, u, _ = drive(p, 1000.0, 0.0, [0.0004, 0.0006, 0.00149, 0.0021])
    np.testing.assert_allclose(u, 1000.0 * np.array([0.0, 0.001, 0.001, 0.002]), atol=1e-12)


def test_saturation():
    p = Params(delay=0.0, force_limit=3.0, uncertainty=1.0)
    _, u, _ = drive(p, 1000.0, 0.0, [0.001, 0.01, -0.01])
    np.testing.assert_allclose(u, [1.0, 3.0, -3.0])


def test_one_sided_wall_pushes_only_inside():
    p = Params(delay=0.0, wall="one-sided", wall_position=0.01, uncertainty=1.0)
    xs = [0.0, 0.012, 0.013, 0.012, 0.008]
    v, u, _ = drive(p, 1000.0, 5.0, xs)
    # Inside (x > x_w) the spring-damper pushes, never pulls: at index 3 it would pull
    # (2 N - 5 N), so it gives 0; outside (index 0 and 4) it is 0 whatever the velocity.
    expect = [0.0, 1000 * 0.002 + 5 * 12.0, 1000 * 0.003 + 5 * 1.0, 0.0, 0.0]
    np.testing.assert_allclose(u, expect, atol=1e-12)
    # Leaving fast inside the wall: the damper would pull, the one-sided wall gives 0.
    _, u2, _ = drive(p, 10.0, 5.0, [0.02, 0.015])
    assert u2[1] == 0.0


def test_batched_gains_are_independent():
    p = Params(delay=0.002, uncertainty=1.0)
    cp = Coupling(p, [0.0, 10.0, 20.0], [1.0, 0.0, 2.0], samples=3)
    previous = np.zeros(3)
    for x in (0.0, 0.1, 0.3):
        u = observe(cp, np.full((3, 1), x), previous)
        previous = np.full(3, x)
    np.testing.assert_allclose(u[0], [1.0 * 200, 10 * 0.3, 20 * 0.3 + 2.0 * 200])
    np.testing.assert_allclose(cp.forces_rows(2, 1)[0], 0.0)  # u_0, all zero at x = 0


@pytest.mark.parametrize("d, block", [(3, 3), (5, 2), (4, 4)])
def test_blocks_equal_single_samples(d, block):
    """Observing d samples at a time gives the commands of observing them one by one."""
    p = Params(delay=d * 0.001, uncertainty=0)
    xs = np.sin(np.arange(12.0))[None, :] * 1e-3
    before = np.concatenate([xs[:, :1], xs[:, :-1]], axis=1)     # x_{k-1}, x_{-1} = x_0
    one = Coupling(p, 300.0, 2.0, samples=12)
    for i in range(12):
        observe(one, xs[:, i:i + 1], before[:, i])
    many = Coupling(p, 300.0, 2.0, samples=12)
    for i in range(0, 12, block):
        ahead = many.forces_rows(i, min(block, 12 - i))   # known before the block is observed
        np.testing.assert_array_equal(ahead, one.forces_rows(i, min(block, 12 - i)))
        observe(many, xs[:, i:i + block], before[:, i])
    np.testing.assert_array_equal(many.forces_rows(0, 12), one.forces_rows(0, 12))
    np.testing.assert_array_equal(many.commands, one.commands)


def test_forces_ahead_of_the_delay_are_refused():
    cp = Coupling(Params(delay=0.002, uncertainty=1.0), 1.0, 1.0, samples=5)
    cp.forces_rows(0, 2)
    with pytest.raises(ValueError, match="observed"):
        cp.forces_rows(0, 3)


def test_velocity_estimates_of_quantised_reads():
    """The estimates the engines record are the law's: backward differences of the positions
    as read, rounded to q."""
    p = Params(delay=0.0, quantization=1e-3, uncertainty=1.0)
    v = velocity_estimates(p, np.array([[0.0004, 0.0006, 0.00149, 0.0021]]))
    np.testing.assert_allclose(v[0], [0.0, 1.0, 0.0, 1.0], atol=1e-9)      # m/s at T = 1 ms


@pytest.mark.parametrize("k, c", [([1.0, np.nan], 1.0), (1.0, [-1.0]), ([[1.0]], [[1.0]])])
def test_bad_gain_arrays(k, c):
    with pytest.raises(ParameterError):
        Coupling(Params.case(2), k, c, samples=1)


@pytest.mark.parametrize("delay", [0.01, 0.0, 0.003])
def test_engines_share_the_coupling(delay):
    """Both sampled engines close the loop through the one law, Coupling: with the law's
    nonlinear parts (a force limit, a one-sided wall) they agree to the MuJoCo
    engine's round-off, and without them both agree with the discrete engine's closed-loop
    recurrence, which reads the law's coefficients instead."""
    from hapticsim import simulate
    from hapticsim.engines import discrete
    from hapticsim.loop.trajectory import Bounds

    def runs(p):
        return (simulate(p, [(3000.0, 0.5)], engine="mujoco", duration=0.05),
                discrete.simulate(p, [3000.0], [0.5], duration=0.05,
                                  bounds=Bounds.for_params(p), recurrence=False))

    nonlinear = Params(delay=delay, uncertainty=1.0, force_limit=4.0, wall="one-sided")
    linear = Params(delay=delay, uncertainty=1.0)
    mj, block = runs(nonlinear)
    assert np.ptp(mj.x) > 0 and np.max(np.abs(mj.force)) == pytest.approx(4.0)
    # The MuJoCo engine's round-off: about 1e-10 of a run's scale (docs/measurements.md).
    np.testing.assert_allclose(mj.x, block.x, rtol=0, atol=1e-9 * np.max(np.abs(block.x)))
    np.testing.assert_allclose(mj.force, block.force, rtol=0,
                               atol=1e-8 * np.max(np.abs(block.force)))
    exact = discrete.simulate(linear, [3000.0], [0.5], duration=0.05,
                              bounds=Bounds.for_params(linear), recurrence=True)
    for tr in runs(linear):
        np.testing.assert_allclose(tr.x, exact.x, rtol=0, atol=1e-9 * np.max(np.abs(exact.x)))
