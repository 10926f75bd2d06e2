"""One output convention for every command that writes files (docs/outputs.md).

A command writes into the folder ``--out DIR`` (created if missing, with its parents) under
fixed file names that its ``--help`` lists. A file flag (``--csv FILE``, ...) puts that one file
elsewhere; the folder it names must exist, so that a mistyped path is an error and not a new
folder. The commands whose result is what they print (simulate, map) write files only when
asked: ``--out DIR`` writes all of them, a file flag that one. The others always write, by
default into ``out/<command>/`` (the report commands too: the committed ``reports/`` are
written only when asked, by ``scripts/regenerate_reports.sh``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hapticsim.output.io import OutputError, prepare_output


@dataclass(frozen=True)
class OutputFile:
    """One file a command writes.

    Parameters
    ----------
    name : str
        Its name in the ``--out`` folder.
    what : str
        What it holds, for ``--help``.
    flag : str or None
        The flag that overrides its path (e.g. ``"--csv"``), or None for none.
    """

    name: str
    what: str
    flag: str | None = None

    @property
    def dest(self) -> str | None:
        """The attribute of the parsed flags that holds the override."""
        return None if self.flag is None else self.flag[2:].replace("-", "_")


def out_help(files, *, default: str | None) -> str:
    """The ``--out`` help text: where the files go and their names."""
    names = "; ".join(f"{f.name}: {f.what}" for f in files)
    if default is None:
        return (f"write every file into DIR (created if missing): {names}; without --out or a "
                "file flag nothing is written")
    return f"output folder, created if missing (%(default)s): {names}"


def add_output_args(parser, files, *, default: str | None) -> None:
    """``--out DIR`` and the override flag of each of ``files`` that has one.

    Parameters
    ----------
    parser : argparse.ArgumentParser or argument group
        Where the flags go.
    files : sequence of OutputFile
        The command's files, in the order --help lists them.
    default : str or None
        The default folder; None for a command that writes only when asked.
    """
    parser.add_argument("--out", metavar="DIR", default=default,
                        help=out_help(files, default=default))
    for f in files:
        if f.flag is not None:
            parser.add_argument(f.flag, metavar="FILE",
                                help=f"{f.what}: this file instead of DIR/{f.name} (its "
                                     "folder must exist)")


def output_paths(args, files) -> dict[str, Path]:
    """Where each file of ``files`` goes (name in --out -> path), checked before any work.

    A file with its flag given goes there; the others go into ``args.out`` when it is given
    and are left out when it is None.

    Raises
    ------
    OutputError
        If a file flag names a folder that does not exist, or a path cannot be written (the
        message names the flag).
    """
    paths = {}
    for f in files:
        override = getattr(args, f.dest) if f.dest else None
        if override:
            folder = Path(override).parent
            if not folder.is_dir():
                raise OutputError(f"{f.flag}: folder {folder} does not exist (a file flag "
                                  "writes into an existing folder; --out DIR creates its own)")
            paths[f.name] = prepare_output(override, what=f.flag)
        elif args.out is not None:
            paths[f.name] = prepare_output(Path(args.out) / f.name, what="--out")
    return paths
