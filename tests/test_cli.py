"""The ``hapticsim`` command: subcommands, help, version, and one error contract for all."""

import ast
import importlib
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

import hapticsim
from hapticsim.cli import SUBCOMMANDS

BIN = Path(sys.executable).with_name("hapticsim")
SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def hapticsim_cmd(*args, cwd):
    """Run the installed console command as a user would."""
    proc = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_console_command_is_installed_with_every_subcommand(tmp_path):
    assert BIN.exists()
    rc, out, _ = hapticsim_cmd("--version", cwd=tmp_path)
    assert rc == 0 and out.strip() == f"hapticsim {hapticsim.__version__}"
    rc, out, _ = hapticsim_cmd("--help", cwd=tmp_path)
    assert rc == 0
    for name in ("simulate", "tune", "map", "video", "sweep", "bench", "report"):
        assert name in out and name in SUBCOMMANDS


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_every_subcommand_has_help(tmp_path, monkeypatch, capsys, name):
    rc, out, err = _in_process(name, ["--help"], tmp_path, monkeypatch, capsys)
    assert rc == 0 and out.startswith(f"usage: hapticsim {name}") and not err


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_each_subcommand_has_a_script_that_runs_exactly_it(monkeypatch, capsys, name):
    path = SCRIPTS / f"{name}.py"
    tree = ast.parse(path.read_text())
    imports = [ast.unparse(n) for n in ast.walk(tree) if isinstance(n, (ast.Import,
                                                                         ast.ImportFrom))]
    # The subcommand is imported inside run_script, where Ctrl-C during its imports is one line.
    assert imports == ["import sys", "from hapticsim.cli import run_script"]
    assert ast.unparse(tree.body[-1]) == ("if __name__ == '__main__':\n    sys.exit(run_script("
                                          f"'{SUBCOMMANDS[name]}', prog='{name}.py'))")
    monkeypatch.setattr(sys, "argv", [str(path), "--help"])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(path), run_name="__main__")
    out = " ".join(capsys.readouterr().out.split())
    summary = " ".join(importlib.import_module(SUBCOMMANDS[name]).__doc__.split("\n\n")[0]
                       .split())
    assert done.value.code == 0 and out.startswith(f"usage: {name}.py ") and summary in out


def test_no_script_without_a_subcommand():
    # Beside the subcommands' shells, only the committed reports' regeneration (docs/outputs.md).
    scripts = sorted(p.name for p in SCRIPTS.iterdir()
                     if p.name not in ("__pycache__", "regenerate_reports.sh"))
    assert scripts == sorted(f"{name}.py" for name in SUBCOMMANDS)


def test_building_the_command_does_not_import_mujoco():
    # The video subcommand must choose an OpenGL backend before MuJoCo is imported.
    code = "import sys, hapticsim.cli as c; c.build_parser(); print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


