"""scripts/simulate.py end to end, and its answers to bad input."""

import csv
import json

import numpy as np
import pytest


def test_writes_csv_json_plot(run_cli, tmp_path):
    (tmp_path / "o").mkdir()              # a file flag writes into an existing folder
    rc, out, err = run_cli("simulate.py", "--stiffness", 30, "--damping", 0.8,
                              "--engine", "mujoco", "--engine", "discrete", "--engine", "tf",
                              "--duration", 0.1, "--csv", "o/r.csv", "--json", "o/r.json",
                              "--plot", "o/r.png")
    assert rc == 0, err
    assert "exact stable" in out and "mujoco" in out and "tf" in out
    doc = json.loads((tmp_path / "o/r.json").read_text())
    assert set(doc["metrics"]) >= {"itae", "iae", "ise", "itse", "settling_time", "overshoot"}
    assert set(doc["stability"]) == {"exact_stable", "spectral_radius", "condition5",
                                     "condition6", "passive", "passive_all_delta",
                                     "required_damping", "passivity_applies"}
    assert doc["diverged_at"] is None and doc["params"]["delay"] == 0.01
    assert doc["gains"]["stiffness"] == 30 and doc["gains"]["paper_B"] == 30
    assert set(doc["engines"]) == {"mujoco", "discrete", "tf"}
    with open(tmp_path / "o/r_mujoco.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x", "v", "force", "error"] and len(rows) == 101
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(data[:, 0], np.arange(100) * 1e-3, atol=1e-15)
    np.testing.assert_allclose(data[:, 3] + data[:, 4], 5.0)          # F_f + e = F_h
    assert (tmp_path / "o/r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_undefined_entry_is_null_in_the_json(run_cli, tmp_path):
    # The passivity damping of the ideal velocity is not defined (NaN in the library): the file
    # stays valid JSON, with null there, and the defined entries beside it.
    rc, out, err = run_cli("simulate.py", "--engine", "discrete", "--velocity", "true",
                           "--duration", 0.05, "--json", "v.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "v.json").read_text())
    assert doc["stability"]["required_damping"] is None
    assert isinstance(doc["stability"]["spectral_radius"], float)


@pytest.mark.parametrize("name", ["zn", "ga", "mpso"])
def test_paper_gains_flag(run_cli, tmp_path, name):
    rc, _, err = run_cli("simulate.py", "--paper-gains", name, "--engine", "discrete",
                            "--json", "p.json", "--duration", 0.05)
    assert rc == 0, err
    g = json.loads((tmp_path / "p.json").read_text())["gains"]
    table5 = {"zn": (12, 1000), "ga": (4.26, 810.30), "mpso": (10.04, 1245.7)}[name]
    assert (g["paper_K"], g["paper_B"]) == table5 and g["damping"] == table5[0]


def test_diverging_run_is_reported_not_crashed(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--paper-gains", "zn", "--engine", "mujoco",
                              "--json", "d.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "d.json").read_text())
    assert 0 < doc["diverged_at"] < 0.2 and doc["metrics"]["diverged"]
    assert "UNSTABLE" in out and "NaN" not in out and "nan" not in out


@pytest.mark.parametrize("args, words", [
    (["--mass", "-1"], ["mass", "> 0"]),
    (["--delay", "0.0015"], ["delay", "whole number of periods"]),
    (["--stiffness", "nan", "--damping", "1"], ["stiffness", "finite"]),
    (["--stiffness", "10"], ["--damping", "together"]),
    (["--uncertainty", "2"], ["uncertainty", "[-1, 1]"]),
    (["--period", "0"], ["period", "> 0"]),
    (["--duration", "0"], ["duration"]),
    (["--engine", "bullet"], ["--engine", "invalid choice"]),
    (["--mass", "abc"], ["--mass", "invalid float"]),
    (["--json", "/proc/nope/r.json"], ["--json", "does not exist"]),
])
def test_bad_input_one_line_exit_2(run_cli, tmp_path, args, words):
    rc, out, err = run_cli("simulate.py", *args, "--csv", "never.csv")
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "never.csv").exists()


def test_unwritable_folder(run_cli, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    import os

    if os.access(ro, os.W_OK):  # root ignores permission bits; use a path under a file
        target = tmp_path / "afile"
        target.write_text("x")
        path = target / "r.json"
    else:
        path = ro / "r.json"
    rc, _, err = run_cli("simulate.py", "--json", path, "--engine", "discrete")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--json" in err


def test_coulomb_friction_regime_in_table_and_json(run_cli, tmp_path):
    # Linearly unstable (td = 2 ms), held by 1 N of friction: the root test's verdict is marked
    # as the linear part's, and the rollouts' regime is the verdict.
    rc, out, err = run_cli("simulate.py", "--stiffness", 300, "--damping", 0.3, "--delay", 0.002,
                           "--uncertainty", 0, "--coulomb", 1.0, "--engine", "mujoco",
                           "--engine", "discrete", "--duration", 0.5, "--json", "f.json")
    assert rc == 0, err
    assert "not applicable with Coulomb friction" in " ".join(out.split()) and "regime" in out
    doc = json.loads((tmp_path / "f.json").read_text())
    assert doc["params"]["coulomb"] == 1.0
    # Stuck 0.2 N short of F_h (within f_c = 1 N, outside the 0.1 N band): a steady error.
    assert doc["regime"] == "steady-error" and doc["stability"]["exact_stable"] is False
    assert doc["stability"]["applies"] is False and "linear part" in doc["stability"]["note"]
    assert {e: r["regime"] for e, r in doc["engines"].items()} == {"mujoco": "steady-error",
                                                                     "discrete": "steady-error"}
    e = doc["engines"]["mujoco"]["steady_error"]
    assert 0.1 < abs(e) <= 1.0 and f"steady-error (e = {e:.3g} N)" in out
    # MuJoCo is checked against the exact engine, and agrees.
    assert doc["engines_agree"]["agree"] is True and "exact engine: agrees" in out


def test_undecided_says_so_and_how_to_extend(run_cli, tmp_path):
    # The new user's stiffest wall: undecided within 0.3 s, diverging at 1.533 s over 2 s, on
    # both engines, with the diverged column and the regime saying the same.
    args = ("--stiffness", 3363.4, "--damping", 14.7, "--delay", 0.002, "--uncertainty", 0,
            "--mass", 0.05, "--device-damping", 0.05, "--coulomb", 0.2, "--engine", "mujoco",
            "--engine", "discrete")
    rc, out, err = run_cli("simulate.py", *args, "--duration", 0.3)
    assert rc == 0, err
    assert out.count("undecided within 0.3 s (--duration to extend)") == 2
    assert "settles" not in out.split("regime", 2)[-1].split("\n")[1]
    rc, out, err = run_cli("simulate.py", *args, "--duration", 2, "--json", "u.json")
    doc = json.loads((tmp_path / "u.json").read_text())
    for r in doc["engines"].values():
        assert r["regime"] == "diverges" and r["diverged_at"] == pytest.approx(1.533)
    assert out.count("1.533 s   diverges at 1.533 s") == 2


def test_limit_cycle_reported_with_amplitude_and_frequency(run_cli, tmp_path):
    rc, out, err = run_cli("simulate.py", "--stiffness", 200, "--damping", 0.3, "--delay", 0,
                           "--uncertainty", 0, "--coulomb", 0.05, "--quantization", 3e-3,
                           "--engine", "discrete", "--duration", 3.0, "--json", "c.json")
    assert rc == 0, err
    doc = json.loads((tmp_path / "c.json").read_text())
    assert doc["regime"] == "limit-cycle"
    lc = doc["limit_cycle"]
    assert 0 < lc["amplitude"] < 3e-3 and 10 < lc["frequency"] < 500
    assert "limit-cycle (" in out and " Hz)" in out
