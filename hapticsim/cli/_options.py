"""Flags built from a record's declared fields (:mod:`hapticsim.loop.options`), and the record
built back from the parsed flags: one argument group per concern, each flag's help with its
unit and default, its choices the tuple the record validates against.
"""

from __future__ import annotations

import argparse
import dataclasses
import textwrap

from hapticsim.loop.options import Option, concerns, declared

__all__ = ["flag", "help_text", "add_fields", "from_args"]

_TYPES = {"float": float, "int": int, "str": str}


def flag(name: str, opt: Option) -> str:
    """The command-line flag of field ``name``."""
    return opt.flag or "--" + name.replace("_", "-")


def help_text(opt: Option, default, *, repeatable: bool = False,
              flags: dict | None = None) -> str:
    """The flag's help: what it is, its unit, its note (the fields it names as their flags:
    ``flags``, field -> flag, else ``--`` and the name), and its default (or what None means)."""
    note = opt.note
    for name in opt.names:
        note = note.replace(name, (flags or {}).get(name) or "--" + name.replace("_", "-"))
    words = opt.help + (f", {opt.unit}" if opt.unit else "") + (f"; {note}" if note else "")
    if default is None:
        shown = f"default: {opt.none or 'none'}"
    else:
        shown = ("repeatable; " if repeatable else "") + str(default)
    return f"{words} ({shown})".replace("%", "%%")     # argparse formats help with %


def _value_type(cls, name: str):
    annotation = {f.name: f.type for f in dataclasses.fields(cls)}[name]
    text = (annotation if isinstance(annotation, str)
            else getattr(annotation, "__name__", str(annotation)))     # float, or float | None
    base = text.replace(" | None", "").strip()
    if base not in _TYPES:
        raise TypeError(f"{cls.__name__}.{name}: a flag needs a float, int or str field, "
                        f"not {text}")
    return _TYPES[base]


def add_fields(parser: argparse.ArgumentParser, cls, *, groups: dict, intro: str = "",
               repeatable: tuple = (), defaults: dict | None = None) -> None:
    """A flag for every field of the dataclass ``cls`` offered on the command line, in one
    argument group per concern.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Gets the groups.
    cls : type
        A dataclass whose fields are declared with :func:`hapticsim.loop.options.option`.
    groups : dict
        Concern -> (title, description) of its group (the concern's name where absent).
    intro : str
        Added to the first group's description.
    repeatable : tuple of str
        Fields whose flag may be given several times (a list, or None when not given).
    defaults : dict or None
        Field -> default replacing the record's own.
    """
    options = declared(cls)
    unknown = sorted(set(repeatable) - {n for n, o in options.items() if o.cli})
    if unknown:
        raise ValueError(f"repeatable names no flag of {cls.__name__}: {', '.join(unknown)}")
    base = cls(**(defaults or {}))
    flags = {n: flag(n, o) for n, o in options.items()}
    first = True
    for concern, names in concerns(cls).items():
        offered = [n for n in names if options[n].cli]
        if not offered:
            continue
        title, words = groups.get(concern, (concern, ""))
        words = "; ".join(w for w in (words, intro if first else "") if w)
        # Wrapped here too: a parser with a raw description formatter prints it as given.
        group = parser.add_argument_group(title, textwrap.fill(words, 76) or None)
        first = False
        for name in offered:
            opt, many = options[name], name in repeatable
            kw = {"choices": opt.choices} if opt.choices else {"type": _value_type(cls, name)}
            if many:
                kw.update(action="append", default=None)
            else:
                kw["default"] = getattr(base, name)
            group.add_argument(flag(name, opt), dest=name, metavar=opt.metavar,
                               help=help_text(opt, getattr(base, name), repeatable=many,
                                              flags=flags), **kw)


def from_args(args: argparse.Namespace, cls, **changes):
    """``cls`` from the parsed flags of :func:`add_fields` (fields not offered keep their
    default), with ``changes`` replacing some values."""
    values = {n: getattr(args, n) for n, o in declared(cls).items() if o.cli}
    return cls(**{**values, **changes})