BAD = {
    "simulate": [
        (["--mass", "-0.01"], "mass must be > 0"),
        (["--duration", "1e9"], "GiB limit"),
        (["--engine", "tf", "--delay-model", "pade", "--pade-order", "0"], "pade_order"),
        (["--stiffness", "nan", "--damping", "1"], "stiffness must be finite"),
        (["--json", "/proc/nope/x.json"], "--json"),
        (["--coulomb", "-1"], "coulomb must be >= 0"),
        (["--coulomb", "0.5", "--engine", "tf"], "tf engine is linear"),
        (["--coulomb", "0.5", "--hand-stiffness", "10"], "hand_stiffness"),
        (["--local-damping", "5"], "local_damping applies only with passivity_control"),
        (["--passivity-control", "local-damping", "--force-cutoff", "600"], "Nyquist"),
        (["--velocity-filter", "first-order", "--velocity-cutoff", "500"],
         "velocity_cutoff must be below the Nyquist frequency"),
        (["--velocity-filter", "butterworth2"], "needs velocity_cutoff"),
        (["--velocity-cutoff", "50"], "velocity_cutoff applies only with a velocity_filter"),
        (["--amplifier-bandwidth", "0"], "amplifier_bandwidth must be > 0"),
        (["--amplifier-bandwidth", "-3"], "amplifier_bandwidth must be > 0"),
        (["--motor-mass", "0.005"], "transmission_stiffness is not"),
        (["--transmission-stiffness", "5000"], "motor_mass is not"),
        (["--motor-mass", "-0.005", "--transmission-stiffness", "5000"],
         "motor_mass must be > 0"),
        (["--motor-mass", "0.005", "--transmission-stiffness", "5000",
          "--transmission-damping", "-1"], "transmission_damping must be >= 0"),
        (["--coulomb", "0.1", "--amplifier-bandwidth", "100"], "cannot be combined"),
        (["--model", "models/haptic_slider.xml", "--amplifier-bandwidth", "100"],
         "amplifier_bandwidth"),
    ],
    "tune": [
        (["--stiffness-bounds", "100", "10"], "lower < upper"),
        (["--population", "1"], "--population must be >= 2"),
        (["--delay", "0.0015"], "whole number of periods"),
        (["--duration", "1e9", "--engine", "discrete"], "GiB limit"),
        (["--robust", "worst", "--psi", "1.5"], "psi < 1"),
        (["--resume", "nowhere"], "no checkpoint"),
        (["--coulomb", "nan"], "coulomb must be finite"),
        (["--coulomb", "0.5", "--pareto"], "--pareto searches the root test's stable set"),
        (["--max-ripple", "-1"], "--max-ripple"),
        (["--velocity-filter", "first-order", "--velocity-cutoff", "700"], "Nyquist"),
        (["--motor-mass", "0.005"], "transmission_stiffness is not"),
    ],
    "map": [
        (["--stiffness-range", "50", "5"], "--stiffness-range"),
        (["--delay", "0.0015"], "whole number of periods"),
        (["--empirical", "30", "--samples", "10000000"], "GiB limit"),
        (["--png", "/proc/nope/m.png"], "--png"),
        (["--coulomb", "0.5", "--friction-points", "-1"], "--friction-points"),
    ],
    "video": [
        (["--size", "7x7"], "--size"),
        (["--video", "v.avi"], ".mp4 or .gif"),
        (["--out", "v.gif"], "--video v.gif"),
        (["--fps", "0"], "--fps"),
        (["--duration", "100"], "GiB limit"),
    ],
    "sweep": [
        (["--delays", "0.0015"], "whole number of periods"),
        (["--population", "1"], "--population"),
        (["--csv", "/proc/nope/s.csv"], "--csv"),
    ],
    "bench": [(["--out", "/proc/nope"], "--out")],
    "report": [
        (["--population", "1"], "--population"),
        (["--out", "/proc/nope"], "--out"),
    ],
    "friction": [
        (["--samples", "10"], "--samples"),
        (["--out", "/proc/nope"], "--out"),
    ],
}


def _in_process(name, args, tmp_path, monkeypatch, capsys):
    """``hapticsim NAME ARGS`` through the same entry point, in this process."""
    from hapticsim.cli import main

    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    try:
        rc = main([name, *args])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("name, args, words", [(n, a, w) for n, cases in BAD.items()
                                                for a, w in cases])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys, name,
                                                         args, words):
    rc, out, err = _in_process(name, args, tmp_path, monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and "Traceback" not in err and words in lines[0], err
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert not written, written


@pytest.mark.slow
def test_bad_input_from_the_installed_command(tmp_path):
    """The same contract through the console script a user runs."""
    rc, _, err = hapticsim_cmd("tune", "--delay", "0.0015", "--out", "o", cwd=tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "whole number of periods" in err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_scripts_are_the_same_entry_points(run_script, tmp_path):
    rc, script_help, _ = run_script("tune.py", "--help")
    _, command_help, _ = hapticsim_cmd("tune", "--help", cwd=tmp_path)
    assert rc == 0 and "exit status" in script_help
    flags = sorted(set(re.findall(r"--[a-z-]+", script_help)))
    assert flags == sorted(set(re.findall(r"--[a-z-]+", command_help))) and len(flags) > 30


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_f_c_is_coulomb_friction_alone_in_the_help(monkeypatch, capsys, name):
    # f_c is Coulomb friction (as SPEC names it); the velocity cut-off is f_v and the local
    # damping's force cut-off f_L.
    module = importlib.import_module(SUBCOMMANDS[name])
    with pytest.raises(SystemExit):
        module.main(["--help"])
    words = " ".join(capsys.readouterr().out.split())
    for at in (m.start() for m in re.finditer(r"\bf_c\b", words)):
        assert "oulomb" in words[max(0, at - 80):at], words[max(0, at - 80):at + 20]
    if "--velocity-cutoff" in words:
        assert "cut-off f_v of the velocity filter" in words
