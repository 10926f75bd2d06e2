"""Checkpoints of a tuning run in a format that cannot run code: JSON and a NumPy ``.npz``.

A checkpoint is a folder's ``checkpoint.json`` (the run's settings, the finished rows, and the
running GA or m-PSO: every attribute, its rng's bit-generator state included; or the running
global search's record of its evaluations, :class:`~hapticsim.tuning.global_search.SearchRecord`)
and ``checkpoint.npz`` (every array it refers to by name, read with ``allow_pickle=False``).
Floats are written with ``repr``, which reads back to the same bits, so a resumed run is
bit-identical to one that was never interrupted. Only the classes of :data:`OPTIMIZERS` are
rebuilt; anything else, or a file that does not parse, is a :class:`CheckpointError` with one
line that says why.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path

import numpy as np
from hapticsim.tuning.confirm import Check
from hapticsim.tuning.ga import GA
from hapticsim.tuning.global_search import SearchRecord
from hapticsim.tuning.pso import MPSO
from hapticsim.tuning.result import OptimizeResult, SearchBounds

from hapticsim.loop.params import ParameterError
from hapticsim.output.io import write_atomic

__all__ = ["save", "load", "exists", "remove", "CheckpointError", "OPTIMIZERS", "FORMAT"]

FORMAT = "hapticsim tune checkpoint"
VERSION = 2
#: The optimizer classes a checkpoint may hold (SearchRecord: the global search's evaluations).
OPTIMIZERS = {"MPSO": MPSO, "GA": GA, "SearchRecord": SearchRecord}
_JSON, _NPZ = "checkpoint.json", "checkpoint.npz"


class CheckpointError(ParameterError):
    """A checkpoint that cannot be read, or is not one (the message says which and why)."""


class _Writer:
    """Encodes objects as JSON-ready values, collecting the arrays for the ``.npz``."""

    def __init__(self):
        self.arrays: dict[str, np.ndarray] = {}

    def array(self, a) -> dict:
        key = f"a{len(self.arrays)}"
        self.arrays[key] = np.asarray(a)
        return {"__array__": key}

    def value(self, v):
        if isinstance(v, np.ndarray):
            return self.array(v)
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        if isinstance(v, (float, np.floating)):
            return float(v)
        if v is None or isinstance(v, str):
            return v
        if isinstance(v, tuple):
            return {"__tuple__": [self.value(x) for x in v]}
        if isinstance(v, list):
            return [self.value(x) for x in v]
        if isinstance(v, dict):
            if not all(isinstance(k, str) for k in v):
                raise TypeError("checkpoint dictionaries need string keys")
            return {"__dict__": {k: self.value(x) for k, x in v.items()}}
        if isinstance(v, np.random.Generator):
            return {"__rng__": v.bit_generator.state}
        if isinstance(v, SearchBounds):
            return {"__bounds__": [self.array(v.lower), self.array(v.upper)]}
        if isinstance(v, OptimizeResult):
            return {"__result__": self.value({f: getattr(v, f) for f in _RESULT_FIELDS})}
        if isinstance(v, Check):
            return {"__check__": self.value({f: getattr(v, f) for f in _CHECK_FIELDS})}
        raise TypeError(f"cannot write a {type(v).__name__} into a checkpoint")

    def optimizer(self, opt) -> dict | None:
        if opt is None:
            return None
        name = type(opt).__name__
        if OPTIMIZERS.get(name) is not type(opt):
            raise TypeError(f"cannot write a {name} into a checkpoint")
        return {"class": name, "attributes": self.value(vars(opt))}


_RESULT_FIELDS = ("x", "fun", "nfev", "nit", "success", "message", "history", "method", "extra")
_CHECK_FIELDS = tuple(Check.__dataclass_fields__)


class _Reader:
    def __init__(self, arrays):
        self.arrays = arrays

    def value(self, v):
        if isinstance(v, list):
            return [self.value(x) for x in v]
        if not isinstance(v, dict):
            return v
        if set(v) == {"__array__"}:
            return np.array(self.arrays[v["__array__"]])
        if set(v) == {"__tuple__"}:
            return tuple(self.value(x) for x in v["__tuple__"])
        if set(v) == {"__dict__"}:
            return {k: self.value(x) for k, x in v["__dict__"].items()}
        if set(v) == {"__rng__"}:
            state = v["__rng__"]
            if state.get("bit_generator") != "PCG64":
                raise ValueError(f"unknown bit generator {state.get('bit_generator')!r}")
            rng = np.random.Generator(np.random.PCG64())
            rng.bit_generator.state = state
            return rng
        if set(v) == {"__bounds__"}:
            lower, upper = (self.value(x) for x in v["__bounds__"])
            return SearchBounds(lower=lower, upper=upper)
        if set(v) == {"__result__"}:
            return OptimizeResult(**self.value(v["__result__"]))
        if set(v) == {"__check__"}:
            return Check(**self.value(v["__check__"]))
        raise ValueError(f"unknown entry with keys {sorted(v)}")

    def optimizer(self, v):
        if v is None:
            return None
        cls = OPTIMIZERS.get(v.get("class"))
        if cls is None:
            raise ValueError(f"unknown optimizer {v.get('class')!r}")
        opt = cls.__new__(cls)
        attributes = self.value(v["attributes"])
        if not isinstance(attributes, dict):
            raise ValueError("optimizer attributes are not a mapping")
        opt.__dict__.update(attributes)
        return opt


def exists(folder) -> bool:
    """True if ``folder`` holds a checkpoint."""
    return (Path(folder) / _JSON).is_file()


def remove(folder) -> None:
    """Delete ``folder``'s checkpoint files, if any."""
    for name in (_JSON, _NPZ):
        (Path(folder) / name).unlink(missing_ok=True)


