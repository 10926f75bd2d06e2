"""The scenario on the command line: the paper's cases as presets (--case), a device of the user's
own simulated as given, the first line that says what is simulated, each help's own defaults, the
Table 5 rows only where they mean something, and flags that would do nothing refused."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import statement

from hapticsim.cli import _common as _cli
from hapticsim.loop.paper import CASE1, CASE2, TABLE1
from hapticsim.loop.params import Params

BIN = Path(sys.executable).with_name("hapticsim")
SHORT = ("--engine", "discrete", "--duration", "0.05")


def _simulated(run_cli, tmp_path, *flags):
    """(the first statement, the params of --json) of ``simulate`` with ``flags``."""
    rc, out, err = run_cli("simulate.py", *SHORT, "--json", "s.json", *flags)
    assert rc == 0, err
    return statement(out), json.loads((tmp_path / "s.json").read_text())["params"]


@pytest.mark.parametrize("flags, expected", [
    ((), CASE2),                                           # no scenario flag: case 2
    (("--case", "1"), CASE1),
    (("--case", "2"), CASE2),
    (("--mass", "0.05"), Params(mass=0.05, uncertainty=0.0)),     # own device, as given
    (("--device-damping", "0.05", "--delay", "0.002"),
     Params(device_damping=0.05, delay=0.002, uncertainty=0.0)),
    (("--mass", "0.05", "--uncertainty", "1"), Params(mass=0.05, uncertainty=1.0)),
    (("--mass", "0.05", "--case", "2"), Params(mass=0.05, delay=0.01, uncertainty=1.0)),
    (("--case", "2", "--delay", "0.002"), Params(delay=0.002, uncertainty=1.0)),
    (("--mass", str(TABLE1.mass)), Params(uncertainty=0.0)),     # given, though the paper's
])
def test_cases_are_presets_and_an_own_device_is_simulated_as_given(run_cli, tmp_path, flags,
                                                                   expected):
    first, params = _simulated(run_cli, tmp_path, *flags)
    got = (params["mass"], params["device_damping"], params["delay"], params["uncertainty"])
    assert got == (expected.mass, expected.device_damping, expected.delay,
                   expected.uncertainty)
    # The first line states what is simulated: m_D = m (1 + psi Delta), eq. (4).
    m_d = expected.mass * (1 + expected.psi * expected.uncertainty)
    b_d = expected.device_damping * (1 + expected.omega * expected.uncertainty)
    assert first.startswith(f"simulated device: m_D = {m_d:.4g} kg, b_D = {b_d:.4g} N s/m, "
                            f"T = 1 ms, td = {expected.delay * 1e3:g} ms, Delta = "
                            f"{expected.uncertainty:g} (")
    own = {"--mass", "--device-damping"} & set(flags) and not {"--case", "--uncertainty"} & set(
        flags)
    assert ("your device as given" in first) == bool(own)


def test_a_model_is_an_own_device(run_cli, tmp_path):
    from hapticsim.plants.device import linearised

    model = Path(__file__).resolve().parents[1] / "models" / "phantom_premium.xml"
    first, params = _simulated(run_cli, tmp_path, "--model", model)
    assert params["uncertainty"] == 0.0
    m_eff = linearised(Params(uncertainty=0.0), model).mass
    assert f"m_D = {m_eff:.4g} kg" in first and "your device as given" in first


def test_every_simulating_command_offers_the_case_and_states_its_defaults(run_cli):
    for name in ("simulate", "tune", "map", "video", "workspace"):
        rc, out, _ = run_cli(f"{name}.py", "--help")
        text = " ".join(out.split())
        assert rc == 0 and "--case {1,2}" in text, name
        assert "a device of your own (--mass, --device-damping or --model given)" in text
    for name, defaults in (("simulate", CASE2), ("video", Params(delay=0.001, uncertainty=0.0)),
                           ("workspace", Params(delay=0.001, uncertainty=0.0))):
        text = " ".join(run_cli(f"{name}.py", "--help")[1].split())
        said = f"with td = {defaults.delay * 1e3:g} ms, Delta = {defaults.uncertainty:g}"
        assert said in text, name
        assert ("the paper's case 2" in text.split(said)[1][:30]) == (defaults == CASE2), name


def test_table5_rows_only_for_the_papers_device_or_on_request(run_cli, tmp_path):
    def methods(*flags):
        out = f"o{len(list(tmp_path.iterdir()))}"
        rc, _, err = run_cli("tune.py", *SHORT, "--method", "global", "--quiet", "--out", out,
                             *flags)
        assert rc in (0, 3), err
        doc = json.loads((tmp_path / out / "results.json").read_text())
        return [m["method"] for m in doc["methods"] if m["method"].startswith("paper-")]

    table5 = ["paper-zn", "paper-ga", "paper-mpso"]
    assert methods() == table5
    assert methods("--mass", "0.05") == []
    assert methods("--mass", "0.05", "--paper-gains") == table5
    assert methods("--no-paper-gains") == []

    def points(*flags):
        rc, _, err = run_cli("map.py", "--empirical", "0", "--json", "m.json", *flags)
        assert rc == 0, err
        return [p["label"] for p in json.loads((tmp_path / "m.json").read_text())["points"]]

    assert points() == ["paper zn", "paper ga", "paper mpso"]
    assert points("--device-damping", "0.05") == []
    assert points("--device-damping", "0.05", "--paper-gains") == ["paper zn", "paper ga",
                                                                    "paper mpso"]


@pytest.mark.parametrize("flag, value, instead", [("--delay", "0.002", "--delays"),
                                                  ("--uncertainty", "0", "--deltas"),
                                                  ("--period", "0.002", "--periods")])
def test_sweep_refuses_a_flag_it_would_ignore(run_cli, tmp_path, flag, value, instead):
    rc, out, err = run_cli("sweep.py", flag, value, "--csv", "s.csv")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{flag} cannot set it" in err and f"give {instead} {value}" in err
    assert not any(tmp_path.iterdir())


def test_sweep_of_an_own_device_is_at_delta_0(run_cli, tmp_path):
    rc, out, err = run_cli("sweep.py", "--delays", "0.001", "--population", "4", "--iterations",
                           "1", "--quiet", "--mass", "0.05", "--csv", "s.csv", "--png", "s.png",
                           "--zwidth-png", "z.png")
    assert rc == 0, err
    assert "Delta = 0 (your device as given" in statement(out)
    row = (tmp_path / "s.csv").read_text().splitlines()[1].split(",")
    assert float(row[2]) == 0.0                       # the uncertainty column of the only cell


def _checkpoint(run_cli, tmp_path, monkeypatch, out, *flags):
    """A finished tune run in ``out`` with its checkpoint left in place (as an interrupted run
    leaves it)."""
    from hapticsim.tuning import checkpoint

    monkeypatch.setattr(checkpoint, "remove", lambda folder: None)
    rc, _, err = run_cli("tune.py", *SHORT, "--method", "global", "--quiet", "--out", out,
                         *flags)
    assert rc in (0, 3), err
    monkeypatch.undo()
    assert checkpoint.exists(tmp_path / out)


def test_resume_refuses_a_changed_scenario_or_method(run_cli, tmp_path, monkeypatch):
    _checkpoint(run_cli, tmp_path, monkeypatch, "run", "--mass", "0.05")
    before = (tmp_path / "run" / "results.json").read_bytes()
    for flags, named in ((("--mass", "0.2"), "--mass"), (("--case", "2"), "--case"),
                         (("--seed", "1", "--engine", "mujoco"), "--engine, --seed"),
                         (("--out", "elsewhere"), "--out")):
        rc, out, err = run_cli("tune.py", "--resume", "run", *flags)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert f"--resume continues the saved run's scenario and methods; {named} cannot" in err
        assert (tmp_path / "run" / "results.json").read_bytes() == before
        assert not (tmp_path / "elsewhere").exists()
    # The same values, and the flags of where it computes, are no change: it resumes, and the
    # own device stays at Delta = 0 as the first run resolved it.
    rc, out, err = run_cli("tune.py", "--resume", "run", "--mass", "0.05", "--quiet")
    assert rc in (0, 3), err
    assert json.loads((tmp_path / "run" / "results.json").read_text())["params"][
        "uncertainty"] == 0.0
    assert "Delta = 0 (your device as given" in statement(out)


def test_given_records_only_the_flags_on_the_command_line():
    p = _cli.Parser()
    _cli.add_scenario_args(p)
    args = p.parse_args(["--mass", "0.01", "--wall", "one-sided"])
    assert _cli.given(args) == {"mass", "wall"}
    assert _cli.given(p.parse_args([])) == frozenset()


@pytest.mark.slow
def test_the_installed_command_simulates_an_own_device_as_given(tmp_path):
    def cmd(*args):
        proc = subprocess.run([str(BIN), *args], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300)
        return proc.returncode, proc.stdout, proc.stderr

    rc, out, err = cmd("simulate", *SHORT, "--mass", "0.05", "--device-damping", "0.05",
                       "--delay", "0.002")
    assert rc == 0, err
    assert statement(out).startswith("simulated device: m_D = 0.05 kg, b_D = 0.05 N s/m, "
                                      "T = 1 ms, td = 2 ms, Delta = 0 (your device")
    rc, _, err = cmd("sweep", "--delay", "0.002")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--delays" in err
    rc, _, err = cmd("tune", "--resume", "nowhere", "--mass", "0.2")
    assert rc == 2 and len(err.strip().splitlines()) == 1
    rc, out, _ = cmd("video", "--help")
    assert rc == 0 and "td = 1 ms, Delta = 0" in " ".join(out.split())
