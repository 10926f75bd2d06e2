"""The sampled-data loop shared by the MuJoCo and exact discrete engines.

Both engines advance a plant over one sample period under a held force and let
:class:`hapticsim.coupling.Coupling` close the loop at the sample instants; only the plant
differs. A plant has ``state() -> (x, v)`` (arrays of shape (B,)) and
``advance(coupling_force, hand_force, active)``, which integrates
m x'' + b x' (+ k_h x) = hand_force - F_f over one period, both forces held, for the runs flagged
``active`` and leaves the others untouched. ``hand_force`` is the user's F_h(t_k), plus
k_h x_w when a hand spring is modelled.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..coupling import Coupling
from ..params import Params
from ..trajectory import Bounds, Trajectory, sample_count

__all__ = ["Plant", "run_sampled"]


class Plant(Protocol):
    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def advance(self, coupling_force: np.ndarray, hand_force: float,
                active: np.ndarray) -> None: ...


def run_sampled(engine: str, params: Params, coupling: Coupling, plant: Plant, *,
                duration: float, bounds: Bounds, progress=None) -> Trajectory:
    """Run the loop for ``duration`` seconds and collect the trajectory at the sample instants.

    Parameters
    ----------
    engine : str
        Name recorded in the trajectory.
    params : Params
        The loop.
    coupling : Coupling
        The controller (freshly reset), batched over B gain pairs.
    plant : Plant
        Integrates the device between samples.
    duration : float
        Horizon, s; rounded up to whole periods.
    bounds : Bounds
        Divergence bounds.
    progress : callable, optional
        Called as ``progress(k, N)`` after each sample.
    """
    n = sample_count(duration, params.period)
    b = coupling.batch_size
    names = ("x", "v", "command", "force")
    out = {name: np.zeros((b, n)) for name in names}
    held_after = {name: np.zeros(b) for name in names}  # values a diverged run is held at
    diverged = np.full(b, -1, dtype=np.int64)
    active = np.ones(b, dtype=bool)
    t = np.arange(n) * params.period
    user = params.user_force(t)                       # F_h(t_k), held over each period
    drive = user + params.hand_stiffness * params.wall_position

    for k in range(n):
        x, v_true = plant.state()
        s = coupling.step(x, v_true)
        signals = {"x": x, "v": s.velocity, "command": s.command, "force": s.force}
        gone = active & bounds.exceeded(x, s.force)
        if gone.any():
            diverged[gone] = k
            active &= ~gone
            clipped = bounds.clip(x, s.velocity, s.command, s.force, period=params.period)
            for name, value in zip(names, clipped):
                held_after[name][gone] = value[gone]
        for name in names:
            out[name][:, k] = np.where(active, signals[name], held_after[name])
        if not active.any():
            # Every run has diverged: the rest of the horizon is held at the frozen values.
            for name in names:
                out[name][:, k + 1:] = held_after[name][:, None]
            if progress is not None:
                progress(n, n)
            break
        if k + 1 < n:
            plant.advance(np.where(active, s.force, 0.0), float(drive[k]), active)
        if progress is not None:
            progress(k + 1, n)

    return Trajectory(
        engine=engine, params=params, stiffness=coupling.stiffness, damping=coupling.damping,
        t=t, x=out["x"], v=out["v"], command=out["command"], force=out["force"],
        error=user - out["force"], held=True, horizon=n * params.period,
        diverged_index=diverged,
    )
