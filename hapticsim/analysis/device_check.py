"""Where a device's MuJoCo rollouts part from its linearisation, and why.

The root test, the analytic conditions and the ``discrete`` and ``tf`` engines see a device model
through its linearisation along the wall normal at the contact configuration
(:func:`hapticsim.plants.device.linearised`). The MuJoCo rollouts simulate the device itself, and
three things can make them part from that prediction; :func:`explain` names those that held in a
run:

- **the motors saturate**: the wall asks the motors for more than their torque limits
  (``ctrlrange`` / ``forcerange``), so the force that reaches the end effector is not the
  coupling's and a linearly unstable wall can be held in a bounded oscillation
  (the run's ``motor_load`` above 1);
- **the arm leaves its linearisation**: the end effector moved far enough for its effective
  mass along the normal to change, by more than :data:`MASS_CHANGE` of its value at contact, at
  some sample of the run;
- **near the boundary**: the linearisation's spectral radius lies within :data:`NEAR` of 1, so
  its modes decay or grow so slowly that the horizon cannot tell (the run is undecided, or the
  slightest change of the plant moves it across).
"""

from __future__ import annotations

import numpy as np

from hapticsim.analysis.regime import STABLE

__all__ = ["MASS_CHANGE", "NEAR", "mass_range", "explain", "verdict_of", "summary"]

#: Relative change of the effective mass along a run beyond which the arm counts as having left
#: its linearisation.
MASS_CHANGE = 0.1
#: Distance of the spectral radius from 1 within which a wall counts as near the boundary.
NEAR = 0.01
#: Most configurations of a run at which the effective mass is evaluated.
_POINTS = 300


def verdict_of(label: str) -> str:
    """A regime as a stability verdict: ``stable`` (comes to rest), ``unstable`` (diverges or
    keeps oscillating: a linear loop's mode that neither grows nor decays is not stable), or
    ``undecided``."""
    if label in STABLE:
        return "stable"
    return "undecided" if label == "undecided" else "unstable"


def mass_range(device, qpos: np.ndarray) -> tuple[float, float]:
    """(min, max) of the effective mass along the normal, 1 / (j M^-1 j^T), over the
    configurations ``qpos`` (N, nq) of a run (at most :data:`_POINTS` of them, evenly spaced),
    relative to its value at contact."""
    import mujoco

    model = device.model
    data = mujoco.MjData(model)
    m = np.zeros((model.nv, model.nv))
    jacp = np.zeros((3, model.nv))

    def inverse_mass(q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_crb(model, data)
        mujoco.mj_fullM(model, data, m)
        mujoco.mj_jacSite(model, data, jacp, None, device.site)
        j = device.wall_normal @ jacp
        return float(j @ np.linalg.solve(m, j))

    ref = inverse_mass(device.q0)
    step = max(1, int(np.ceil(len(qpos) / _POINTS)))
    inv = np.array([inverse_mass(q) for q in qpos[::step]])
    with np.errstate(divide="ignore"):
        rel = np.where(inv > 0, ref / inv, np.inf)    # a singular configuration: unbounded
    return float(rel.min()), float(rel.max())


def explain(*, root_stable: bool, rho: float, label: str, motor_load: float,
            masses: tuple[float, float]) -> dict:
    """Whether a run's regime agrees with the linearisation's root test, and what of this
    module's causes held in it.

    Returns
    -------
    dict
        ``agree`` (True, False, or None when the run is undecided), ``rollout`` (its verdict),
        ``root_test`` (``stable`` or ``unstable``), ``causes`` (names), ``why`` (in words),
        ``motor_load``, ``mass_range``, ``spectral_radius``.
    """
    verdict = verdict_of(label)
    root = "stable" if root_stable else "unstable"
    agree = None if verdict == "undecided" else verdict == root
    causes, words = [], []
    if motor_load > 1.0:
        causes.append("saturation")
        words.append(f"the motors saturate (asked for up to {motor_load:.3g} x their limit)")
    lo, hi = masses
    if lo < 1.0 - MASS_CHANGE or hi > 1.0 + MASS_CHANGE:
        causes.append("nonlinear arm")
        words.append(f"the arm leaves its linearisation (m_eff {lo:.3g} .. {hi:.3g} x its "
                     "value at contact)")
    if abs(rho - 1.0) < NEAR:
        causes.append("near boundary")
        words.append(f"near the boundary (spectral radius {rho:.4f})")
    return {"agree": agree, "rollout": verdict, "root_test": root, "causes": causes,
            "why": "; ".join(words) if words else ("" if agree else "no cause found"),
            "motor_load": float(motor_load), "mass_range": [lo, hi],
            "spectral_radius": float(rho)}


def summary(rows: list) -> dict:
    """Counts over rows of :func:`explain`: ``agree``, ``disagree``, ``undecided``, ``total``,
    and per cause the disagreeing or undecided rows it holds in (``unexplained``: none)."""
    parted = [r for r in rows if r["agree"] is not True]
    causes = {}
    for r in parted:
        for c in r["causes"] or ["unexplained"]:
            causes[c] = causes.get(c, 0) + 1
    return {"agree": sum(r["agree"] is True for r in rows),
            "disagree": sum(r["agree"] is False for r in rows),
            "undecided": sum(r["agree"] is None for r in rows), "total": len(rows),
            "causes": causes}
