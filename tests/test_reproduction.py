"""The committed paper-reproduction report is what the generator produces."""

import json
from pathlib import Path

import pytest

from hapticsim.reports.paper import render_markdown

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "reports" / "paper_reproduction.json"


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


def test_committed_markdown_is_rendered_from_its_data():
    data = json.loads(COMMITTED.read_text())
    assert (ROOT / "reports" / "paper_reproduction.md").read_text() == render_markdown(data)
