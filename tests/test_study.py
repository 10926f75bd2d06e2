"""The study's verdicts: a gap for every row, the recommended pair, and its stability."""

import numpy as np
import pytest
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.study import run_study, verdict

from hapticsim import Params
from hapticsim.analysis.stability import STABLE_RADIUS, spectral_radius


@pytest.fixture(scope="module")
def robust_study():
    obj = Objective(Params(delay=0.004, uncertainty=1.0), engine="discrete", robust="worst")
    return run_study(obj, ["mpso"], population=10, iterations={"mpso": 6})


def test_global_row_first_and_every_row_has_a_gap(robust_study):
    rows = robust_study.rows
    assert [r.method for r in rows] == ["global", "mpso", "stiffest", "paper-zn", "paper-ga", "paper-mpso"]
    ref = robust_study.reference
    assert ref is rows[0] and ref.gap == 0.0
    for r in rows:
        assert r.gap == pytest.approx(r.objective / ref.objective - 1.0, rel=1e-12)


def test_robust_recommendation_is_stable_for_every_delta(robust_study):
    rec = robust_study.recommended
    assert rec is not None and rec.feasible and rec.stable_all_delta
    assert rec.objective == min(r.objective for r in robust_study.rows if r.feasible)
    # Independently of the 41 values the project checks: 801 values of Delta, by eigenvalues.
    p = robust_study.objective.params
    rho = [float(spectral_radius(p.with_(uncertainty=d), rec.stiffness, rec.damping))
           for d in np.linspace(-1.0, 1.0, 801)]
    assert max(rho) < STABLE_RADIUS
    line = robust_study.verdict()
    assert line.startswith(f"recommended: k = {rec.stiffness:.6g} N/m")
    assert "stable for every Delta in [-1, 1]" in line and "certified within" in line


def test_unstable_rows_say_so_in_words(robust_study):
    for r in robust_study.rows:
        assert r.verdict == verdict(r.stability["exact_stable"], r.stable_all_delta, True)
        if not r.stability["exact_stable"]:
            assert r.verdict == "UNSTABLE" and not r.feasible
    assert any(r.verdict == "UNSTABLE" for r in robust_study.rows)   # the paper's gains
    assert verdict(True, False, True) == "UNSTABLE for some Delta"
    assert verdict(True, False, False) == "stable"


def test_nothing_stable_means_nothing_recommended():
    obj = Objective(Params.case(2), engine="discrete")
    study = run_study(obj, ["mpso"], bounds="table3", population=6, iterations={"mpso": 2})
    assert study.recommended is None and study.reference is None
    assert not study.stable_region_found
    assert all(r.gap is None and r.verdict == "UNSTABLE" for r in study.rows)
    assert study.verdict().startswith("no stable pair found: the box holds no exactly stable")


def test_friction_study_without_a_settling_pair_says_so():
    # Every pair of this box diverges even with friction (k far above what 0.05 N can hold).
    obj = Objective(Params(delay=0.01, coulomb=0.05, uncertainty=1.0), engine="discrete",
                    duration=0.2)
    st = run_study(obj, ["mpso"], bounds=[(5000.0, 6000.0), (0.0, 0.01)], population=4,
                   iterations={"mpso": 2}, baselines=False)
    assert st.recommended is None
    assert [r.method for r in st.rows] == ["mpso"] and st.rows[0].regime["regime"] == "diverges"
    assert st.verdict().startswith("no pair found that comes to rest (settles or holds a "
                                   "steady error) on discrete with Coulomb")


