"""The paper's modified particle swarm optimisation (m-PSO, section 5, eqs. 7-13, Table 4).

- Velocity and position updates, eqs. (7)-(8), with c1 = c2 = 2 and independent uniform random
  numbers per particle and dimension.
- Inertia weight falling linearly from w_max = 0.9 to w_min = 0.4 (Shi and Eberhart; the text and
  Table 4), w = w_max - (w_max - w_min) iter / iter_max with iter = 1 .. iter_max. The formula as
  printed, eq. (9) w = (w_max - w_min) - ((iter_max - iter) / iter_max) w_min, rises from 0.1 to
  0.5 instead (docs/loop.md, misprint 2); ``inertia="printed"`` uses it.
- Velocity clamp |v_j| <= v_max,j = 0.1 (k_max,j - k_min,j) per dimension, eqs. (10)-(11).
- Initial velocities uniform in [v_min, v_max], eq. (12); initial positions uniform in the
  parameter bounds, eq. (13) corrected (docs/loop.md, misprint 3: it prints v_min, v_max;
  ``initial="printed"`` draws them there, as printed, then clips them into the bounds).
- Bounds policy (the paper states none): ``clip`` (default) puts a particle that leaves the box
  on the boundary and zeroes that velocity component (an absorbing wall, so no evaluation is ever
  spent outside the bounds); ``reflect`` mirrors it back and reverses that velocity component.
- Personal and global bests follow Deb's feasibility rules when the objective reports
  constraint violations (:mod:`hapticsim.tuning.optimizer`); the initial positions may be given (for
  example drawn inside the stable set, :mod:`hapticsim.tuning.problem`).
"""

from __future__ import annotations

import numpy as np
from hapticsim.tuning.optimizer import AskTell, better, ranking, run
from hapticsim.tuning.result import OptimizeResult

from hapticsim.loop.paper import TABLE4, VELOCITY_FRACTION
from hapticsim.loop.params import ParameterError

__all__ = ["MPSO", "inertia_weight", "minimize_mpso", "INERTIA_SCHEDULES", "BOUNDARY_POLICIES"]

INERTIA_SCHEDULES = ("linear", "printed")
BOUNDARY_POLICIES = ("clip", "reflect")


def inertia_weight(iteration: int, iterations: int, *, w_max: float = TABLE4["w_max"],
                   w_min: float = TABLE4["w_min"], schedule: str = "linear") -> float:
    """Inertia weight at ``iteration`` (1 .. ``iterations``), eq. (9) read per ``schedule``."""
    if schedule not in INERTIA_SCHEDULES:
        raise ParameterError(f"inertia schedule must be one of {', '.join(INERTIA_SCHEDULES)}; "
                         f"got {schedule!r}")
    if schedule == "linear":
        return w_max - (w_max - w_min) * iteration / iterations
    return (w_max - w_min) - (iterations - iteration) / iterations * w_min


