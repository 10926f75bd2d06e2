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
    assert [r.method for r in rows] == ["global", "mpso", "stiffest", "paper-zn", "paper-ga",
                                        "paper-mpso"]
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
    from hapticsim.tuning.study import Study, assess_pair

    p = Params(mass=0.05, device_damping=0.05, delay=0.002, uncertainty=0.0, coulomb=0.2)
    obj = Objective(p, engine="mujoco", duration=0.3, constraints=Constraints(max_ripple=20.0))
    row = assess_pair(obj, "by-hand", [3363.4, 14.7])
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
    from hapticsim.tuning.study import _reference_holds, assess_pair

    obj = Objective(Params(delay=0.01, uncertainty=1.0), engine="discrete", duration=0.3)
    box = as_bounds([(0.0, 3000.0), (0.0, 20.0)])
    rows = [assess_pair(obj, "global", [2900.0, 0.1]), assess_pair(obj, "mpso", [1.6, 0.7])]
    assert not rows[0].feasible and rows[1].feasible
    out = _reference_holds(obj, box, rows, None)
    assert [r.method for r in out].count("global") == 1
    assert next(r for r in out if r.method == "global").feasible


#: The device of issue 29: a 40 g device at 2 kHz with a filtered velocity and an amplifier lag.
ISSUE_DEVICE = Params(mass=0.04, device_damping=0.03, period=0.0005, delay=0.0015,
                      uncertainty=0.0, velocity_filter="first-order", velocity_cutoff=100.0,
                      amplifier_bandwidth=500.0)


@pytest.fixture(scope="module")
def edge_studies():
    """The stiffest wall of the issue's device on the exact engine: with the default gain
    margin, and with none (the boundary itself)."""
    out = {}
    for margin in (None, 1.0):
        obj = Objective(ISSUE_DEVICE, engine="discrete", metric="stiffness", gain_margin=margin)
        out[margin] = run_study(obj, ["global"], baselines=False, walls=False)
    return out


def test_the_stiffest_wall_keeps_its_gain_margin_and_settles(edge_studies):
    from hapticsim.tuning.objective import DEFAULT_GAIN_MARGIN

    from hapticsim.analysis.stability import stable
    from hapticsim.analysis.stability_map import boundary_stiffness

    study = edge_studies[None]
    rec = study.recommended
    assert rec is not None and rec.method == "global" and rec.confirmed
    g = DEFAULT_GAIN_MARGIN
    # The boundary at its damping, from the root test's own boundary routine: the wall is at
    # most 1/G of it, G k is stable and G k (1 + 1e-4) is not.
    edge = float(boundary_stiffness(ISSUE_DEVICE, [rec.damping], rtol=1e-9)[0])
    assert edge == pytest.approx(1959.9, rel=1e-4)        # the issue's number, at c = 9.74
    assert rec.damping == pytest.approx(9.74, rel=1e-3)
    assert rec.stiffness <= edge / g * (1 + 1e-6)
    assert stable(ISSUE_DEVICE, g * rec.stiffness, rec.damping)
    assert not stable(ISSUE_DEVICE, g * rec.stiffness * (1 + 1e-4), rec.damping)
    b = study.boundary()
    assert b["stiffness"] == pytest.approx(edge, rel=1e-6) and b["damping"] == rec.damping
    assert b["gain_margin"] == pytest.approx(g, rel=1e-5)
    # It comes to rest on the tuning horizon and over the confirmation horizon (10 x), with a
    # force ripple under 2 % of F_h.
    from hapticsim.analysis.metrics import ripple
    from hapticsim.analysis.regime import classify

    from hapticsim import simulate

    fh = abs(ISSUE_DEVICE.force)
    assert rec.regime["regime"] == "settles"
    assert rec.check.horizon == pytest.approx(3.0)
    assert all(r["regime"] == "settles" for r in rec.check.long["discrete"])
    for horizon in (0.3, 3.0):      # independently of the study's own rollouts
        tr = simulate(ISSUE_DEVICE, [(rec.stiffness, rec.damping)], duration=horizon,
                      engine="discrete")
        assert classify(tr).label[0] == "settles" and ripple(tr)[0] < 0.02 * fh
    line = study.verdict()
    assert "with a gain margin of 2" in line
    assert (f"the boundary (the Z-width's edge, never a wall to render) at c = "
            f"{rec.damping:.6g} N s/m is k = {edge:.6g} N/m") in line


def test_a_wall_that_limit_cycles_is_never_recommended(edge_studies):
    # At the boundary itself (gain margin 1) the root test says stable (spectral radius
    # 1 - 1e-9) and the wall rings for ever: the study recommends nothing rather than that, and
    # says why.
    study = edge_studies[1.0]
    row = study.rows[0]
    assert row.feasible and row.stability["exact_stable"]
    assert row.stability["spectral_radius"] > 1 - 1e-6
    assert row.regime["regime"] == "limit-cycle"
    assert [r["regime"] for r in row.check.long["discrete"]] == ["limit-cycle"]
    assert not row.at_rest and not row.confirmed
    assert study.recommended is None and study.boundary() is None
    line = study.verdict()
    assert line.startswith("no pair recommended: every feasible row fails its confirmation")
    assert "global: over 3 s: discrete limit-cycle (" in line


