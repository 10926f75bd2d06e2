"""The committed paper-reproduction report holds what the physics gives: its cheap numbers
recomputed by independent routes (fast), and the whole report regenerated on a small budget
against the committed copy (slow)."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from hapticsim import compute_metrics, simulate
from hapticsim.loop.paper import CASE1, CASE2, TABLE5

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "reports" / "paper_reproduction.json"
CASES = {"case1": CASE1, "case2": CASE2}


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("report")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "report.py"), "--out", str(out),
         "--population", "6", "--iterations", "2", "--budget", "12", "--empirical", "3",
         "--samples", "600", "--quiet"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.slow
def test_files_written(regenerated):
    md = (regenerated / "paper_reproduction.md").read_text()
    assert md.startswith("# Reproducing") and "## 6. Conclusion" in md
    assert "## 5. What a wall designer gets" in md
    figs = sorted(p.name for p in (regenerated / "figures").glob("*.png"))
    assert len(figs) == 9 and "fig_pareto_case2.png" in figs
    for name in figs:                    # every figure the report links exists
        assert f"figures/{name}" in md


@pytest.mark.slow
def test_table5_rows_and_verdicts_match_the_committed_copy(regenerated):
    new = json.loads((regenerated / "paper_reproduction.json").read_text())
    old = json.loads(COMMITTED.read_text())
    for case in ("case1", "case2"):
        for name in ("zn", "ga", "mpso"):
            a, b = new["table5"][case][name], old["table5"][case][name]
            assert a["stability"]["exact_stable"] == b["stability"]["exact_stable"]
            for key in ("condition5", "condition6", "passive"):
                assert a["stability"][key] == b["stability"][key]
            assert a["stable_all_delta"] == b["stable_all_delta"]
            assert a["stability"]["spectral_radius"] == pytest.approx(
                b["stability"]["spectral_radius"], rel=1e-9)
            for engine in ("mujoco", "tf_taylor", "tf_lag"):
                for metric in ("itae", "overshoot"):
                    assert a[engine][metric] == pytest.approx(b[engine][metric], rel=1e-6)
                assert (a[engine]["settling_time"] is None) == (b[engine]["settling_time"] is None)
        assert new["maps"][case]["max_stable_stiffness"] == pytest.approx(
            old["maps"][case]["max_stable_stiffness"], rel=1e-6)


@pytest.fixture(scope="module")
def committed():
    return json.loads(COMMITTED.read_text())


def _radius(params, k: float, c: float) -> float:
    """The largest |root| of the loop's characteristic polynomial, built here from transfer
    functions instead of the closed-loop matrix the report's radius comes from: the ZOH plant
    N(z) / D(z) of 1 / (m_D s^2 + b_D s) (eq. 4: m_D = m (1 + psi Delta), b_D = b (1 + Omega
    Delta)), the backward-difference law (k + c / T) - (c / T) z^-1 and d samples of delay, so
    z^(d+1) D(z) + ((k + c / T) z - c / T) N(z) = 0."""
    m = params.mass * (1.0 + params.psi * params.uncertainty)
    b = params.device_damping * (1.0 + params.omega * params.uncertainty)
    num, den, _ = signal.cont2discrete(([1.0], [m, b, 0.0]), params.period, method="zoh")
    num = np.trim_zeros(np.ravel(num), "f")
    d = round(params.delay / params.period)
    law = [k + c / params.period, -c / params.period]
    char = np.polyadd(np.polymul(den, np.r_[1.0, np.zeros(d + 1)]), np.polymul(law, num))
    return float(np.max(np.abs(np.roots(char))))


def test_committed_table5_verdicts_follow_from_the_characteristic_polynomial(committed):
    for case, p in CASES.items():
        b, T, td = p.effective_damping, p.period, p.delay
        for name, row in TABLE5.items():
            k, c = row.gains.stiffness, row.gains.damping
            got = committed["table5"][case][name]["stability"]
            rho = _radius(p, k, c)
            # Two exact routes to the same roots: they agree to round-off.
            assert got["spectral_radius"] == pytest.approx(rho, rel=1e-9), (case, name)
            assert got["exact_stable"] == (rho < 1.0)
            assert got["condition5"] == (k < (b + c) / (T / 2 + td))          # eq. (5)
            assert got["condition6"] == (b + c > k * T / 2)                    # eq. (6)
        for name, row in TABLE5.items():   # the printed (K, B) read the other way round
            k, c = row.gains.damping, row.gains.stiffness
            swapped = committed["misprints"]["swapped_K_B_exact_stable"][name][case]
            assert swapped == (_radius(p, k, c) < 1.0)


def test_committed_table5_rollouts_match_the_exact_discrete_engine(committed):
    # MuJoCo (RK4, one step a period) follows the exact ZOH loop to below 1e-6 of the response
    # (docs/measurements.md), so ITAE and overshoot agree to that, and the settling and
    # divergence instants to a sample.
    duration = committed["settings"]["duration"]
    for case, p in CASES.items():
        for name, row in TABLE5.items():
            got = committed["table5"][case][name]["mujoco"]
            traj = simulate(p, [row.gains], engine="discrete", duration=duration)
            m = compute_metrics(traj).row(0)
            assert got["itae"] == pytest.approx(m["itae"], rel=1e-6), (case, name)
            assert got["overshoot"] == pytest.approx(m["overshoot"], rel=1e-6), (case, name)
            for key, exact in (("settling_time", m["settling_time"]),
                               ("diverged_at", traj.diverged_at(0))):
                assert (got[key] is None) == (exact is None), (case, name, key)
                if exact is not None:
                    assert abs(got[key] - exact) <= p.period * 1.001, (case, name, key)


def test_committed_largest_stable_stiffness_is_on_the_boundary(committed):
    for case, p in CASES.items():
        k, c = (committed["maps"][case][key] for key in ("max_stable_stiffness",
                                                          "damping_at_max"))
        assert _radius(p, k * (1 - 1e-3), c) < 1.0 < _radius(p, k * (1 + 1e-3), c)
        # It is the largest over every damping: a part in 1000 stiffer is unstable for all c.
        assert min(_radius(p, k * (1 + 1e-3), x) for x in np.linspace(0.0, 5 * c, 201)) > 1.0


def test_committed_passive_limits_are_the_analytic_bound(committed):
    # A pure spring with d delayed samples is passive for k < 2 b / ((2 d + 1) T) (docs/loop.md,
    # the Dirichlet kernel at 0), for every Delta at the smallest damping b (1 - Omega).
    for label, row in committed["walls"]["stiffest"].items():
        td = float(label.removesuffix(" ms")) * 1e-3
        p = CASE2.with_(delay=td)
        bound = 2 * p.device_damping * (1 - p.omega) / ((2 * p.delay_samples + 1) * p.period)
        assert row["passive_limit_at_c0"] == pytest.approx(bound, rel=1e-8), label
