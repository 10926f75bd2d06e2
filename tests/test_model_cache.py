"""The per-thread caches of the MuJoCo engine stay bounded over many models: a study that
places a device at many points, or simulates many frictional scenarios, holds the working
objects of the most recent few models only, and reuses them for a model it simulates again."""

import gc
import threading
import weakref

import numpy as np

from hapticsim import Params, simulate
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
    # at_contact copies the model per point (its added hand follows the normal); once a study
    # has moved on, the engine lets the first points' models (and their MjData) go, and a
    # point simulated again gives the same run bit for bit.
    p = Params(uncertainty=0.0, delay=0.0, force=1.0)
    dev = load_device(model_path("phantom_premium.xml"), p)
    n, first, again = 5 * MODELS, [], None
    for i in range(n):
        placed = at_contact(dev, (0.01 * i, 0.1, 0.3), (0, -1, 0))
        tr = simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.002, model=placed)
        if i < MODELS:
            first.append(weakref.ref(placed.model))
    again = simulate(p, [(0.0, 0.0)], engine="mujoco", duration=0.002, model=placed)
    np.testing.assert_array_equal(again.x, tr.x)
    del placed
    gc.collect()
    assert [r() for r in first] == [None] * MODELS


def test_many_frictional_scenarios_agree_with_the_exact_reference():
    # Each wall position is a compiled model of its own, and its working copies are made and
    # dropped as the scenarios go by (hapticsim.engines.mujoco_friction): every run still
    # agrees with the exact friction engine.
    for x_w in np.arange(3 * MODELS) * 1e-4:
        p = Params(delay=0.002, coulomb=0.2, force=1.5, uncertainty=1.0, wall_position=x_w)
        tr = simulate(p, [(300.0, 2.0)], engine="mujoco", duration=0.01)
        ref = simulate(p, [(300.0, 2.0)], engine="discrete", duration=0.01)
        np.testing.assert_allclose(tr.x, ref.x, rtol=1e-9, atol=1e-15)
