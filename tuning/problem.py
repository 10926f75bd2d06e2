"""The tuning problem on genes: an objective, an encoding, and the stable set as a constraint.

:class:`Problem` is what GA, m-PSO and the global search see: a batch of genes in [0, 1]^2 maps to
gains (:mod:`hapticsim.tuning.encoding`), and each gain pair gets an objective value and a
constraint violation, 0 where the pair is feasible: exactly stable at every Delta the objective must
hold (the scenario's own, or every value of :data:`hapticsim.analysis.stability.CHECK_DELTAS` for a
robust objective), and at G k where the objective keeps a stiffness gain margin G
(:attr:`hapticsim.tuning.objective.Objective.margin`), else the largest ``spectral radius -
STABLE_RADIUS`` over the Delta values where it is not. The Schur-Cohn test decides; eigenvalues
are computed only for the pairs that fail it.

The objective's other constraints (:mod:`hapticsim.tuning.constraints`) add to the violation:
those on the gains (stability margin, stiffness floor, passivity) before any rollout, those read
from the rollout (overshoot, settling) after it. An infeasible pair is never preferred: its
objective is +inf and Deb's rules rank it by its violation alone
(:mod:`hapticsim.tuning.optimizer`); a pair that breaks a constraint on the gains is never
simulated.

:meth:`Problem.sample` draws feasible genes (rejection sampling on the square), a share of them on
the lines where the coupling's zero k/c sits on a pole of the device, m s^2 + b s + k_h (the
internal-model, or lambda-tuning, design of a PI controller for a first-order plant: T_i = m/b).
Those lines hold the transparency valley of a step response (:mod:`hapticsim.tuning.encoding`); the
rest of the population is spread over the whole feasible square.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from hapticsim.tuning.encoding import Encoding

from hapticsim.analysis.stability import (
    STABLE_RADIUS,
    closed_loop_matrix,
    spectral_radius,
    stable,
    stable_over_uncertainty,
)
from hapticsim.loop.params import ParameterError

__all__ = ["Problem", "feasible", "violation", "rollout_violation", "pole_ratios",
           "pole_designs", "ROOT_TEST_REFUSAL", "require_root_test"]

#: The error of a search that needs the root test's stable set, asked for where rollouts decide.
ROOT_TEST_REFUSAL = ("{what} searches the root test's stable set, which does not apply with "
                     "Coulomb friction, TDPA, energy bounding or the adaptive window: use GA, "
                     "m-PSO or the global "
                     "method, which score rollouts there, or the stability map's rollouts for "
                     "the stable region")


def require_root_test(objective, what: str) -> None:
    """Raise :class:`ParameterError` with :data:`ROOT_TEST_REFUSAL` when ``objective``'s verdict
    is the rollout's (Coulomb friction, passivity control)."""
    if objective.params.rollouts_decide:
        raise ParameterError(ROOT_TEST_REFUSAL.format(what=what))

#: Relative spread of the seeds' corner frequencies about each pole.
SEED_SPREAD = 0.05


def _radius(objective) -> float:
    r = objective.constraints.max_spectral_radius
    return STABLE_RADIUS if r is None else min(float(r), STABLE_RADIUS)


def stable_enough(objective, gains) -> np.ndarray:
    """True for each (k, c) row exactly stable at every Delta ``objective`` must hold (with
    every root inside the objective's ``max_spectral_radius`` when it sets one), and at G k
    for the objective's stiffness gain margin G. With Coulomb
    friction the root test does not apply (the rollout's regime decides, in
    :meth:`Problem.evaluate`) and every row passes here."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    if objective.params.rollouts_decide:
        return np.ones(gains.shape[0], dtype=bool)
    p, deltas, radius = objective.params, objective.check_deltas(), _radius(objective)
    ok = stable_over_uncertainty(p, gains[:, 0], gains[:, 1], deltas, radius=radius)
    g = _margin(objective)
    if g > 1.0 and ok.any():
        # The gain margin: the wall stays stable while its stiffness grows by G (the stable
        # stiffnesses at a damping need not reach down to 0 with device effects, so k itself
        # is tested too).
        ok[ok] = stable_over_uncertainty(p, g * gains[ok, 0], gains[ok, 1], deltas,
                                         radius=radius)
    return ok


def _margin(objective) -> float:
    """The objective's stiffness gain margin (1 for an objective without one)."""
    return float(getattr(objective, "margin", 1.0))


