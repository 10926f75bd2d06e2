"""The scenario a results file records, and the scenario read back from one.

A results file (tune's ``results.json``, simulate's and map's JSON, workspace's) holds its whole
scenario under the key ``scenario`` (docs/outputs.md): every field of the loop's
:class:`~hapticsim.loop.params.Params` (the device, its uncertainty, device effects, hand and
friction), the engine and its options, the horizon, and the device model: the built-in slider by
name, or a model file by its absolute path and the SHA-256 of its content. A command that reads
the file simulates that scenario again, bit for bit (:meth:`Scenario.from_dict` is the inverse of
:meth:`Scenario.to_dict`), and a model file whose content changed since the run is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from hapticsim.loop.params import ParameterError, Params

__all__ = ["KEY", "Scenario", "file_sha256", "read_results", "results_pairs"]

#: The key of a results file under which its scenario is recorded.
KEY = "scenario"
#: The built-in devices (hapticsim.plants.mjcf's), by whether the loop has a transmission.
_BUILTIN = {False: "haptic_slider.xml", True: "haptic_slider_flexible.xml"}


def file_sha256(path) -> str:
    """The SHA-256 of the file's content, as 64 hex digits.

    Raises
    ------
    ParameterError
        If the file cannot be read.
    """
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise ParameterError(f"device model {path}: cannot read it: "
                             f"{exc.strerror or exc}") from None


@dataclass(frozen=True)
class Scenario:
    """What a run simulated: the loop, the engine with its options and horizon, the device model.

    Parameters
    ----------
    params : Params
        The loop simulated (with a model file, its linearisation along the wall normal, which
        linearising again leaves as it is).
    engine : str or None
        The engine the run's numbers are of (None for a run of the root test alone).
    engine_options : dict
        The engine's own options (``hapticsim.simulate``'s ``options``), JSON values.
    duration : float or None
        The rollouts' horizon, s (None where the run has none of its own).
    model : str or None
        The device model file, an absolute path; None for the built-in slider.
    model_sha256 : str or None
        The SHA-256 of the model file's content when the run read it (None without a file).
    """

    params: Params
    engine: str | None = None
    engine_options: dict = field(default_factory=dict)
    duration: float | None = None
    model: str | None = None
    model_sha256: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, Params):
            raise ParameterError(f"a scenario's params must be Params, got {self.params!r}")
        if self.duration is not None and not (isinstance(self.duration, (int, float))
                                              and math.isfinite(self.duration)
                                              and self.duration > 0):
            raise ParameterError(f"a scenario's duration must be > 0 s, got {self.duration!r}")
        if (self.model is None) != (self.model_sha256 is None):
            raise ParameterError("a scenario's model file needs both its path and its sha256")
        object.__setattr__(self, "engine_options", dict(self.engine_options))

    @classmethod
    def of(cls, params: Params, *, engine: str | None = None, engine_options=None,
           duration: float | None = None, model=None) -> "Scenario":
        """The scenario of a run on ``params``, hashing the model file ``model`` (a path, or
        None for the built-in slider) as it is now.

        Raises
        ------
        ParameterError
            If the model file cannot be read.
        """
        path = None if model is None else str(Path(model).resolve())
        return cls(params=params, engine=engine, engine_options=dict(engine_options or {}),
                   duration=None if duration is None else float(duration), model=path,
                   model_sha256=None if path is None else file_sha256(path))

    @property
    def model_name(self) -> str:
        """The device model in words: the file's path, or the built-in slider's name."""
        return self.model or f"{_BUILTIN[self.params.has_transmission]} (built in)"

    def to_dict(self) -> dict:
        """The scenario as JSON values (the ``scenario`` key of a results file)."""
        return {"params": self.params.to_dict(),
                "device_effects": list(self.params.hardware),
                "engine": self.engine, "engine_options": dict(self.engine_options),
                "duration": self.duration,
                "model": {"builtin": None if self.model else _BUILTIN[self.params.has_transmission],
                          "path": self.model, "sha256": self.model_sha256}}

    @classmethod
    def from_dict(cls, doc, *, where: str = "scenario", check_model: bool = True) -> "Scenario":
        """The scenario of :meth:`to_dict`'s dict, the model file checked against its hash.

        Parameters
        ----------
        doc : dict
            A dict of :meth:`to_dict`.
        where : str
            How the messages name the record (e.g. the file it comes from).
        check_model : bool
            Whether a model file must still have the content it had in the run.

        Raises
        ------
        ParameterError
            If the dict is not a scenario, names a field Params does not have or leaves one
            out, or the model file is missing or changed since the run.
        """
        if not isinstance(doc, dict) or not isinstance(doc.get("params"), dict):
            raise ParameterError(f"{where}: not a scenario (no params)")
        try:
            params = Params.from_dict(doc["params"])
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
        model = doc.get("model") or {}
        path, digest = model.get("path"), model.get("sha256")
        try:
            scenario = cls(params=params, engine=doc.get("engine"),
                           engine_options=doc.get("engine_options") or {},
                           duration=doc.get("duration"), model=path, model_sha256=digest)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
        if check_model:
            scenario.check_model(where=where)
        return scenario

    def check_model(self, *, where: str = "scenario") -> None:
        """Refuse a model file that is gone or whose content is not the run's.

        Raises
        ------
        ParameterError
            If the file cannot be read or its SHA-256 differs from the recorded one.
        """
        if self.model is None:
            return
        if not Path(self.model).is_file():
            raise ParameterError(f"{where}: the run's model file {self.model} is not there "
                                 "any more")
        now = file_sha256(self.model)
        if now != self.model_sha256:
            raise ParameterError(f"{where}: the model file {self.model} changed since the run "
                                 f"(sha256 {self.model_sha256[:12]}... then, {now[:12]}... now): "
                                 "its results are of another device")


def read_results(path) -> tuple[Scenario, dict]:
    """(the scenario, the whole document) of a results file.

    Raises
    ------
    ParameterError
        If the file cannot be read as JSON, records no scenario, or its model file changed.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8-sig"))
    except (OSError, ValueError) as exc:
        raise ParameterError(f"{path}: cannot read it as a results file: "
                             f"{getattr(exc, 'strerror', None) or exc}") from None
    if not isinstance(doc, dict) or KEY not in doc:
        raise ParameterError(f"{path}: records no scenario (a results file written before "
                             "results recorded theirs, or not a results file): run it again")
    return Scenario.from_dict(doc[KEY], where=str(path)), doc


def results_pairs(doc: dict, *, tuned_only: bool = False) -> list[tuple[str, float, float]]:
    """(label, k, c) of every gain pair of a results document: tune's rows (``methods``; with
    ``tuned_only`` not the paper's Table 5 rows), simulate's gains, map's points.

    Raises
    ------
    ParameterError
        If an entry has no numeric stiffness and damping.
    """
    pairs = []
    try:
        for row in doc.get("methods") or []:
            if not (tuned_only and row["method"].startswith("paper-")):
                pairs.append((row["method"], float(row["stiffness"]), float(row["damping"])))
        if isinstance(doc.get("gains"), dict):
            g = doc["gains"]
            pairs.append((g.get("label", "gains"), float(g["stiffness"]), float(g["damping"])))
        for point in doc.get("points") or []:
            pairs.append((point["label"], float(point["stiffness"]), float(point["damping"])))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ParameterError(f"a gain pair of the results has no stiffness and damping: "
                             f"{exc!r}") from None
    return pairs
