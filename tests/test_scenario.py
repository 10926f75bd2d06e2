"""The scenario travels with its results (hapticsim.output.scenario).

A results file records its whole scenario; Params and the scenario come back from it bit for
bit; ``video``, ``map`` and ``simulate`` given ``--results`` simulate exactly that scenario, so
the numbers they print are the tune run's (compared here number for number, on a device that is
neither the paper's nor the commands' default: 40 g, 0.03 N s/m, T = 0.5 ms, td = 1.5 ms); a flag
that contradicts the scenario, and a model file changed since the run, are refused in one line
with exit 2.
"""

import contextlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import statement

from hapticsim import stability
from hapticsim.loop.params import ParameterError, Params
from hapticsim.output.io import json_text
from hapticsim.output.scenario import Scenario, file_sha256, read_results

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "tests" / "fixtures" / "planar_arm.xml"

#: The trial's device, tuned on the exact engine (a small search: the rows are what matter).
DEVICE = ("--mass", "0.04", "--device-damping", "0.03", "--period", "0.0005", "--delay",
          "0.0015", "--uncertainty", "0")
TUNE = ("--engine", "discrete", *DEVICE, "--population", "8", "--iterations", "5", "--quiet")


def _params_cases():
    base = dict(uncertainty=0.0, delay=0.002)
    return [
        Params(**base),
        Params(mass=0.04, device_damping=0.03, period=0.0005, delay=0.0015, uncertainty=0.0),
        # Values with no short decimal form, as round-off leaves them.
        Params(mass=0.1 + 0.2, device_damping=1.0 / 3.0, period=1e-3, delay=0.003,
               uncertainty=-0.7, psi=0.123456789012345678, force=np.nextafter(5.0, 6.0)),
        Params(**base, velocity_filter="first-order", velocity_cutoff=100.0,
               amplifier_bandwidth=500.0, motor_mass=0.003, motor_damping=0.011,
               transmission_stiffness=20000.0, transmission_damping=0.2),
        Params(**base, coulomb=0.03, passivity_control="local-damping", local_damping=0.4,
               force_cutoff=25.0, force_limit=20.0, wall="one-sided", initial_position=-0.01),
        Params(**base, hand_mass=0.2, hand_damping=2.0, hand_stiffness=300.0, quantization=1e-6,
               velocity_filter="adaptive-window", force_profile="ramp", ramp_time=0.02),
    ]


@pytest.mark.parametrize("params", _params_cases())
def test_params_come_back_from_json_bit_for_bit(params):
    back = Params.from_dict(json.loads(json_text(params.to_dict())))
    assert back == params
    for name, value in params.to_dict().items():
        got = getattr(back, name)
        assert type(got) is type(value) and (got == value), name
        if isinstance(value, float):
            assert np.float64(got).tobytes() == np.float64(value).tobytes(), name


@pytest.mark.parametrize("change, words", [
    (lambda d: d.pop("uncertainty"), "missing: uncertainty"),
    (lambda d: d.update(stiffness=3.0), "unknown: stiffness"),
    (lambda d: d.update(delay=0.0012), "delay must be a whole number of periods"),
])
def test_params_from_dict_refuses_a_record_that_is_not_one(change, words):
    doc = Params(uncertainty=0.0, delay=0.001).to_dict()
    change(doc)
    with pytest.raises(ParameterError, match=words):
        Params.from_dict(doc)


@pytest.mark.parametrize("params", _params_cases()[:4])
def test_a_scenario_comes_back_from_its_dict(params, tmp_path):
    model = tmp_path / "arm.xml"
    shutil.copy(ARM, model)
    for m in (None, model):
        s = Scenario.of(params, engine="tf", duration=0.3, model=m,
                        engine_options={"delay_model": "pade", "pade_order": 3})
        doc = json.loads(json_text(s.to_dict()))
        assert Scenario.from_dict(doc) == s
        assert doc["device_effects"] == list(params.hardware)
        assert doc["model"]["sha256"] == (None if m is None else file_sha256(model))
        assert doc["model"]["path"] == (None if m is None else str(model.resolve()))


def test_the_built_in_model_is_named_as_the_engine_loads_it():
    from hapticsim.plants.mjcf import scenario

    for params in _params_cases():
        s = Scenario.of(params)
        assert s.to_dict()["model"]["builtin"] == scenario(params)


def test_a_changed_or_missing_model_file_is_refused(tmp_path):
    model = tmp_path / "arm.xml"
    shutil.copy(ARM, model)
    doc = json.loads(json_text(Scenario.of(Params(uncertainty=0.0, delay=0.001),
                                           model=model).to_dict()))
    model.write_text(model.read_text() + "\n")              # one byte more: another file
    with pytest.raises(ParameterError, match="model file .* changed since the run"):
        Scenario.from_dict(doc)
    model.unlink()
    with pytest.raises(ParameterError, match="is not there any more"):
        Scenario.from_dict(doc)