@pytest.mark.parametrize("grid, beaten", [(3, False), (5, True)], ids=["none-feasible", "worse"])
def test_a_reference_that_another_method_beats_goes_on_from_its_pair(monkeypatch, grid, beaten):
    # A lattice of 3 x 3 (5 x 5) points and no zoom or polish: a poor reference, which finds no
    # feasible pair (a worse one) while GA finds a better one. The global row must then go on
    # from GA's pair, so that every feasible row has a reference and no gap is negative.
    import hapticsim.tuning.tuner as tuner
    from hapticsim.tuning.rollout_search import rollout_global

    monkeypatch.setattr(tuner, "rollout_global",
                        lambda problem, **kw: rollout_global(problem, grid=grid, zooms=0,
                                                             polish=0, **kw))
    p = Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2)
    obj = Objective(p, engine="discrete", duration=0.2)
    study = run_study(obj, ["ga"], population=10, iterations={"ga": 6}, walls=False,
                      baselines=False)
    ref = study.reference
    assert ref is not None and study.rows[0] is ref
    cert = ref.result.extra["certificate"]
    ga = next(r for r in study.rows if r.method == "ga")
    assert ga.feasible and cert["continued_from"] == "ga" and cert["certified"] is False
    if beaten:
        assert ga.objective < cert["first_answer"]["objective"]
    else:
        assert cert["first_answer"] is None
    assert ref.objective <= ga.objective and ga.gap >= 0.0
    assert all(r.gap >= 0.0 for r in study.rows if r.feasible)


@pytest.mark.slow
def test_recommendation_needs_the_long_horizon_and_the_exact_engine():
    # Every row carries the exact engine's word and the 10-horizon confirmation; the
    # recommended row is confirmed on both engines, and the verdict says over how long.
    p = Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2)
    obj = Objective(p, engine="mujoco", duration=0.2)
    study = run_study(obj, ["mpso"], population=4, iterations={"mpso": 2}, walls=False,
                      baselines=False)
    for r in study.rows:
        assert r.check.horizon == pytest.approx(2.0)
        assert set(r.check.long) == {"mujoco", "discrete"}
        assert r.check.engines["agree"] and abs(r.check.engines["relative_difference"]) < 1e-6
    rec = study.recommended
    assert rec is not None and rec.confirmed
    assert "over 2 s: " in study.verdict() and "the exact engine agrees" in study.verdict()


def test_a_pair_the_long_horizon_refutes_is_not_recommended():
    # Under a 20 N ripple bound the new user's stiffest wall is feasible within 0.3 s (a 14 N
    # ripple, undecided), but it diverges at 1.533 s: the 3 s confirmation refutes it on both
    # engines, the row says so, and the study recommends nothing rather than that.
    from hapticsim.tuning.constraints import Constraints
    from hapticsim.tuning.study import Study, describe

    p = Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2)
    obj = Objective(p, engine="mujoco", duration=0.3, constraints=Constraints(max_ripple=20.0))
    row = describe(obj, "by-hand", [3363.4, 14.7])
    assert row.feasible and not row.confirmed
    assert "over 3 s: mujoco diverges at 1.533 s, discrete diverges at 1.533 s" in row.verdict
    study = Study(objective=obj, seed=0, bounds=((0, 4000), (0, 20)), rows=[row])
    assert study.recommended is None
    assert study.verdict().startswith("no pair recommended: every feasible row fails")


@pytest.mark.parametrize("kw, words", [
    ({"coulomb": 0.2}, "Coulomb friction f_c = 0.2 N makes the loop nonlinear"),
    ({"passivity_control": "tdpa"}, "passivity control tdpa makes the loop nonlinear"),
    ({"quantization": 1e-5, "velocity_filter": "adaptive-window"},
     "the adaptive-window velocity estimate makes the loop nonlinear"),
])
def test_the_rollout_note_names_what_makes_the_loop_nonlinear(kw, words):
    from hapticsim.tuning.study import rollout_note

    assert words in rollout_note(Params(uncertainty=1.0, **kw))


def test_a_continued_reference_search_leaves_one_global_row():
    # An infeasible global row (here an unstable pair) beside a feasible rival: the reference
    # search goes on from the rival and its row replaces the first, never stands beside it.
    from hapticsim.tuning.result import as_bounds
    from hapticsim.tuning.study import _reference_holds, describe

    obj = Objective(Params(delay=0.01, uncertainty=1.0), engine="discrete", duration=0.3)
    box = as_bounds([(0.0, 3000.0), (0.0, 20.0)])
    rows = [describe(obj, "global", [2900.0, 0.1]), describe(obj, "mpso", [1.6, 0.7])]
    assert not rows[0].feasible and rows[1].feasible
    out = _reference_holds(obj, box, rows, None)
    assert [r.method for r in out].count("global") == 1
    assert next(r for r in out if r.method == "global").feasible
