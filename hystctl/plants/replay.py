"""A recorded run played back as a plant (kind ``replay``): measured data in the loop.

A lab's recording (the input that was applied and the output that was measured, sampled
together) becomes a plant whose measured output at sample ``k`` is the recorded one::

    y(k)       = y_rec(k)                  the recorded response (no noise of its own)
    state(k+1) = k + 1                     the state is the sample index

so that a recorded experiment is identified (``model: {kind: identify, excitation: {kind:
recorded}}``), predicted and scored (``drive: {kind: recorded}`` with a ``model:``) and
reported like a simulated one. A recording cannot answer another input: the plant checks at
every sample that the applied input is the recorded one (within ``tolerance`` of its range)
and fails the run otherwise, and a spec that puts a controller (or any drive but the
recording's own) in front of it is refused before anything runs (:attr:`open_loop`,
:mod:`hystctl.spec.recordings`).

The file is read by :func:`hystctl.files.recording.read_recording` (CSV/TSV, decimal commas, MATLAB
``.mat`` v5 and v7.3, ``.npz``; ``time`` or ``sample_rate``, ``start``/``stop``); a relative
``path`` is found from the spec's folder. Without a time axis the spec's ``dt`` is the sample
time; with one, the spec's ``dt`` must equal the recording's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import njit

from hystctl.errors import HystctlError, InputError
from hystctl.loop.compiled import CompiledPlant
from hystctl.models import Signal
from hystctl.plants.base import Plant, check_dt

__all__ = ["Replay", "replay_output", "replay_update", "DT_TOL"]

#: relative difference between the loop's and the recording's sample time that is accepted
DT_TOL = 1e-6


@njit(inline="always", cache=True)
def replay_output(state, params, noise, k, y):
    """``y[0] = y_rec[state[0]]``: the recorded output at the run's sample index."""
    i = int(state[0])
    if i >= params[0].shape[0]:
        raise IndexError("replay: the run is longer than the recording")
    y[0] = params[0][i]


@njit(inline="always", cache=True)
def replay_update(u, state, params):
    """Check the applied input against the recorded one, then go to the next sample."""
    i = int(state[0])
    if abs(u[0] - params[1][i]) > params[2]:
        raise ValueError("replay: the applied input differs from the recorded one; a replay "
                         "is open loop: drive it with drive: {kind: recorded}")
    state[0] = i + 1.0


