"""Identification specs: several recordings listed for ``hystctl identify`` and ``compare``.

A lab's recordings rarely share one layout: a CSV logged by one program, a dSPACE capture
by another, each with its own columns, time axis and history. An identification spec lists
them, each with what the command line would say of it, so that one model is fitted over all
of them (each run from its own history) and scored on the held-out ones::

    recordings:                     # identification: one model over all of them
      - path: f2.csv                # relative to this spec; CSV/TSV, .mat (dSPACE too), .npz
        u: u                        # input column (name, 0-based index, .mat variable,
        y: y                        #   dSPACE block name, path or Y(i))
        time: t                     # or sample_rate: HZ
        warmup: 0.5                 # s run, neither fitted nor scored
        initial_state: zero         # zero (the papers') | input | estimate
      - {path: f5.csv, time: t, warmup: 0.2}
    validate:                       # held out, each from its own initial state and warm-up
      - {path: f25.csv, time: t, warmup: 0.04}
    fit: {kind: rdpi, n_operators: 7}          # what hystctl identify SPEC fits
    compare: {models: [pi, rdpi, hammerstein]} # what hystctl compare SPEC ranks

A recording's fields are those of a ``replay`` plant's ``params`` (``path``, ``u``, ``y``,
``time``, ``sample_rate``, ``time_unit``, ``decimal``, ``delimiter``, ``encoding``,
``start``, ``stop``, ``u_unit``, ``y_unit``: :mod:`hystctl.plants.replay`) and an
identification stage's ``warmup`` and ``initial_state``. The file is read by
:func:`hystctl.files.datafile.read_table`, the reader of ``--data``, with the same options, so
a spec gives the numbers of the same fit typed with repeated ``--data``, ``--validate`` and
``--warmup`` flags.

Every problem is one :class:`~hystctl.errors.SpecError` line ``file:line: field: message``
(exit code 2): unknown keys, wrong types and values (all of them, one line each), a file that
is not there, a column the file does not have (a dSPACE capture lists its signals), a
warm-up not shorter than its recording, a missing time axis where the model or the warm-up
needs one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from hystctl.errors import HystctlError, SpecError
from hystctl.files.yamlio import YamlDoc, load_yaml, validate

__all__ = ["IdentificationSpec", "RecordingEntry", "load_identification", "is_identification",
           "RecordingSpec", "FitSection", "CompareSection"]

#: the read options of a recording, as ``hystctl identify``'s options (and their defaults)
READ_FIELDS = {"time": None, "sample_rate": None, "time_unit": "s", "decimal": "auto",
               "delimiter": "auto", "encoding": "utf-8", "start": None, "stop": None}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RecordingSpec(_Strict):
    """One recording: its file, signals, time axis and history."""

    path: str = Field(description="data file (relative: from the spec's folder)")
    u: str | int = Field(default="u", description="input column: name, 0-based index, .mat "
                         "variable, dSPACE block name, path or Y(i)")
    y: str | int = Field(default="y", description="measured output column (as u)")
    time: str | int | None = Field(default=None, description="time column")
    sample_rate: float | None = Field(default=None, gt=0,
                                      description="Hz, for a file without a time column")
    time_unit: Literal["s", "ms", "us", "ns", "min"] = Field(
        default="s", description="unit of the time column (converted to s)")
    decimal: Literal["auto", ".", ","] = Field(default="auto",
                                               description="a text file's decimal separator")
    delimiter: Literal["auto", ",", ";", "tab", "space", "|"] = Field(
        default="auto", description="a text file's field separator")
    encoding: str = Field(default="utf-8", description="a text file's encoding")
    start: float | None = Field(default=None, description="s: keep samples with t >= start")
    stop: float | None = Field(default=None, description="s: keep samples with t < stop")
    u_unit: str = Field(default="", description="input unit (of the first recording: the "
                        "model's)")
    y_unit: str = Field(default="", description="output unit (as u_unit)")
    warmup: float = Field(default=0.0, ge=0, allow_inf_nan=False,
                          description="s at the start the model runs over but that are "
                                      "neither fitted nor scored")
    initial_state: Literal["zero", "input", "estimate"] = Field(
        default="zero", description="operator states before the first sample "
                                    "(hystctl.identify.initial)")


class FitSection(_Strict):
    """What ``hystctl identify SPEC`` fits (its options of the same names)."""

    kind: str = Field(description="model kind (hystctl identify --model)")
    direction: Literal["forward", "inverse"] = Field(
        default="forward", description="forward: u -> y; inverse: identified as DIHC")
    thresholds: list[float] | None = Field(default=None, description="fixed thresholds "
                                           "(input units)")
    n_operators: int | None = Field(default=None, ge=1, description="operators, uniform over "
                                    "the inputs' range (instead of thresholds)")
    method: Literal["lsq", "varpro", "multistart"] = Field(
        default="lsq", description="several recordings: lsq")
    constraint: Literal["none", "nonneg", "invertible"] = Field(
        default="none", description="on the weights")
    seed: int = Field(default=0, description="of the multistart method")
    split: float | None = Field(default=None, gt=0, lt=1,
                                description="one recording: the training fraction")
    dynamics: str | None = Field(default=None, description="arx:NA,NB, fir:NB or auto "
                                 "(hystctl identify --dynamics)")
    rate_ridge: str | float | None = Field(
        default=None, description="rdpi over several recordings: auto, none or a ridge "
        "strength >= 0 (hystctl identify --rate-ridge)")


class CompareSection(_Strict):
    """What ``hystctl compare SPEC`` ranks (its options of the same names)."""

    models: list[str] | None = Field(default=None, description="families (default: as "
                                     "hystctl compare --models)")
    split: float | None = Field(default=None, gt=0, lt=1, description="one recording, no "
                                "validate: the training fraction")
    n_operators: int | None = Field(default=None, ge=1, description="operators of pi, gpi, "
                                    "mpim, rdpi")
    options: dict[str, dict[str, Any]] = Field(default_factory=dict,
                                               description="KIND: {OPTION: VALUE} (--set)")
    keep_going: bool = Field(default=False, description="rank the others when a family "
                             "fails to fit")
    seed: int = Field(default=0, description="of random starts")


class IdentificationSpec(_Strict):
    """Recordings for identification and validation (module docstring)."""

    description: str = ""
    recordings: list[RecordingSpec] = Field(min_length=1, description="identification "
                                            "recordings, each its own history")
    validate_: list[RecordingSpec] = Field(default_factory=list, alias="validate",
                                           description="held-out recordings")
    fit: FitSection | None = Field(default=None, description="hystctl identify SPEC")
    compare: CompareSection | None = Field(default=None, description="hystctl compare SPEC")


@dataclass
class RecordingEntry:
    """One recording of a loaded spec, ready to read.

    Attributes
    ----------
    path : Path
        The file, resolved from the spec's folder.
    cols : dict
        ``{"u": selector, "y": selector}``.
    read : dict
        The read options (:data:`READ_FIELDS`), as ``hystctl identify``'s.
    warmup : float
        s run but not fitted or scored.
    initial_state : str
    units : (str, str)
        Input and output units.
    field : tuple
        Where it is in the document (``("recordings", 0)``), for messages.
    doc : YamlDoc
    """

    path: Path
    cols: dict
    read: dict
    warmup: float
    initial_state: str
    units: tuple[str, str]
    field: tuple
    doc: YamlDoc

    @property
    def name(self) -> str:
        """``recordings.0``, as messages name it (the field path of the validation's)."""
        return f"{self.field[0]}.{self.field[1]}"

    def where(self, key: str | None = None) -> str:
        """``file:line: recordings.0.key``."""
        path = self.field if key is None else (*self.field, key)
        return f"{self.doc.where(path)}: {self.name}" + (f".{key}" if key else "")

    def read_frame(self, min_samples: int = 2):
        """The recording's columns as :func:`~hystctl.files.datafile.read_table` reads them
        (``attrs``: names, ``dt``); a problem as one ``file:line: field: message``."""
        from hystctl.files.datafile import read_table
        from hystctl.files.recording import spec_terms

        labels = {"u": f"{self.name}.u", "y": f"{self.name}.y", "t": f"{self.name}.time"}
        try:
            df = read_table(self.path, columns=self.cols, min_samples=min_samples,
                            labels=labels, **self.read)
        except HystctlError as exc:
            msg = spec_terms(exc.message)
            key = next((k for k, label in (("u", labels["u"]), ("y", labels["y"]),
                                           ("time", labels["t"])) if f"{label} " in msg),
                       "path")
            raise SpecError(f"{self.where(key)}: {msg}") from None
        names = df.attrs["names"]
        if "t" in names and names["t"] in (names["u"], names["y"]):
            key = "u" if names["t"] == names["u"] else "y"
            raise SpecError(f"{self.where(key)}: selects the time column {names['t']!r} of "
                            f"{self.path}; give the {'input' if key == 'u' else 'output'}")
        if names["u"] == names["y"]:
            raise SpecError(f"{self.where('y')}: selects column {names['y']!r} of {self.path}, "
                            "the input's too; they must be different columns (identifying a "
                            "column against itself fits the identity)")
        return df

    def warmup_samples(self, df) -> int:
        """The warm-up as leading samples of ``df`` (its time axis)."""
        import numpy as np

        if not self.warmup:
            return 0
        if "t" not in df:
            raise SpecError(f"{self.where('warmup')}: a warm-up in seconds needs the time "
                            "axis; give time: COLUMN or sample_rate: HZ")
        t = df["t"].to_numpy()
        k = int(np.searchsorted(t, t[0] + self.warmup, side="left"))
        if k >= t.size:
            raise SpecError(f"{self.where('warmup')}: {self.warmup:g} s is not shorter than "
                            f"the record of {self.path} ({t[-1] - t[0]:g} s); nothing would be "
                            "scored")
        return k

    def sample_time(self, df, kind: str, needs_dt: bool) -> float | None:
        """The sample time of ``df`` (s); a ``kind`` model that ``needs_dt`` needs one,
        uniform within 1 % (as ``hystctl identify --data``)."""
        import numpy as np

        dt = df.attrs.get("dt")
        if not needs_dt:
            return dt
        what = f"the {kind} model is rate-dependent and"
        if dt is None:
            raise SpecError(f"{self.where()}: {what} needs the sample time of {self.path}; "
                            "give time: COLUMN or sample_rate: HZ")
        steps = np.diff(df["t"].to_numpy())
        worst = int(np.argmax(np.abs(steps - dt)))
        if abs(steps[worst] - dt) > 0.01 * dt:
            raise SpecError(f"{self.where('time')}: {what} needs uniform sampling, but sample "
                            f"{worst + 1} is {steps[worst]:g} s after the previous one (median "
                            f"{dt:g} s); resample the data or give sample_rate: HZ")
        return float(dt)


@dataclass
class LoadedIdentification:
    """What :func:`load_identification` returns: the validated spec and its recordings."""

    spec: IdentificationSpec
    doc: YamlDoc
    recordings: list[RecordingEntry]
    validate: list[RecordingEntry]

    def where(self, *path) -> str:
        """``file:line`` of a field path (``("fit", "kind")``)."""
        return self.doc.where(tuple(path))


def is_identification(doc_data) -> bool:
    """Whether a parsed YAML document is an identification spec (it lists ``recordings:``
    and is not an experiment spec)."""
    return isinstance(doc_data, dict) and "recordings" in doc_data and \
        "experiment" not in doc_data


def _entries(doc: YamlDoc, key: str, recs: list[RecordingSpec], folder: Path
             ) -> list[RecordingEntry]:
    out = []
    for j, r in enumerate(recs):
        p = Path(r.path).expanduser()
        if not p.is_absolute():
            p = folder / p
        if not p.is_file():
            raise SpecError(f"{doc.where((key, j, 'path'))}: {key}.{j}.path: no such file "
                            f"{r.path!r} (looked for {p}; a relative path is from the spec's "
                            "folder)")
        read = {k: getattr(r, k) for k in READ_FIELDS}
        if isinstance(read["time"], int):
            read["time"] = str(read["time"])
        if read["sample_rate"] is not None and not math.isfinite(read["sample_rate"]):
            raise SpecError(f"{doc.where((key, j, 'sample_rate'))}: {key}.{j}.sample_rate: "
                            "must be a finite rate in Hz")
        cols = {"u": r.u if isinstance(r.u, str) else str(r.u),
                "y": r.y if isinstance(r.y, str) else str(r.y)}
        out.append(RecordingEntry(p, cols, read, float(r.warmup), r.initial_state,
                                  (r.u_unit, r.y_unit), (key, j), doc))
    return out


def load_identification(path: str | Path, doc: YamlDoc | None = None) -> LoadedIdentification:
    """Read and validate an identification spec (module docstring).

    Raises
    ------
    SpecError
        One line per problem, ``file:line: field: message``.
    """
    path = Path(path)
    doc = doc if doc is not None else load_yaml(path, error=SpecError)
    if not isinstance(doc.data, dict):
        raise SpecError(f"{doc.where(())}: an identification spec is a map with "
                        "recordings: [...] (and validate:, fit:, compare:)")
    spec = validate(IdentificationSpec, doc, error=SpecError)
    folder = path.resolve().parent
    return LoadedIdentification(spec, doc, _entries(doc, "recordings", spec.recordings, folder),
                                _entries(doc, "validate", spec.validate_, folder))
