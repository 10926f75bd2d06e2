"""The global method and the stiffest wall where the rollout decides (friction, passivity
control): the lattice search against the certified search on a loop where both apply, its
determinism, the stiffest settling wall as the top of its settling run, and the ripple bound."""

import numpy as np
import pytest
from hapticsim.tuning.constraints import Constraints, ripple
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.result import Status, as_bounds
from hapticsim.tuning.rollout_search import rollout_global
from hapticsim.tuning.stiffest import stiffest_wall
from hapticsim.tuning.tuner import make_problem, run_method

from hapticsim import Params, simulate
from hapticsim.analysis.regime import STABLE, classify
from hapticsim.loop.params import ParameterError


@pytest.mark.parametrize("p", [Params.case(2), Params(delay=0.002, uncertainty=-0.5, mass=0.03,
                                                device_damping=0.05, period=0.0005)],
                         ids=["case2", "other"])
def test_lattice_search_is_near_the_certified_optimum_on_a_linear_loop(p):
    # On the plain loop the root test applies, so the certified search gives the optimum; the
    # lattice search, run on the same problem, must come within 1 % of it (measured: 1e-4; it
    # is not certified, a narrow feasible island could be missed).
    obj = Objective(p, engine="discrete", duration=0.3)
    box = as_bounds([(0.0, 3.0), (0.0, 1.5)]) if p.delay == 0.01 else \
        as_bounds([(0.0, 400.0), (0.0, 4.0)])
    certified = run_method("global", obj, box)
    problem = make_problem(obj, box)
    lattice = rollout_global(problem)
    assert lattice.success and lattice.extra["certificate"]["certified"] is False
    assert certified.fun <= lattice.fun <= 1.01 * certified.fun


@pytest.mark.slow
def test_global_method_on_rollouts_is_deterministic_and_settles():
    p = Params(delay=0.002, uncertainty=0.0, coulomb=0.5)
    obj = Objective(p, engine="discrete", duration=0.3)
    box = as_bounds([(0.0, 600.0), (0.0, 3.0)])
    a, b = run_method("global", obj, box), run_method("global", obj, box)
    assert a.success and np.array_equal(a.x, b.x) and a.fun == b.fun
    tr = simulate(p, [a.x], engine="discrete", duration=0.3)
    assert classify(tr).label[0] == "settles"


def test_rollout_global_validates_its_lattice():
    problem = make_problem(Objective(Params(coulomb=0.5, uncertainty=1.0), engine="discrete"),
                           as_bounds([(0.0, 100.0), (0.0, 2.0)]))
    with pytest.raises(ParameterError, match="grid >= 2"):
        rollout_global(problem, grid=1)


@pytest.mark.parametrize("p", [pytest.param(Params(delay=0.002, uncertainty=0.0, coulomb=1.0),
                                            marks=pytest.mark.slow),
                               Params(passivity_control="tdpa", uncertainty=1.0)],
                         ids=["friction", "tdpa"])
def test_stiffest_on_rollouts_is_the_top_of_its_settling_run(p):
    obj = Objective(p, engine="discrete", duration=0.3, metric="stiffness")
    box = as_bounds([(0.0, 3000.0), (0.0, 6.0)])
    res = stiffest_wall(obj, box)
    assert res.success and res.extra["certificate"]["certified"] is False
    k, c = res.x
    tr = simulate(p, [(k, c), (1.01 * k, c)], engine="discrete", duration=0.3)
    label = classify(tr).label    # the top of the run: 1 % stiffer does not come to rest
    assert label[0] in STABLE and label[1] not in STABLE


def test_local_damping_is_a_linear_law_its_stiffest_wall_certified_by_the_root_test():
    # local damping joins the root test: the stiffest wall is the certified search's, the top
    # of the exact boundary of the whole loop (the law's low-pass and damper included).
    from hapticsim.analysis.stability_map import trace_boundary

    p = Params(passivity_control="local-damping", uncertainty=1.0)
    assert not p.rollouts_decide
    # (at the boundary itself: no gain margin)
    res = stiffest_wall(Objective(p, engine="discrete", metric="stiffness", gain_margin=1.0),
                        as_bounds([(0.0, 3000.0), (0.0, 12.0)]))
    top = trace_boundary(p, rtol=1e-7)
    assert res.success and res.extra["certificate"]["certified"] is True
    assert res.x[0] == pytest.approx(top.max_stable_stiffness, rel=1e-3)


def test_a_ripple_bound_admits_a_quiet_limit_cycle_and_refuses_a_loud_one():
    # TDPA holds the paper's GA pair in an oscillation of a few newtons peak to peak that dies
    # out slowly and irregularly (the passivity report): infeasible when the pair must come to
    # rest, feasible under a bound above its ripple, infeasible under one below it.
    p = Params(passivity_control="tdpa", uncertainty=1.0)
    gains = np.array([[810.3, 4.26]])
    tr = simulate(p, gains, engine="discrete", duration=1.0)
    assert classify(tr).label[0] == "undecided"
    rp = float(ripple(tr)[0])
    assert 0.5 < rp < 20
    box = as_bounds([(0.0, 2000.0), (0.0, 12.0)])
    for bound, ok in ((None, False), (2.0 * rp, True), (0.5 * rp, False)):
        obj = Objective(p, engine="discrete", duration=1.0,
                        constraints=Constraints(max_ripple=bound))
        problem = make_problem(obj, box)
        f, v = problem.evaluate(problem.encoding.encode(gains))
        assert (v[0] == 0) == ok, bound
        assert np.isfinite(f[0]) == ok


def test_ripple_is_infinite_once_diverged():
    tr = simulate(Params.case(2), [(1000.0, 12.0), (1.5, 0.7)], engine="discrete", duration=0.3)
    rp = ripple(tr)
    assert rp[0] == np.inf and np.isfinite(rp[1])
    n = tr.t.size
    assert rp[1] == np.ptp(tr.force[1, 3 * n // 4:])


def test_stiffest_within_a_ripple_bound_tightens_with_the_bound():
    p = Params(passivity_control="tdpa", uncertainty=1.0)
    box = as_bounds([(0.0, 600.0), (0.0, 3.0)])
    found = {}
    for bound in (0.05, 1.0):
        obj = Objective(p, engine="discrete", duration=0.5, metric="stiffness",
                        constraints=Constraints(max_ripple=bound))
        res = stiffest_wall(obj, box)
        assert res.success
        tr = simulate(p, [res.x], engine="discrete", duration=0.5)
        assert ripple(tr)[0] <= bound and classify(tr).label[0] != "diverges"
        found[bound] = res.x[0]
    assert found[0.05] < found[1.0]


def test_rollout_global_reports_a_status_per_lattice():
    problem = make_problem(Objective(Params(delay=0.002, coulomb=0.5, uncertainty=1.0),
                                     engine="discrete",
                                     duration=0.1), as_bounds([(0.0, 600.0), (0.0, 3.0)]))
    seen = []
    res = rollout_global(problem, grid=4, zooms=1, zoom_grid=3, polish=0, progress=seen.append)
    assert res.success and [s.nit for s in seen] == [1, 2]
    assert all(isinstance(s, Status) for s in seen)
    assert seen[-1].nfev == res.nfev and seen[-1].best_f == res.fun
    np.testing.assert_array_equal(seen[-1].best_x, res.x)         # genes, as the result's x
