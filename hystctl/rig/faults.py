"""What can go wrong with a rig, in words: the errors, and the reasons a run records.

Two kinds of trouble, with the project's two exit codes:

* :class:`RigError` (exit code 2, bad input): the rig cannot be used at all. The port does not
  exist or cannot be opened, another run holds it, the device never answers the hello, its
  answer is not a valid frame (checksum, sequence), or it speaks another protocol. Raised
  before any command is sent (``hystctl track`` checks every rig of a spec before the first
  run: nothing runs).
* :class:`RigFault` (exit code 1, a run that started and failed): anything during a run.
  The actuator has already been sent its safe values when it is raised; the run is FAILED with
  the fault's :attr:`RigFault.reason`, which names the sample.

:func:`kernel_fault` turns a compiled kernel's fault code (:data:`hystctl.rig.kernels.FAULTS`)
and its details into that reason.
"""

from __future__ import annotations

import math

from hystctl.errors import HystctlError

__all__ = ["RigError", "RigFault", "kernel_fault"]


class RigError(HystctlError):
    """A rig that cannot be used: no port, no answer, a broken handshake (exit code 2)."""


class RigFault(HystctlError):
    """A fault during a run (exit code 1); the safe values have been sent.

    Attributes
    ----------
    reason : str
        What happened, naming the sample (what ``meta.json`` records as ``error``).
    kind : str
        A short tag (``"timeout"``, ``"checksum"``, ``"limit"``, ...), for tests and tables.
    """

    exit_code = 1

    def __init__(self, reason: str, kind: str) -> None:
        super().__init__(reason)
        self.reason = reason
        self.kind = kind


def _num(v: float) -> str:
    return "NaN" if math.isnan(v) else f"{v:.6g}"


def kernel_fault(code: int, info, *, k: int, t: float, plant, url: str) -> RigFault:
    """The :class:`RigFault` of a kernel's fault ``code`` at sample ``k`` (time ``t`` [s]).

    Parameters
    ----------
    info : sequence of float
        The kernel's details (see :mod:`hystctl.rig.kernels`).
    plant : hystctl.plants.rig.RigPlant
        Names and units of the signals.
    url : str
        The device, for the message.
    """
    from hystctl.rig import frames
    from hystctl.rig import kernels as K

    at = f"at sample {k} (t = {t:.6g} s)"
    dev = f"the device at {url}"
    ins, outs = plant.inputs, plant.outputs
    if code == K.F_COMMAND:
        s = ins[int(info[0])]
        return RigFault(f"the controller commanded {s.name} = {_num(info[1])} {s.unit} {at}: "
                        "not a finite number", "command")
    if code == K.F_LIMITS:
        s = ins[int(info[0])]
        return RigFault(f"no float32 value of {s.name} lies inside its limits {at}", "limits")
    if code == K.F_SYNC:
        return RigFault(f"garbage bytes from {dev} {at}: the reply does not start with a frame "
                        "(a5 5a)", "garbage")
    if code == K.F_SHORT:
        return RigFault(f"a truncated frame from {dev} {at}", "garbage")
    if code == K.F_CRC:
        return RigFault(f"bad checksum in the reply of {dev} {at}", "checksum")
    if code == K.F_TYPE:
        return RigFault(f"{dev} answered {at} with a frame of type {chr(int(info[0]))!r}, "
                        "expected a measurement 'M'", "protocol")
    if code == K.F_SHAPE:
        return RigFault(f"{dev} answered {at} with {int(info[0])} x {int(info[1])} values, "
                        f"expected the frame's samples x {len(outs)} outputs", "protocol")
    if code == K.F_SEQ:
        return RigFault(f"wrong sequence number from {dev} {at}: got {int(info[0])}, expected "
                        f"{k} (a lost or repeated frame)", "sequence")
    if code == K.F_DEVICE_ERROR:
        what = frames.ERROR_CODES.get(int(info[0]), f"code {int(info[0])}")
        return RigFault(f"{dev} reported an error {at}: {what}", "device")
    if code == K.F_DEVICE_STATUS:
        return RigFault(f"{dev} reports {frames.status_text(int(info[0]))} {at}", "device")
    if code in (K.F_SENSOR_NAN, K.F_SENSOR_RANGE, K.F_SENSOR_STUCK):
        s = outs[int(info[0])]
        lo, hi = plant.output_ranges[s.name]
        if code == K.F_SENSOR_NAN:
            return RigFault(f"sensor {s.name} read {_num(info[1])} at sample {int(info[2])}: "
                            "not a finite number", "sensor")
        if code == K.F_SENSOR_RANGE:
            return RigFault(f"limit breach: {s.name} = {_num(info[1])} {s.unit} at sample "
                            f"{int(info[2])}, outside its range [{lo:g}, {hi:g}] {s.unit}",
                            "limit")
        return RigFault(f"sensor {s.name} stuck at {_num(info[1])} {s.unit}: the same reading "
                        f"{int(info[2])} times in a row {at}", "stuck")
    return RigFault(f"fault code {code} {at}", "unknown")
