"""Waveform files a rig plays: a command as CSV, as two columns, as a Keysight ``.arb`` file.

Most piezo and DEA rigs are driven by a signal generator or the vendor's software, which play
a waveform file at their own sample rate; the power amplifier after the generator multiplies
its voltage by its gain. These writers take a command ``u`` sampled every ``1 / rate`` s, in
the plant's input unit (V for a piezo stack, kV for the DEA), and write:

``csv``     ``waveform.csv``: a header line ``t,u`` and one row per point, ``t`` in s and the
            command in the plant's input unit, at full precision (``%.17g``): for vendor
            software and DAQ cards that take the actuator's command as numbers.
``twocol``  ``waveform_tv.csv``: two columns without a header, time in s and the *generator*
            voltage ``u / gain`` in V, one point per line (``0.000125,1.234...``): the
            two-column time/value arbitrary-waveform file of function generators and their
            waveform editors.
``arb``     ``waveform.arb``: the arbitrary-waveform file of the Keysight (Agilent) 33500B and
            33600A series, ``File Format:1.10`` as the instruments load it from a USB stick
            (``MMEM:LOAD:DATA``): a header of ``name:value`` lines (``Sample Rate``, ``High
            Level`` and ``Low Level`` in V, ``Data Points``) then ``Data:`` and one signed
            16-bit DAC code per line, ``-32767`` at ``Low Level`` and ``+32767`` at ``High
            Level`` (the piezo paper's rig plays its waveforms from a 33500B). The code
            steps are ``(High - Low) / 65534`` V; :func:`write_arb` returns the largest
            rounding error. The generator should hold each point (arb filter ``STEP`` or
            ``OFF``: the twin holds its input for a sample) and play the waveform once per
            trigger (burst of one cycle).

:func:`read_arb` reads an ``.arb`` file back (codes to volts). Every file is written
atomically (:func:`hystctl.safeio.atomic_write`): whole or not at all.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hystctl.errors import DataError, InputError

__all__ = ["FORMATS", "FILE_NAMES", "ARB_CODE", "ARB_MAX_POINTS", "ARB_MAX_VOLTS",
           "write_csv", "write_twocol", "check_arb", "write_arb", "read_arb", "ArbInfo"]

#: export formats and the file each writes in a run folder
FILE_NAMES = {"csv": "waveform.csv", "twocol": "waveform_tv.csv", "arb": "waveform.arb"}
FORMATS = tuple(FILE_NAMES)
#: the largest DAC code of a 33500B/33600A .arb file (symmetric, 16 bit)
ARB_CODE = 32767
#: points a 33500B/33600A arbitrary waveform may have (16 M with the memory option; 1 M without)
ARB_MAX_POINTS = 16_000_000
ARB_MIN_POINTS = 8
#: the largest |voltage| a 33500B/33600A delivers into a high-impedance load (20 Vpp)
ARB_MAX_VOLTS = 10.0


def _rows(columns: list[np.ndarray]) -> str:
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(columns), fmt="%.17g", delimiter=",")
    return buf.getvalue()


def _check(u, rate: float) -> np.ndarray:
    u = np.asarray(u, dtype=float).ravel()
    if u.size == 0 or not np.all(np.isfinite(u)):
        raise InputError("waveform: expected a non-empty command of finite numbers")
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"waveform: the sample rate must be > 0 Hz, got {rate!r}")
    return u


def write_csv(path: str | Path, u, rate: float) -> Path:
    """``waveform.csv``: ``t,u`` (s, the plant's input unit), one row per point."""
    from hystctl.safeio import atomic_write

    u = _check(u, rate)
    return atomic_write(path, "t,u\n" + _rows([np.arange(u.size) / rate, u]))


def write_twocol(path: str | Path, u, rate: float, gain: float = 1.0) -> Path:
    """``waveform_tv.csv``: time [s] and generator voltage ``u / gain`` [V], no header."""
    from hystctl.safeio import atomic_write

    u = _check(u, rate)
    return atomic_write(path, _rows([np.arange(u.size) / rate, u / float(gain)]))


@dataclass(frozen=True)
class ArbInfo:
    """What :func:`write_arb` wrote.

    Attributes
    ----------
    rate : float
        Sample rate in Sa/s.
    high, low : float
        ``High Level`` and ``Low Level`` in V (the command's extremes at the generator).
    points : int
        Data points.
    quantization : float
        Largest difference between a written point (as the generator plays it) and the
        generator voltage asked for, in V.
    """

    rate: float
    high: float
    low: float
    points: int
    quantization: float


def _codes(v: np.ndarray, low: float, high: float) -> np.ndarray:
    return np.rint((v - low) / (high - low) * (2 * ARB_CODE) - ARB_CODE).astype(np.int64)


def _volts(codes: np.ndarray, low: float, high: float) -> np.ndarray:
    return low + (codes + ARB_CODE) * (high - low) / (2 * ARB_CODE)


def check_arb(u, gain: float = 1.0) -> tuple[float, float]:
    """``(Low Level, High Level)`` in V of the command ``u`` as an ``.arb`` file, or raise.

    Raises
    ------
    InputError
        A constant command (nothing for an arbitrary waveform to play), fewer than 8 or more
        than 16 M points, or a generator voltage beyond +-10 V (give the amplifier's gain).
    """
    v = np.asarray(u, dtype=float) / float(gain)
    high, low = float(v.max()), float(v.min())
    if not high > low:
        raise InputError(f"arb: the command is constant ({low:g} V at the generator); an "
                         "arbitrary waveform needs it to vary (set a DC offset instead)")
    if not ARB_MIN_POINTS <= v.size <= ARB_MAX_POINTS:
        raise InputError(f"arb: {v.size} points; a 33500B/33600A waveform has "
                         f"{ARB_MIN_POINTS} to {ARB_MAX_POINTS} (1 M without the memory "
                         "option); change --export-rate or the run's length")
    if max(abs(high), abs(low)) > ARB_MAX_VOLTS:
        raise InputError(f"arb: the generator voltage spans [{low:.6g}, {high:.6g}] V, beyond "
                         f"the 33500B's +-{ARB_MAX_VOLTS:g} V; give --amplifier-gain (plant "
                         "input units per generator volt, e.g. 2 for a 2 kV/V amplifier "
                         "driving the DEA in kV)")
    return low, high


def write_arb(path: str | Path, u, rate: float, gain: float = 1.0) -> ArbInfo:
    """A Keysight 33500B/33600A ``.arb`` file (module docstring) of the generator voltage
    ``u / gain`` [V] at ``rate`` Sa/s.

    Raises
    ------
    InputError
        As :func:`check_arb`.
    """
    from hystctl.safeio import atomic_write

    u = _check(u, rate)
    low, high = check_arb(u, gain)
    v = u / float(gain)
    codes = _codes(v, low, high)
    head = ["File Format:1.10", "Checksum:0", "Channel Count:1", f"Sample Rate:{rate:.17g}",
            f"High Level:{high:.17g}", f"Low Level:{low:.17g}", 'Data Type:"short"',
            f"Data Points:{v.size}", "Data:"]
    text = "\n".join(head) + "\n" + "\n".join(map(str, codes.tolist())) + "\n"
    atomic_write(path, text)
    err = float(np.max(np.abs(_volts(codes, low, high) - v)))
    return ArbInfo(rate=float(rate), high=high, low=low, points=int(v.size), quantization=err)


def read_arb(path: str | Path) -> tuple[float, np.ndarray]:
    """Read a ``.arb`` file (File Format 1.10, ``short`` data): ``(rate [Sa/s], volts)``.

    Raises
    ------
    DataError
        Not such a file, a missing header field, or a point count that disagrees.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read as an .arb file: {exc}") from None
    head: dict[str, str] = {}
    for i, line in enumerate(lines):
        if line.strip() == "Data:":
            data = lines[i + 1:]
            break
        key, sep, value = line.partition(":")
        if sep:
            head[key.strip()] = value.strip()
    else:
        raise DataError(f"{path}: no 'Data:' line; not an .arb file")
    try:
        rate = float(head["Sample Rate"])
        high, low = float(head["High Level"]), float(head["Low Level"])
        n = int(head["Data Points"])
    except (KeyError, ValueError) as exc:
        raise DataError(f"{path}: header field {exc} missing or not a number") from None
    if head.get("Data Type", '"short"').strip('"') != "short":
        raise DataError(f"{path}: Data Type {head['Data Type']}; only \"short\" is read")
    try:
        codes = np.array([int(x) for x in data if x.strip()], dtype=np.int64)
    except ValueError as exc:
        raise DataError(f"{path}: a data line is not an integer code: {exc}") from None
    if codes.size != n:
        raise DataError(f"{path}: Data Points says {n}, the file has {codes.size}")
    return rate, _volts(codes, low, high)
