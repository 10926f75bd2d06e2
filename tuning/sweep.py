"""Sweeps over delays, periods, uncertainty and the device's effects (velocity cut-off,
amplifier bandwidth, transmission stiffness): the largest stable stiffness and the tuned gains of
every cell.

Each cell is a parameter set. For each: the exact boundary's largest stable stiffness and the
damping where it occurs (:func:`hapticsim.analysis.stability_map.trace_boundary`), what eq. (5)
predicts at that damping, and the m-PSO gains minimising the objective (and, on request, the worst
case over Delta), every population evaluated through the given evaluator (the improved m-PSO of
:mod:`hapticsim.tuning.tuner`, in the cell's own ``wide`` box unless one is given).

Beside them, the device's Z-width as a wall designer reads it: the stiffest wall stable for every
Delta in [-1, 1] (:func:`hapticsim.tuning.stiffest.stiffest_wall`, root test at the 41 Delta
values of :data:`hapticsim.analysis.stability.CHECK_DELTAS`), and, on request, the stiffest that is
also passive for every Delta (the exact test with delay, :mod:`hapticsim.analysis.passivity`).
Those are boundaries; the wall the cell recommends (``recommended_stiffness``,
``recommended_damping``) is the stiffest stable for every Delta with the stiffness gain margin G
(``gain_margin``, :data:`hapticsim.tuning.objective.DEFAULT_GAIN_MARGIN` by default): the loop
stays stable while its k grows by G, so it is 1/G of the robust Z-width at its damping.

The device effects (docs/loop.md, "Device effects") enter the boundary and the stiffest walls
through the root test of the whole linear loop (:mod:`hapticsim.plants.loop_model`); eq. (5) is
the rigid, ideal device's condition and does not see them.

With Coulomb friction the boundary, eq. (5) and the stiffest walls are of the linear part (the
root test does not see friction); the tuned pair's regime on the engine (``itae_regime``) is then
its verdict.
"""

from __future__ import annotations

import itertools

import numpy as np
from hapticsim.tuning.bounds import named_bounds, wide_bounds
from hapticsim.tuning.constraints import Constraints
from hapticsim.tuning.objective import (
    DEFAULT_GAIN_MARGIN,
    Objective,
    check_gain_margin,
    stable_over_delta,
)
from hapticsim.tuning.stiffest import stiffest_wall
from hapticsim.tuning.tuner import run_method

from hapticsim import ParameterError, Params, simulate, stability
from hapticsim.analysis.passivity import applies as passivity_applies
from hapticsim.analysis.regime import classify
from hapticsim.analysis.stability_map import analytic_boundaries, trace_boundary

__all__ = ["cells", "sweep_cell", "stiffest_robust", "COLUMNS", "HARDWARE_AXES"]

#: The device effects a sweep may vary beside td, T and Delta (Params fields: the velocity
#: filter's cut-off f_v, Hz; the amplifier's bandwidth f_a, Hz; the transmission's stiffness k_t,
#: N/m). A row holds the cell's value, None where its device lacks the effect.
HARDWARE_AXES = ("velocity_cutoff", "amplifier_bandwidth", "transmission_stiffness")

COLUMNS = ("delay", "period", "uncertainty", *HARDWARE_AXES, "max_stable_stiffness",
           "damping_at_max", "condition5_stiffness", "itae_stiffness", "itae_damping", "itae",
           "itae_stable",
           "robust_stiffness", "robust_damping", "robust_objective", "robust_stable_all_delta",
           "robust_max_stiffness", "robust_max_damping", "passive_max_stiffness",
           "passive_max_damping", "itae_regime", "gain_margin", "recommended_stiffness",
           "recommended_damping")


def cells(base: Params, delays, periods, deltas, *, velocity_cutoffs=None,
          amplifier_bandwidths=None, transmission_stiffnesses=None) -> list[Params]:
    """Every combination of the values as a Params (each validated: td a whole number of T, a
    cut-off below the Nyquist frequency of its T, ...).

    Parameters
    ----------
    base : Params
        Everything not swept: the velocity filter's kind, the motor mass and dampings.
    delays, periods, deltas : sequence of float
        td (s), T (s) and Delta.
    velocity_cutoffs, amplifier_bandwidths, transmission_stiffnesses : sequence of float, optional
        f_v (Hz), f_a (Hz) and k_t (N/m); None keeps ``base``'s value. A cut-off needs
        ``base.velocity_filter`` set and a stiffness ``base.motor_mass``.
    """
    if velocity_cutoffs is not None and not base.has_velocity_filter:
        raise ParameterError("velocity_cutoffs sweeps the cut-off of a velocity filter: set "
                             "velocity_filter (first-order or butterworth2)")
    if transmission_stiffnesses is not None and base.motor_mass is None:
        raise ParameterError("transmission_stiffnesses sweeps a flexible transmission: set "
                             "motor_mass (kg)")
    swept = (velocity_cutoffs, amplifier_bandwidths, transmission_stiffnesses)
    hardware = [[getattr(base, name)] if values is None else list(values)
                for name, values in zip(HARDWARE_AXES, swept)]
    return [base.with_(delay=td, period=T, uncertainty=dl, velocity_cutoff=fc,
                       amplifier_bandwidth=fa, transmission_stiffness=kt)
            for td, T, dl, fc, fa, kt in itertools.product(delays, periods, deltas, *hardware)]


