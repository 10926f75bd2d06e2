"""The velocity filter's cut-off under encoder quantisation: the stiffest wall on rollouts.

An encoder of step q reads positions q round(x / q); the backward difference
v_k = (y_k - y_{k-1}) / T of those readings jumps in steps of q / T, which the damper c turns
into force steps of c q / T, and the held position alone jumps by k q each time the device
crosses a level (with no friction the device hunts between two levels at rest: a steady force
k n q != F_h cannot hold it still). A low-pass on v_k takes the noise out and puts phase lag in:
the root test's Z-width falls as the cut-off f_v falls (docs/hardware.md). Chawda, Celik and
O'Malley (2014) report an ideal cut-off between the two; this study looks for it on rollouts.

The verdict on a wall (k, c), a **held** wall, is read off one rollout of the user's step F_h:

- it **settles**: :func:`hapticsim.analysis.regime.classify` says ``settles`` (|e| within 2 % of
  F_h over the last quarter of the horizon, the force's peak to peak there within it too, and no
  growing oscillation);
- its **ripple** is within the bound: :func:`hapticsim.analysis.metrics.ripple`, the
  peak-to-peak of the held force F_f over the last quarter of the horizon, is at most
  ``ripple`` |F_h| (default 2 %, the same as the regime's band, where the two coincide; a
  smaller ``ripple`` tightens it).

For each (q, filter, f_v), and for the unfiltered loop, the largest held stiffness on each
damping of a small grid (fractions of the rigid unquantised loop's best damping, the root test's
``damping_at_max``) is found by a geometric scan up to 1.25 times the filtered linear loop's
boundary k*(c) at that c and bisection (:func:`top`); the best over the grid is the curve's
point. Both rollout-decided verdicts it rests on, the best wall held and the next stiffness up
(the bisection's upper bracket) not held, are run again on the exact engine
(``engine="discrete"``) over the same horizon (the engines agree or not) and over ``long``
horizons (the held wall still holds, or not: a flagged disagreement; the failing wall may hold
there, which says it failed by settling more slowly than the horizon shows: "held" means held
within the horizon).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hapticsim.analysis.metrics import ripple as ripple_of
from hapticsim.analysis.regime import classify
from hapticsim.analysis.stability_map import (boundary_stiffness, feasible_bracket,
                                              trace_boundary)
from hapticsim.engines import simulate
from hapticsim.loop.params import ParameterError, Params

__all__ = ["QUANTIZATIONS", "FILTERS", "DELAY", "DURATION", "LONG", "RIPPLE", "SCAN_TOP",
           "Verdicts", "held", "scenario", "top", "CutoffPoint", "CutoffCurve", "CutoffStudy",
           "cutoff_grid", "damping_grid", "study_point", "run_study"]

#: Encoder steps q, m: ~1e-5 m is typical of a Phantom-class encoder at the handle; 1e-4 m a
#: coarse one.
QUANTIZATIONS = (1e-5, 1e-4)
#: The filters studied (the unfiltered loop is the reference beside them).
FILTERS = ("first-order", "butterworth2")
#: The loop delay, s: one sample of transport delay (td = 0 is the paper's idealised case 1;
#: its case 2, td = 10 ms, leaves a Z-width of ~70 N/m, where k q is too small to matter).
DELAY = 0.001
#: The rollout horizon, s, and the exact engine's confirmation horizon, in multiples of it.
DURATION = 1.0
LONG = 4.0
#: The ripple bound, a fraction of |F_h|.
RIPPLE = 0.02
#: The scan's top: this many times the filtered linear loop's boundary k*(c).
SCAN_TOP = 1.25


def scenario(quantization: float, *, delay: float = DELAY, velocity_filter: str = "none",
             cutoff: float | None = None) -> Params:
    """The Table 1 device (m = 0.01 kg, b = 0.022 N s/m, T = 1 ms) at Delta = 0 (the device as
    identified: the study isolates the sensor) with the encoder step ``quantization`` (m), the
    delay ``delay`` (s) and the velocity filter."""
    return Params(delay=delay, uncertainty=0.0, quantization=quantization,
                  velocity_filter=velocity_filter, velocity_cutoff=cutoff)


@dataclass(frozen=True)
class Verdicts:
    """The verdict on each of B runs: ``held`` (settles and ripple within the bound), the regime
    label and the ripple (N; inf for a run that left the divergence bounds)."""

    held: np.ndarray
    regime: np.ndarray
    ripple: np.ndarray


def held(traj, *, ripple: float = RIPPLE) -> Verdicts:
    """The study's verdict on every run of ``traj`` (module docstring): it settles and its
    force ripple is at most ``ripple`` |F_h|."""
    label = classify(traj).label
    rp = ripple_of(traj)
    ok = (label == "settles") & (rp <= ripple * abs(traj.params.force))
    return Verdicts(held=np.asarray(ok, dtype=bool), regime=np.asarray(label, dtype=object),
                    ripple=np.asarray(rp, dtype=float))


def top(feasible, damping, k_low, k_high, *, rtol: float = 0.02, scan: int = 12):
    """The largest feasible stiffness at each damping and the next one up that is not, with
    the study's scan and precision: :func:`hapticsim.analysis.stability_map.feasible_bracket`."""
    return feasible_bracket(feasible, damping, k_low, k_high, rtol=rtol, scan=scan)


