"""What changes across a device's workspace: the wall a multi-DOF device can render, point by point.

A point is a contact configuration q and a wall normal n (the wall through the end effector
there). At each point the device is, to first order along n, a mass m_eff(q, n) and a damper
b_eff(q, n) (:func:`hapticsim.plants.device.effective_dynamics`), so the 1-DOF analysis gives the
point's largest stable stiffness (:func:`hapticsim.analysis.stability_map.trace_boundary`) and its
ITAE-optimal gains among the walls stiff enough to hold the user's force within ``max_penetration``
(k >= F_h / max_penetration: the certified global search on the exact model of that
linearisation, the floor as the box's lower bound), with the stiffness gain margin G
(``gain_margin``, :data:`hapticsim.tuning.objective.DEFAULT_GAIN_MARGIN` by default): the loop
stays stable there while k grows by G. Without the floor a device with little
damping has a pure damper as its ITAE optimum, which lets the arm drift far out of the
linearisation. Each point's
optimum is then simulated on MuJoCo with the device itself, for its regime and its ITAE there.

The **robust gains** for the whole workspace minimise the worst ITAE over the points among the
pairs exactly stable at every point (with the gain margin): a log-spaced grid over the box, then
Nelder-Mead from its best pair, on the points' exact linearised models; they are checked on MuJoCo
at every point too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from hapticsim.analysis.metrics import compute_metrics
from hapticsim.analysis.regime import classify
from hapticsim.analysis.stability import stable
from hapticsim.analysis.stability_map import trace_boundary
from hapticsim.engines import simulate
from hapticsim.loop.params import ParameterError, Params
from hapticsim.plants.device import at_contact, effective_dynamics, linearised, load_device
from hapticsim.tuning.bounds import wide_bounds
from hapticsim.tuning.constraints import Constraints
from hapticsim.tuning.objective import DEFAULT_GAIN_MARGIN, Objective, check_gain_margin
from hapticsim.tuning.result import as_bounds
from hapticsim.tuning.tuner import run_method

__all__ = ["WorkspacePoint", "WorkspaceStudy", "study_workspace"]


@dataclass(frozen=True)
class WorkspacePoint:
    """One contact configuration and wall normal, and what the analysis and MuJoCo give there.

    Attributes: ``qpos`` (joint positions), ``normal``, ``effective_mass`` (kg),
    ``effective_damping`` (N s/m), ``max_stable_stiffness`` (N/m, linearised root test) and the
    damping where it is (N s/m), ``itae_gains`` (k N/m, c N s/m) and ``itae`` (linearised),
    ``mujoco_itae`` and ``mujoco_regime`` of those gains on the device.
    """

    qpos: tuple
    normal: tuple
    effective_mass: float
    effective_damping: float
    max_stable_stiffness: float
    damping_at_max: float
    itae_gains: tuple
    itae: float
    mujoco_itae: float
    mujoco_regime: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class WorkspaceStudy:
    """Every point, and the robust pair for all of them (``robust_gains``, its worst linearised
    ITAE ``robust_itae``, and per point its MuJoCo ITAE and regime)."""

    model: str
    points: tuple
    robust_gains: tuple
    robust_itae: float
    robust_mujoco: tuple
    gain_margin: float = DEFAULT_GAIN_MARGIN

    def to_dict(self) -> dict:
        return {"model": self.model, "points": [p.to_dict() for p in self.points],
                "gain_margin": self.gain_margin,
                "robust_gains": list(self.robust_gains), "robust_itae": self.robust_itae,
                "robust_mujoco": [dict(zip(("itae", "regime"), r)) for r in self.robust_mujoco]}


def _worst_itae(params_list, duration, gains, margin=1.0):
    """Worst ITAE over the points' linearised loops (+inf where a loop is not stable, or not
    at ``margin`` times the stiffness)."""
    gains = np.atleast_2d(gains)
    worst = np.zeros(gains.shape[0])
    for p in params_list:
        ok = stable(p, gains[:, 0], gains[:, 1]) & stable(p, margin * gains[:, 0], gains[:, 1])
        itae = np.full(gains.shape[0], np.inf)
        if ok.any():
            tr = simulate(p, gains[ok], engine="discrete", duration=duration)
            itae[ok] = compute_metrics(tr).itae
        worst = np.maximum(worst, itae)
    return worst


def study_workspace(model, params: Params, points, *, duration: float = 0.3, grid: int = 40,
                    max_penetration: float = 0.005, progress=None,
                    gain_margin: float = DEFAULT_GAIN_MARGIN) -> WorkspaceStudy:
    """Analyse ``points`` = [(qpos, normal), ...] of the device ``model`` (see the module
    docstring).

    Raises
    ------
    ParameterError
        Without points, for a bad point, or when no pair is stable at every point.
    """


    if not points:
        raise ParameterError("a workspace study needs at least one (configuration, normal) point")
    if not (np.isfinite(max_penetration) and max_penetration > 0):
        raise ParameterError(f"max_penetration must be > 0 m, got {max_penetration!r}")
    g = check_gain_margin(gain_margin)
    floor = abs(params.force) / max_penetration
    cons = Constraints(min_stiffness=floor)
    device = load_device(model, params)
    out, loops, boxes = [], [], []
    for i, (q, n) in enumerate(points):
        dev = at_contact(device, q, n)
        lp = linearised(params, dev)
        m_eff, b_eff, _ = effective_dynamics(dev)
        b = trace_boundary(lp)
        obj = Objective(lp, engine="discrete", duration=duration, constraints=cons,
                        gain_margin=g)
        wide = wide_bounds(obj)
        if floor >= min(wide.upper[0], b.max_stable_stiffness / g):
            raise ParameterError(f"at point {i + 1} no stable wall with a gain margin of {g:g} "
                                 f"holds F_h within {max_penetration:g} m (needs k >= "
                                 f"{floor:.4g} N/m, the largest stable is "
                                 f"{b.max_stable_stiffness:.4g} N/m, 1/{g:g} of it "
                                 f"{b.max_stable_stiffness / g:.4g} N/m)")

        box = as_bounds([(floor, wide.upper[0]), (wide.lower[1], wide.upper[1])])
        res = run_method("global", obj, box)
        k, c = (float(v) for v in res.x)
        tr = simulate(params, [(k, c)], engine="mujoco", duration=duration, model=dev)
        out.append(WorkspacePoint(
            qpos=tuple(float(v) for v in dev.q0), normal=tuple(float(v) for v in dev.wall_normal),
            effective_mass=m_eff, effective_damping=b_eff,
            max_stable_stiffness=b.max_stable_stiffness, damping_at_max=b.damping_at_max,
            itae_gains=(k, c), itae=float(res.fun),
            mujoco_itae=float(compute_metrics(tr).itae[0]),
            mujoco_regime=str(classify(tr).label[0])))
        loops.append(lp)
        boxes.append(box)
        if progress is not None:
            progress(i + 1, len(points))
    # The robust pair: pairs stable at every point; the box the smallest of the points' boxes.
    k_hi = min(bx.upper[0] for bx in boxes)
    c_hi = min(bx.upper[1] for bx in boxes)
    kk, cc = np.meshgrid(np.geomspace(floor, k_hi, grid), np.geomspace(c_hi * 1e-4, c_hi, grid))
    cand = np.column_stack([kk.ravel(), cc.ravel()])
    worst = _worst_itae(loops, duration, cand, g)
    if not np.isfinite(worst).any():
        raise ParameterError(f"no pair of the grid is stable at every workspace point with a "
                             f"gain margin of {g:g}")
    best = cand[int(np.argmin(worst))]
    def worst_of(z):
        gz = np.exp(z)
        return float(_worst_itae(loops, duration, gz, g)[0]) if gz[0] >= floor else np.inf

    res = minimize(worst_of, np.log(best), method="Nelder-Mead",
                   options={"xatol": 1e-6, "fatol": 0.0, "maxfev": 300})
    gains = np.exp(res.x) if res.fun <= worst.min() else best
    robust_itae = float(_worst_itae(loops, duration, gains, g)[0])
    checks = []
    for q, n in points:
        dev = at_contact(device, q, n)
        tr = simulate(params, [tuple(gains)], engine="mujoco", duration=duration, model=dev)
        checks.append((float(compute_metrics(tr).itae[0]), str(classify(tr).label[0])))
    return WorkspaceStudy(model=str(model), points=tuple(out),
                          robust_gains=(float(gains[0]), float(gains[1])),
                          robust_itae=robust_itae, robust_mujoco=tuple(checks), gain_margin=g)
