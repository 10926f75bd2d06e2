"""The exact reference with Coulomb friction: an event-driven integrator of the held-force plant.

Between two samples the applied force A = F_h - F_f is constant (docs/loop.md), and the device obeys

    m x'' + b x' + f_c sgn(x') = A,    and sticks (x' = 0) while |A| <= f_c at rest,

with m and b the device's m_D and b_D of eq. (4) plus a hand's mass and damping. On a stretch where
the sliding direction s = sgn(x') is fixed the equation is linear with the constant force A - s f_c,
so the state has a closed form, and so has the instant where the velocity reaches zero:

    v(t) = v_inf + (v_0 - v_inf) e^{-t/tau},  tau = m/b,  v_inf = (A - s f_c)/b,
    x(t) = x_0 + v_inf tau phi(t/tau) + v_0 tau (1 - e^{-t/tau}),  phi(u) = u - 1 + e^{-u},
    v(t*) = 0 at t* = tau log(1 - v_0/v_inf) when v_inf is against the motion

(with b = 0: v = v_0 + a t, a = (A - s f_c)/m). At a velocity zero the device sticks for the rest
of the period if |A| <= f_c, else it slides on the other way; at rest it breaks away at the start
of a period when |A| > f_c. Because A is constant within a period, a period holds at most one
velocity zero (after a reversal the velocity runs monotonically towards v_inf, which has the new
direction's sign), so each period is at most two closed-form stretches: there is no time step.
Without friction the same formulas are the plant's zero-order-hold solution.

:class:`FrictionPlant` is the plant the shared sampled loop (:mod:`hapticsim.engines.sampled`)
drives, batched over the runs with masks; the ``discrete`` engine uses it whenever
``params.coulomb > 0``.
"""

from __future__ import annotations

import numpy as np

from hapticsim.engines.sampled import SampledPlant
from hapticsim.loop.params import Params
from hapticsim.plants.linear import held_segment, held_step, phi

__all__ = ["FrictionPlant", "friction_period", "held_segment", "phi", "time_to_rest",
           "period_plan"]

# held_segment and phi, the device's closed form between samples, live in
# hapticsim.plants.linear; they are named here too, beside the events that use them.

