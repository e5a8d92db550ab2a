"""References and excitations: waveforms (:mod:`~hystctl.signals.waveforms`) and the signal
kinds a spec names (:mod:`~hystctl.signals.kinds`, and :mod:`~hystctl.signals.recorded`: a
column of a recording; registered in :data:`hystctl.registry.SIGNALS`).

The waveform functions are re-exported here: ``from hystctl.signals import sine, staircase``.
"""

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

__all__ = [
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
