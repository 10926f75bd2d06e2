"""A record's fields declared once: concern, unit, help, flag, choices, as dataclass metadata.

A field written ``name: float = option(0.0, concern="device", help="...", unit="kg")`` carries
everything a front end needs to offer it (:mod:`hapticsim.cli` builds its flags, their help
and argument groups from it) and the choices its record validates against, so that a new
option is written once: in the record.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["Option", "option", "declared", "concerns"]

#: The metadata key under which :func:`option` stores a field's :class:`Option`.
KEY = "option"


@dataclass(frozen=True)
class Option:
    """How one field of a record is described and offered.

    Parameters
    ----------
    concern : str
        The part of the scenario the field belongs to (its argument group).
    help : str
        What the field is, in words (no unit, no default: those are added where shown).
    unit : str
        SI unit of the value ("" for a pure number or a choice).
    note : str
        A remark shown after the unit (a rule the value follows, what 0 means); it names other
        fields by their field names, listed in ``names``.
    none : str
        For a field whose default is None: what None stands for.
    choices : tuple of str or None
        The values allowed (the tuple the record validates against), or None for a number.
    flag : str or None
        The command-line flag where it is not ``--`` and the name with ``-`` for ``_``.
    metavar : str or None
        The placeholder of the value in usage lines.
    cli : bool
        False for a field that is not offered on the command line.
    names : tuple of str
        The fields ``note`` names (a front end may put its own name for each: the command
        line, the flag).
    """

    concern: str
    help: str
    unit: str = ""
    note: str = ""
    none: str = ""
    choices: tuple | None = None
    flag: str | None = None
    metavar: str | None = None
    cli: bool = True
    names: tuple = ()


def option(default, *, concern: str, help: str, **described):
    """A dataclass field with default ``default`` described by an :class:`Option` (the other
    keywords are its attributes)."""
    return dataclasses.field(default=default,
                             metadata={KEY: Option(concern=concern, help=help, **described)})


@functools.lru_cache(maxsize=None)
def declared(cls) -> Mapping:
    """Field name -> :class:`Option` of the dataclass ``cls``, in field order (read-only, and
    read once per class: records validate their choices against it on construction).

    Raises
    ------
    TypeError
        If a field of ``cls`` is not declared with :func:`option`.
    """
    out = {}
    for f in dataclasses.fields(cls):
        if KEY not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} must be declared with option(...)")
        out[f.name] = f.metadata[KEY]
    return MappingProxyType(out)


def concerns(cls) -> dict:
    """Concern -> the names of its fields, in the order the concerns first appear in ``cls``."""
    out: dict = {}
    for name, opt in declared(cls).items():
        out.setdefault(opt.concern, []).append(name)
    return {concern: tuple(names) for concern, names in out.items()}