def sweep_cell(params: Params, *, engine: str = "discrete", metric: str = "itae",
               duration: float = 0.3, population: int = 20, iterations: int = 20,
               robust: bool = False, seed: int = 0, evaluator=None, bounds=None,
               passive: bool = False, model=None,
               gain_margin: float = DEFAULT_GAIN_MARGIN) -> dict:
    """One row of the sweep (keys :data:`COLUMNS`; robust tuning entries None unless
    ``robust``, passive Z-width entries None unless ``passive`` and the passivity test applies).
    With ``model`` (a device MJCF), ``params`` is its linearisation and the tuning's rollouts
    simulate the device. The recommended wall keeps the stiffness gain margin ``gain_margin``
    (>= 1; 1: the robust Z-width itself)."""
    gain_margin = check_gain_margin(gain_margin)
    options = {"model": model} if model else {}
    b = trace_boundary(params.linear_part(), points=80)
    k5 = float(analytic_boundaries(params, [b.damping_at_max])["condition5"][0])
    row = {"delay": params.delay, "period": params.period, "uncertainty": params.uncertainty,
           **{name: getattr(params, name) for name in HARDWARE_AXES},
           "max_stable_stiffness": b.max_stable_stiffness, "damping_at_max": b.damping_at_max,
           "condition5_stiffness": k5}
    obj = Objective(params, engine=engine, metric=metric, duration=duration,
                    engine_options=options)
    box = bounds or named_bounds("wide", obj)
    res = run_method("mpso", obj, box, rng=np.random.default_rng([seed, 2]),
                     population=population, iterations={"mpso": iterations},
                     evaluator=evaluator)
    row.update(itae_stiffness=float(res.x[0]), itae_damping=float(res.x[1]), itae=res.fun,
               itae_stable=bool(stability(params, stiffness=res.x[0],
                                          damping=res.x[1]).exact_stable))
    # The tuned pair's regime on the engine: with friction this, not itae_stable (the root
    # test of the linear part), is the verdict.
    traj = simulate(params, res.x[None, :], duration=duration, engine=engine, **options)
    row["itae_regime"] = str(classify(traj).label[0])
    row.update(robust_stiffness=None, robust_damping=None, robust_objective=None,
               robust_stable_all_delta=None)
    if robust:
        robj = Objective(params, engine=engine, metric=metric, duration=duration, robust="worst",
                         engine_options=options)
        rr = run_method("mpso", robj, bounds or named_bounds("wide", robj),
                        rng=np.random.default_rng([seed, 5]), population=population,
                        iterations={"mpso": iterations}, evaluator=evaluator)
        row.update(robust_stiffness=float(rr.x[0]), robust_damping=float(rr.x[1]),
                   robust_objective=rr.fun,
                   robust_stable_all_delta=bool(stable_over_delta(params, rr.x[None, :])[0]))
    row.update(zip(("robust_max_stiffness", "robust_max_damping"), stiffest_robust(params)))
    row["gain_margin"] = gain_margin
    row.update(zip(("recommended_stiffness", "recommended_damping"),
                   stiffest_robust(params, gain_margin=gain_margin)))
    # The passivity test does not describe a loop with an amplifier lag, a flexible
    # transmission or the measured velocity (hapticsim.analysis.passivity.applies): no passive
    # Z-width there, rather than 0.
    row.update(zip(("passive_max_stiffness", "passive_max_damping"),
                   stiffest_robust(params, passive=True)
                   if passive and passivity_applies(params.linear_part()) else (None, None)))
    return row


def stiffest_robust(params: Params, *, passive: bool = False, gain_margin: float = 1.0) -> tuple:
    """(k, c) of the stiffest wall stable (and, with ``passive``, passive) for every Delta in
    [-1, 1], N/m and N s/m; (0, None) when there is none. ``gain_margin`` G keeps G k stable too
    (1, the default: the robust Z-width, a boundary)."""
    walls = Objective(params.linear_part(), engine="discrete", metric="stiffness", robust="worst",
                      constraints=Constraints(passive=passive), gain_margin=gain_margin)
    res = stiffest_wall(walls, wide_bounds(walls))
    return (float(res.x[0]), float(res.x[1])) if res.success else (0.0, None)