def feasible(objective, gains) -> np.ndarray:
    """True for each (k, c) row that :func:`stable_enough` admits and that meets the objective's
    constraints on the gains (those read from a rollout are not checked here)."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    ok = stable_enough(objective, gains)
    if objective.constraints.active and ok.any():
        ok[ok] = objective.constraints.gain_violation(
            objective.params, gains[ok], robust=objective.robust != "none") == 0
    return ok


def violation(objective, gains, *, graded: bool = True) -> np.ndarray:
    """Violation of each (k, c) row for ``objective`` before any rollout: 0 where
    :func:`feasible`; else the largest ``rho - radius`` over the Delta values where it is not
    stable enough (at least 1e-12; 1 instead when not ``graded``: no eigenvalues computed) plus
    the violations of the constraints on the gains."""
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    radius = _radius(objective)
    bad = ~stable_enough(objective, gains)
    out = bad.astype(float)
    if graded and bad.any():
        k, c = gains[bad, 0], gains[bad, 1]
        # Graded at G k, where the gain margin asks for stability.
        k = _margin(objective) * k
        worst = np.zeros(k.size)
        for p in objective.check_scenarios():
            rho = np.where(stable(p, k, c, radius=radius), 0.0, 1.0)
            fail = rho > 0
            if fail.any():
                rho[fail] = spectral_radius(p, k[fail], c[fail]) - radius
            worst = np.maximum(worst, rho)
        out[bad] = np.maximum(worst, 1e-12)
    if objective.constraints.active:
        out += objective.constraints.gain_violation(objective.params, gains,
                                                    robust=objective.robust != "none")
    return out


def rollout_violation(objective, responses) -> np.ndarray:
    """Violation read from the rollouts, per pair of ``responses`` (the
    :class:`~hapticsim.tuning.objective.Responses` of :meth:`Objective.evaluate`): not settling
    where the rollout's regime is the verdict, plus the constraints read from a rollout
    (overshoot, settling, ripple, peak penetration); 0 where it meets them."""
    out = responses.unsettled.copy()
    cons = objective.constraints
    if cons.needs_response:
        out += cons.response_violation(responses.overshoot, responses.settling,
                                       responses.ripple, responses.peak_penetration)
    return out


def pole_ratios(objective) -> np.ndarray:
    """Corner frequencies k/c (1/s) that put the coupling's zero on a real pole of the device,
    over the objective's scenarios (unique, ascending)."""
    out = []
    for p in objective.scenarios():
        roots = np.roots([p.plant_mass, p.plant_damping, p.hand_stiffness])
        out += [abs(r.real) for r in roots if abs(r.real) > 0 and abs(r.imag) < 1e-12 * abs(r)]
    return np.unique(np.round(out, 12))


def pole_designs(objective, encoding, *, points: int = 256) -> np.ndarray:
    """Gains (n, 2) of the fastest pole-cancelling designs, one per pole ratio where one exists.

    On the line k = r c of a pole ratio r the coupling's zero cancels the device's pole
    s = -r (z = exp(-r T) sampled), and the step excites only the loop's other modes. This is
    where along the line those decay fastest: the smallest largest |eigenvalue| of the
    closed loop once the eigenvalue nearest exp(-r T) is set aside (the largest over the robust
    Delta values for a robust objective), searched over c on a logarithmic grid, then refined
    between its neighbours. Where the loop can be made deadbeat
    (the true velocity without delay, for instance) that is the deadbeat design, whose
    objective minimum is narrower than any grid over the box.
    """
    from scipy.optimize import minimize_scalar


    scenarios = objective.scenarios()
    lo, hi = np.log10(encoding.c_floor), np.log10(encoding.bounds.upper[1])
    out = []
    for r in pole_ratios(objective):
        cancelled = np.exp(-r * scenarios[0].period)

        def decay(c, r=r, cancelled=cancelled):
            # The slowest remaining mode, in the worst scenario (one, or every robust Delta).
            c = np.atleast_1d(c)
            worst = np.zeros(c.shape)
            for p in scenarios:
                ev = np.linalg.eigvals(closed_loop_matrix(p, r * c, c))
                far = np.argsort(np.abs(ev - cancelled), axis=-1)[..., 1:]
                worst = np.maximum(worst, np.max(np.abs(np.take_along_axis(ev, far, axis=-1)),
                                                 axis=-1))
            return worst

        cs = np.geomspace(10 ** lo, 10 ** hi, points)
        ok = (r * cs >= encoding.k_floor) & (r * cs <= encoding.bounds.upper[0])
        if not ok.any():
            continue
        rho = np.where(ok, decay(cs), np.inf)
        i = int(np.argmin(rho))
        if not rho[i] < STABLE_RADIUS:
            continue
        a, b = cs[max(i - 1, 0)], cs[min(i + 1, cs.size - 1)]
        best = minimize_scalar(lambda c: float(decay(c)[0]), bounds=(a, b), method="bounded",
                               options={"xatol": 1e-9 * b})
        c = float(best.x) if best.fun < rho[i] else float(cs[i])
        out.append((r * c, c))
    gains = np.array(out).reshape(-1, 2)
    return gains[feasible(objective, gains)] if gains.size else gains