@dataclass(frozen=True)
class CutoffPoint:
    """One (q, filter, f_v): the stiffest held wall on the damping grid, and its checks.

    Attributes
    ----------
    quantization : float
        q, m.
    velocity_filter : str
        ``none`` for the unfiltered loop, else the filter.
    cutoff : float or None
        f_v, Hz (None unfiltered).
    damping : tuple of float
        The damping grid, N s/m.
    stiffness_by_damping : tuple of float
        The largest held stiffness at each damping, N/m (NaN where none; where the root test
        admits no stiffness at that c the damping is not scanned).
    stiffness : float
        The largest over the grid, N/m (0 where none is held); ``best_damping`` its c (NaN).
    failing : float or None
        The next stiffness up at that c, not held (the bisection's upper bracket), N/m; None
        where the scan's top was held (``top_of_scan``) or none was.
    linear_stiffness : float
        The filtered loop's largest stable stiffness without quantisation (root test, over all
        c), N/m.
    ripple, regime : float or None, str or None
        The best wall's ripple (N) and regime on the rollout engine.
    exact : dict
        The exact engine's verdicts: ``same`` over the rollout's horizon, ``long`` over
        ``long`` of them; in each ``held`` {regime, ripple, held} of the best wall and
        ``failing`` the same of the failing one (None where there is none). Empty where no wall
        is held.
    engines_agree : bool
        Over the same horizon the exact engine gives both verdicts the rollout gave: the best
        wall held, the failing one not.
    confirmed : bool
        The exact engine holds the best wall over the long horizon too (no slow growth, no
        ripple that builds up).
    failing_holds_long : bool or None
        The failing wall holds over the long horizon: it failed only because it settles more
        slowly than the rollout's horizon shows (the verdict "held" includes "within the
        horizon"); None where there is no failing wall.
    rollouts : int
        Rollouts of the search (the exact engine's not counted).
    """

    quantization: float
    velocity_filter: str
    cutoff: float | None
    damping: tuple
    stiffness_by_damping: tuple
    stiffness: float
    best_damping: float
    failing: float | None
    top_of_scan: bool
    linear_stiffness: float
    ripple: float | None
    regime: str | None
    exact: dict
    engines_agree: bool
    confirmed: bool
    failing_holds_long: bool | None
    rollouts: int

    def to_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


@dataclass(frozen=True)
class CutoffCurve:
    """One (q, filter) over the cut-off grid, with the unfiltered loop's point beside it.

    ``best_cutoff`` maximises the held stiffness (the lowest such cut-off where several tie
    within the search's precision); ``interior`` is True when it is neither end of the grid and
    its stiffness exceeds both ends' and the unfiltered loop's by more than that precision.
    """

    quantization: float
    velocity_filter: str
    points: tuple
    unfiltered: CutoffPoint
    adaptive: CutoffPoint | None
    best_cutoff: float | None
    best_stiffness: float
    interior: bool

    def to_dict(self) -> dict:
        return {"quantization": self.quantization, "velocity_filter": self.velocity_filter,
                "points": [p.to_dict() for p in self.points],
                "unfiltered": self.unfiltered.to_dict(),
                "adaptive": None if self.adaptive is None else self.adaptive.to_dict(),
                "best_cutoff": self.best_cutoff,
                "best_stiffness": self.best_stiffness, "interior": self.interior}


