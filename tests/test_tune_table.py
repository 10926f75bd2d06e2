"""The penetration a user feels and the readable table, through the command line: the peak
penetration in every row, table and file, its constraint, and the default table within 100
columns (the full one behind --wide)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hapticsim import Params, simulate

#: The installed console command, beside the interpreter that runs the tests.
BIN = Path(sys.executable).with_name("hapticsim")
SMALL = ["--engine", "discrete", "--population", "6", "--iterations", "3", "--quiet"]


def _table(out):
    """The table and the lines under it that say what it means, up to the files written."""
    return out[out.index("\nmethod "):out.index("\nwrote ")].strip("\n").splitlines()


# The linear run in the fast tier; the rollout-decided and robust runs (ten seconds each) slow.
@pytest.mark.parametrize("extra", [
    [], pytest.param(["--coulomb", "0.05"], marks=pytest.mark.slow),
    pytest.param(["--robust", "worst"], marks=pytest.mark.slow),
    pytest.param(["--max-ripple", "1", "--coulomb", "0.05"], marks=pytest.mark.slow)],
    ids=["linear", "friction", "robust", "ripple"])
def test_the_default_table_fits_100_columns_and_wide_has_every_column(run_cli, tmp_path, extra):
    rc, out, err = run_cli("tune.py", *SMALL, *extra, "--out", "n")
    assert rc in (0, 3), err
    table = _table(out)
    assert max(map(len, table)) <= 100
    head = table[0].split()
    assert head[:7] == ["method", "k", "c", "F_h/k", "peak", "t_s", "M_p"]
    # The units in brackets on a row of their own, under their columns.
    units = table[1]
    assert units.split()[:5] == ["[N/m]", "[N", "s/m]", "[m]", "[m]"]
    assert units.index("[m]") + 3 == table[0].index("F_h/k") + 5
    assert head[-2:] == ["gap", "verdict"] and "allD" not in head
    assert ("ripple" in head) == ("--max-ripple" in extra)
    doc = json.loads((tmp_path / "n/results.json").read_text())
    rows = {r["method"]: r for r in doc["methods"]}
    # Every row is in the table, in the order of the file.
    starts = [line.split()[0] for line in table[2:] if line[:1] not in (" ", "-")]
    assert starts[:len(rows)] == list(rows)
    rc, wide, err = run_cli("tune.py", *SMALL, *extra, "--wide", "--out", "w")
    assert rc in (0, 3), err
    wtable = _table(wide)
    for name in ("K", "B", "peak", "exact", "(5)", "(6)", "pass.", "allD", "ITAE mujoco",
                 "ITAE tf", "conf."):
        assert name in wtable[0]
    # --wide: one line per row, as wide as its header.
    assert "[N s/m]" in wtable[1] and "[N s^2]" in wtable[1]
    assert len(wtable[2]) == len(wtable[0]) > 150
    assert [line.split()[0] for line in wtable[3:3 + len(rows)]] == list(rows)
    # On the exact engine the rows are checked too, and both tables say so.
    checked = "checked over 3 s (10 x the horizon) on the exact engine itself"
    assert checked in " ".join(out.split()) and f"conf.: {checked}" in wide
    assert all(r["long"].keys() == {"discrete"} for r in doc["methods"] if r["feasible"])


def test_every_row_has_its_peak_penetration(run_cli, tmp_path):
    rc, out, err = run_cli("tune.py", *SMALL, "--out", "o")
    assert rc == 0, err
    doc = json.loads((tmp_path / "o/results.json").read_text())
    p = Params.case(2)
    for r in doc["methods"]:
        tr = simulate(p, [(r["stiffness"], r["damping"])], duration=0.3, engine="mujoco")
        # Read off the position of an independent rollout; a diverged run's is held at a bound.
        assert r["peak_penetration"] == pytest.approx((tr.x[0] - p.wall_position).max(),
                                                      rel=1e-8)
        assert r["metrics"]["peak_penetration"] == r["peak_penetration"]
        line = next(x for x in _table(out) if x.startswith(r["method"] + " "))
        assert ("diverged" in line.split()) == r["metrics"]["diverged"]
    assert doc["recommended"]["peak_penetration"] > 0


def test_max_peak_penetration_from_the_installed_command(tmp_path):
    exe = str(BIN)
    # Above the stiffest robust wall's peak at the default gain margin (0.52 m), below the ITAE
    # optimum's (1.5 m).
    bound = 0.6
    proc = subprocess.run([exe, "tune", *SMALL, "--max-peak-penetration", str(bound),
                           "--out", "o"], capture_output=True, text=True, cwd=tmp_path,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "o/results.json").read_text())
    rec = doc["recommended"]
    p = Params.case(2)
    tr = simulate(p, [(rec["stiffness"], rec["damping"])], duration=0.3, engine="mujoco")
    assert (tr.x[0] - p.wall_position).max() <= bound
    rows = {r["method"]: r for r in doc["methods"]}
    # The stiffest wall is within the bound too, and a row that breaks it says so.
    assert rows["stiffest"]["peak_penetration"] <= bound and rows["stiffest"]["feasible"]
    for r in doc["methods"]:
        assert ("max_peak_penetration" in r["violated"]) == (r["peak_penetration"] > bound)
    assert "constraints: peak penetration <= 0.6 m" in " ".join(proc.stdout.split())
    assert max(map(len, _table(proc.stdout))) <= 100


def test_the_help_says_which_penetration_each_flag_bounds(run_cli):
    _, out, _ = run_cli("tune.py", "--help")
    words = " ".join(out.split())
    assert "--max-penetration X the steady penetration F_h / k" in words
    assert "--max-peak-penetration X the peak penetration, the largest x - x_w" in words
    assert "--wide" in words


@pytest.mark.parametrize("value", ["-1", "0", "nan"])
def test_a_bad_peak_bound_is_one_line_exit_2(run_cli, tmp_path, value):
    rc, out, err = run_cli("tune.py", *SMALL, "--max-peak-penetration", value, "--out", "o")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "--max-peak-penetration (m) must be finite and > 0" in err
    assert not (tmp_path / "o").exists()


def test_simulate_prints_and_writes_the_peak(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--engine", "discrete", "--engine", "mujoco",
                           "--stiffness", "20", "--damping", "0.4", "--json", "s.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "s.json").read_text())
    p = Params.case(2)
    tr = simulate(p, [(20.0, 0.4)], duration=0.2, engine="discrete")
    peak = (tr.x[0] - p.wall_position).max()
    assert doc["metrics"]["peak_penetration"] == pytest.approx(peak, rel=1e-12)
    assert doc["engines"]["mujoco"]["metrics"]["peak_penetration"] == pytest.approx(peak,
                                                                                    rel=1e-8)
    assert peak > 1.5 * p.force / 20.0                # beyond the steady F_h / k
    lines = out.splitlines()
    head = next(line for line in lines if line.startswith("engine "))
    col = head.split().index("peak")
    row = next(line for line in lines if line.startswith("discrete "))
    assert float(row.split()[col + 0]) == pytest.approx(peak, rel=1e-3)


def test_simulate_peak_from_the_installed_command(tmp_path):
    exe = str(BIN)
    proc = subprocess.run([exe, "simulate", "--engine", "discrete", "--stiffness", "20",
                           "--damping", "0.4", "--json", "s.json"], capture_output=True,
                          text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "peak" in proc.stdout.splitlines()[next(
        i for i, line in enumerate(proc.stdout.splitlines()) if line.startswith("engine "))]
    doc = json.loads((tmp_path / "s.json").read_text())
    assert np.isfinite(doc["metrics"]["peak_penetration"])


def _row(regime, confirmed_regime):
    from hapticsim.tuning.confirm import Check
    from hapticsim.tuning.study import Row

    long = {"discrete": [{"regime": confirmed_regime, "describe": f"{confirmed_regime} at 1.2 s",
                          "ripple": None}]}
    check = Check(engines=None, horizon=3.0, long=long,
                  confirmed=confirmed_regime in ("settles", "steady-error"))
    return Row(method="ga", stiffness=100.0, damping=1.0, objective=1.0, nfev=1, metrics={},
               stability={}, stable_all_delta=True, cross_check={}, feasible=True,
               verdict="stable", regime={"regime": regime}, check=check)


@pytest.mark.parametrize("long, words", [
    ("settles", "stable, settles"),
    ("diverges", "stable, settles; not confirmed: over 3 s: discrete diverges at 1.2 s"),
])
def test_a_row_on_the_exact_engine_says_when_its_confirmation_fails(long, words):
    from hapticsim.cli.tune import _row_words

    # The tuning engine is the exact engine: no engine to agree with, the long run alone.
    assert _row_words(_row("settles", long), on_rollouts=False) == words
