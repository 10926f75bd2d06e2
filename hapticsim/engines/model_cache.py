"""Working objects of compiled models (MjData, model copies), kept per thread and per model, for
a bounded number of models.

``mujoco.rollout`` sets the state of the MjData it is handed, and the friction engine sets the
timestep of its model copies, so two threads simulating at once must not share them; one thread
simulating the same model again reuses its own. A study that places a device at many points
(:func:`hapticsim.plants.device.at_contact` copies the model per point) simulates many models
once each: each thread keeps the objects of its :data:`MODELS` most recently used models only,
so memory does not grow with the number of points.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

__all__ = ["PerThread", "MODELS"]

#: Models whose working objects a thread keeps; the least recently used are dropped first.
MODELS = 8


class PerThread:
    """A per-thread map from (compiled model, key) to a value made on first use, holding at most
    ``size`` entries per thread (least recently used dropped first).

    Parameters
    ----------
    size : int
        Entries kept per thread (>= 1).
    """

    def __init__(self, size: int = MODELS):
        self.size = int(size)
        self._local = threading.local()

    def _entries(self) -> OrderedDict:
        entries = getattr(self._local, "entries", None)
        if entries is None:
            entries = self._local.entries = OrderedDict()
        return entries

    def get(self, model, key, make):
        """The calling thread's value for ``(model, key)``, made by ``make()`` the first time.

        The entry holds the model, so the model's id, which keys it, is not reused while it is
        kept.
        """
        entries = self._entries()
        k = (id(model), key)
        entry = entries.get(k)
        if entry is None or entry[0] is not model:
            entry = entries[k] = (model, make())
            while len(entries) > self.size:
                entries.popitem(last=False)
        else:
            entries.move_to_end(k)
        return entry[1]

    def __len__(self) -> int:
        """Entries the calling thread holds."""
        return len(self._entries())