@dataclass(frozen=True)
class CutoffStudy:
    """The study: every curve and the settings it ran with (SI units)."""

    delay: float
    duration: float
    long_duration: float
    ripple_bound: float
    rtol: float
    engine: str
    rigid_max_stiffness: float
    rigid_best_damping: float
    curves: tuple

    @property
    def disagreements(self) -> list:
        """The points where the exact engine differs from the rollout over the same horizon, or
        does not hold the best wall over the long one (each point once)."""
        pts = []
        for cv in self.curves:
            pts += [p for p in (cv.unfiltered, cv.adaptive, *cv.points) if p is not None
                    and not (p.engines_agree and p.confirmed)
                    and all(p is not x for x in pts)]
        return pts

    def to_dict(self) -> dict:
        return {"delay": self.delay, "duration": self.duration,
                "long_duration": self.long_duration, "ripple_bound": self.ripple_bound,
                "rtol": self.rtol, "engine": self.engine,
                "rigid_max_stiffness": self.rigid_max_stiffness,
                "rigid_best_damping": self.rigid_best_damping,
                "curves": [c.to_dict() for c in self.curves],
                "disagreements": len(self.disagreements)}


def cutoff_grid(points: int, *, low: float = 10.0, high: float = 400.0) -> np.ndarray:
    """``points`` cut-offs, Hz, geometric from ``low`` to ``high`` (below the 500 Hz Nyquist
    frequency of T = 1 ms)."""
    return np.geomspace(low, high, points)


def damping_grid(best_damping: float, points: int) -> np.ndarray:
    """``points`` dampings, N s/m, geometric from 1/32 of ``best_damping`` (the rigid loop's
    best, where quantisation noise allows little damping) up to it."""
    return np.geomspace(best_damping / 32.0, best_damping, points)


def _verdict_row(v: Verdicts, i: int) -> dict:
    r = float(v.ripple[i])
    return {"regime": str(v.regime[i]), "ripple": r if np.isfinite(r) else None,
            "held": bool(v.held[i])}


def study_point(params: Params, damping, *, engine: str = "mujoco", duration: float = DURATION,
                long: float = LONG, ripple: float = RIPPLE, rtol: float = 0.02,
                scan: int = 12) -> CutoffPoint:
    """The stiffest held wall of ``params`` over the dampings ``damping`` (module docstring),
    confirmed on the exact engine over ``long`` x ``duration``."""
    c = np.asarray(damping, dtype=float)
    lin = params.linear_part()          # no quantisation (and the window's backward difference)
    k_star = boundary_stiffness(lin, c, rtol=1e-3)
    scanned = np.isfinite(k_star)
    k_hi = SCAN_TOP * np.where(scanned, k_star, 1.0)

    def feasible(k, cc):
        k, cc = np.broadcast_arrays(np.asarray(k, float), np.asarray(cc, float))
        tr = simulate(params, np.column_stack([k.ravel(), cc.ravel()]), duration=duration,
                      engine=engine)
        return held(tr, ripple=ripple).held.reshape(k.shape)

    lo = np.full(c.shape, np.nan)
    hi = np.full(c.shape, np.nan)
    calls = 0
    if scanned.any():
        lo[scanned], hi[scanned], calls = top(feasible, c[scanned], 1e-2 * k_hi[scanned],
                                              k_hi[scanned], rtol=rtol, scan=scan)
    found = np.isfinite(lo)
    linear = trace_boundary(lin).max_stable_stiffness
    base = dict(quantization=params.quantization, velocity_filter=params.velocity_filter,
                cutoff=params.velocity_cutoff, damping=tuple(float(v) for v in c),
                stiffness_by_damping=tuple(float(v) for v in lo), linear_stiffness=linear,
                rollouts=calls)
    if not found.any():
        return CutoffPoint(**base, stiffness=0.0, best_damping=float("nan"), failing=None,
                           top_of_scan=False, ripple=None, regime=None, exact={},
                           engines_agree=True, confirmed=True, failing_holds_long=None)
    i = int(np.nanargmax(lo))
    k_best, c_best = float(lo[i]), float(c[i])
    k_fail = float(hi[i]) if np.isfinite(hi[i]) else None
    g = [(k_best, c_best)] + ([(k_fail, c_best)] if k_fail is not None else [])
    mine = held(simulate(params, g[:1], duration=duration, engine=engine), ripple=ripple)
    same = held(simulate(params, g, duration=duration, engine="discrete"), ripple=ripple)
    longer = held(simulate(params, g, duration=long * duration, engine="discrete"),
                  ripple=ripple)
    exact = {"same": {"held": _verdict_row(same, 0),
                      "failing": _verdict_row(same, 1) if k_fail is not None else None},
             "long": {"held": _verdict_row(longer, 0),
                      "failing": _verdict_row(longer, 1) if k_fail is not None else None}}
    engines_agree = bool(same.held[0]) and (k_fail is None or not bool(same.held[1]))
    return CutoffPoint(**base, stiffness=k_best, best_damping=c_best, failing=k_fail,
                       top_of_scan=k_fail is None, ripple=_verdict_row(mine, 0)["ripple"],
                       regime=str(mine.regime[0]), exact=exact, engines_agree=engines_agree,
                       confirmed=bool(longer.held[0]),
                       failing_holds_long=(bool(longer.held[1]) if k_fail is not None
                                           else None))