class MPSO(AskTell):
    """Ask/tell m-PSO over a box.

    Parameters
    ----------
    bounds : sequence of (lower, upper)
        One pair per dimension (for the coupling: stiffness, then damping).
    population : int
        Particles (Table 4: 50).
    iterations : int
        Iterations (Table 4: 50); each evaluates the whole swarm once.
    c1, c2 : float
        Acceleration coefficients (Table 4: 2, 2).
    w_max, w_min : float
        Inertia weight range (0.9, 0.4).
    inertia : {"linear", "printed"}
        Inertia schedule, see the module docstring.
    velocity_fraction : float
        v_max as a fraction of each dimension's span (eqs. 10-11: 0.1).
    boundary : {"clip", "reflect"}
        Bounds policy.
    initial : {"bounds", "printed"} or array_like, shape (population, dim)
        Initial positions: uniform in the bounds (eq. 13 corrected), as printed, or these
        positions (inside the bounds).
    rng : int, Generator or None
        Seed or generator.
    """

    method = "mpso"

    def __init__(self, bounds, *, population: int = TABLE4["population"],
                 iterations: int = TABLE4["iterations"], c1: float = TABLE4["c1"],
                 c2: float = TABLE4["c2"], w_max: float = TABLE4["w_max"],
                 w_min: float = TABLE4["w_min"], inertia: str = "linear",
                 velocity_fraction: float = VELOCITY_FRACTION,
                 boundary: str = "clip", initial: str = "bounds", rng=None, names=None):
        super().__init__(bounds, max_iterations=iterations, rng=rng, names=names)
        if int(population) != population or population < 2:
            raise ParameterError(f"population must be a whole number >= 2, got {population!r}")
        if boundary not in BOUNDARY_POLICIES:
            raise ParameterError(f"boundary must be one of {', '.join(BOUNDARY_POLICIES)}; "
                             f"got {boundary!r}")
        if not velocity_fraction > 0:
            raise ParameterError(f"velocity_fraction must be > 0, got {velocity_fraction!r}")
        inertia_weight(1, iterations, schedule=inertia)  # validates the schedule name
        given = not isinstance(initial, str)
        if not given and initial not in ("bounds", "printed"):
            raise ParameterError(f"initial must be 'bounds', 'printed' or an array, "
                                 f"got {initial!r}")
        self.population, self.c1, self.c2 = int(population), float(c1), float(c2)
        self.w_max, self.w_min, self.inertia = float(w_max), float(w_min), inertia
        self.boundary = boundary
        lo, span = self.bounds.lower, self.bounds.span
        self.v_max = velocity_fraction * span                                   # eqs. (10)-(11)
        shape = (self.population, self.bounds.dim)
        if given:
            self.x = _initial_array(initial, shape, self.bounds)
        elif initial == "bounds":
            self.x = lo + span * self.rng.random(shape)                         # eq. (13)
        else:  # eq. (13) as printed, v_min + (v_max - v_min) eps, brought into the bounds
            self.x = np.clip(-self.v_max + 2.0 * self.v_max * self.rng.random(shape),
                             lo, self.bounds.upper)
        self.v = -self.v_max + 2.0 * self.v_max * self.rng.random(shape)        # eq. (12)
        self.pbest_x = self.x.copy()
        self.pbest_f = np.full(self.population, np.inf)
        self.pbest_v = np.full(self.population, np.inf)

    def ask(self) -> np.ndarray:
        return self.x.copy()

    def _advance(self, x: np.ndarray, f: np.ndarray, v: np.ndarray) -> None:
        won = better(f, v, self.pbest_f, self.pbest_v)
        self.pbest_f = np.where(won, f, self.pbest_f)
        self.pbest_v = np.where(won, v, self.pbest_v)
        self.pbest_x = np.where(won[:, None], x, self.pbest_x)
        if self._done:
            return
        gbest = self.pbest_x[ranking(self.pbest_f, self.pbest_v)[0]]
        w = inertia_weight(self.nit, self.max_iterations, w_max=self.w_max, w_min=self.w_min,
                           schedule=self.inertia)
        r1 = self.rng.random(self.x.shape)
        r2 = self.rng.random(self.x.shape)
        vel = w * self.v + self.c1 * r1 * (self.pbest_x - x) + self.c2 * r2 * (gbest - x)  # (7)
        vel = np.clip(vel, -self.v_max, self.v_max)                                      # clamp
        nx = x + vel                                                                     # (8)
        lo, hi = self.bounds.lower, self.bounds.upper
        out = (nx < lo) | (nx > hi)
        if self.boundary == "clip":
            nx = np.clip(nx, lo, hi)
            vel = np.where(out, 0.0, vel)
        else:
            nx = np.where(nx < lo, 2 * lo - nx, nx)
            nx = np.where(nx > hi, 2 * hi - nx, nx)
            nx = np.clip(nx, lo, hi)  # a step longer than the box itself
            vel = np.where(out, -vel, vel)
        self.x, self.v = nx, vel


def _initial_array(initial, shape, bounds) -> np.ndarray:
    """Given initial positions, checked against the population shape and the bounds."""
    x = np.array(initial, dtype=float)
    if x.shape != shape:
        raise ParameterError(f"initial positions must have shape {shape}, got {x.shape}")
    if not np.all((x >= bounds.lower) & (x <= bounds.upper)):
        raise ParameterError("initial positions must lie inside the bounds")
    return x


def minimize_mpso(objective, bounds, *, callback=None, **options) -> OptimizeResult:
    """Run :class:`MPSO` on a batch objective; ``options`` are MPSO's keyword arguments."""
    return run(MPSO(bounds, **options), objective, callback=callback)