# -- the commands -------------------------------------------------------------------------------

def _main(name, *args):
    """(rc, stdout, stderr) of the subcommand ``name`` run in this process."""
    import importlib

    from hapticsim.cli import SUBCOMMANDS

    module = importlib.import_module(SUBCOMMANDS[name])
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = module.main([str(a) for a in args])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """The results.json of a tune run on the trial's device, and the document."""
    folder = tmp_path_factory.mktemp("tuned")
    rc, _, err = _main("tune", *TUNE, "--out", folder / "t1")
    assert rc == 0, err
    path = folder / "t1" / "results.json"
    return path, json.loads(path.read_text())


def _rows(doc):
    return {r["method"]: r for r in doc["methods"]}


def test_tune_records_the_scenario_it_ran(tuned):
    path, doc = tuned
    scenario, _ = read_results(path)
    assert scenario.params == Params(mass=0.04, device_damping=0.03, period=0.0005,
                                     delay=0.0015, uncertainty=0.0)
    assert scenario.params == Params.from_dict(doc["params"])
    assert (scenario.engine, scenario.duration, scenario.model) == ("discrete", 0.3, None)
    assert doc["scenario"]["model"]["builtin"] == "haptic_slider.xml"


def test_map_of_the_results_is_of_their_device(tuned, run_cli, tmp_path):
    path, doc = tuned
    rc, out, err = run_cli("map", "--results", path, "--empirical", "0", "--json", "m.json")
    assert rc == 0, err
    assert "T = 0.5 ms, td = 1.5 ms" in statement(out)
    got = json.loads((tmp_path / "m.json").read_text())
    rows = _rows(doc)
    points = {p["label"]: p for p in got["points"]}
    assert set(points) == {m for m in rows if not m.startswith("paper-")}
    for label, p in points.items():
        want = rows[label]["stability"]
        assert p["exact_stable"] == want["exact_stable"] is True
        assert p["spectral_radius"] == pytest.approx(want["spectral_radius"], rel=1e-12, abs=0)
    # The default device (T = 1 ms, td = 1 ms) would say otherwise of the stiff pairs: the
    # comparison above tells the two apart.
    default = Params(delay=0.001, uncertainty=0.0)
    assert not all(stability(default, stiffness=p["stiffness"], damping=p["damping"]).row()
                   ["exact_stable"] for p in points.values())
    assert got["scenario"]["params"] == doc["scenario"]["params"]


@pytest.mark.parametrize("method", ["global", "zn", "stiffest"])
def test_simulate_a_row_of_the_results_gives_its_metrics(tuned, run_cli, tmp_path, method):
    path, doc = tuned
    rc, out, err = run_cli("simulate", "--results", path, "--method", method, "--json", "s.json")
    assert rc == 0, err
    got = json.loads((tmp_path / "s.json").read_text())
    row = _rows(doc)[method]
    assert got["engine"] == "discrete" and got["duration"] == pytest.approx(0.3)
    assert (got["gains"]["stiffness"], got["gains"]["damping"]) == (row["stiffness"],
                                                                    row["damping"])
    for name in ("itae", "settling_time", "overshoot", "peak_penetration"):
        assert got["metrics"][name] == pytest.approx(row["metrics"][name], rel=1e-9), name
    assert got["stability"]["spectral_radius"] == pytest.approx(
        row["stability"]["spectral_radius"], rel=1e-12)
    assert got["scenario"]["params"] == doc["scenario"]["params"]
    # simulate's own JSON is a results file: simulating it again gives the same numbers.
    rc, _, err = run_cli("simulate", "--results", "s.json", "--json", "again.json")
    assert rc == 0, err
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["metrics"] == got["metrics"] and again["scenario"] == got["scenario"]


def test_simulate_takes_the_recommended_row_by_default(tuned, run_cli, tmp_path):
    path, doc = tuned
    rc, out, _ = run_cli("simulate", "--results", path, "--json", "s.json")
    got = json.loads((tmp_path / "s.json").read_text())
    assert rc == 0 and got["gains"]["label"] == doc["recommended"]["method"]
    assert got["metrics"]["itae"] == pytest.approx(doc["recommended"]["metrics"]["itae"],
                                                   rel=1e-9)


