"""One report contract (hapticsim.output.report): every file rendered before any is written,
then all of them written or none, whatever step fails."""

import os
import stat

import pytest

from hapticsim.output import report as report_module
from hapticsim.output.io import OutputError
from hapticsim.output.report import ReportFiles

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
FILES = {"r.json": '{\n  "k": 1.5\n}\n', "r.md": "# r\n\n![f](figures/f.png)\n",
         "figures/f.png": PNG}


def _snapshot(folder):
    """Every path under ``folder``: its bytes (None for a folder) and its mode."""
    return {p.relative_to(folder).as_posix(): (None if p.is_dir() else p.read_bytes(),
                                               stat.S_IMODE(p.stat().st_mode))
            for p in sorted(folder.rglob("*"))}


@pytest.fixture
def old_report(tmp_path):
    """A folder holding an earlier report: an old r.md and an unrelated file."""
    folder = tmp_path / "reports"
    folder.mkdir()
    (folder / "r.md").write_text("old markdown\n")
    (folder / "notes.txt").write_text("not the report's\n")
    return folder


def test_a_normal_write_writes_every_file(old_report):
    written = ReportFiles(FILES).write(old_report)
    assert written == [old_report / n for n in FILES]
    for name, data in FILES.items():
        path = old_report / name
        assert (path.read_bytes() if isinstance(data, bytes) else path.read_text()) == data
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((old_report / "r.json").stat().st_mode) == 0o666 & ~mask
    names = sorted(p.relative_to(old_report).as_posix() for p in old_report.rglob("*"))
    assert names == ["figures", "figures/f.png", "notes.txt", "r.json", "r.md"]  # no temp


def test_paths_outside_the_folder_are_written_where_they_say(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ReportFiles({tmp_path / "a" / "x.csv": "t,x\n", "b/y.json": "{}\n"}).write()
    assert (tmp_path / "a/x.csv").read_text() == "t,x\n"
    assert (tmp_path / "b/y.json").read_text() == "{}\n"


def test_the_record_takes_rendered_files_only():
    with pytest.raises(TypeError, match="r.json: the content must be rendered, str or bytes"):
        ReportFiles({"r.json": {"k": 1.5}})
    with pytest.raises(ValueError, match="at least one file"):
        ReportFiles({})
    files = ReportFiles(FILES)
    with pytest.raises(TypeError):
        files.files["r.md"] = "changed"              # the record is read-only


def test_a_failing_last_folder_leaves_no_new_file(old_report):
    (old_report / "blocker").write_text("a file where the last folder would be\n")
    before = _snapshot(old_report)
    files = {**FILES, "blocker/last.png": PNG}
    with pytest.raises(OutputError, match="blocker/last.png: .*no file of the report"):
        ReportFiles(files).write(old_report)
    assert _snapshot(old_report) == before


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"),
                                     KeyboardInterrupt()], ids=["no space", "Ctrl-C"])
def test_a_failing_last_rename_puts_back_what_was_there(old_report, monkeypatch, failure):
    # The first files are in place when the last one fails: they are taken back, and the
    # replaced r.md has its old content again.
    before = _snapshot(old_report)
    last = old_report / "figures" / "f.png"
    real_replace, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if os.fspath(dst) == os.fspath(last) and calls.count(dst) == 1:
            raise failure
        real_replace(src, dst)

    monkeypatch.setattr(report_module.os, "replace", replace)
    with pytest.raises(OutputError if isinstance(failure, OSError) else KeyboardInterrupt):
        ReportFiles(FILES).write(old_report)
    monkeypatch.undo()
    renamed = [os.fspath(p) for p in calls]
    assert renamed[:2] == [os.fspath(old_report / "r.json"), os.fspath(old_report / "r.md")]
    assert _snapshot(old_report) == before


def test_a_replaced_file_keeps_its_mode_when_put_back(old_report, monkeypatch):
    (old_report / "r.md").chmod(0o640)
    before = _snapshot(old_report)

    def fail_on_json(src, dst, real=os.replace):
        if os.fspath(dst).endswith("r.json"):
            raise OSError(13, "Permission denied")
        real(src, dst)

    monkeypatch.setattr(report_module.os, "replace", fail_on_json)
    with pytest.raises(OutputError, match="r.json: Permission denied"):
        ReportFiles({"r.md": "new\n", "r.json": "{}\n"}).write(old_report)
    monkeypatch.undo()
    assert _snapshot(old_report) == before


def _fake_reproduce(stem):
    data = {"stem": stem}
    figures = {"fig_x.png": PNG}
    return (lambda **kw: data) if stem == "passivity" else (lambda **kw: (data, figures))


@pytest.mark.parametrize("command, stem", [("report.py", "paper"), ("friction.py", "friction"),
                                           ("passivity.py", "passivity")])
def test_a_report_whose_markdown_fails_to_render_writes_nothing(run_cli, tmp_path, monkeypatch,
                                                                command, stem):
    import importlib

    reports = importlib.import_module(f"hapticsim.reports.{stem}")
    folder = tmp_path / "out" / {"paper": "report"}.get(stem, stem)     # the default --out
    (folder / "figures").mkdir(parents=True)
    (folder / f"{stem}_reproduction.md").write_text("the committed report\n")
    (folder / "figures" / "fig_x.png").write_bytes(b"old figure")
    before = _snapshot(folder)

    def render_markdown(data, **kw):
        raise RuntimeError("a rendering bug")

    monkeypatch.setattr(reports, "reproduce", _fake_reproduce(stem))
    monkeypatch.setattr(reports, "render_markdown", render_markdown)
    with pytest.raises(RuntimeError, match="a rendering bug"):
        run_cli(command, "--engine", "discrete", "--quiet")
    assert _snapshot(folder) == before


def test_a_read_only_file_is_refused_before_any_file_is_written(tmp_path):
    # Every target is checked first: the writable one is not replaced, no temporary is left.
    (tmp_path / "a.md").write_text("old a\n")
    (tmp_path / "r.json").write_text("old r\n")
    (tmp_path / "r.json").chmod(0o444)
    with pytest.raises(OutputError, match="r.json is read-only"):
        ReportFiles({"a.md": "new a\n", "new.csv": "x\n", "r.json": "{}\n"}).write(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.md", "r.json"]
    assert (tmp_path / "a.md").read_text() == "old a\n"
