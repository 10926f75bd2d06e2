"""The stiffness-transparency front: exactly stable, non-dominated points that a brute-force
epsilon-constraint grid cannot beat, and its files."""

import numpy as np
import pytest
from hapticsim.tuning.bounds import wide_bounds
from hapticsim.tuning.objective import Objective
from hapticsim.tuning.pareto import non_dominated, pareto_front
from hapticsim.tuning.problem import feasible

from hapticsim import Params
from hapticsim.analysis.stability import stable_over_uncertainty


def test_non_dominated_by_hand():
    k = np.array([1.0, 2.0, 2.0, 3.0, 4.0, 4.0 * (1 + 1e-9)])
    m = np.array([1.0, 0.5, 2.0, 3.0, 2.5, 2.5])
    # (2, 0.5) dominates (1, 1) and (2, 2); (4, 2.5) dominates (3, 3); the two (4, 2.5) are one.
    assert non_dominated(k, m).tolist() == [False, True, False, False, True, False]


@pytest.mark.parametrize("params, robust", [
    pytest.param(Params.case(2), "none", marks=pytest.mark.slow),
    pytest.param(Params(delay=0.002, uncertainty=0.0), "none", marks=pytest.mark.slow),
    pytest.param(Params.case(2), "worst", marks=pytest.mark.slow),
])
def test_front_is_stable_non_dominated_and_unbeaten(params, robust):
    o = Objective(params, engine="discrete", robust=robust)
    box = wide_bounds(o)
    front = pareto_front(o, box, points=8)
    k, m = front.stiffness, front.metric
    assert np.all(np.diff(k) > 0) and np.all(np.diff(m) > 0)   # stiffer costs transparency
    assert non_dominated(k, m).all()
    assert stable_over_uncertainty(params, k, front.damping, o.check_deltas()).all()
    assert np.all(front.spectral_radius < 1)
    # The last point is the stiffest stable wall; the first the objective's optimum.
    from dataclasses import replace

    from hapticsim.tuning.stiffest import stiffest_wall
    top = stiffest_wall(replace(o, metric="stiffness", gain_margin=o.margin), box)
    assert k[-1] == pytest.approx(top.x[0], rel=1e-9)
    # Brute-force epsilon constraint: no grid pair at least as stiff as a front point does
    # better than it (by more than the global search's 0.2 % tolerance).
    kk = np.geomspace(1e-3 * box.upper[0], box.upper[0], 140)
    cc = np.geomspace(1e-3 * box.upper[1], box.upper[1], 140)
    K, C = np.meshgrid(kk, cc)
    g = np.column_stack([K.ravel(), C.ravel()])
    g = g[feasible(o, g)]
    f = o(g)
    for ki, mi in zip(k[:-1], m[:-1]):
        assert mi <= f[g[:, 0] >= ki].min() * (1 + 0.002 + 1e-9)


def test_pareto_files(run_cli, tmp_path):
    rc, out, err = run_cli("tune.py", "--engine", "discrete", "--quiet", "--out", "o",
                           "--method", "mpso", "--iterations", "5", "--pareto",
                           "--pareto-points", "5")
    assert rc == 0
    lines = (tmp_path / "o" / "pareto.csv").read_text().splitlines()
    assert lines[0] == "stiffness,damping,itae,spectral_radius,passive,floor"
    rows = [list(map(float, line.split(",")[:4])) for line in lines[1:]]
    assert len(rows) >= 3 and all(r[3] < 1 for r in rows)
    assert (tmp_path / "o" / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    assert "Pareto front" in out


def test_stiffness_objective_has_no_front(run_cli):
    rc, out, err = run_cli("tune.py", "--engine", "discrete", "--quiet", "--out", "o",
                           "--objective", "stiffness", "--pareto")
    assert rc == 2 and "transparency metric" in err