def test_video_of_the_results_shows_their_verdicts(tuned, run_cli, tmp_path):
    from conftest import needs_gl

    needs_gl()
    path, doc = tuned
    rc, out, err = run_cli("video", "--results", path, "--duration", "0.02", "--fps", "10",
                           "--slowmo", "10", "--size", "96x64", "--video", "v.gif")
    assert rc == 0, err
    lines = out.splitlines()
    assert "T = 0.5 ms, td = 1.5 ms" in lines[0]
    rows = _rows(doc)
    shown = {line.split()[0]: line.split()[7] for line in lines[1:]
             if line.split() and line.split()[0] in rows}
    assert set(shown) == {m for m in rows if not m.startswith("paper-")}
    for method, verdict in shown.items():
        assert verdict == ("stable" if rows[method]["stability"]["exact_stable"]
                           else "unstable"), method
    assert set(shown.values()) == {"stable"}       # on the default device: every pair unstable


@pytest.mark.parametrize("command", ["simulate", "map", "video"])
@pytest.mark.parametrize("flags, named", [
    (("--period", "0.001"), "--period 0.001 (the run's: 0.0005)"),
    (("--delay", "0.001"), "--delay 0.001 (the run's: 0.0015)"),
    (("--case", "2"), "--case 2"),
    (("--mass", "0.01", "--force-limit", "20"), "--mass 0.01 (the run's: 0.04), --force-limit "
                                                "20 (the run's: none)"),
    (("--model", str(ARM)), "--model"),
])
def test_a_flag_that_contradicts_the_scenario_is_refused(tuned, run_cli, tmp_path, command,
                                                         flags, named):
    path, _ = tuned
    rc, out, err = run_cli(command, "--results", path, *flags, "--out", "o")
    assert rc == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith(f"error: --results {path} is simulated in "
                                                   "the scenario it records; ")
    assert named in err
    assert list(tmp_path.iterdir()) == []


def test_flags_that_agree_with_the_scenario_are_taken(tuned, run_cli, tmp_path):
    path, _ = tuned
    rc, _, err = run_cli("map", "--results", path, *DEVICE, "--empirical", "0")
    assert rc == 0, err


def test_a_results_file_whose_model_changed_is_refused(run_cli, tmp_path):
    model = tmp_path / "arm.xml"
    shutil.copy(ARM, model)
    scenario = Scenario.of(Params(uncertainty=0.0, delay=0.002), engine="discrete",
                           duration=0.05, model=model)
    (tmp_path / "r.json").write_text(json_text(
        {"scenario": scenario.to_dict(), "gains": {"stiffness": 20.0, "damping": 5.0}}))
    rc, out, err = run_cli("simulate", "--results", "r.json")
    assert rc == 0, err
    assert f"--model {model.resolve()}" in statement(out)
    model.write_text(model.read_text().replace("<mujoco", "<mujoco ", 1))
    for command in ("simulate", "map"):
        rc, out, err = run_cli(command, "--results", "r.json")
        assert rc == 2 and out == "" and err.count("\n") == 1
        assert f"the model file {model.resolve()} changed since the run" in err


def test_resume_refuses_a_model_file_changed_since_the_run(run_cli, tmp_path, monkeypatch):
    from hapticsim.cli import tune
    from hapticsim.tuning import checkpoint

    model = tmp_path / "arm.xml"
    shutil.copy(ARM, model)
    save = checkpoint.save

    def save_then_stop(folder, *, settings, state):
        save(folder, settings=settings, state=state)
        if state["optimizer"] is not None:
            raise KeyboardInterrupt          # as Ctrl-C inside GA: the checkpoint stays

    monkeypatch.setattr(tune.checkpoints, "save", save_then_stop)
    rc, _, err = run_cli("tune", "--engine", "discrete", "--model", "arm.xml", "--delay",
                         "0.002", "--method", "ga", "--population", "6", "--iterations", "3",
                         "--duration", "0.1", "--quiet", "--out", "cut")
    assert rc == 130, err
    settings, _ = checkpoint.load(tmp_path / "cut")
    assert settings["model_sha256"] == file_sha256(model)
    model.write_text(model.read_text() + "\n")
    rc, out, err = run_cli("tune", "--resume", "cut")
    assert rc == 2 and err.count("\n") == 1
    assert "--resume: the model file arm.xml (--model) changed since the run" in err


def test_a_results_file_without_a_scenario_is_refused(run_cli, tmp_path):
    (tmp_path / "old.json").write_text(json.dumps(
        {"params": Params(uncertainty=0.0).to_dict(),
         "methods": [{"method": "ga", "stiffness": 1.0, "damping": 1.0}]}))
    for command in ("simulate", "map", "video"):
        rc, out, err = run_cli(command, "--results", "old.json")
        assert rc == 2 and err.count("\n") == 1 and "records no scenario" in err