@pytest.mark.parametrize("rho, words", [
    (0.9999999988, "0.99999999880"), (0.997802, "0.997802"), (1.0, "1"),
    (1.0000012, "1.00000120")])
def test_radius_words_tell_the_edge_from_one(rho, words):
    from hapticsim.tuning.study import radius_words

    assert radius_words(rho) == words


@pytest.mark.parametrize("travel, warned", [(0.1, True), (5.0, False)])
def test_a_wall_beyond_the_travel_is_said_to_be_useless(travel, warned):
    # The paper's case 2 ITAE optimum: k = 1.58 N/m, a 5 N push 3.16 m inside the wall.
    obj = Objective(Params(uncertainty=1.0, delay=0.01), engine="discrete")
    study = run_study(obj, ["global"], baselines=False, walls=False, travel=travel)
    rec = study.recommended
    assert rec.penetration == pytest.approx(5.0 / rec.stiffness) and rec.penetration > 3.0
    w = study.warnings()
    line = study.verdict()
    assert f"penetration: steady F_h / k = {rec.penetration:.4g} m, peak " in line
    if not warned:
        assert w == [] and "WARNING" not in line
        return
    assert [x["kind"] for x in w] == ["penetration"]
    assert w[0]["steady"] == rec.penetration and w[0]["peak"] == rec.peak_penetration
    assert w[0]["travel"] == travel and w[0]["exceeded"] == ["steady", "peak"]
    assert f"WARNING: {w[0]['words']}" in line
    assert "beyond the device's travel of 0.1 m" in line


@pytest.mark.parametrize("travel", [0.0, -1.0, float("nan"), float("inf")])
def test_the_travel_must_be_a_length(travel):
    from hapticsim.loop.params import ParameterError

    obj = Objective(Params(uncertainty=1.0, delay=0.01), engine="discrete")
    with pytest.raises(ParameterError, match="travel must be a finite length > 0 m"):
        run_study(obj, ["global"], travel=travel)


@pytest.mark.slow
def test_the_stiffest_wall_with_its_margin_settles_on_mujoco():
    # The issue's command on MuJoCo: the recommended wall (the stiffness objective's global
    # pair, searched on the exact engine) comes to rest on MuJoCo and on the exact engine over
    # the confirmation horizon, the engines agree, and the force ripple is under 2 % of F_h.
    from hapticsim.tuning.bounds import wide_bounds
    from hapticsim.tuning.stiffest import stiffest_wall
    from hapticsim.tuning.study import assess_pair

    obj = Objective(ISSUE_DEVICE, engine="mujoco", metric="stiffness")
    res = stiffest_wall(obj, wide_bounds(obj))
    row = assess_pair(obj, "global", res.x)
    assert row.confirmed and row.check.agree
    fh = abs(ISSUE_DEVICE.force)
    for engine in ("mujoco", "discrete"):
        (long,) = row.check.long[engine]
        assert long["regime"] == "settles" and long["ripple"] < 0.02 * fh


def test_a_row_keeps_the_rollouts_it_was_scored_with(robust_study):
    # The rollout a row keeps is the one its metrics and plots read: the same bits as the pair
    # simulated afresh, its ITAE the row's own, and a row read back without rollouts (as from a
    # checkpoint) gets the same trajectory from Study.rollouts.
    from dataclasses import replace

    from hapticsim import compute_metrics, simulate

    o = robust_study.objective
    for row in robust_study.rows:
        fresh = simulate(o.params, [[row.stiffness, row.damping]], engine=o.engine,
                         duration=o.duration)
        kept = row.runs[o.engine]
        np.testing.assert_array_equal(kept.x, fresh.x)
        np.testing.assert_array_equal(kept.force, fresh.force)
        assert row.metrics["itae"] == float(compute_metrics(fresh).itae[0])
        assert float(compute_metrics(row.runs["tf"]).itae[0]) == row.cross_check["tf"]
    bare = replace(robust_study, rows=[replace(r, runs={}) for r in robust_study.rows])
    for method, traj in bare.rollouts().items():
        kept = next(r for r in robust_study.rows if r.method == method).runs[o.engine]
        np.testing.assert_array_equal(traj.x, kept.x)


@pytest.mark.parametrize("advice", [None, {"box": "the BOX", "robust": "ROBUST"}])
def test_results_hold_the_rows_and_the_verdict_in_the_front_ends_words(robust_study, advice):
    import json

    from hapticsim.tuning.study import ADVICE

    doc = json.loads(json.dumps(robust_study.results(advice=advice), allow_nan=False))
    assert [m["method"] for m in doc["methods"]] == [r.method for r in robust_study.rows]
    assert doc["recommended"]["method"] == robust_study.recommended.method
    assert doc["reference"] == {"method": "global",
                                "objective": robust_study.reference.objective}
    words = robust_study.verdict()
    for key, phrase in (advice or {}).items():
        words = words.replace(ADVICE[key], phrase)
    assert doc["verdict"] == words
    assert "device" not in doc and "linear_checks" not in doc
