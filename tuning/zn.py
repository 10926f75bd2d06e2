"""Ziegler-Nichols tuning by the ultimate-gain experiment, run on a simulation engine.

With the stiffness k at zero, the coupling is a pure damper u = c v acting on the velocity loop
(C(s) = c + k/s is a PI controller on velocity). The damping c is raised until the loop
oscillates without growing or decaying: that c is the ultimate gain K_u and the oscillation's
period the ultimate period T_u. The classic PI rule then gives

    K_p = 0.45 K_u,  T_i = T_u / 1.2,  so  c = K_p  and  k = K_p / T_i = 0.54 K_u / T_u.

The oscillation is measured on the simulated force: the sample-to-sample change of F_f removes
its steady value, and the ratio of its amplitude late in the run to that midway gives the growth
per sample; K_u is bracketed by batched bisection on that growth.
"""

from __future__ import annotations

import numpy as np
from hapticsim.tuning.result import OptimizeResult

from hapticsim import Params, simulate
from hapticsim.analysis.metrics import oscillation_growth

__all__ = ["ultimate_gain", "ziegler_nichols", "growth_per_sample"]


def growth_per_sample(params: Params, dampings, *, engine: str = "mujoco",
                      samples: int = 2000) -> tuple[np.ndarray, object]:
    """Growth factor per sample of the k = 0 loop's oscillation for each damping in the batch
    (see :func:`hapticsim.analysis.metrics.oscillation_growth`), and the trajectory."""
    c = np.atleast_1d(np.asarray(dampings, dtype=float))
    traj = simulate(params, np.column_stack([np.zeros_like(c), c]), engine=engine,
                    duration=samples * params.period)
    return oscillation_growth(traj), traj


def _period(force: np.ndarray, T: float) -> float:
    """Oscillation period of a force trace from its mean-crossing times (linear interpolation)."""
    y = np.diff(force)
    y = y[y.size // 2:] - y[y.size // 2:].mean()
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    if up.size < 2:
        return float("inf")
    t = (up + y[up] / (y[up] - y[up + 1])) * T
    return float(np.mean(np.diff(t)))


def ultimate_gain(params: Params, *, engine: str = "mujoco", samples: int = 2000,
                  rtol: float = 1e-4, points: int = 8, c_max: float = 1e4
                  ) -> tuple[float, float, int, int]:
    """(K_u in N s/m, T_u in s, rollouts used, bisection rounds) of the k = 0 loop.

    Raises
    ------
    ValueError
        If no damping up to ``c_max`` makes the loop oscillate (no ultimate gain: e.g. no delay).
    """
    # The k = 0 loop of the user's controller: its other nonlinear elements would stop the
    # growth that marks the ultimate gain.
    params = params.linear_part(keep=("passivity control",))
    rollouts, rounds = 0, 0
    lo, hi = 0.0, 1.0
    while True:  # bracket: double until the loop grows
        g, _ = growth_per_sample(params, [hi], engine=engine, samples=samples)
        rollouts += 1
        if g[0] > 1.0:
            break
        lo, hi = hi, 2 * hi
        if hi > c_max:
            raise ValueError(f"no ultimate gain up to c = {c_max:g} N s/m: the k = 0 loop never "
                             f"oscillates (delay {params.delay} s)")
    while hi - lo > rtol * hi:
        c = np.linspace(lo, hi, points + 2)[1:-1]
        g, _ = growth_per_sample(params, c, engine=engine, samples=samples)
        rollouts += c.size
        rounds += 1
        grows = g > 1.0
        first = int(np.argmax(grows)) if grows.any() else c.size
        lo = c[first - 1] if first > 0 else lo
        hi = c[first] if first < c.size else hi
    k_u = 0.5 * (lo + hi)
    _, traj = growth_per_sample(params, [k_u], engine=engine, samples=samples)
    rollouts += 1
    return k_u, _period(traj.force[0], params.period), rollouts, rounds


def ziegler_nichols(params: Params, *, engine: str = "mujoco", objective=None,
                    samples: int = 2000) -> OptimizeResult:
    """Classic ZN PI gains (k, c) from the ultimate-gain experiment on ``engine``.

    ``objective`` (a batch objective), when given, scores the resulting gains.
    """
    k_u, t_u, rollouts, rounds = ultimate_gain(params, engine=engine, samples=samples)
    c = 0.45 * k_u
    k = c / (t_u / 1.2)
    x = np.array([k, c])
    fun = float(objective(x[None, :])[0]) if objective is not None else float("nan")
    return OptimizeResult(
        x=x, fun=fun, nfev=rollouts + (objective is not None), nit=rounds, success=True,
        message=f"K_u = {k_u:.6g} N s/m, T_u = {t_u:.6g} s", history=[], method="zn",
        extra={"ultimate_gain": k_u, "ultimate_period": t_u},
    )