@dataclass(frozen=True)
class Problem:
    """Genes in, (objective, violation) out.

    Parameters
    ----------
    objective : Objective
        Scores gain pairs; its stability penalty is not used (the constraint replaces it).
    encoding : Encoding
    graded : bool
        Grade an unstable pair's violation by its spectral radius (for Deb's rules); a search
        that needs only the verdict sets False and skips the eigenvalues.
    """

    objective: object
    encoding: Encoding
    graded: bool = True

    def __post_init__(self):
        object.__setattr__(self, "objective", replace(self.objective, stability_penalty=False))

    def violation(self, genes) -> np.ndarray:
        """Constraint violation of each gene row (0 where feasible)."""
        return violation(self.objective, self.encoding.decode(np.atleast_2d(genes)),
                         graded=self.graded)

    def evaluate(self, genes, *, evaluator=None) -> tuple[np.ndarray, np.ndarray]:
        """(objective, violation) of each gene row; the objective is +inf where infeasible
        (a constraint read from the rollout adds its violation after the rollout)."""
        genes = np.atleast_2d(np.asarray(genes, dtype=float))
        v = self.violation(genes)
        f = np.full(genes.shape[0], np.inf)
        ok = v == 0
        if ok.any():
            r = self.objective.evaluate(self.encoding.decode(genes[ok]), evaluator=evaluator)
            score = r.score
            late = rollout_violation(self.objective, r)
            if late.any():
                score = np.where(late > 0, np.inf, score)
                v = v.copy()
                v[ok] = late
            f[ok] = score
        return f, v

    def bind(self, evaluator):
        """:meth:`evaluate` as a one-argument function (for
        :func:`hapticsim.tuning.optimizer.run`)."""
        return lambda genes: self.evaluate(genes, evaluator=evaluator)

    def designs(self) -> np.ndarray:
        """Genes of :func:`pole_designs` (inside the square)."""
        g = self.encoding.encode(pole_designs(self.objective, self.encoding))
        return g[np.all((g >= 0) & (g <= 1), axis=1)]

    def sample(self, n: int, rng, *, seeded: float = 0.0, tries: int = 40) -> np.ndarray:
        """``n`` feasible genes, a fraction ``seeded`` of them on the pole-cancelling lines.

        The seeds are the lines' fastest designs (:func:`pole_designs`) and genes spread along
        the lines; the rest are uniform on the feasible part of the square, by rejection. Where
        the square holds too few feasible genes in ``tries`` rounds, the least infeasible fill
        the rest.
        """
        rng = np.random.default_rng(rng)
        n_seed = int(round(seeded * n))
        picked = list(self.designs()[:n_seed]) if n_seed else []
        ratios = pole_ratios(self.objective) if n_seed else []
        if n_seed and len(ratios):
            # Stratified in c: one seed in each of n_seed equal slices of [c_floor, c_hi], so
            # that every part of the damping range has its share (the seeds that are unstable
            # or outside the box are dropped and drawn again).
            lo, hi = self.encoding.c_floor, self.encoding.bounds.upper[1]
            spread = []
            for _ in range(tries):
                c = lo + (hi - lo) * (np.arange(n_seed) + rng.random(n_seed)) / n_seed
                # Spread within +-SEED_SPREAD of each line: sampling and delay move the valley
                # off the continuous-time pole a little, and identical genes would not recombine.
                r = (ratios[rng.integers(0, ratios.size, n_seed)]
                     * (1.0 + SEED_SPREAD) ** rng.uniform(-1.0, 1.0, n_seed))
                g = self.encoding.encode(np.column_stack([r * c, c]))
                g = g[np.all((g >= 0) & (g <= 1), axis=1)]
                spread += list(g[self.violation(g) == 0])
                if len(picked) + len(spread) >= n_seed:
                    break
            keep = max(0, n_seed - len(picked))
            picked += [spread[i] for i in np.sort(rng.permutation(len(spread))[:keep])]
        spare, edge = [], []
        for _ in range(tries):
            if len(picked) >= n:
                break
            g = rng.random((max(4 * n, 64), 2))
            v = self.violation(g)
            # Genes that decode onto a stiffness bound are many (whole triangles of the square
            # map onto each bound) and all alike; they start the search only where too few
            # others are feasible, so that a bound does not collect the first population.
            on_edge = self.encoding.clipped(g)
            picked += list(g[(v == 0) & ~on_edge][: n - len(picked)])
            edge += list(g[(v == 0) & on_edge])
            spare += list(zip(v[v > 0], g[v > 0]))
        if len(picked) < n:
            picked += edge[: n - len(picked)]
        if len(picked) < n:
            spare.sort(key=lambda t: t[0])
            picked += [g for _, g in spare[: n - len(picked)]]
        return np.array(picked[:n])
