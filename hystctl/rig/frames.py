"""The rig frame protocol: one binary frame layout for every message, both directions.

``docs/rig_protocol.md`` is the specification (and has a reference firmware); this module is
its implementation, twice: compiled kernels for the paced loop and the emulator (no
allocation, explicit buffers) and plain-Python :func:`encode_frame` / :func:`parse_frame`
(``struct``), the independent reference the kernels are tested against. Nothing here does
I/O or imports pyserial.

Layout (little-endian), ``12 + 4 n w`` bytes::

    offset  size    field
    0       2       sync        0xA5 0x5A
    2       1       type        H hello, C command, S safe, M measurement, E error,
                                R reference block, D data block (ASCII)
    3       1       n           samples in the frame (1..255)
    4       1       width       values per sample (inputs for C/S, outputs for M)
    5       1       status      device status bits (:data:`STATUS_BITS`); 0 from the host
    6       4       seq         uint32: index k of the frame's first sample
    10      4 n w   values      float32, sample-major
    10+4nw  2       crc         CRC-16/CCITT-FALSE of bytes 2 .. 9+4nw (type .. last value)

The CRC is the common MCU one: polynomial 0x1021, initial value 0xFFFF, no reflection, no
final xor (check value of ``b"123456789"``: 0x29B1).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "SYNC0", "SYNC1", "HEADER", "OVERHEAD", "MAX_SAMPLES", "MAX_WIDTH", "VERSION",
    "VERSION_DEVICE", "VERSIONS", "MODE_DEVICE",
    "HELLO", "COMMAND", "SAFE", "MEASURE", "ERROR", "REFERENCE", "DATA",
    "ST_SAFE", "ST_WATCHDOG", "ST_CLIPPED", "ST_OVERRUN", "ST_UNDERRUN", "ST_FAULT",
    "STATUS_BITS", "E_UNDERRUN", "E_NO_DEVICE_MODE", "E_CONTROLLER", "device_hello_values",
    "ERROR_CODES", "frame_length", "crc16", "crc16_py", "put_frame", "check_frame",
    "get_values", "Frame", "FrameError", "encode_frame", "parse_frame", "status_text",
    "hello_values",
]

SYNC0, SYNC1 = 0xA5, 0x5A
#: bytes before the values
HEADER = 10
#: bytes of a frame that are not values (header and CRC)
OVERHEAD = 12
MAX_SAMPLES = 255
MAX_WIDTH = 255
#: protocol version carried by the hello frames of the paced mode (the host keeps the clock)
VERSION = 1
#: the version that adds device-side control (R and D frames; docs/rig_protocol.md): a device
#: that speaks only version 1 refuses its hello with E 9
VERSION_DEVICE = 2
#: the versions this implementation speaks
VERSIONS = (VERSION, VERSION_DEVICE)
#: the mode value of a version-2 hello: the device closes the loop on its own timer
MODE_DEVICE = 1

# frame types (ASCII letters: readable in a byte dump)
HELLO = ord("H")
COMMAND = ord("C")
SAFE = ord("S")
MEASURE = ord("M")
ERROR = ord("E")
REFERENCE = ord("R")  # device mode, host -> device: a block of references
DATA = ord("D")       # device mode, device -> host: a block of y, u, timing, flags

# status bits of a device's frames
ST_SAFE = 0x01      # the outputs are at their safe values (latched until the next hello)
ST_WATCHDOG = 0x02  # the device's own watchdog tripped (no command in time)
ST_CLIPPED = 0x04   # the device clipped a command to its own limits (the limits disagree)
ST_OVERRUN = 0x08   # the device missed its own sample timer
ST_UNDERRUN = 0x10  # device mode: a reference block did not arrive by its deadline
ST_FAULT = 0x80     # a device-side fault (sensor, amplifier, a non-finite command)
STATUS_BITS = {ST_SAFE: "outputs at their safe values", ST_WATCHDOG: "its watchdog tripped",
               ST_CLIPPED: "it clipped a command to its own limits",
               ST_OVERRUN: "it missed its sample timer",
               ST_UNDERRUN: "no reference block arrived by its deadline (underrun)",
               ST_FAULT: "a device fault"}

#: error codes of an E frame (its one value)
ERROR_CODES = {1: "bad checksum", 2: "malformed frame", 3: "wrong sequence number",
               4: "command before hello", 5: "sample time not supported",
               6: "inputs/outputs do not match", 7: "busy (another host is connected)",
               8: "watchdog tripped: outputs at their safe values until the next hello",
               9: "protocol version not supported",
               10: "outputs latched at their safe values (after a safe frame): send a hello",
               11: "reference underrun: no reference block by its deadline; outputs at their "
                   "safe values",
               12: "device-side control is not built into this device (no generated "
                   "controller)",
               13: "the device's generated controller does not match the hello (references "
                   "or block size)"}
E_UNDERRUN, E_NO_DEVICE_MODE, E_CONTROLLER = 11, 12, 13

# check_frame results
OK, SHORT, BAD_SYNC, BAD_CRC, BAD_TYPE, BAD_SHAPE, BAD_SEQ, DEVICE_ERROR = range(8)


def frame_length(n: int, width: int) -> int:
    """Bytes of a frame of ``n`` samples of ``width`` values."""
    return OVERHEAD + 4 * n * width


def _crc_table() -> np.ndarray:
    table = np.zeros(256, dtype=np.uint16)
    for b in range(256):
        c = b << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
        table[b] = c & 0xFFFF
    return table


_TABLE = _crc_table()


@njit(cache=True)
def crc16(buf, start, stop):
    """CRC-16/CCITT-FALSE of ``buf[start:stop]`` (module docstring), as an int."""
    c = 0xFFFF
    for i in range(start, stop):
        c = ((c << 8) & 0xFFFF) ^ _TABLE[((c >> 8) ^ buf[i]) & 0xFF]
    return c


def crc16_py(data: bytes) -> int:
    """:func:`crc16` bit by bit in plain Python (the reference)."""
    c = 0xFFFF
    for b in data:
        c ^= b << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
            c &= 0xFFFF
    return c


@njit(inline="always", cache=True)
def _put_u32(buf, pos, v):
    buf[pos] = v & 0xFF
    buf[pos + 1] = (v >> 8) & 0xFF
    buf[pos + 2] = (v >> 16) & 0xFF
    buf[pos + 3] = (v >> 24) & 0xFF


@njit(inline="always", cache=True)
def _get_u32(buf, pos):
    return (np.int64(buf[pos]) | (np.int64(buf[pos + 1]) << 8) | (np.int64(buf[pos + 2]) << 16)
            | (np.int64(buf[pos + 3]) << 24))


@njit(cache=True)
def put_frame(buf, ftype, n, width, status, seq, values, scratch):
    """Write a frame into ``buf`` (uint8, long enough); returns its length in bytes.

    Parameters
    ----------
    buf : ndarray of uint8
        Output buffer.
    ftype, n, width, status : int
        Header fields (module docstring).
    seq : int
        Sequence number (0 .. 2**32 - 1).
    values : ndarray of float32, shape (>= n * width,)
        The values, sample-major (already rounded to float32 by the caller).
    scratch : ndarray of float32, shape (1,)
        A scratch cell (its bits are copied out: no allocation here).
    """
    bits = scratch.view(np.uint32)
    buf[0] = SYNC0
    buf[1] = SYNC1
    buf[2] = ftype
    buf[3] = n
    buf[4] = width
    buf[5] = status
    _put_u32(buf, 6, seq)
    pos = HEADER
    for i in range(n * width):
        scratch[0] = values[i]
        _put_u32(buf, pos, np.int64(bits[0]))
        pos += 4
    c = crc16(buf, 2, pos)
    buf[pos] = c & 0xFF
    buf[pos + 1] = (c >> 8) & 0xFF
    return pos + 2


@njit(cache=True)
def check_frame(buf, length, want_type, want_seq, want_n, want_width):
    """Check the frame in ``buf[:length]`` against what is expected; a result code.

    ``want_seq`` / ``want_n`` / ``want_width`` of -1 accept any value. An E frame is
    reported as ``DEVICE_ERROR`` (its code is its first value, :func:`get_values`) when its CRC
    holds, whatever was expected.

    Returns
    -------
    int
        ``OK``, ``SHORT`` (fewer bytes than the header says), ``BAD_SYNC``, ``BAD_CRC``,
        ``BAD_TYPE``, ``BAD_SHAPE``, ``BAD_SEQ`` or ``DEVICE_ERROR``.
    """
    if length >= 2 and (buf[0] != SYNC0 or buf[1] != SYNC1):
        return BAD_SYNC
    if length < OVERHEAD:
        return SHORT
    n = np.int64(buf[3])
    w = np.int64(buf[4])
    total = OVERHEAD + 4 * n * w
    if length < total:
        return SHORT
    c = crc16(buf, 2, total - 2)
    if buf[total - 2] != (c & 0xFF) or buf[total - 1] != ((c >> 8) & 0xFF):
        return BAD_CRC
    if buf[2] == ERROR:
        return DEVICE_ERROR
    if buf[2] != want_type:
        return BAD_TYPE
    if n == 0 or (want_n >= 0 and n != want_n) or (want_width >= 0 and w != want_width):
        return BAD_SHAPE
    if want_seq >= 0 and _get_u32(buf, 6) != want_seq:
        return BAD_SEQ
    return OK


@njit(cache=True)
def get_values(buf, count, out, scratch):
    """The first ``count`` float32 values of a checked frame into ``out`` (float64)."""
    bits = scratch.view(np.uint32)
    pos = HEADER
    for i in range(count):
        bits[0] = np.uint32(_get_u32(buf, pos))
        out[i] = scratch[0]
        pos += 4


# -- plain Python (the reference, the emulator's session set-up, tests) ------------------------
class Frame(NamedTuple):
    """A parsed frame: ``values`` has shape ``(n, width)`` (float64 of the float32 sent)."""

    type: str
    n: int
    width: int
    status: int
    seq: int
    values: np.ndarray


class FrameError(ValueError):
    """Bytes that are not a valid frame; ``code`` is a :func:`check_frame` result."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def encode_frame(ftype: str, seq: int, values, *, status: int = 0) -> bytes:
    """A frame as bytes (plain Python, ``struct``).

    Parameters
    ----------
    ftype : {"H", "C", "S", "M", "E", "R", "D"}
    seq : int
    values : array_like, shape (n, width) or (width,)
        Rounded to float32.
    status : int
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v.reshape(1, -1)
    n, w = v.shape
    if not (1 <= n <= MAX_SAMPLES and 0 <= w <= MAX_WIDTH):
        raise ValueError(f"a frame holds 1..{MAX_SAMPLES} samples of 0..{MAX_WIDTH} values, "
                         f"got {n} x {w}")
    body = struct.pack("<BBBBI", ord(ftype), n, w, status, seq & 0xFFFFFFFF)
    body += struct.pack(f"<{n * w}f", *v.ravel())
    return bytes((SYNC0, SYNC1)) + body + struct.pack("<H", crc16_py(body))


def parse_frame(data: bytes) -> Frame:
    """The frame at the start of ``data`` (plain Python); raises :class:`FrameError`."""
    if len(data) < OVERHEAD:
        raise FrameError(f"{len(data)} bytes: shorter than a frame", SHORT)
    if data[0] != SYNC0 or data[1] != SYNC1:
        raise FrameError(f"no frame start: got {data[:2].hex(' ')}, expected a5 5a", BAD_SYNC)
    ftype, n, w, status, seq = struct.unpack_from("<BBBBI", data, 2)
    total = frame_length(n, w)
    if len(data) < total:
        raise FrameError(f"{len(data)} bytes of a {total}-byte frame", SHORT)
    (crc,) = struct.unpack_from("<H", data, total - 2)
    if crc != crc16_py(data[2:total - 2]):
        raise FrameError(f"bad checksum {crc:#06x}, computed {crc16_py(data[2:total - 2]):#06x}",
                         BAD_CRC)
    vals = np.array(struct.unpack_from(f"<{n * w}f", data, HEADER), dtype=np.float64)
    return Frame(chr(ftype), n, w, status, seq, vals.reshape(n, w))


def status_text(status: int) -> str:
    """The status bits in words (``"outputs at their safe values, its watchdog tripped"``)."""
    words = [text for bit, text in STATUS_BITS.items() if status & bit]
    return ", ".join(words) if words else "ok"


def hello_values(dt: float, n_in: int, n_out: int, seed: int) -> np.ndarray:
    """The host's hello: ``[version, dt in ns, n_in, n_out, seed >> 16, seed & 0xFFFF]``.

    Every value is an integer below 2**24, exact in float32 (``dt`` up to 16 ms exactly in ns;
    longer ones to the float32 spacing there, a few ns).
    """
    seed = int(seed) & 0xFFFFFFFF
    return np.array([VERSION, round(dt * 1e9), n_in, n_out, seed >> 16, seed & 0xFFFF],
                    dtype=np.float64)


def device_hello_values(dt: float, n_in: int, n_out: int, seed: int, *, n_ref: int,
                        block: int, lead: int, samples: int) -> np.ndarray:
    """The host's hello of device-side control (version 2, docs/rig_protocol.md)::

        [2, dt in ns, n_in, n_out, seed >> 16, seed & 0xFFFF, MODE_DEVICE, n_ref, block,
         lead, samples >> 16, samples & 0xFFFF]

    ``block`` samples per R and D frame, ``lead`` R frames the device holds before its clock
    starts, ``samples`` in the run (up to 2**32 - 1). Every value is exact in float32.
    """
    seed = int(seed) & 0xFFFFFFFF
    samples = int(samples)
    if not 0 < samples < 2 ** 32:
        raise ValueError(f"a device-mode run has 1 .. 2**32 - 1 samples, got {samples}")
    return np.array([VERSION_DEVICE, round(dt * 1e9), n_in, n_out, seed >> 16, seed & 0xFFFF,
                     MODE_DEVICE, n_ref, block, lead, samples >> 16, samples & 0xFFFF],
                    dtype=np.float64)