@dataclass
class Replay(Plant):
    """A recorded run (input ``u`` applied, output ``y`` measured) played back.

    Attributes
    ----------
    path : str
        The data file (relative: from the spec's folder).
    u, y : str or int
        Columns (header names, 0-based indices or ``.mat`` variables) of the applied input and
        the measured output; the plant's signals are called ``u`` and ``y`` whatever their
        names in the file.
    time : str, optional
        Time column (s, or ``time_unit``), evenly spaced within 1 %.
    sample_rate : float, optional
        Samples per second (Hz) when the file has no time column (default: the spec's dt).
    time_unit, decimal, delimiter, encoding, start, stop
        How the file is read (:func:`hystctl.files.datafile.read_table`); ``start``/``stop`` [s]
        keep a window of the record.
    u_unit, y_unit : str
        Units of the two columns (``V``, ``um``), for data.csv's reader and the model's.
    tolerance : float
        Largest accepted difference between the applied and the recorded input, as a fraction
        of the recorded input's range.
    """

    kind: ClassVar[str] = "replay"
    #: a spec may not put a controller in front of it (hystctl.spec.recordings)
    open_loop: ClassVar[bool] = True
    open_loop_reason: ClassVar[str] = (
        "it plays a recorded run back open loop, and its input is the recording's own")
    #: parameters that are paths relative to the spec's folder (hystctl.spec.builders)
    file_params: ClassVar[tuple[str, ...]] = ("path",)

    path: str = ""
    u: str | int = "u"
    y: str | int = "y"
    time: str | int | None = None
    sample_rate: float | None = None
    time_unit: str = "s"
    decimal: str = "auto"
    delimiter: str = "auto"
    encoding: str = "utf-8"
    start: float | None = None
    stop: float | None = None
    u_unit: str = ""
    y_unit: str = ""
    tolerance: float = 1e-9
    _rec: Any = field(default=None, init=False, repr=False)
    _arrays: Any = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        from hystctl.files.recording import read_recording, spec_terms

        if not self.path:
            raise InputError("plant.params.path: a replay needs the recording's data file")
        if not (isinstance(self.tolerance, int | float) and 0 <= self.tolerance < 1):
            raise InputError(f"plant.params.tolerance: expected a fraction in [0, 1), got "
                             f"{self.tolerance!r}")
        try:
            self._rec = read_recording(
                self.path, {"u": self.u, "y": self.y}, time=self.time,
                sample_rate=self.sample_rate, time_unit=self.time_unit, decimal=self.decimal,
                delimiter=self.delimiter, encoding=self.encoding, start=self.start,
                stop=self.stop, labels={"u": "plant.params.u", "y": "plant.params.y",
                                        "t": "plant.params.time"})
        except HystctlError as exc:  # the reader names CLI options; a spec has params
            raise type(exc)(spec_terms(exc.message)) from None
        self.inputs = (Signal("u", self.u_unit),)
        self.outputs = (Signal("y", self.y_unit),)

    # -- the recording -------------------------------------------------------------------
    @property
    def recording(self):
        """The :class:`hystctl.files.recording.Recording` played back."""
        return self._rec

    @property
    def n_samples(self) -> int:
        """Samples in the recording."""
        return self._rec.n

    @property
    def dt(self) -> float | None:
        """The recording's sample time in s (``None``: it has no time axis)."""
        return self._rec.dt

    def recorded(self, name: str = "u") -> np.ndarray:
        """The recorded input ``u`` or output ``y``, shape (n,), read-only."""
        return self._rec.columns[name]

    def check_dt(self, dt: float) -> float:
        """``dt`` if it is the recording's sample time (or the recording has none)."""
        dt = check_dt(dt)
        if self._rec.dt is not None and abs(dt - self._rec.dt) > DT_TOL * self._rec.dt:
            raise InputError(
                f"replay {self._rec.source}: the loop runs at dt = {dt:g} s but the recording "
                f"is sampled every {self._rec.dt:g} s; set the spec's dt: {self._rec.dt:g}")
        return dt

    def _tol(self) -> float:
        u = self._rec.columns["u"]
        return float(self.tolerance) * max(float(np.ptp(u)), float(np.max(np.abs(u))), 1e-300)

    # -- the plant interface -------------------------------------------------------------
    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """The recorded input's range: the loop never clips the recording."""
        u = self._rec.columns["u"]
        return {"u": (float(u.min()), float(u.max()))}

    def rest_input(self) -> np.ndarray:
        """The first recorded input (where a slew limit would start)."""
        return np.array([float(self._rec.columns["u"][0])])

    def initial_state(self) -> np.ndarray:
        """The sample index, 0."""
        return np.zeros(1)

    def output(self, state, noise) -> np.ndarray:
        """The recorded output at the sample index ``state[0]``."""
        i = int(state[0])
        if i >= self._rec.n:
            raise InputError(f"replay {self._rec.source}: the run is longer than the "
                             f"recording ({self._rec.n} samples)")
        return np.array([float(self._rec.columns["y"][i])])

    def update(self, u, state, dt) -> np.ndarray:
        """The next sample index, after checking that ``u`` is the recorded input."""
        self.check_dt(dt)
        i = int(state[0])
        rec = float(self._rec.columns["u"][i])
        if abs(float(u[0]) - rec) > self._tol():
            raise InputError(
                f"replay {self._rec.source}: sample {i}: the applied input {float(u[0]):.9g} "
                f"differs from the recorded {rec:.9g}; a replay is open loop: drive it with "
                "drive: {kind: recorded}")
        return np.array([i + 1.0])

    def compiled(self, dt: float) -> CompiledPlant:
        """:func:`replay_output` and :func:`replay_update` over this recording."""
        self.check_dt(dt)
        if self._arrays is None:  # writable copies, made once (the loop asks every chunk)
            self._arrays = (np.array(self._rec.columns["y"]), np.array(self._rec.columns["u"]))
        return CompiledPlant(replay_output, replay_update, (*self._arrays, self._tol()))

    def to_dict(self) -> dict[str, Any]:
        """The recording played back (file, digest, columns, samples, sample time)."""
        return {"kind": self.kind, **self._rec.describe(),
                "units": {"u": self.u_unit, "y": self.y_unit}}