def save(folder, *, settings: dict, state: dict) -> None:
    """Write the checkpoint of ``state`` (``rows``, ``next``, ``optimizer``, as
    :func:`hapticsim.tuning.study.run_study` hands it over) and the run's ``settings``.

    The ``.npz`` is written first and the JSON, which lists its arrays, last, each through a
    rename; :func:`load` checks that the two match, so a run killed between the two writes
    leaves a checkpoint that is refused, not one that is read wrong.
    """
    from hapticsim.tuning.row import Row

    w = _Writer()
    # A row's rollouts are left out (a resumed run simulates a row again where it needs them).
    kept = [f.name for f in dataclasses.fields(Row) if f.metadata.get("checkpoint", True)]
    rows = [{f: w.value(getattr(r, f)) for f in kept} for r in state["rows"]]
    doc = {"format": FORMAT, "version": VERSION, "settings": w.value(settings),
           "next": int(state["next"]), "rows": rows, "optimizer": w.optimizer(state["optimizer"])}
    doc["arrays"] = sorted(w.arrays)
    buf = io.BytesIO()
    np.savez(buf, **w.arrays)
    Path(folder).mkdir(parents=True, exist_ok=True)   # the run's folder, made when first needed
    write_atomic(Path(folder) / _NPZ, buf.getvalue())
    write_atomic(Path(folder) / _JSON, json.dumps(doc, allow_nan=True))


def load(folder) -> tuple[dict, dict]:
    """(settings, state) of ``folder``'s checkpoint.

    Raises
    ------
    CheckpointError
        If there is none, or it cannot be read, or it is not a checkpoint of this program.
    """
    from hapticsim.tuning.row import Row

    path = Path(folder) / _JSON
    if not path.is_file():
        raise CheckpointError(f"no checkpoint ({_JSON}) in {folder}")
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError("it does not say it is one")
        if doc.get("version") != VERSION:
            raise ValueError(f"version {doc.get('version')!r}, this program reads {VERSION}")
        with np.load(Path(folder) / _NPZ, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        if sorted(arrays) != doc["arrays"]:
            raise ValueError(f"{_NPZ} does not match {_JSON}")
        r = _Reader(arrays)
        rows = [Row(**{f: r.value(v) for f, v in row.items()}) for row in doc["rows"]]
        state = {"rows": rows, "next": int(doc["next"]), "optimizer": r.optimizer(doc["optimizer"])}
        settings = r.value(doc["settings"])
        if not isinstance(settings, dict):
            raise ValueError("its settings are not a mapping")
        return settings, state
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{path} is not a readable hapticsim tune checkpoint "
                              f"({exc})") from None