def _curve(points: list, unfiltered: CutoffPoint, rtol: float,
           adaptive: CutoffPoint | None = None) -> CutoffCurve:
    ks = np.array([p.stiffness for p in points])
    best = float(ks.max())
    # The lowest cut-off within the search's precision of the best.
    j = int(np.flatnonzero(ks >= best * (1.0 - rtol))[0]) if best > 0 else 0
    margin = best * (1.0 - 2.0 * rtol)
    interior = bool(best > 0 and 0 < j < ks.size - 1 and ks[0] < margin and ks[-1] < margin
                    and unfiltered.stiffness < margin)
    p = points[0]
    return CutoffCurve(quantization=p.quantization, velocity_filter=p.velocity_filter,
                       points=tuple(points), unfiltered=unfiltered, adaptive=adaptive,
                       best_cutoff=points[j].cutoff if best > 0 else None,
                       best_stiffness=best, interior=interior)


def run_study(*, quantizations=QUANTIZATIONS, filters=FILTERS, cutoffs=None, dampings: int = 5,
              delay: float = DELAY, engine: str = "mujoco", duration: float = DURATION,
              long: float = LONG, ripple: float = RIPPLE, rtol: float = 0.02, scan: int = 12,
              adaptive: bool = True, progress=None) -> CutoffStudy:
    """The whole study (module docstring): one :class:`CutoffCurve` per (q, filter).

    Parameters
    ----------
    quantizations : sequence of float
        Encoder steps q, m (> 0).
    filters : sequence of str
        Velocity filters (``first-order``, ``butterworth2``).
    cutoffs : array_like, optional
        Cut-offs, Hz (default :func:`cutoff_grid` of 7).
    dampings : int
        Size of the damping grid (:func:`damping_grid`).
    delay, engine, duration, long, ripple, rtol, scan
        The loop delay (s), the rollout engine, its horizon (s), the exact engine's horizon in
        multiples of it, the ripple bound (fraction of F_h), the search's precision and scan.
    adaptive : bool
        Also the adaptive-window estimate's stiffest held wall at each q (beside the unfiltered
        loop's: an estimator without a cut-off).
    progress : callable, optional
        ``progress(text)`` before each curve.
    """
    say = progress or (lambda text: None)
    cut = cutoff_grid(7) if cutoffs is None else np.asarray(cutoffs, dtype=float)
    if not quantizations or any(not q > 0 for q in quantizations):
        raise ParameterError("quantizations must be one or more encoder steps > 0 m")
    if dampings < 1:
        raise ParameterError(f"dampings must be >= 1, got {dampings}")
    if not long >= 1.0:
        raise ParameterError(f"long must be >= 1 (horizons), got {long!r}")
    rigid = trace_boundary(scenario(0.0, delay=delay))
    c = damping_grid(rigid.damping_at_max, dampings)
    opts = dict(engine=engine, duration=duration, long=long, ripple=ripple, rtol=rtol,
                scan=scan)
    curves = []
    for q in quantizations:
        say(f"q = {q:g} m: unfiltered")
        plain = study_point(scenario(q, delay=delay), c, **opts)
        window = None
        if adaptive:
            say(f"q = {q:g} m: adaptive window")
            window = study_point(scenario(q, delay=delay, velocity_filter="adaptive-window"), c,
                                 **opts)
        for f in filters:
            say(f"q = {q:g} m: {f}, {cut.size} cut-offs")
            pts = [study_point(scenario(q, delay=delay, velocity_filter=f, cutoff=float(fc)),
                               c, **opts) for fc in cut]
            curves.append(_curve(pts, plain, rtol, window))
    return CutoffStudy(delay=delay, duration=duration, long_duration=long * duration,
                       ripple_bound=ripple, rtol=rtol, engine=engine,
                       rigid_max_stiffness=rigid.max_stable_stiffness,
                       rigid_best_damping=rigid.damping_at_max, curves=tuple(curves))
