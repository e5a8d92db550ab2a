"""Signal kind ``recorded``: a column of a recording, sample for sample.

Two forms::

    drive: {kind: recorded}                       # the input column of the spec's replay plant
    inputs: {F: {kind: recorded, path: load.csv, column: F, time: t}}   # any data file

The first is how a recorded experiment is played back: the identification stage's excitation
(``model: {kind: identify, excitation: {kind: recorded}, ...}``) or an open-loop ``drive:`` of
a ``replay`` plant (:mod:`hystctl.plants.replay`) is the recording's own input, so the plant's
recorded output is its response. The second reads a column of another file (a recorded load
profile on a twin); a relative ``path`` is found from the spec's folder.

A recorded signal fixes its own length (the recording's) and has no frequency unless
``period:`` says the recording repeats (a staircase played three times: ``region: stable`` of
an identification needs the period). Its samples are the file's: the spec's ``dt`` must be the
recording's sample time (or, for a file without a time axis, is taken as it). The values are
attached when the spec is loaded (:func:`hystctl.spec.recordings.resolve`), never written
back into the spec: ``meta.json`` records the spec as written and the recording (file,
SHA-256, columns) under ``plant``.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr

from hystctl.errors import InputError
from hystctl.signals.kinds import SignalKind

__all__ = ["Recorded"]


class Recorded(SignalKind):
    """A recorded column, attached to the spec by :func:`hystctl.spec.recordings.resolve`."""

    kind: Literal["recorded"]
    path: str | None = Field(default=None, description="data file (default: the replay "
                             "plant's recording)")
    column: str | int | None = Field(default=None, description="column or .mat variable "
                                     "(default: the replay plant's input)")
    time: str | int | None = Field(default=None, description="time column of path")
    sample_rate: float | None = Field(default=None, gt=0, description="Hz, for path without "
                                      "a time column")
    period: float | None = Field(default=None, gt=0, description="s: the recording repeats "
                                 "with this period")

    fixed_length: ClassVar[bool] = True
    length_reason: ClassVar[str] = "a recorded signal lasts as long as its recording"

    _values: np.ndarray | None = PrivateAttr(default=None)
    _dt: float | None = PrivateAttr(default=None)
    _source: str = PrivateAttr(default="")

    def problem(self):
        if self.path is None and (self.time is not None or self.sample_rate is not None):
            key = "time" if self.time is not None else "sample_rate"
            return ((key,), f"{key}: only with path: (a replay plant's recording has its own "
                    "time axis, in the plant's params)")
        if self.path is not None and self.column is None:
            return (("column",), "column: required with path: (which column of the file)")
        if self.time is not None and self.sample_rate is not None:
            return (("sample_rate",), "give time: or sample_rate:, not both")
        return None

    # -- attached values -----------------------------------------------------------------
    def attach(self, values: np.ndarray, dt: float, source: str) -> None:
        """Attach the recorded ``values`` (shape (n,)), sampled every ``dt`` s, from ``source``."""
        self._values = np.asarray(values, dtype=float)
        self._dt = float(dt)
        self._source = str(source)

    @property
    def attached(self) -> bool:
        """Whether the recording's values are attached."""
        return self._values is not None

    @property
    def source(self) -> str:
        """The file the values came from ("" until attached)."""
        return self._source

    def _need(self) -> np.ndarray:
        if self._values is None:
            raise InputError("recorded: the signal's recording is not attached (a spec loaded "
                             "by hystctl.spec.load.load_spec attaches it)")
        return self._values

    # -- the SignalKind interface ----------------------------------------------------------
    @property
    def frequency_hz(self) -> float | None:
        return None if self.period is None else 1.0 / self.period

    @property
    def period_s(self) -> float | None:
        return self.period

    def own_duration(self) -> float:
        return self._need().size * self._dt

    def sample(self, duration, dt):
        v = self._need()
        if abs(float(dt) - self._dt) > 1e-6 * self._dt:
            raise InputError(f"recorded {self._source}: sampled every {self._dt:g} s, asked "
                             f"for dt = {float(dt):g} s")
        return np.arange(v.size) * float(dt), v.copy()
