"""The signal kinds of a spec: ``reference:``, ``drive:``, a load profile, an excitation.

Each kind is a pydantic model (its spec schema, ``extra="forbid"``) that samples itself with
the waveforms of :mod:`hystctl.signals.waveforms`. Registered in
:data:`hystctl.signals.SIGNALS`; adding a kind is a class here and one registry entry.

``units`` says what the values mean; which units are valid depends on where the signal is
used (a displacement reference: the plant's output unit or ``normalized``; a drive: the
input's unit), which the spec checks against the plant (:mod:`hystctl.spec.load`).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hystctl.signals import waveforms

__all__ = ["SignalKind", "Sine", "Staircase", "Sweep", "Triangle", "MultiLoop"]


class SignalKind(BaseModel):
    """Base of the signal kinds: ``units`` and how to sample the signal."""

    model_config = ConfigDict(extra="forbid")
    units: str | None = None

    #: the signal fixes its own length (a staircase: one cycle per amplitude), and why
    fixed_length: ClassVar[bool] = False
    length_reason: ClassVar[str] = ""
    #: the signal needs ``duration:`` (``cycles:`` has no meaning for it)
    needs_duration: ClassVar[bool] = False

    @property
    def frequency_hz(self) -> float | None:
        """The signal's (fundamental) frequency in Hz, ``None`` if it has none."""
        return getattr(self, "frequency", None)

    @property
    def max_frequency(self) -> float:
        """The fastest component in Hz (for the sampling check)."""
        return float(self.frequency_hz or 0.0)

    @property
    def period_s(self) -> float | None:
        """The signal's repetition period in s (None if it does not repeat)."""
        f = self.frequency_hz
        return None if not f else 1.0 / f

    def own_duration(self) -> float | None:
        """The duration the signal fixes itself (s), or None."""
        return None

    def problem(self) -> tuple[tuple[str, ...], str] | None:
        """A problem between fields: ``(field path, message)``, or None."""
        return None

    def sample(self, duration: float | None, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Times ``t`` [s] and values, shape (n,) each."""
        raise NotImplementedError


class Sine(SignalKind):
    """``offset + amplitude sin(2 pi f t + phase)``; the default phase starts at the minimum."""

    kind: Literal["sine"]
    amplitude: float = Field(gt=0)
    offset: float = 0.0
    frequency: float = Field(gt=0, description="Hz")
    phase: float = Field(default=-math.pi / 2, description="rad; the default, -pi/2, starts "
                         "the sine at its minimum, offset - amplitude (a sweep or a "
                         "staircase from rest)")

    def sample(self, duration, dt):
        t = waveforms.time_vector(duration, dt)
        return t, waveforms.sine(t, amplitude=self.amplitude, offset=self.offset,
                                 frequency=self.frequency, phase=self.phase)


class Staircase(SignalKind):
    """DEA eq. 1: one cycle of 1/f per amplitude, growing amplitude and offset (kV by default);
    ``repeats`` times in a row (the first repetitions are the creep's transition region, the
    later ones the stable region of DEA Fig. 5B)."""

    kind: Literal["staircase"]
    frequency: float = Field(gt=0)
    amplitudes: list[float] = Field(default=[0.5, 0.75, 1.0, 1.25, 1.5], min_length=1)
    offsets: list[float] = Field(default=[1.0, 1.25, 1.5, 1.75, 2.0], min_length=1)
    phase: float = -math.pi / 2
    repeats: int = Field(default=1, ge=1)

    fixed_length: ClassVar[bool] = True
    length_reason: ClassVar[str] = "a staircase (DEA eq. 1) lasts one cycle per amplitude"

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.amplitudes) != len(self.offsets):
            raise ValueError(
                f"amplitudes ({len(self.amplitudes)} values) and offsets "
                f"({len(self.offsets)}) must have one value per cycle each"
            )
        if any(a <= 0 for a in self.amplitudes):
            raise ValueError("every amplitude must be > 0")
        return self

    @property
    def period_s(self) -> float:
        """One staircase: ``len(amplitudes) / f``."""
        return len(self.amplitudes) / self.frequency

    def own_duration(self) -> float:
        return self.repeats * self.period_s

    def sample(self, duration, dt):
        return waveforms.staircase(self.frequency, dt, amplitudes=self.amplitudes * self.repeats,
                                   offsets=self.offsets * self.repeats, phase=self.phase)


class Sweep(SignalKind):
    """Logarithmic frequency sweep from ``f0`` to ``f1`` over the spec's duration (DEA Fig. 4)."""

    kind: Literal["sweep"]
    f0: float = Field(gt=0)
    f1: float = Field(gt=0)
    amplitude: float = Field(gt=0)
    offset: float = 0.0

    needs_duration: ClassVar[bool] = True

    @property
    def frequency_hz(self) -> float | None:
        return None

    @property
    def period_s(self) -> float | None:
        return None

    def problem(self):
        if not self.f1 > self.f0:
            return (("f1",), f"f1 ({self.f1:g} Hz) must be above f0 ({self.f0:g} Hz)")
        return None

    @property
    def max_frequency(self) -> float:
        return float(max(self.f0, self.f1))

    def sample(self, duration, dt):
        return waveforms.log_sweep(self.f0, self.f1, duration, dt, amplitude=self.amplitude,
                                   offset=self.offset)


class Triangle(SignalKind):
    """``low`` -> ``high`` in ``period / 2`` and back, ``cycles`` times (piezo Fig. 8).

    The piezo paper's compensation reference is ``low: 10, high: 46, period: 0.15`` (``z = 480 t
    + 10`` on [0, 0.075] s, then ``-480 t + 82``; the paper's ``+480 t + 82`` is a typo, see
    :data:`hystctl.signals.waveforms.PIEZO_TRIANGLE`). ``hold`` whole periods at ``low`` come
    first (an actuator at rest cannot be at 10 at t = 0: the first sample is measured before
    any input acts), so cycle ``hold`` is the first triangle. The signal fixes its own length.
    """

    kind: Literal["triangle"]
    low: float
    high: float
    period: float = Field(gt=0, description="s")
    cycles: int = Field(default=1, ge=1)
    hold: int = Field(default=0, ge=0, description="periods held at low before the first cycle")

    fixed_length: ClassVar[bool] = True
    length_reason: ClassVar[str] = "a triangle lasts cycles * period"

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self.period

    @property
    def max_frequency(self) -> float:
        # the corners: resolve the fundamental's 10th harmonic no worse than a sine's
        return 1.0 / self.period

    def problem(self):
        if not self.high > self.low:
            return (("high",), f"high ({self.high:g}) must be above low ({self.low:g})")
        return None

    def own_duration(self) -> float:
        return (self.hold + self.cycles) * self.period

    def sample(self, duration, dt):
        _, v = waveforms.triangle(dt, low=self.low, high=self.high, period=self.period,
                                  cycles=self.cycles)
        # [0, cycles * period): the end point would start a cycle of its own (the runs'
        # half-open sampling, as the periodic kinds)
        v = v[:-1]
        n_hold = int(round(self.hold * self.period / dt))
        v = np.concatenate([np.full(n_hold, float(self.low)), v])
        return np.arange(v.size) * dt, v


class MultiLoop(SignalKind):
    """One positive half sine per amplitude, ``A_k sin(2 pi f (t - k / 2f))`` (piezo Fig. 4b)."""

    kind: Literal["multi_loop"]
    amplitudes: list[float] = Field(default=[50.0, 30.0, 20.0], min_length=1)
    frequency: float = Field(default=5.0, gt=0, description="Hz")

    fixed_length: ClassVar[bool] = True
    length_reason: ClassVar[str] = "a multi-loop lasts one half period per amplitude"

    def problem(self):
        if any(a <= 0 for a in self.amplitudes):
            return (("amplitudes",), "every amplitude must be > 0")
        return None

    def own_duration(self) -> float:
        return len(self.amplitudes) * 0.5 / self.frequency

    def sample(self, duration, dt):
        t, v = waveforms.multi_loop(dt, amplitudes=self.amplitudes, frequency=self.frequency)
        return t[:-1], v[:-1]
