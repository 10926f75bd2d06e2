"""The study's verdicts: a gap for every row, the recommended pair, and its stability."""

import numpy as np
import pytest

from hapticsim import Params
from hapticsim.stability import STABLE_RADIUS, spectral_radius
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.study import run_study, verdict


@pytest.fixture(scope="module")
def robust_study():
    obj = Objective(Params(delay=0.004), engine="discrete", robust="worst")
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
    obj = Objective(Params(), engine="discrete")
    study = run_study(obj, ["mpso"], bounds="table3", population=6, iterations={"mpso": 2})
    assert study.recommended is None and study.reference is None
    assert not study.stable_region_found
    assert all(r.gap is None and r.verdict == "UNSTABLE" for r in study.rows)
    assert study.verdict().startswith("no stable pair found: the box holds no exactly stable")


def test_friction_study_without_a_settling_pair_says_so():
    # Every pair of this box diverges even with friction (k far above what 0.05 N can hold).
    obj = Objective(Params(delay=0.01, coulomb=0.05), engine="discrete", duration=0.2)
    st = run_study(obj, ["mpso"], bounds=[(5000.0, 6000.0), (0.0, 0.01)], population=4,
                   iterations={"mpso": 2}, baselines=False)
    assert st.recommended is None
    assert [r.method for r in st.rows] == ["mpso"] and st.rows[0].regime["regime"] == "diverges"
    assert st.verdict().startswith("no pair found that settles on discrete with Coulomb")
