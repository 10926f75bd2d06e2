"""The exact discrete-time engine: the plant's zero-order-hold discretisation, batched.

Between samples the force is constant, so the plant m x'' + b x' = F of eq. (1) (with the
uncertainty of eq. 4, and a hand's mass, damping and spring when one is modelled) advances exactly
by its ZOH discretisation (Ad, Bd) of :mod:`hapticsim.plants.linear`, the same plant the root test
uses.

Two methods, which agree to round-off (tested):

- the block loop (any law): the loop of :mod:`hapticsim.engines.sampled` with the coupling of
  :mod:`hapticsim.loop.coupling`, the same code the MuJoCo engine calls. A block of m periods under
  known held forces w_0 .. w_{m-1} is one pass over the whole batch:
  s_i = Ad^i s_0 + sum_{l<i} Ad^(i-1-l) Bd w_l for i = 0 .. m, with the coefficients computed
  once; the pass is a matrix product in fixed-size chunks (see :data:`CHUNK`);
- the closed-loop recurrence (the default where it applies: a linear law, a step force, a delay
  of at most :data:`LINEAR_MAX_DELAY` samples): the same loop written as the linear map it then is,
  with the law's coefficients from :func:`hapticsim.loop.coupling.linear_law`, advanced ~32 samples
  per product instead of d (:func:`_simulate_linear`); see :data:`LINEAR_MAX_DELAY` for where
  it pays.

Either way each run's numbers do not depend on how many runs share the batch: results are
bit-identical across batch splits and worker counts (tested).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from hapticsim.engines.friction import FrictionPlant
from hapticsim.engines.sampled import finish, run_sampled
from hapticsim.loop.coupling import as_gain_arrays, linear_law
from hapticsim.loop.params import ParameterError, Params
from hapticsim.loop.trajectory import Bounds, Trajectory, sample_count
from hapticsim.plants.linear import DeviceModel, device_plant, zoh_plant

__all__ = ["DiscretePlant", "DeviceStatePlant", "simulate"]


@functools.lru_cache(maxsize=64)
def _block_coefficients(params: Params, n: int) -> np.ndarray:
    """coef[k] (shape (n + 2, 2 (n + 1))): how s_0 .. s_n depend on the k-th input of a block.

    Inputs are (x_0, v_0, w_0 .. w_{n-1}); s_i = Ad^i s_0 + sum_{l<i} Ad^(i-1-l) Bd w_l.
    Columns 0 .. n are x_0 .. x_n and columns n + 1 .. 2 n + 1 are v_0 .. v_n.
    """
    ad, bd = zoh_plant(params)
    powers = [np.eye(2)]
    for _ in range(n):
        powers.append(ad @ powers[-1])
    c = np.zeros((n + 2, 2 * (n + 1)))
    for i in range(n + 1):
        cols = [i, n + 1 + i]
        c[:2, cols] = powers[i].T
        for j in range(i):
            c[2 + j, cols] = powers[i - 1 - j] @ bd
    return c


#: Rows per matrix product. Every product has exactly this many rows (the batch is cut into
#: chunks and the last one zero-padded), so each run's row goes through the same BLAS kernel
#: whatever the batch size and its place in it: results are bit-identical across batch splits
#: and worker counts (tested; a plain product over the whole batch is not).
CHUNK = 64


def _product_by_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b computed in blocks of exactly :data:`CHUNK` rows of a (the last zero-padded), so
    that each row's result does not depend on how many rows a has."""
    rows = a.shape[0]
    padded = np.zeros((-(-rows // CHUNK) * CHUNK, a.shape[1]))
    padded[:rows] = a
    chunks = [padded[i:i + CHUNK] @ b for i in range(0, padded.shape[0], CHUNK)]
    return np.concatenate(chunks)[:rows]


class DiscretePlant:
    """B copies of the device, advanced a block of periods at a time by (Ad, Bd)."""

    #: Runs past the divergence bounds are harmless here (held afterwards anyway), so the loop
    #: never asks this plant to freeze a run: ``advance`` integrates every run.
    stop_diverged = False

    def __init__(self, params: Params, batch_size: int):
        self._params = params
        self._coef = {}
        self._b = batch_size
        self._cols = -(-batch_size // CHUNK) * CHUNK
        self._y = {}                       # padded inputs per block length, time-major
        self._xp = np.full((2, batch_size), float(params.initial_position))  # x_{k-1}, x_k
        self._v = np.zeros(batch_size)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._xp.copy(), self._v[None].copy()

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        # Time-major: the block's inputs are the rows of y (x_{-1}, x_0, v_0, w_0 .. w_{n-1}),
        # one column per run, and one product gives the rows of s: x_{-1} (passed through for
        # the backward difference), x_0 .. x_n, v_0 .. v_n.
        n, b = forces.shape
        if n not in self._coef:
            c = _block_coefficients(self._params, n).T
            coef = np.zeros((2 * n + 3, n + 3))
            coef[0, 0] = 1.0
            coef[1:, 1:] = c
            self._coef[n] = coef
            self._y[n] = np.zeros((n + 3, self._cols))
        coef, y = self._coef[n], self._y[n]
        y[0:2, :b] = self._xp
        y[2, :b] = self._v
        np.subtract(drive[:, None], forces, out=y[3:, :b])     # net held force of each period
        if self._cols == CHUNK:
            s = coef @ y
        else:
            s = np.concatenate([coef @ y[:, i:i + CHUNK] for i in range(0, self._cols, CHUNK)],
                               axis=1)
        s = s[:, :b]
        self._xp, self._v = s[n:n + 2], s[2 * n + 2]
        return s[:n + 1], s[n + 2:2 * n + 2]


class DeviceStatePlant:
    """B copies of a device with an amplifier lag or a flexible transmission, advanced a period
    at a time by its exact ZOH discretisation (:func:`hapticsim.plants.linear.device_plant`), or
    by another per-period map of the same device (``model``: MuJoCo's RK4 map,
    :func:`hapticsim.engines.rk4_steps.rk4_device`).

    The loop sees the sensed (motor-side) position and velocity; :meth:`outputs` gives the
    handle's positions, the trajectory's ``x``, and the motor's. Every product is over fixed
    :data:`CHUNK`-row blocks, so each run's numbers do not depend on the batch around it.
    """

    stop_diverged = False

    def __init__(self, params: Params, batch_size: int, *, model: DeviceModel | None = None):
        self._p = p = device_plant(params) if model is None else model
        self._adt = np.ascontiguousarray(p.ad.T)
        self._s = np.zeros((batch_size, p.size))
        x0 = float(params.initial_position)
        self._s[:, p.sensed] = self._s[:, p.handle] = x0         # at rest, the spring relaxed
        self._previous = self._s[:, p.sensed].copy()
        self._handle, self._motor = [], []

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        p = self._p
        return (np.stack([self._previous, self._s[:, p.sensed]]),
                self._s[:, p.sensed_velocity][None].copy())

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        p, m = self._p, forces.shape[0]
        xp = np.empty((m + 1, forces.shape[1]))
        v = np.empty((m, forces.shape[1]))
        xp[0] = self._previous
        s = self._s
        for r in range(m):
            xp[r + 1], v[r] = s[:, p.sensed], s[:, p.sensed_velocity]
            self._handle.append(s[:, p.handle].copy())
            self._motor.append(xp[r + 1].copy())
            s = self._step(s, forces[r], drive[r])
        self._s = s
        self._previous = xp[-1].copy()
        return xp, v

    def _step(self, s: np.ndarray, force: np.ndarray, drive: float) -> np.ndarray:
        """The states (B, n) one period on under the held forces (B,) and the drive."""
        p = self._p
        return _product_by_rows(s, self._adt) + force[:, None] * p.bd_force + drive * p.bd_drive

    def outputs(self, n: int) -> dict:
        """``x`` (the handle's positions) and ``motor_position`` at the first ``n`` samples,
        (B, n) each."""
        p = self._p
        h = self._handle + [self._s[:, p.handle]]
        mo = self._motor + [self._s[:, p.sensed]]
        out = {"x": np.stack(h[:n], axis=1)}
        if p.handle != p.sensed:
            out["motor_position"] = np.stack(mo[:n], axis=1)
        return out


#: Largest delay (samples) that the closed-loop path takes. Its state has d + 4 entries while the
#: block loop advances d periods a pass, so the closed-loop path gains most at small d and loses
#: to the block loop beyond about a dozen samples (docs/measurements.md gives the timings).
LINEAR_MAX_DELAY = 10
#: Samples per product of the closed-loop path: units are doubled until they cover this (or the
#: whole horizon).
LINEAR_BLOCK = 32


class _Unit(NamedTuple):
    """One unit of the linear loop: d periods (one without delay), for each of B runs.

    A unit starts from the row z = (x_{-1}, x_0, v_0, W_0 .. W_{d-1}, 1): the sample before it,
    the state at its start, the forces held over its d periods (the previous unit's commands)
    and a constant; without delay z = (x_{-1}, x_0, v_0, 1). ``z @ step`` is the next unit's row.
    The unit's positions are ``z @ position`` and its velocities ``z @ velocity`` (shared by all
    runs, (n, u)); its commands are the next row's W, or ``z @ command`` without delay.
    """

    step: np.ndarray                 # (B, n, n)
    position: np.ndarray             # (n, u)
    velocity: np.ndarray             # (n, u)
    command: np.ndarray | None       # (B, n, 1) without delay, else None


def _unit(params: Params, law) -> _Unit:
    """The unit map of :class:`_Unit` from the plant's ZOH block and the law's coefficients."""
    d = params.delay_samples
    drive = params.force + params.hand_stiffness * params.wall_position
    a, p, q, e = (np.asarray(f, dtype=float) for f in law)
    b = a.shape[0]
    if d == 0:
        ad, bd = zoh_plant(params)
        cmd = np.stack([p, a, q, e], axis=1)                     # U_0 over (x_{-1}, x_0, v_0, 1)
        held = -cmd
        held[:, 3] += drive                                      # D - U_0, the period's force
        step = np.zeros((b, 4, 4))
        step[:, 1, 0] = 1.0                                      # x_{-1} <- x_0
        for col in (1, 2):                                       # x_1, v_1 = Ad (x_0, v_0) + Bd F
            step[:, 1, col], step[:, 2, col] = ad[col - 1]
            step[:, :, col] += bd[col - 1] * held
        step[:, 3, 3] = 1.0
        eye = np.eye(4)
        return _Unit(step, eye[:, 1:2], eye[:, 2:3], cmd[:, :, None])
    # Positions x_0 .. x_d and velocities v_0 .. v_d as rows over z: the ZOH block of the plant
    # under the net forces D - W_l, the same for every run.
    c = _block_coefficients(params, d)                           # rows x_0, v_0, w_0 .. w_{d-1}
    n = d + 4
    g = np.zeros((n, 2 * (d + 1)))
    g[1:3] = c[:2]
    g[3:3 + d] = -c[2:]
    g[n - 1] = drive * c[2:].sum(axis=0)
    gx, gv = g[:, :d], g[:, d + 1:2 * d + 1]
    # step = S_0 + a S_a + p S_p + q S_q + e S_e: the plant's part S_0, shared, and the law's
    # coefficients times fixed matrices that put a X_i + p X_{i-1} + q V_i + e into column
    # W_i (U_i with X_{-1} = x_{-1}). Built flat, one outer product per coefficient.
    parts = np.zeros((5, n, n))
    parts[0, :, 0] = g[:, d - 1]                                 # x_{-1} <- X_{d-1}
    parts[0, :, 1] = g[:, d]                                     # x_0 <- x_d
    parts[0, :, 2] = g[:, 2 * d + 1]                             # v_0 <- v_d
    parts[0, n - 1, n - 1] = 1.0
    parts[1, :, 3:3 + d] = gx
    parts[2, 0, 3] = 1.0
    parts[2, :, 4:3 + d] = gx[:, :-1]
    parts[3, :, 3:3 + d] = gv
    parts[4, n - 1, 3:3 + d] = 1.0
    coef = np.stack([np.ones_like(a), a, p, q, e], axis=1)       # (B, 5)
    step = _product_by_rows(coef, parts.reshape(5, n * n)).reshape(b, n, n)
    return _Unit(step, gx, gv, None)


def _simulate_linear(params: Params, stiffness: np.ndarray, damping: np.ndarray, *,
                     duration: float, bounds: Bounds, progress=None) -> Trajectory:
    """The loop as the linear recurrence it is when the law is linear and F_h constant.

    A unit of d periods maps its starting row (x_{-1}, x_0, v_0, held forces, 1) to the next
    linearly (:class:`_Unit`), so one product with [S, S^2, .., S^r] (per run, built by doubling)
    advances the whole batch by r units, ~:data:`LINEAR_BLOCK` samples, where the block loop
    advances d. The samples are read off the unit rows afterwards. Every product is per run (a
    stacked matmul), so a run's numbers do not depend on the batch around it.
    """
    n = sample_count(duration, params.period)
    b, d = stiffness.size, params.delay_samples
    u = max(d, 1)
    unit = _unit(params, linear_law(params, stiffness, damping))
    ns = unit.step.shape[1]
    units = -(-n // u)                                           # units to cover the horizon
    powers = unit.step[:, None]                                  # (B, r, n, n): S^1 .. S^r
    top = unit.step                                              # S^r
    while powers.shape[1] * u < LINEAR_BLOCK and powers.shape[1] < units:
        powers = np.concatenate([powers, powers @ top[:, None]], axis=1)
        top = top @ top
    r = powers.shape[1]
    block = np.ascontiguousarray(powers.transpose(0, 2, 1, 3)).reshape(b, ns, r * ns)
    rows = np.empty((b, -(-units // r) * r + 1, ns))             # the row of every unit start
    rows[:, 0] = 0.0
    rows[:, 0, 0] = rows[:, 0, 1] = params.initial_position      # x_{-1} = x_0 (docs/loop.md)
    rows[:, 0, ns - 1] = 1.0
    for j in range(0, units, r):
        rows[:, j + 1:j + 1 + r] = (rows[:, j:j + 1] @ block).reshape(b, r, ns)
        if progress is not None:
            progress(min((j + r) * u, n), n)
    start = rows[:, :units]
    xs = (start @ unit.position).reshape(b, units * u)[:, :n]
    vs = None
    if params.velocity == "true":
        vs = (start @ unit.velocity).reshape(b, units * u)[:, :n]
    if d == 0:
        us = (start @ unit.command)[:, :n, 0]
    else:
        us = rows[:, 1:units + 1, 3:3 + d].reshape(b, units * u)[:, :n]
    force = np.zeros((b, n))
    force[:, d:] = us[:, :n - d]                                 # F_f = u_{k-d}
    return finish("discrete", params, stiffness, damping, x=xs, v=vs, command=us, force=force,
                  bounds=bounds)


def simulate(params: Params, stiffness, damping, *, duration: float, bounds: Bounds,
             progress=None, closed_loop: bool | None = None) -> Trajectory:
    """Simulate B gain pairs on the exact discrete model; see :func:`hapticsim.simulate`.

    With Coulomb friction (``params.coulomb > 0``) the plant is the event-driven integrator of
    :mod:`hapticsim.engines.friction` in the block loop.

    ``closed_loop`` picks the method: True the linear recurrence of :func:`_simulate_linear`
    (the law linear, a step force, d <= :data:`LINEAR_MAX_DELAY`), False the block loop with
    :class:`hapticsim.loop.coupling.Coupling`; None (default) the first where it applies. The two
    agree to round-off (tested).
    """
    k, c = as_gain_arrays(stiffness, damping)
    applies = (params.linear and not params.general_loop and params.force_profile == "step"
               and params.delay_samples <= LINEAR_MAX_DELAY)
    if closed_loop and not applies:
        raise ParameterError("the closed-loop method needs the rigid loop's linear law (no "
                             "Coulomb friction, passivity control or device effects), a step "
                             f"force and a delay of at most {LINEAR_MAX_DELAY} samples")
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging run may overflow: held
        if applies and closed_loop is not False:
            return _simulate_linear(params, k, c, duration=duration, bounds=bounds,
                                    progress=progress)
        # Coulomb friction: the event-driven integrator, exact at every stick and slip.
        if params.has_friction:
            plant = FrictionPlant(params, k.size)
        elif params.has_amplifier or params.has_transmission:
            plant = DeviceStatePlant(params, k.size)
        else:
            plant = DiscretePlant(params, k.size)
        return run_sampled("discrete", params, k, c, plant, duration=duration,
                           bounds=bounds, progress=progress)
