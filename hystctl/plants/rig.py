"""A real rig: a device that streams over a serial port or a socket (kind ``rig``).

The plant of a spec that drives hardware::

    plant:
      kind: rig
      params:
        url: /dev/ttyACM0                # or socket://127.0.0.1:5555 (hystctl emulate)
        inputs:                          # every input: unit, range, slew rate, safe value
          - {name: u, unit: kV, range: [0.5, 3.5], slew: 30.0, safe: 0.5}
        outputs:                         # every output: unit, admissible range
          - {name: y, unit: mm, range: [-0.5, 5.5]}
        timeout: 0.02                    # s: a reply later than this is a fault
        normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}

Every input needs its ``range`` [lo, hi] (input units), its ``slew`` (largest rate of change,
input units per second) and its ``safe`` value (where the actuator goes on any fault, inside
the range); every output its ``range``. There are no defaults: a rig whose limits are not all
declared is refused (``hystctl validate``, exit code 2). The range and slew are applied to every
command in the compiled step of the paced loop (:mod:`hystctl.rig.kernels`), a measurement
outside its output's range is a limit breach that ends the run at its safe values.

A rig is never simulated: :meth:`RigPlant.output` and :meth:`RigPlant.update` raise, and the
runner drives it in real time through :mod:`hystctl.rig.session` (serially, one run at a
time). ``docs/rig_protocol.md`` is the protocol the device speaks.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from hystctl.errors import InputError
from hystctl.models.base import Signal
from hystctl.plants.base import Plant
from hystctl.units import Normalization

__all__ = ["RigPlant", "RigParams", "InputLimits", "OutputRange"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _pair(v):
    if v is None:
        return v
    if len(v) != 2 or not all(np.isfinite(x) for x in v) or not v[0] < v[1]:
        raise ValueError(f"{list(v)} must be [lo, hi], finite, lo < hi")
    lo, hi = float(v[0]), float(v[1])
    if hi - lo < 1e-6 * max(abs(lo), abs(hi), 1.0):
        raise ValueError(f"[{lo:g}, {hi:g}] is narrower than float32's resolution there")
    return (lo, hi)


_NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
_REQUIRED = ("range", "slew", "safe")


class InputLimits(_Strict):
    """One input of a rig and its actuator limits (all required)."""

    name: str = Field(pattern=_NAME)
    unit: str = ""
    range: tuple[float, float] | None = Field(default=None, description="[lo, hi], input units")
    slew: float | None = Field(default=None, gt=0, description="input units per second")
    safe: float | None = Field(default=None, description="input units, inside the range")

    _pair = field_validator("range")(classmethod(lambda cls, v: _pair(v)))


class OutputRange(_Strict):
    """One output (a sensor) of a rig and its admissible range."""

    name: str = Field(pattern=_NAME)
    unit: str = ""
    range: tuple[float, float] | None = Field(default=None, description="[lo, hi], its units")

    _pair = field_validator("range")(classmethod(lambda cls, v: _pair(v)))


class RigParams(_Strict):
    """The ``params:`` of a ``kind: rig`` plant (module docstring)."""

    url: str | None = Field(default=None, min_length=1)
    inputs: list[InputLimits] | None = None
    outputs: list[OutputRange] | None = None
    baudrate: int = Field(default=115200, gt=0, description="serial ports only")
    # 20 ms: this 2-core VM pauses a process for up to ~10 ms now and then even under
    # SCHED_FIFO (measured: with 5 ms, 2 of 3 runs of 60 s at 1 kHz failed on one such pause)
    timeout: float = Field(default=0.02, gt=0, le=10.0, description="s: reply deadline")
    connect_timeout: float = Field(default=2.0, gt=0, le=60.0, description="s: hello deadline")
    stuck_s: float | None = Field(default=0.5, gt=0, description="s of identical readings "
                                  "that make a stuck sensor (null: not checked)")
    batch: int = Field(default=1, ge=1, le=255, description="samples per frame (open loop)")
    watchdog_s: float | None = Field(default=None, gt=0, description="s without a finished "
                                     "cycle before the host's watchdog sends the safe values "
                                     "(default: 20 periods, at least 50 ms)")
    spin_us: float = Field(default=250.0, ge=0, le=5000.0, description="us of busy-waiting "
                           "before each deadline (after sleeping; at most a quarter period)")
    realtime_priority: int | None = Field(default=None, ge=1, le=99, description="SCHED_FIFO "
                                          "priority of the paced loop (needs CAP_SYS_NICE)")
    cpu: int | None = Field(default=None, ge=0, description="CPU the paced loop's thread is "
                            "bound to (an emulator on the same CPU answers without a "
                            "cross-CPU wake-up)")
    normalization: dict[str, float] | None = None

    @field_validator("url")
    @classmethod
    def _url(cls, v: str | None) -> str | None:
        # what the link opens (pyserial's serial_for_url): a device path, or a URL of one of
        # its handlers; anything else (http://...) is refused here, not when the run starts
        if v is None or "://" not in v:
            return v
        scheme, _, rest = v.partition("://")
        if scheme not in _URL_SCHEMES:
            raise ValueError(f"{v!r}: a rig is a device path (/dev/ttyACM0, COM3) or a "
                             f"URL of {', '.join(s + '://' for s in _URL_SCHEMES)}; "
                             f"not {scheme}://")
        if scheme in ("socket", "rfc2217"):
            host, colon, port = rest.split("?")[0].rpartition(":")
            if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"{v!r}: expected {scheme}://HOST:PORT")
        return v


#: the URL schemes a rig's ``url`` may use (pyserial's URL handlers)
_URL_SCHEMES = ("socket", "rfc2217", "loop", "spy", "alt", "hwgrep", "cp2110")


def _describe(exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in err["loc"])
        lines.append(f"params.{loc}".replace(".[", "["))
        lines[-1] += f": {err['msg']}"
    return "; ".join(lines)


class RigPlant(Plant):
    """A real device speaking the rig protocol (module docstring).

    Parameters
    ----------
    url : str
        A device path (``/dev/ttyACM0``) or a pyserial URL (``socket://127.0.0.1:5555``).
    inputs : list of dict
        ``{name, unit, range: [lo, hi], slew: units/s, safe: value}`` per input, in the order
        of the device's command values.
    outputs : list of dict
        ``{name, unit, range: [lo, hi]}`` per output, in the order of its measurements.
    baudrate, timeout, connect_timeout, stuck_s, batch, watchdog_s, spin_us,
    realtime_priority, cpu, normalization
        See :class:`RigParams` (seconds, microseconds as named).
    """

    kind: ClassVar[str] = "rig"
    hardware: ClassVar[bool] = True
    n_noise: ClassVar[int] = 0

    def __init__(self, url: str | None = None, inputs: list | None = None,
                 outputs: list | None = None, baudrate: int = 115200, timeout: float = 0.02,
                 connect_timeout: float = 2.0, stuck_s: float | None = 0.5, batch: int = 1,
                 watchdog_s: float | None = None, spin_us: float = 250.0,
                 realtime_priority: int | None = None, cpu: int | None = None,
                 normalization: dict[str, float] | None = None) -> None:
        raw = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        try:
            p = RigParams(**raw)
        except ValidationError as exc:
            raise InputError(f"rig: {_describe(exc)}") from None
        missing = [name for name in ("url", "inputs", "outputs") if getattr(p, name) is None]
        if missing:
            raise InputError(f"rig: params.{missing[0]}: required: a real rig declares its url, "
                             "its inputs (name, unit, range, slew, safe) and its outputs (name, "
                             "unit, range); docs/rig_protocol.md")
        if not p.inputs or not p.outputs:
            raise InputError("rig: params.inputs and params.outputs: at least one each")
        for i, s in enumerate(p.inputs):
            for key in _REQUIRED:
                if getattr(s, key) is None:
                    raise InputError(
                        f"rig: params.inputs[{i}].{key}: required: a real rig's input "
                        f"{s.name!r} needs its range [lo, hi], its slew rate ({s.unit or 'units'}"
                        "/s) and its safe value; the actuator is never driven without them")
            lo, hi = s.range
            if not lo <= s.safe <= hi:
                raise InputError(f"rig: params.inputs[{i}].safe: {s.safe:g} {s.unit} is outside "
                                 f"its range [{lo:g}, {hi:g}] {s.unit}")
        for i, s in enumerate(p.outputs):
            if s.range is None:
                raise InputError(f"rig: params.outputs[{i}].range: required: a measurement "
                                 f"of {s.name!r} outside [lo, hi] ends the run (a limit breach)")
        names = [s.name for s in p.inputs] + [s.name for s in p.outputs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"rig: params: signal name(s) {', '.join(dup)} given twice")
        if p.normalization is not None:
            try:
                self._norm = Normalization(**p.normalization)
            except TypeError as exc:
                raise InputError(f"rig: params.normalization: {exc}; give u_zero, u_span, "
                                 "y_zero, y_range") from None
        else:
            self._norm = None
        self.params = p
        self.url = p.url
        self.inputs = tuple(Signal(s.name, s.unit) for s in p.inputs)
        self.outputs = tuple(Signal(s.name, s.unit) for s in p.outputs)
        self._ranges = {s.name: s.range for s in p.inputs}

    # -- limits -------------------------------------------------------------------------
    @property
    def input_limits(self) -> dict[str, tuple[float, float]]:
        """``{input: (lo, hi)}``: the declared ranges (input units)."""
        return dict(self._ranges)

    @property
    def slew(self) -> dict[str, float]:
        """``{input: largest rate}`` in input units per second."""
        return {s.name: float(s.slew) for s in self.params.inputs}

    @property
    def safe(self) -> np.ndarray:
        """The safe value of every input, shape (n_inputs,)."""
        return np.array([float(s.safe) for s in self.params.inputs])

    @property
    def output_ranges(self) -> dict[str, tuple[float, float]]:
        """``{output: (lo, hi)}``: outside is a limit breach."""
        return {s.name: s.range for s in self.params.outputs}

    def with_limits(self, limits: tuple[float, float] | None) -> RigPlant:
        """This rig with its first input's range tightened to a spec's ``limits: [lo, hi]``.

        Raises
        ------
        InputError
            ``limits`` reach outside the declared range, or leave the safe value outside.
        """
        if limits is None:
            return self
        lo, hi = float(limits[0]), float(limits[1])
        first = self.params.inputs[0]
        a, b = first.range
        if lo < a - 1e-12 or hi > b + 1e-12:
            raise InputError(f"limits: [{lo:g}, {hi:g}] {first.unit} exceed the rig's range "
                             f"[{a:g}, {b:g}] {first.unit} of {first.name}")
        if not lo <= first.safe <= hi:
            raise InputError(f"limits: [{lo:g}, {hi:g}] {first.unit} leave the safe value "
                             f"{first.safe:g} {first.unit} of {first.name} outside")
        data = self.params.model_dump()
        data["inputs"][0]["range"] = (max(lo, a), min(hi, b))
        return RigPlant(**data)

    def rest_input(self) -> np.ndarray:
        """The safe values: where a run starts from (the device is at them after a hello)."""
        return self.safe

    @property
    def normalization(self) -> Normalization | None:
        """The declared normalization (first input, first output), if any."""
        return self._norm

    def derived_columns(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """With a normalization: ``r_n`` (with a reference), ``u_n``, ``y_n`` of the first
        input and output, as the DEA twin's."""
        nz = self._norm
        if nz is None:
            return {}
        out = {}
        if "r" in columns:
            out["r_n"] = nz.y_to_n(columns["r"])
        out["u_n"] = nz.u_to_n(columns[self.input_names[0]])
        out["y_n"] = nz.y_to_n(columns[self.output_names[0]])
        return out

    def to_dict(self) -> dict[str, Any]:
        """The parameters (``meta.json``)."""
        return {"kind": self.kind, **self.params.model_dump(mode="json")}

    # -- never simulated ---------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """No state: the device holds it."""
        return np.zeros(0)

    def _not_simulated(self):
        return InputError(f"plant rig ({self.url}): a real device is driven in real time by "
                          "`hystctl track`, never simulated; identify its model from a recorded "
                          "drive run (hystctl identify --data RUN/data.csv)")

    def output(self, state, noise) -> np.ndarray:
        """Raises: a rig is not simulated."""
        raise self._not_simulated()

    def update(self, u, state, dt) -> np.ndarray:
        """Raises: a rig is not simulated."""
        raise self._not_simulated()
