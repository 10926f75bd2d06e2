"""The global optimum of the objective over the stable part of the gain box, with a certificate.

With two gains and a batched exact engine, the box can be searched exhaustively. The search works
on the genes of :mod:`hapticsim.tuning.encoding` (log damping and log corner frequency by default)
and is a Lipschitz branch and bound over rectangular cells, on g = log(f + f_0) with f_0 the best
value of the first grid: g follows f linearly below f_0 (a V-shaped valley keeps straight sides)
and logarithmically far above it, where the objective climbs by orders of magnitude towards the
stability boundary and a bound on f itself would cut cells there forever.

1. **Grid.** The gene square is cut into ``grid x grid`` cells, each evaluated at its centre
   (constraint first: an unstable centre is never simulated). Beside them, ``candidates``: the
   designs whose minimum can be narrower than any cell (the pole-cancelling designs of
   :func:`hapticsim.tuning.problem.pole_designs`, among them the deadbeat wall where one
   exists); the best of them competes with the cells' values.
2. **Slopes and bounds.** Each cell carries a slope of g per axis: on the first grid the larger
   change to a stable neighbour along that axis, per gene unit; after a cut, along the cut axis,
   the larger of the two changes between the three new centres (the parent's slope where
   unstable centres leave none to measure), and along the other axis the parent's. A cell's
   lower bound is ``g(centre) - safety (s_1 h_1 + s_2 h_2)`` with h its half-widths, and never
   below its parent's. A cell whose centre is unstable is bounded from its stable neighbours
   (their value, less their slopes out to the cell's far side); one with none is taken to be
   unstable throughout.
3. **Refinement.** Every cell whose bound lies below g((1 - tol) best) is cut in three along the
   axis of the larger ``s h`` (the centre third keeps its value, two new centres are evaluated);
   until no cell is left to cut, or a stable-centred cell would be narrower than ``min_width``
   (an unstable-centred one than the boundary resolution), or ``max_evaluations`` is spent.
4. **Polish.** Nelder-Mead from the best centre, inside the feasible set.

:class:`Certificate` states the outcome: the best value, a lower bound on the global minimum
(``(1 - tol)`` times the best where every stable-centred cell was excluded, else the smallest
bound of one left open), and so the largest gap the answer can have, under the stated assumption
on the slopes. The bound is that of Lipschitz global optimisation with locally estimated
constants (Strongin and Sergeyev 2000, "Global optimization with non-convex constraints"); it is
not a proof about the physics, and the certificate says which assumption it rests on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import time

import numpy as np
from hapticsim.tuning.result import OptimizeResult, Status
from scipy.optimize import minimize

from hapticsim.loop.params import ParameterError

__all__ = ["Certificate", "global_search", "polish", "GRID", "TOL", "SAFETY", "SearchRecord",
           "Replay"]

#: Cells per side of the first grid.
GRID = 33
#: Relative tolerance of the certificate: cells are refined until none can hold a value below
#: (1 - TOL) times the best found.
TOL = 0.002
#: Factor on the locally observed slope in every cell's bound.
SAFETY = 3.0


@dataclass(frozen=True)
class Certificate:
    """What :func:`global_search` guarantees, and how it got there.

    Attributes
    ----------
    grid : int
        Cells per side of the first grid over the gene square.
    coordinates : dict
        The encoding of the genes (:meth:`hapticsim.tuning.encoding.Encoding.to_dict`).
    evaluations : int
        Objective evaluations on the search engine (grid, refinement and polish).
    stability_checks : int
        Gene pairs tested for feasibility.
    refinements : int
        Rounds of cutting cells.
    tolerance : float
        Relative tolerance (``tol``).
    safety : float
        Factor on the local slope.
    best : float
        The best objective value found on the search engine.
    lower_bound : float
        No feasible pair in the searched box has an objective below this, under the assumption.
    gap_bound : float
        ``best / lower_bound - 1``: the largest relative gap the answer can have.
    certified : bool
        True when every cell was excluded (``gap_bound`` is then ``tol / (1 - tol)``).
    open_cells : int
        Cells with a stable centre left with a bound below the threshold (at ``min_width`` or
        when the budget ran out): the lower bound is then the smallest of their bounds.
    boundary_cells : int
        Cells with an unstable centre at the boundary resolution whose bound (from their stable
        neighbours) is below the threshold: the edge of the stable set, not covered.
    boundary_width : float
        Resolution of the stable set's edge, in gene units.
    min_width : float
        Narrowest cell allowed, in gene units.
    method : str
        How the bound was obtained, in words.
    assumption : str
        What the bound rests on.
    """

    grid: int
    coordinates: dict
    evaluations: int
    stability_checks: int
    refinements: int
    tolerance: float
    safety: float
    best: float
    lower_bound: float
    gap_bound: float
    certified: bool
    open_cells: int
    boundary_cells: int
    boundary_width: float
    min_width: float
    method: str
    assumption: str

    def to_dict(self) -> dict:
        return asdict(self)


def _grid_slopes(g: np.ndarray, spacing: float) -> np.ndarray:
    """Per-axis slopes of g on the first grid, (n, n, 2): the larger change to a stable
    neighbour along each axis, per gene unit (inf where no stable neighbour lies on that axis)."""
    out = np.full(g.shape + (2,), -np.inf)
    for a in (0, 1):
        d = np.abs(np.diff(g, axis=a)) / spacing                  # nan/inf where unstable
        d = np.where(np.isfinite(d), d, -np.inf)
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[a], hi[a] = slice(0, -1), slice(1, None)
        out[tuple(lo) + (a,)] = np.maximum(out[tuple(lo) + (a,)], d)
        out[tuple(hi) + (a,)] = np.maximum(out[tuple(hi) + (a,)], d)
    out[~np.isfinite(out)] = np.inf
    # An axis with no stable neighbour borrows the other axis's slope, when it has one.
    for a in (0, 1):
        borrow = ~np.isfinite(out[..., a]) & np.isfinite(out[..., 1 - a])
        out[..., a][borrow] = out[..., 1 - a][borrow]
    return out


def _first_grid_bounds(g, slope, half, safety):
    """Lower bounds of g on the first grid's cells: from the cell's own value and slopes
    where it is stable, from its stable neighbours (out to the cell's far side) where not."""
    lb = np.where(np.isfinite(g), g - safety * (slope[..., 0] * half + slope[..., 1] * half),
                  np.inf)
    bad = ~np.isfinite(g)
    for a in (0, 1):
        for shift in (-1, 1):
            nb_g = np.roll(g, shift, axis=a)
            nb_s = np.roll(slope, shift, axis=a)
            edge = [slice(None)] * 2
            edge[a] = 0 if shift == 1 else -1
            nb_g[tuple(edge)] = np.inf                          # no wrap-around
            far = nb_g - safety * (nb_s[..., a] * 3 * half + nb_s[..., 1 - a] * half)
            lb = np.where(bad & np.isfinite(nb_g), np.minimum(lb, far), lb)
    return lb


# Unstable cells carry g = +inf and slopes may be +inf: the arithmetic on them is masked, and
# NumPy's warnings about inf - inf are expected here.
@np.errstate(invalid="ignore")
def global_search(problem, *, evaluator=None, grid: int = GRID, tol: float = TOL,
                  safety: float = SAFETY, min_width: float = 1e-7, boundary_levels: int = 3,
                  max_evaluations: int = 20000, polish_evaluations: int = 80, candidates=None,
                  progress=None) -> OptimizeResult:
    """Branch and bound for the global minimum of ``problem`` over its gene square.

    Parameters
    ----------
    problem : hapticsim.tuning.problem.Problem
        Objective, encoding and stability constraint (anything with ``evaluate(genes) ->
        (f, violation)`` and an ``encoding``). The objective must be non-negative, as every
        metric of a response is.
    evaluator : optional
        Where batches are evaluated (:mod:`hapticsim.tuning.evaluators`).
    grid : int
        Cells per side of the first grid (>= 3).
    tol : float
        Relative tolerance of the certificate, in (0, 0.5).
    safety : float
        Factor (>= 1) on the locally observed slope.
    min_width : float
        Narrowest cell with a stable centre, in gene units.
    boundary_levels : int
        Cells with an unstable centre are cut at most this many times per axis below the first
        grid: the stable set's edge is resolved to ``1 / (grid 3^boundary_levels)``.
    max_evaluations : int
        Budget of the grid and refinement.
    polish_evaluations : int
        Budget of the final Nelder-Mead.
    candidates : array_like, shape (n, 2), optional
        Genes evaluated beside the grid (designs whose minimum may be narrower than a cell, such
        as :meth:`hapticsim.tuning.problem.Problem.designs`); the best of them competes with the
        cells'.
    progress : callable, optional
        ``progress(status)`` after every round, a :class:`~hapticsim.tuning.result.Status` whose
        ``best_x`` is genes.

    Returns
    -------
    OptimizeResult
        ``x`` is the best gene pair (decode it with the problem's encoding), ``fun`` its
        objective (+inf when no feasible pair was found), ``history`` one entry per round, and
        ``extra["certificate"]`` the :class:`Certificate` (as :meth:`Certificate.to_dict`).
    """
    if int(grid) != grid or grid < 3:
        raise ParameterError(f"grid must be a whole number >= 3, got {grid!r}")
    if not 0 < tol < 0.5:
        raise ParameterError(f"tol must lie in (0, 0.5), got {tol!r}")
    if not safety >= 1:
        raise ParameterError(f"safety must be >= 1, got {safety!r}")
    grid = int(grid)
    nfev = checks = 0

    def evaluate(u):
        nonlocal nfev, checks
        f, v = problem.evaluate(u, evaluator=evaluator)
        checks += u.shape[0]
        nfev += int(np.sum(v == 0))
        return f, v

    ticks = (np.arange(grid) + 0.5) / grid
    centre = np.array(np.meshgrid(ticks, ticks, indexing="ij")).reshape(2, -1).T
    f, v = evaluate(centre)
    extra_x = np.zeros((0, 2)) if candidates is None else np.atleast_2d(candidates).reshape(-1, 2)
    extra_f = np.full(len(extra_x), np.inf)
    if len(extra_x):
        ef, ev = evaluate(extra_x)
        extra_f = np.where(ev == 0, ef, np.inf)
    # g = log(f + f_0), f_0 the best value of the first grid (module docstring).
    scale = float(np.min(np.where(v == 0, f, np.inf)))
    if not np.isfinite(scale) or scale <= 0:
        scale = 1.0

    def transform(f, v):
        return np.where(v == 0, np.log(np.where(v == 0, f, 0.0) + scale), np.inf)

    g = transform(f, v)
    h0 = 0.5 / grid
    slope = _grid_slopes(g.reshape(grid, grid), 2 * h0).reshape(-1, 2)
    lb = _first_grid_bounds(g.reshape(grid, grid), slope.reshape(grid, grid, 2), h0,
                            safety).ravel()
    half = np.full(centre.shape, h0)
    fval = f.copy()
    open_ = np.ones(g.size, dtype=bool)
    boundary_width = 1.0 / (grid * 3 ** int(boundary_levels))
    history, rounds = [], 0

    def best():
        """(best value, its genes, its cell or -1 for a candidate)."""
        i = int(np.argmin(np.where(np.isfinite(g), fval, np.inf)))
        bf = float(fval[i]) if np.isfinite(g[i]) else float("inf")
        j = int(np.argmin(extra_f)) if len(extra_f) else -1
        if j >= 0 and extra_f[j] < bf:
            return float(extra_f[j]), extra_x[j], -1
        return bf, centre[i], i

    def note():
        bf, bx, _ = best()
        history.append({"nit": rounds, "nfev": nfev, "best": bf, "mean": float("nan"),
                        "x": bx.tolist()})
        if progress is not None:
            progress(Status(nit=rounds, nfev=nfev, best_f=bf, best_x=bx))

    def cuttable(thresh):
        stable_c = np.isfinite(g)
        axis = np.argmax(np.where(stable_c[:, None], slope * half, half), axis=1)
        width = half[np.arange(g.size), axis] * 2 / 3
        small = np.where(stable_c, width < min_width, width < boundary_width)
        return open_ & (lb < thresh) & ~small, open_ & (lb < thresh) & small, axis

    note()
    while True:
        bf, _, _ = best()
        if not np.isfinite(bf) or bf <= 0:
            break                          # no stable centre anywhere: nothing to bound
        cut, _, axis = cuttable(np.log(bf * (1 - tol) + scale))
        if not cut.any() or nfev >= max_evaluations:
            break
        sel = np.flatnonzero(cut)
        ax, n = axis[sel], sel.size
        rows = np.arange(n)
        h = half[sel].copy()
        h[rows, ax] /= 3.0
        step = np.zeros_like(h)
        step[rows, ax] = 2.0 * h[rows, ax]
        new = np.concatenate([centre[sel] - step, centre[sel] + step])
        nf, nv = evaluate(new)
        ng = transform(nf, nv)
        trip_g = np.stack([ng[:n], g[sel], ng[n:]], axis=1)      # (n, 3): -, 0, +
        trip_f = np.stack([nf[:n], fval[sel], nf[n:]], axis=1)
        # Slope along the cut axis: the larger of the two changes between the three centres,
        # for all three children (an edge child's own change can be small when a valley floor
        # lies between it and the centre; the change on the other side then is not), or the
        # parent's where unstable centres leave no change to measure.
        d01 = np.abs(trip_g[:, 1] - trip_g[:, 0]) / step[rows, ax]
        d12 = np.abs(trip_g[:, 2] - trip_g[:, 1]) / step[rows, ax]
        d01 = np.where(np.isfinite(d01), d01, -np.inf)
        d12 = np.where(np.isfinite(d12), d12, -np.inf)
        parent = slope[sel]
        along = np.maximum(d01, d12)
        along = np.where(np.isfinite(along), along, parent[rows, ax])
        along = np.repeat(along[:, None], 3, axis=1)
        child_slope = np.repeat(parent[:, None, :], 3, axis=1)
        child_slope[rows, :, ax] = along
        other = 1 - ax
        own = trip_g - safety * (along * h[rows, ax][:, None]
                                 + child_slope[rows, :, other] * h[rows, other][:, None])
        # A child with an unstable centre is bounded from its stable siblings.
        sib = np.full((n, 3), np.inf)
        for x, y in ((0, 1), (1, 0), (1, 2), (2, 1)):
            from_y = trip_g[:, y] - safety * (child_slope[rows, y, ax] * 3 * h[rows, ax]
                                              + child_slope[rows, y, other] * h[rows, other])
            sib[:, x] = np.minimum(sib[:, x], np.where(np.isfinite(trip_g[:, y]), from_y,
                                                       np.inf))
        child_lb = np.where(np.isfinite(trip_g), own, sib)
        child_lb = np.maximum(child_lb, lb[sel][:, None])
        open_[sel] = False
        centre = np.concatenate([centre, centre[sel] - step, centre[sel], centre[sel] + step])
        half = np.concatenate([half, h, h, h])
        g = np.concatenate([g] + [trip_g[:, i] for i in range(3)])
        fval = np.concatenate([fval] + [trip_f[:, i] for i in range(3)])
        slope = np.concatenate([slope] + [child_slope[:, i] for i in range(3)])
        lb = np.concatenate([lb] + [child_lb[:, i] for i in range(3)])
        open_ = np.concatenate([open_, np.ones(3 * n, dtype=bool)])
        rounds += 1
        note()
    bf, bx, bi = best()
    used = 0
    if np.isfinite(bf):
        step = half[bi] if bi >= 0 else np.full(2, 0.5 / (grid * 3 ** int(boundary_levels)))
        pf, px, used = polish(problem, bx, step=step, budget=polish_evaluations,
                              evaluator=evaluator)
        nfev += used
        if pf < bf:
            bf, bx = pf, px
    if np.isfinite(bf) and bf > 0:
        thresh = np.log(bf * (1 - tol) + scale)
        cut, stuck, _ = cuttable(thresh)
        interior = (cut | stuck) & np.isfinite(g)
        edge = (cut | stuck) & ~np.isfinite(g)
        low = float(np.exp(min(thresh, lb[interior].min())) - scale) if interior.any() \
            else bf * (1 - tol)
        gap = bf / low - 1.0 if low > 0 else float("inf")
    else:
        interior = edge = np.zeros(g.size, dtype=bool)
        low, gap = float("nan"), float("inf")
    cert = Certificate(
        grid=grid, coordinates=problem.encoding.to_dict(), evaluations=int(nfev),
        stability_checks=int(checks), refinements=int(rounds), tolerance=float(tol),
        safety=float(safety), best=float(bf), lower_bound=low, gap_bound=float(gap),
        certified=bool(np.isfinite(bf) and not interior.any()),
        open_cells=int(interior.sum()), boundary_cells=int(edge.sum()),
        boundary_width=float(boundary_width), min_width=float(min_width),
        method=(f"Lipschitz branch and bound on g = log(f + f_0) (f_0 = {scale:.6g}, the best "
                f"value of the first grid) over a {grid} x {grid} grid of the gene square: "
                f"every cell bounded by g(centre) - {safety:g} (s_1 h_1 + s_2 h_2), "
                f"s the slopes seen between neighbouring centres and h the half-widths, and "
                f"cut in three until the bound was at least log((1 - {tol:g}) best); "
                f"{len(extra_x)} candidate designs evaluated beside the grid; then "
                f"Nelder-Mead"),
        assumption=(f"inside a cell g changes at most {safety:g} times as fast along each "
                    f"axis as between the neighbouring centres it was measured on; the stable "
                    f"set is resolved to {boundary_width:.3g} in gene units (a stable pair "
                    f"closer than that to the stability boundary may be missed)"),
    )
    history.append({"nit": rounds + 1, "nfev": nfev, "best": float(bf), "mean": float("nan"),
                    "x": np.asarray(bx).tolist()})
    return OptimizeResult(
        x=np.asarray(bx, dtype=float), fun=float(bf), nfev=int(nfev), nit=rounds,
        success=bool(np.isfinite(bf)),
        message=("no stable pair found" if not np.isfinite(bf) else
                 "certified" if cert.certified else f"{cert.open_cells} cells left open"),
        history=history, method="global", extra={"certificate": cert.to_dict()})


def polish(problem, x0, *, step, budget: int, evaluator=None, restarts: int = 4):
    """Nelder-Mead from the genes ``x0`` inside the feasible part of the square.

    Each run's first simplex spans ``step`` (a number, or one per gene) from the best point so
    far: Nelder-Mead's simplex flattens in a narrow valley and can stop short of the valley's
    lowest point, and a fresh simplex of the first size moves on along it. Runs repeat while they
    improve, at most ``restarts`` times after the first. Infeasible genes count as +inf.

    Returns
    -------
    (float, ndarray, int)
        Best objective, its genes, and the evaluations spent (at most ``budget``).
    """
    used = 0

    def fn(u):
        nonlocal used
        if not np.all((u >= 0) & (u <= 1)):
            return np.inf
        used += 1
        f, v = problem.evaluate(u[None, :], evaluator=evaluator)
        return float(f[0]) if v[0] == 0 else np.inf

    best_f, best_x = np.inf, np.asarray(x0, dtype=float)
    size = np.broadcast_to(np.asarray(step, dtype=float), (2,)).copy()
    for _ in range(int(restarts) + 1):
        left = int(budget) - used
        if left < 3:
            break
        simplex = np.array([best_x, best_x + [size[0], 0.0], best_x + [0.0, size[1]]])
        res = minimize(fn, best_x, method="Nelder-Mead",
                       options={"maxfev": left, "initial_simplex": simplex, "xatol": 1e-12,
                                "fatol": 0.0})
        if not res.fun < best_f:
            break
        best_f, best_x = float(res.fun), np.asarray(res.x, dtype=float)
    return best_f, best_x, used


class SearchRecord:
    """Every batch a search has evaluated so far, in order: its genes ``u`` (n, 2), values
    ``f`` and violations ``v`` (n,), and the size of each call (``calls``).

    The search is a deterministic function of these values, so a search run again with them
    served back (:class:`Replay`) passes through the same states bit for bit and goes on from
    where the record ends: the checkpoint of an interrupted global search
    (:mod:`hapticsim.tuning.checkpoint` writes it as it writes a GA or m-PSO).
    """

    def __init__(self):
        self.u = np.zeros((0, 2))
        self.f = np.zeros(0)
        self.v = np.zeros(0)
        self.calls = []

    def add(self, u, f, v) -> None:
        """Append one call's batch."""
        self.u = np.concatenate([self.u, np.asarray(u, dtype=float).reshape(-1, 2)])
        self.f = np.concatenate([self.f, np.asarray(f, dtype=float).ravel()])
        self.v = np.concatenate([self.v, np.asarray(v, dtype=float).ravel()])
        self.calls.append(int(np.asarray(u).shape[0]))

    def best(self):
        """(value, genes) of the best feasible point evaluated, or (inf, None)."""
        ok = np.flatnonzero(self.v == 0)
        if not ok.size:
            return float("inf"), None
        i = ok[int(np.argmin(self.f[ok]))]
        return float(self.f[i]), self.u[i].copy()


class Replay:
    """Problems whose evaluations come from a :class:`SearchRecord` while it lasts and are
    recorded after it: :meth:`wrap` a problem, hand it to the search.

    Parameters
    ----------
    record : SearchRecord
        What was evaluated before (empty for a fresh search); extended in place.
    saved : callable, optional
        ``saved(record)`` after new evaluations, at most every ``every`` seconds (the first at
        once), to checkpoint the record.
    every : float
        Seconds between two calls of ``saved``.
    """

    def __init__(self, record: SearchRecord, *, saved=None, every: float = 0.5):
        self.record, self.saved, self.every = record, saved, float(every)
        self._call = self._row = 0
        self._last = -float("inf")

    def wrap(self, problem):
        """``problem`` with its evaluations replayed and recorded (its encoding unchanged)."""
        return _Replayed(self, problem)

    def evaluate(self, problem, u, evaluator=None):
        u = np.asarray(u, dtype=float)
        n, rec = u.shape[0], self.record
        if self._call < len(rec.calls):
            rows = slice(self._row, self._row + n)
            if rec.calls[self._call] != n or not np.array_equal(rec.u[rows], u):
                raise ParameterError("the checkpoint's global search does not match this run "
                                     "(another scenario or program version): start it afresh")
            f, v = rec.f[rows].copy(), rec.v[rows].copy()
        else:
            f, v = problem.evaluate(u, evaluator=evaluator)
            rec.add(u, f, v)
            now = time.monotonic()
            if self.saved is not None and now - self._last >= self.every:
                self._last = now
                self.saved(rec)
        self._call += 1
        self._row += n
        return f, v


class _Replayed:
    def __init__(self, replay: Replay, problem):
        self._replay, self._problem, self.encoding = replay, problem, problem.encoding

    def evaluate(self, u, evaluator=None):
        return self._replay.evaluate(self._problem, u, evaluator=evaluator)
