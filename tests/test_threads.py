"""Simulations and tuning in threads of one process give the bits of serial calls."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hapticsim.tuning.bounds import wide_bounds
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.tuner import run_method

from hapticsim import Params, simulate

GAINS = np.column_stack([np.linspace(1, 60, 12), np.linspace(0.2, 1.5, 12)])


def _simulate(engine, delay):
    traj = simulate(Params(delay=delay, uncertainty=1.0), GAINS, duration=0.1, engine=engine)
    return np.concatenate([traj.x.ravel(), traj.force.ravel()])


def _tune(engine, method):
    obj = Objective(Params(delay=0.002, uncertainty=1.0), engine=engine, duration=0.05)
    res = run_method(method, obj, wide_bounds(obj), rng=np.random.default_rng(3),
                     population=8, iterations={"mpso": 3, "ga": 3})
    return np.concatenate([res.x, [res.fun], [h["best"] for h in res.history]])


JOBS = [(_simulate, ("mujoco", 0.01)), (_simulate, ("mujoco", 0.002)),
        (_simulate, ("discrete", 0.01)), (_simulate, ("mujoco", 0.0)),
        (_tune, ("mujoco", "mpso")), (_tune, ("mujoco", "ga")), (_tune, ("discrete", "global")),
        (_tune, ("discrete", "mpso"))]


@pytest.mark.parametrize("repeat", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_concurrent_calls_give_the_serial_bits(repeat):
    serial = [fn(*args) for fn, args in JOBS]
    with ThreadPoolExecutor(max_workers=len(JOBS)) as pool:
        futures = [pool.submit(fn, *args) for fn, args in JOBS * 2]     # each job twice at once
        threaded = [f.result() for f in futures]
    for i, got in enumerate(threaded):
        np.testing.assert_array_equal(got, serial[i % len(JOBS)])
