"""The per-thread caches of the MuJoCo engine stay bounded over many models: a study that
places a device at many points, or simulates many frictional scenarios, holds the working
objects of the most recent few models only, and reuses them for a model it simulates again."""

import threading

import numpy as np

from hapticsim import Params, simulate
from hapticsim.engines import mujoco as engine
from hapticsim.engines import mujoco_friction
from hapticsim.engines.model_cache import MODELS, PerThread
from hapticsim.plants.device import at_contact, load_device
from hapticsim.plants.mjcf import model_path


def test_least_recently_used_entries_go_first():
    cache = PerThread(size=3)
    keys = [object() for _ in range(5)]
    made = [cache.get(k, None, list) for k in keys[:3]]
    assert cache.get(keys[0], None, list) is made[0]          # reused, and now the most recent
    cache.get(keys[3], None, list)                             # drops keys[1], the oldest
    assert len(cache) == 3
    assert cache.get(keys[0], None, list) is made[0]
    assert cache.get(keys[1], None, list) is not made[1]       # made again
    assert cache.get(keys[0], 2, list) is not made[0]          # another key, another value


def test_each_thread_has_its_own_values():
    cache, key = PerThread(), object()
    here = cache.get(key, None, list)
    there = []
    worker = threading.Thread(target=lambda: there.append(cache.get(key, None, list)))
    worker.start()
    worker.join()
    assert there[0] is not here and cache.get(key, None, list) is here


def test_many_placements_keep_the_rollout_data_bounded():
    # at_contact copies the model per point (its added hand follows the normal).
    p = Params(uncertainty=0.0, delay=0.0, force=1.0)
    dev = load_device(model_path("phantom_premium.xml"), p)
    placed = [at_contact(dev, (0.01 * i, 0.1, 0.3), (0, -1, 0)) for i in range(3 * MODELS)]
    assert len({id(d.model) for d in placed}) == 3 * MODELS
    for d in placed:
        simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.002, model=d)
        assert len(engine._SCRATCH) <= MODELS
    last = engine._scratch(placed[-1].model, 1)
    simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.002, model=placed[-1])
    assert engine._scratch(placed[-1].model, 1) is last


def test_many_frictional_scenarios_keep_the_model_copies_bounded():
    # Each force is a new compiled model (hapticsim.engines.mujoco.cached_model).
    forces = 1.0 + np.arange(3 * MODELS) / 10
    for f in forces:
        p = Params(delay=0.002, coulomb=0.2, force=float(f), uncertainty=1.0)
        tr = simulate(p, [(300.0, 2.0)], engine="mujoco", duration=0.01)
        assert len(mujoco_friction._COPIES) <= MODELS
        ref = simulate(p, [(300.0, 2.0)], engine="discrete", duration=0.01)
        np.testing.assert_allclose(tr.x, ref.x, rtol=1e-9, atol=1e-15)
