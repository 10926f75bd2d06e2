"""One report contract: every file of a report rendered first, then all of them written or none.

A report (the paper, friction and passivity reports, the workspace study) is several files that
stand together: the markdown quotes the JSON and links the figures. :class:`ReportFiles` holds
them rendered, text or bytes with nothing left to compute, so that an error while rendering is
raised before any file is touched. :meth:`ReportFiles.write` writes each file to a temporary
file beside its target first, then renames them into place; if any step fails, the files it
had replaced get their old content back and the ones it had added are removed.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

from hapticsim.output.io import (
    OutputError,
    check_writable,
    make_folders,
    remove_folders,
    remove_quietly,
    stage,
)

__all__ = ["ReportFiles"]


@dataclass(frozen=True, eq=False)    # compared by identity: a read-only mapping has no hash
class ReportFiles:
    """The rendered files of one report.

    Parameters
    ----------
    files : mapping of str or Path to str or bytes
        Each file's path (a relative one is taken from the folder given to :meth:`write`) and
        its content: text (markdown, JSON, CSV) or bytes (PNG). Files are written in this order.

    Raises
    ------
    ValueError
        If ``files`` is empty.
    TypeError
        If a content is neither str nor bytes (a report's files are rendered before the record
        is made, never while it is written).
    """

    files: Mapping[Path, str | bytes]

    def __post_init__(self):
        if not self.files:
            raise ValueError("a report has at least one file")
        files = {}
        for name, data in self.files.items():
            if not isinstance(data, (str, bytes)):
                raise TypeError(f"report file {name}: the content must be rendered, str or "
                                f"bytes; got {type(data).__name__}")
            files[Path(name)] = data
        object.__setattr__(self, "files", MappingProxyType(files))

    def write(self, folder=".") -> list[Path]:
        """Write every file under ``folder``, or none of them.

        Parameters
        ----------
        folder : str or Path
            Where the relative paths of :attr:`files` start; missing folders are created.

        Returns
        -------
        list of Path
            The files written, in order.

        Raises
        ------
        OutputError
            If a file cannot be written, or one that exists is read-only (checked for every file
            before any is written; the message names it). The folder is then as it was:
            the files this call had replaced have their old content and the files and folders
            it had created are gone.
        """
        targets = [Path(folder) / name for name in self.files]
        for target in targets:              # every target checked before any is touched
            check_writable(target, what="report file")
        created, staged, replaced = [], [], []
        target = targets[0]
        try:
            for target, data in zip(targets, self.files.values()):
                created += make_folders(target.parent)
                staged.append(stage(target, data))
            for tmp, target in zip(staged, targets):
                replaced.append((target, _keep(target)))
                os.replace(tmp, target)
        except OSError as exc:
            _undo(replaced, staged, created)
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}; no file of the "
                              f"report was written") from exc
        except BaseException:              # Ctrl-C included: the folder is left as it was
            _undo(replaced, staged, created)
            raise
        for _, backup in replaced:
            if backup is not None:
                remove_quietly(backup)
        return targets


def _keep(target: Path) -> Path | None:
    """A copy of the file ``target`` beside it, to put back if the report fails (None if there
    is no such file)."""
    if not os.path.lexists(target):
        return None
    fd, backup = tempfile.mkstemp(prefix=f".{target.name}.old.", dir=target.parent)
    os.close(fd)
    try:
        shutil.copy2(target, backup)       # copy2 keeps the mode for the restore
    except BaseException:
        remove_quietly(backup)
        raise
    return Path(backup)


def _undo(replaced, staged, created) -> None:
    """Put the folder back as it was before :meth:`ReportFiles.write`."""
    for target, backup in reversed(replaced):
        if backup is None:
            remove_quietly(target)
        else:
            os.replace(backup, target)
    for tmp in staged:                     # the renamed ones are gone already
        remove_quietly(tmp)
    remove_folders(created)
