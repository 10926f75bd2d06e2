"""One output convention for every command (hapticsim.cli._outputs): --out DIR with the file
names --help lists, file flags as overrides into existing folders, all files or none."""

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hapticsim.cli import SUBCOMMANDS
from hapticsim.loop.params import shown

BIN = Path(sys.executable).with_name("hapticsim")

#: The commands with a FILES table, and quick flags for each.
QUICK = {
    "simulate": ["--engine", "discrete", "--duration", "0.05"],
    "map": ["--empirical", "0"],
    "sweep": ["--delays", "0", "0.001", "--population", "4", "--iterations", "2", "--quiet"],
}


def _run(name, args, tmp_path, monkeypatch, capsys):
    from hapticsim.cli import main

    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    try:
        rc = main([name, *map(str, args)])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def _files(tmp_path):
    return sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())


@pytest.mark.parametrize("name", ["simulate", "map", "sweep", "workspace", "video", "tune"])
def test_help_names_every_file_of_out_and_each_override(tmp_path, monkeypatch, capsys, name):
    module = importlib.import_module(SUBCOMMANDS[name])
    files = getattr(module, "FILES", None) or module._OUTPUTS
    rc, out, _ = _run(name, ["--help"], tmp_path, monkeypatch, capsys)
    text = " ".join(out.split())
    assert rc == 0 and "--out DIR" in text and "created if missing" in text
    for f in files:
        assert f.name in text
        if f.flag:
            assert f"{f.flag} FILE" in text and f"instead of DIR/{f.name}" in text


@pytest.mark.parametrize("name", ["simulate", "map"])
def test_a_printing_command_writes_nothing_unasked_and_everything_into_out(
        tmp_path, monkeypatch, capsys, name):
    rc, _, err = _run(name, QUICK[name], tmp_path, monkeypatch, capsys)
    assert rc == 0, err
    assert _files(tmp_path) == []
    rc, out, err = _run(name, [*QUICK[name], "--out", "a/b"], tmp_path, monkeypatch, capsys)
    assert rc == 0, err
    names = [f.name for f in importlib.import_module(SUBCOMMANDS[name]).FILES]
    assert _files(tmp_path) == sorted(f"a/b/{n}" for n in names)    # missing folders created
    assert out.splitlines()[-1].startswith("wrote ") and f"a/b/{names[0]}" in out


def test_a_file_flag_overrides_one_file_of_out(tmp_path, monkeypatch, capsys):
    rc, out, err = _run("simulate", [*QUICK["simulate"], "--out", "d", "--json", "r.json"],
                        tmp_path, monkeypatch, capsys)
    assert rc == 0, err
    assert _files(tmp_path) == ["d/bode.png", "d/simulate.csv", "d/simulate.png", "r.json"]
    rc, _, err = _run("simulate", [*QUICK["simulate"], "--plot", "p.png"], tmp_path,
                      monkeypatch, capsys)
    assert rc == 0, err
    assert "p.png" in _files(tmp_path) and len(_files(tmp_path)) == 5


def test_a_writing_command_writes_into_its_default_folder_and_takes_overrides(
        tmp_path, monkeypatch, capsys):
    rc, out, err = _run("sweep", QUICK["sweep"], tmp_path, monkeypatch, capsys)
    assert rc == 0, err
    assert _files(tmp_path) == ["out/sweep/sweep.csv", "out/sweep/sweep.png",
                                "out/sweep/zwidth.png"]
    rc, out, err = _run("sweep", [*QUICK["sweep"], "--out", "s", "--csv", "rows.csv"], tmp_path,
                        monkeypatch, capsys)
    assert rc == 0, err
    assert {"rows.csv", "s/sweep.png", "s/zwidth.png"} <= set(_files(tmp_path))
    assert "s/sweep.csv" not in _files(tmp_path)
    assert (tmp_path / "rows.csv").read_text() == (tmp_path / "out/sweep/sweep.csv").read_text()


@pytest.mark.parametrize("name, flag", [("simulate", "--json"), ("simulate", "--csv"),
                                        ("map", "--png"), ("sweep", "--zwidth-png")])
def test_a_file_flag_into_a_missing_folder_is_refused(tmp_path, monkeypatch, capsys, name,
                                                      flag):
    rc, out, err = _run(name, [*QUICK[name], "--out", "d", flag, "nowhere/x.out"], tmp_path,
                        monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith(f"error: {flag}: folder nowhere does not exist")
    assert _files(tmp_path) == [] and not (tmp_path / "nowhere").exists()


def test_an_error_while_rendering_writes_no_file(tmp_path, monkeypatch, capsys):
    # The figure is rendered after the CSV and the JSON: failing there must leave neither.
    from hapticsim.loop.params import ParameterError
    from hapticsim.output import plotting

    def broken(*args, **kwargs):
        raise ParameterError("figure failed")

    monkeypatch.setattr(plotting, "plot_responses", broken)
    rc, _, err = _run("simulate", [*QUICK["simulate"], "--out", "d"], tmp_path, monkeypatch,
                      capsys)
    assert rc == 2 and "figure failed" in err
    assert not (tmp_path / "d").exists()        # not even the folder: it is made to write


def test_video_out_is_a_folder(tmp_path, monkeypatch, capsys):
    rc, _, err = _run("video", ["--out", "clip.gif"], tmp_path, monkeypatch, capsys)
    assert rc == 2 and "--video clip.gif" in err and _files(tmp_path) == []


def test_shown_keeps_numbers_short():
    assert shown(1e300) == "1e+300" and shown(float("nan")) == "nan"
    assert shown(10 ** 300) == "1e+300" and shown(0.0015) == "0.0015"
    assert shown(1.0000001) == "1.0000001" and shown("abc") == "'abc'"


@pytest.mark.parametrize("args", [["--duration", "1e300"], ["--period", "1e-300"],
                                  ["--delay", "1e300"], ["--mass", "1e300", "--psi", "-1e300"],
                                  ["--mass", "nan"]])
def test_huge_or_nan_values_give_a_short_error(tmp_path, monkeypatch, capsys, args):
    rc, _, err = _run("simulate", [*args, "--engine", "discrete"], tmp_path, monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err
    assert len(lines[0]) < 240 and not re.search(r"\d{20}", lines[0]), lines[0]


def test_the_installed_command_follows_the_convention(tmp_path):
    """Item 5 and 6 through the console script a user runs."""
    def cmd(*args):
        proc = subprocess.run([str(BIN), *args], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300)
        return proc.returncode, proc.stdout, proc.stderr

    rc, out, err = cmd("simulate", *QUICK["simulate"], "--out", "o")
    assert rc == 0, err
    assert _files(tmp_path) == ["o/bode.png", "o/simulate.csv", "o/simulate.json",
                                "o/simulate.png"]
    rc, _, err = cmd("simulate", "--json", "/nonexistent_dir/x.json")
    assert rc == 2 and "/nonexistent_dir does not exist" in err
    assert not Path("/nonexistent_dir").exists()
    rc, _, err = cmd("simulate", "--duration", "1e300")
    assert rc == 2 and "1e+300" in err and not re.search(r"\d{20}", err)
