"""The sampled-data loop shared by the MuJoCo and exact discrete engines.

Both engines advance a plant over whole sample periods under held forces and let
:class:`hapticsim.loop.coupling.Coupling` close the loop at the sample instants; only the plant
differs. Because the force over [t_k, t_{k+1}) is u_{k-d}, the next d forces are known before the
plant gets there, so with a delay the loop runs in blocks of d periods: one call integrates the
whole block for the whole batch (one ``mujoco.rollout`` call, or one pass of the exact
discretisation), and the controller then computes the block's d commands. That keeps the time in
the integrator rather than in Python. Without delay the block is a single period.

Arrays in the loop are time-major (a row per sample, a column per run), so that each operation
on a block runs over the batch. A plant has ``state() -> (P, V)`` and
``advance(forces, drive, active) -> (P, V)``: with ``forces`` (m, B) the held coupling forces
F_f and ``drive`` (m,) the user's force (plus k_h x_w with a hand spring) of the next m periods,
``advance`` integrates m x'' + b x' (+ k_h x) = drive - F_f over them for the runs flagged
``active`` (the others stay where they are). Both return the positions P, (m + 1, B), whose row 0
is the sample before them (the initial position before the first; the backward difference needs
it) and rows 1 .. m the states at the start of each period, and the velocities V, (m, B);
``state`` returns the current sample (m = 1) without moving.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hapticsim.loop.coupling import Coupling, quantised, velocity_estimates
from hapticsim.loop.params import Params
from hapticsim.loop.trajectory import Bounds, Trajectory, sample_count

__all__ = ["Plant", "run_sampled", "finish", "MAX_BLOCK"]

#: Longest block integrated in one call (bounds the work arrays for long delays).
MAX_BLOCK = 64


class Plant(Protocol):
    def state(self) -> tuple[np.ndarray, np.ndarray]: ...  # (2, B), (1, B)

    def advance(self, forces: np.ndarray, drive: np.ndarray,
                active: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def run_sampled(engine: str, params: Params, stiffness, damping, plant: Plant, *,
                duration: float, bounds: Bounds, progress=None) -> Trajectory:
    """Run the loop for ``duration`` seconds and collect the trajectory at the sample instants.

    Parameters
    ----------
    engine : str
        Name recorded in the trajectory.
    params : Params
        The loop.
    stiffness, damping : array_like
        The B gain pairs.
    plant : Plant
        Integrates the device between samples.
    duration : float
        Horizon, s; rounded up to whole periods.
    bounds : Bounds
        Divergence bounds: a run that leaves them stops being integrated, and its signals are
        held at their (clipped) values at that sample for the rest of the horizon.
    progress : callable, optional
        Called as ``progress(k, N)`` after each block.
    """
    n = sample_count(duration, params.period)
    coupling = Coupling(params, stiffness, damping, samples=n)
    b, d = coupling.batch_size, params.delay_samples
    block = max(1, min(d, MAX_BLOCK))
    true_velocity = params.velocity == "true"
    xs = np.zeros((n, b))                             # time-major while the loop fills them
    vs = np.zeros((n, b)) if true_velocity else None  # else the estimates, from xs at the end
    # A plant that must not run past the bounds (MuJoCo resets a state past 1e10) is checked
    # every block and stops integrating a run that left them; one that may (the exact model)
    # is checked once at the end, with the same result.
    stop_diverged = getattr(plant, "stop_diverged", True)
    diverged = np.full(b, -1, dtype=np.int64)
    active = np.ones(b, dtype=bool)
    t = np.arange(n) * params.period
    user = params.user_force(t)                       # F_h(t_k), held over each period
    drive = user + params.hand_stiffness * params.wall_position

    advance, observe, forces_of = plant.advance, coupling.observe_rows, coupling.forces_rows
    checked = active if stop_diverged else None
    # Passivity control acts on the force about to be held, from the state at that sample: the
    # loop then goes one period at a time, and records the forces it applied.
    from hapticsim.loop.passivity_control import controller

    pc = controller(params, b)
    if pc is not None:
        block = 1
        applied = np.zeros((n, b))
        energy = np.zeros((n, b))
        damper = np.zeros((n, b))
    k = 0
    while k < n:
        m = min(block, n - k)
        if pc is not None:                            # observe, correct, then step one period
            xp, v = plant.state()
            xq, _ = observe(xp, v)                    # u_k into the history; xq the read x_k
            previous = quantised(params, xp[0])       # x_{k-1} as read (x_0 before the start)
            if k:
                pc.account(applied[k - 1], xq[0] - previous)
            vel = v[0] if true_velocity else (xq[0] - previous) / params.period
            energy[k] = pc.energy
            applied[k], damper[k] = pc.force(forces_of(k, 1)[0], vel, xq[0])
            forces = applied[k:k + 1]
            if k + 1 < n:
                advance(forces, drive[k:k + 1], checked)
        elif d == 0:                                  # u_k acts at once: observe, then step
            xp, v = plant.state()
            observe(xp, v)
            forces = forces_of(k, 1)
            if k + 1 < n:
                advance(forces, drive[k:k + 1], checked)
        else:                                         # the block's forces are already known
            forces = forces_of(k, m)
            xp, v = advance(forces, drive[k:k + m], checked)
            observe(xp, v)
        x = xp[1:]
        xs[k:k + m] = x                               # the true position, not the quantised one
        if true_velocity:
            vs[k:k + m] = v
        if stop_diverged:
            inside = np.abs(x) <= bounds.position     # NaN counts as outside
            inside &= np.abs(forces) <= bounds.force
            gone = active & ~inside.all(axis=0)
            if gone.any():
                bad = bounds.exceeded(x[:, gone].T, forces[:, gone].T)
                diverged[gone] = k + np.argmax(bad, axis=1)
                active &= ~gone
                if not active.any():
                    k += m
                    break
        k += m
        if progress is not None:
            progress(k, n)

    force = np.zeros((n, b))  # a copy, not a view of the commands: the holds below edit it
    if pc is not None:
        force[:k] = applied[:k]
    else:
        force[:k] = coupling.forces_rows(0, k)  # k < n when every run diverged before the end
    traj = finish(engine, params, coupling.stiffness, coupling.damping, x=xs.T,
                  v=None if vs is None else vs.T, command=coupling.commands, force=force.T,
                  bounds=bounds, diverged=None if not stop_diverged else diverged)
    if pc is not None:
        from dataclasses import replace

        traj = replace(traj, energy=np.ascontiguousarray(energy.T),
                       pc_damping=np.ascontiguousarray(damper.T))
    return traj


def finish(engine: str, params: Params, stiffness: np.ndarray, damping: np.ndarray, *,
           x: np.ndarray, v: np.ndarray | None, command: np.ndarray, force: np.ndarray,
           bounds: Bounds, diverged: np.ndarray | None = None) -> Trajectory:
    """The trajectory of a sampled run from its signals (each (B, N), any memory layout).

    ``v`` None means the backward-difference estimates of ``x``. ``diverged`` holds the sample
    at which each run left the bounds (-1 for none) when the engine has checked as it went;
    None has it found here in one pass over the whole run. Diverged runs are then held at their
    (clipped) values from that sample on.
    """
    n = x.shape[1]
    if diverged is None:
        bad = bounds.exceeded(x, force)
        hit = bad.any(axis=1)
        diverged = np.full(x.shape[0], -1, dtype=np.int64)
        diverged[hit] = np.argmax(bad[hit], axis=1)
    signals = {"x": np.ascontiguousarray(x),
               "v": velocity_estimates(params, x) if v is None else np.ascontiguousarray(v),
               "command": np.ascontiguousarray(command), "force": np.ascontiguousarray(force)}
    for i in np.flatnonzero(diverged >= 0):           # hold diverged runs from where they left
        j = diverged[i]
        held = bounds.clip(*(signals[name][i, j] for name in ("x", "v", "command", "force")),
                           period=params.period)
        for name, value in zip(("x", "v", "command", "force"), held):
            signals[name][i, j:] = value
    t = np.arange(n) * params.period
    return Trajectory(
        engine=engine, params=params, stiffness=stiffness, damping=damping,
        t=t, x=signals["x"], v=signals["v"], command=signals["command"],
        force=signals["force"], error=params.user_force(t) - signals["force"], held=True,
        horizon=n * params.period, diverged_index=diverged,
    )