def time_to_rest(mass: float, damping: float, v0, net) -> np.ndarray:
    """When the velocity of m x'' + b x' = net, starting at v0 != 0, reaches zero (s); inf if
    it never does (``net`` friction included, constant)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if damping > 0.0:
            v_inf = net / damping
            ratio = -v0 / v_inf                        # > 0 when v_inf opposes the motion
            t = (mass / damping) * np.log1p(ratio)
            return np.where((v0 * v_inf < 0.0) & np.isfinite(ratio), t, np.inf)
        t = -v0 * mass / net
        return np.where(v0 * net < 0.0, t, np.inf)


def period_plan(mass: float, damping: float, coulomb: float, v: np.ndarray,
                applied: np.ndarray, active: np.ndarray | None = None):
    """How each run's period begins under the held force ``applied`` (B,), from velocity ``v``:
    ``(moving, s, net, t_stop)``, the runs that move (sliding, or at rest and broken away: at
    rest a device stays stuck while |applied| <= f_c), their sliding direction s (0 for the
    others), the net force applied - s f_c of the first stretch, and when it reaches zero
    velocity (inf if not in this stretch; only a motion the net force opposes can stop). None
    when no ``active`` run moves."""
    rest = v == 0.0
    moving = ~rest | (np.abs(applied) > coulomb)
    if active is not None:
        moving &= active
    if not moving.any():
        return None
    s = np.where(rest, np.sign(applied), np.sign(v))
    s[~moving] = 0.0
    net = applied - s * coulomb
    t_stop = np.full(v.shape, np.inf)
    slows = moving & ~rest & (v * net < 0.0)
    if slows.any():
        t_stop[slows] = time_to_rest(mass, damping, v[slows], net[slows])
    return moving, s, net, t_stop


def friction_period(mass: float, damping: float, coulomb: float, period: float, v: np.ndarray,
                    applied: np.ndarray, active: np.ndarray | None, *, slide, rest) -> None:
    """One period of the stick-slip law for every run, under the held force ``applied`` (B,),
    from the velocities ``v`` (the module docstring): the one place a plant decides between
    sticking and sliding.

    The plant moves its runs through two hand-offs: ``slide(rows, duration, s)`` advances the
    runs ``rows`` by ``duration`` (s, per run) sliding in the direction ``s`` (per run, +-1), the
    friction force -s f_c; ``rest(rows)`` sets them at rest at the velocity zero each reached
    (after its first stretch). A run that stops slides on the other way for the rest of the
    period when |applied| > f_c, and sticks otherwise.
    """
    plan = period_plan(mass, damping, coulomb, v, applied, active)
    if plan is None:                       # every run stuck: nothing moves this period
        return
    moving, s, _, t_stop = plan
    stops = t_stop < period
    first = np.where(stops, t_stop, period)
    rows = np.flatnonzero(moving & (first > 0.0))
    if rows.size:
        slide(rows, first[rows], s[rows])
    if stops.any():
        at = np.flatnonzero(stops)
        rest(at)
        again = at[np.abs(applied[at]) > coulomb]          # else it sticks for the rest
        if again.size:
            slide(again, period - t_stop[again], np.sign(applied[again]))


class FrictionPlant(SampledPlant):
    """B copies of the device with Coulomb friction, advanced period by period by
    :func:`held_segment` with the velocity zeros located exactly (see the module docstring).

    Parameters
    ----------
    params : Params
    batch_size : int
    velocity : float
        The velocity at the start, m/s (the loop starts at rest; a log may begin in motion).
    """

    stop_diverged = False

    def __init__(self, params: Params, batch_size: int, *, velocity: float = 0.0):
        self._m = params.plant_mass
        self._b = params.plant_damping
        self._fc = params.coulomb
        self._h = params.period
        self._x = np.full(batch_size, float(params.initial_position))
        super().__init__(self._x)
        self._v = np.full(batch_size, float(velocity))
        # A whole period of one stretch, the common case, is x_1 = x_0 + cx v_0 + cf net and
        # v_1 = cv v_0 + cg net: the device's ZOH step.
        ad, bd = held_step(self._m, self._b, self._h)
        self._whole = (float(ad[0, 1]), float(bd[0]), float(ad[1, 1]), float(bd[1]))

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        return self._x, self._v

    def _period(self, applied: np.ndarray) -> None:
        """Advance every run by one period under the held force ``applied`` (B,)."""
        m, b, fc, h = self._m, self._b, self._fc, self._h
        x, v = self._x, self._v

        def slide(rows, duration, s):
            net = applied[rows] - s * fc
            whole = duration == h          # a stretch of the whole period: the ZOH step
            if whole.any():
                cx, cf, cv, cg = self._whole
                go, f = rows[whole], net[whole]
                v0 = v[go]
                x[go] += cx * v0 + cf * f
                v[go] = cv * v0 + cg * f
            if not whole.all():
                part = rows[~whole]
                x[part], v[part] = held_segment(m, b, x[part], v[part], net[~whole],
                                                duration[~whole])

        def rest(rows):
            v[rows] = 0.0

        friction_period(m, b, fc, h, v, applied, None, slide=slide, rest=rest)

    def advance(self, forces: np.ndarray, drive: np.ndarray, active: np.ndarray):
        n = forces.shape[0]
        xp, vs = self.begin_block(n)
        with np.errstate(over="ignore", invalid="ignore"):
            for j in range(n):
                xp[j + 1] = self._x
                vs[j] = self._v
                self._period(drive[j] - forces[j])
        return self.end_block(xp, vs)
