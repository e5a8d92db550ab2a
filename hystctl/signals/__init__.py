"""References and excitations: waveforms (:mod:`~hystctl.signals.waveforms`) and the signal
kinds a spec names (:mod:`~hystctl.signals.kinds`, and :mod:`~hystctl.signals.recorded`: a
column of a recording; registered in :data:`hystctl.signals.SIGNALS`); the pre-roll's ramps
from rest into a reference, at rest or at speed (:mod:`~hystctl.signals.joins`).

The waveform functions are re-exported here: ``from hystctl.signals import sine, staircase``.
"""

from hystctl.registry import Registry
from hystctl.signals.waveforms import (
    PIEZO_TRIANGLE,
    log_sweep,
    log_sweep_frequency,
    multi_loop,
    piezo_triangle,
    ramp,
    sine,
    staircase,
    time_vector,
    triangle,
)

__all__ = ["SIGNALS",
    "time_vector",
    "sine",
    "staircase",
    "log_sweep",
    "log_sweep_frequency",
    "multi_loop",
    "triangle",
    "piezo_triangle",
    "ramp",
    "PIEZO_TRIANGLE",
]

#: signal kinds of a spec (``reference:``, ``drive:``, ``excitation:``)
SIGNALS = Registry("signal", "hystctl.signals.kinds:SignalKind")
SIGNALS.add("sine", "hystctl.signals.kinds:Sine", "offset + amplitude sin(2 pi f t + phase)")
SIGNALS.add("staircase", "hystctl.signals.kinds:Staircase",
            "DEA eq. 1: one sine cycle per amplitude, growing")
SIGNALS.add("sweep", "hystctl.signals.kinds:Sweep", "logarithmic sine sweep f0 -> f1 (DEA Fig. 4)")
SIGNALS.add("triangle", "hystctl.signals.kinds:Triangle",
            "low -> high -> low in one period, repeated (piezo Fig. 8)")
SIGNALS.add("multi_loop", "hystctl.signals.kinds:MultiLoop",
            "one positive half sine per amplitude (piezo Fig. 4b)")
SIGNALS.add("recorded", "hystctl.signals.recorded:Recorded",
            "a column of a recording: a replay plant's own input, or path: + column:")
