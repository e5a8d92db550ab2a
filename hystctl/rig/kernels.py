"""The compiled per-cycle work of the paced rig loop: commands out, measurements in.

Two kernels per cycle, each one call from the Python loop (:mod:`hystctl.rig.paced`), both
with every array preallocated (nothing is allocated, formatted or logged per sample). The loop
calls them through the module :mod:`hystctl.rig.host_template` generates per controller (a
fingerprinted copy: never a stale numba cache after an edit of these kernels or of
:mod:`hystctl.rig.frames`); the functions here are its ``inline="always"`` parts.

* a *command* kernel builds the frame of cycle ``k``: the commands (from the controller's
  compiled step, :mod:`hystctl.rig.host_template`, or given by a Python controller,
  :func:`command_given`), the other inputs from their signals, then **the same compiled
  slew-and-clip as the simulated loop** (:func:`hystctl.loop.limits.slew_and_clip`), then the
  float32 rounding of the frame kept inside the limits (:func:`round_in_limits`), then the
  frame; it records the sample's row (``t``, ``r``, ``u``, ``y``);
* :func:`accept` checks the reply (sync, checksum, type, shape, sequence, device status) and
  decodes the measurements, checks every output against its range and for a stuck sensor,
  and keeps the timing statistics (lateness and round-trip histograms at 1 us, overruns).

A fault is returned as a code (:data:`FAULTS`) with its details in ``info``; the Python loop
turns it into words after the run (no formatting in the loop).

Record rows (``rec``, a ring of blocks the writer thread drains)::

    t  [r_1 .. r_m]  u_1 .. u_p  y_1 .. y_q  rtt

``t`` is the measured start of the cycle [s since the run's first deadline]; ``rtt`` the time
from there to the reply [s]. Row ``k`` holds ``y(k)``, the measurement before ``u(k)`` acts (the
reply to frame ``k - 1``; the hello's for ``k = 0``), as in a simulated run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.limits import slew_and_clip
from hystctl.rig.frames import (
    BAD_SEQ,
    BAD_SHAPE,
    BAD_TYPE,
    COMMAND,
    DEVICE_ERROR,
    MEASURE,
    ST_CLIPPED,
    ST_FAULT,
    ST_SAFE,
    ST_WATCHDOG,
    check_frame,
    get_values,
    put_frame,
)

__all__ = ["FAULTS", "HIST_US", "round_in_limits", "command_given", "command_drive", "accept",
           "apply_commands"]

# fault codes of the kernels (0: none)
F_NONE = 0
F_COMMAND = 1          # a non-finite command (info: input index, value)
F_SYNC = 2
F_CRC = 3
F_TYPE = 4
F_SHAPE = 5
F_SEQ = 6              # info: got seq
F_DEVICE_ERROR = 7     # an E frame (info: its code)
F_DEVICE_STATUS = 8    # info: status byte
F_SENSOR_NAN = 9       # info: output index, value
F_SENSOR_RANGE = 10    # info: output index, value
F_SENSOR_STUCK = 11    # info: output index, value, samples
F_SHORT = 12
F_LIMITS = 13          # the limits hold no float32 value (info: input index)

FAULTS = {F_COMMAND: "command", F_SYNC: "sync", F_CRC: "checksum", F_TYPE: "type",
          F_SHAPE: "shape", F_SEQ: "sequence", F_DEVICE_ERROR: "device error",
          F_DEVICE_STATUS: "device status", F_SENSOR_NAN: "sensor", F_SENSOR_RANGE: "limit",
          F_SENSOR_STUCK: "stuck sensor", F_SHORT: "short frame", F_LIMITS: "limits"}

#: bins of the lateness and round-trip histograms (1 us each; the last one collects the rest)
HIST_US = 20000

_CHECK_TO_FAULT = np.array([F_NONE, F_SHORT, F_SYNC, F_CRC, F_TYPE, F_SHAPE, F_SEQ,
                            F_DEVICE_ERROR], dtype=np.int64)
_BAD_STATUS = ST_SAFE | ST_WATCHDOG | ST_CLIPPED | ST_FAULT


@njit(inline="always", cache=True)
def round_in_limits(v, prev, lo, hi, slew):
    """``v`` rounded to float32 without leaving ``[lo, hi]`` or the slew band around ``prev``.

    ``v`` is already inside both (after :func:`~hystctl.loop.limits.slew_and_clip`); the
    nearest float32 may lie a half-ulp outside, so it is stepped one float32 at a time back
    inside. Returns ``(value, ok)``: ``ok`` is False when no float32 lies inside (a range
    narrower than float32's spacing, refused when the rig is built).
    """
    f = np.float32(v)
    for _ in range(4):
        if f > hi or f - prev > slew:
            f = np.nextafter(f, np.float32(-np.inf))
        elif f < lo or prev - f > slew:
            f = np.nextafter(f, np.float32(np.inf))
        else:
            return f, True
    return f, False


@njit(inline="always", cache=True)
def apply_commands(k, exo, c, cmd_to_in, n_cmd, lo, hi, slew, u_last, u, u_prev, vals, j0,
                   info):
    """Inputs of sample ``k``: signals, then the commands, limited; ``vals[j0:]`` as sent.

    Returns a fault code (``F_COMMAND`` for a non-finite command, before any clip).
    """
    n_in = u.shape[0]
    for i in range(n_in):
        u[i] = exo[k, i]
        u_prev[i] = u_last[i]
    for j in range(n_cmd):
        v = c[j]
        if not np.isfinite(v):
            info[0] = cmd_to_in[j]
            info[1] = v
            return F_COMMAND
        u[cmd_to_in[j]] = v
    # slew first, range last: the one compiled clip of every loop
    slew_and_clip(u, u_last, lo, hi, slew)
    for i in range(n_in):
        f, ok = round_in_limits(u[i], u_prev[i], lo[i], hi[i], slew[i])
        if not ok:
            info[0] = i
            info[1] = u[i]
            return F_LIMITS
        u[i] = f
        u_last[i] = f
        vals[j0 + i] = f
    return F_NONE


@njit(inline="always", cache=True)
def record_row(rec, row, t, ref, k, n_ref, u, y):
    """Row ``row`` of the record: ``t, r(k), u(k), y(k)`` (``rtt`` comes with the reply)."""
    rec[row, 0] = t
    col = 1
    for j in range(n_ref):
        rec[row, col] = ref[k, j]
        col += 1
    for i in range(u.shape[0]):
        rec[row, col] = u[i]
        col += 1
    for i in range(y.shape[0]):
        rec[row, col] = y[i]
        col += 1


@njit(inline="always", cache=True)
def command_given(k, seq, t, c, ref, n_ref, exo, cmd_to_in, lo, hi, slew, u_last, u, u_prev,
                  y, vals, scratch, tx, rec, row, info):
    """The frame (sequence number ``seq``) of sample ``k`` of the phase's signals, from the
    commands ``c`` a Python controller computed.

    Returns ``(fault code, frame length)``.
    """
    code = apply_commands(k, exo, c, cmd_to_in, c.shape[0], lo, hi, slew, u_last, u, u_prev,
                          vals, 0, info)
    if code != F_NONE:
        return code, 0
    record_row(rec, row, t, ref, k, n_ref, u, y)
    return F_NONE, put_frame(tx, COMMAND, 1, u.shape[0], 0, seq, vals, scratch)


@njit(inline="always", cache=True)
def command_drive(k, seq, nb, t, dt, c, cmd_to_in, ref, exo, lo, hi, slew, u_last, u, u_prev,
                  y, vals, scratch, tx, rec, row, size, info):
    """The frame of ``nb`` samples ``k .. k+nb-1`` of an open-loop drive (no controller).

    ``c``, ``cmd_to_in`` and ``ref`` are empty placeholders (preallocated: nothing is
    allocated here). Sample ``i`` of the frame is recorded at ``t + i dt`` (the device clocks
    the samples of a frame). Returns ``(fault code, frame length)``.
    """
    n_in = u.shape[0]
    for i in range(nb):
        code = apply_commands(k + i, exo, c, cmd_to_in, 0, lo, hi, slew, u_last, u, u_prev,
                              vals, i * n_in, info)
        if code != F_NONE:
            return code, 0
        record_row(rec, (row + i) % size, t + i * dt, ref, 0, 0, u, y)
    return F_NONE, put_frame(tx, COMMAND, nb, n_in, 0, seq, vals, scratch)


@njit(inline="always", cache=True)
def accept(rx, length, seq, nb, late, rtt, period, y, ylo, yhi, stuck_n, stuck_count,
           meas, scratch, rec, row, size, rtt_col, y_col, stats, hist_late, hist_rtt,
           overruns, info):
    """Check and decode the reply to frame ``seq`` (``nb`` samples); keep the statistics.

    Parameters
    ----------
    rx : ndarray of uint8
        The reply's bytes, ``length`` of them.
    late, rtt : float
        The cycle's lateness (start - deadline) and the reply's round trip [s].
    period : float
        The frame period [s]: a cycle whose reply comes after the next deadline is an overrun.
    y : ndarray, shape (n_out,)
        Set to the last measurement (the next frame's ``y(k)``).
    ylo, yhi : ndarray, shape (n_out,)
        Every output's range: a measurement outside is a limit breach.
    stuck_n : int
        Identical readings in a row that make a stuck sensor (0: not checked).
    stuck_count : ndarray of int64, shape (n_out,)
        Identical readings so far (carried from cycle to cycle).
    stats : ndarray, shape (8,)
        ``[cycles, max lateness, max rtt, overruns, sum lateness, 0, 0, 0]`` [s].
    hist_late, hist_rtt : ndarray of int64, shape (HIST_US,)
        Histograms at 1 us.
    overruns : ndarray, shape (cap, 3)
        ``(k, lateness, rtt)`` of the first ``cap`` overruns.
    info : ndarray, shape (4,)
        A fault's details.

    Returns
    -------
    int
        Fault code (``F_NONE``: all well).
    """
    n_out = y.shape[0]
    stats[0] += 1
    stats[4] += late
    if late > stats[1]:
        stats[1] = late
    if rtt > stats[2]:
        stats[2] = rtt
    b = int(late * 1e6)
    hist_late[min(max(b, 0), HIST_US - 1)] += 1
    b = int(rtt * 1e6)
    hist_rtt[min(max(b, 0), HIST_US - 1)] += 1
    if late + rtt > period:
        m = int(stats[3])
        if m < overruns.shape[0]:
            overruns[m, 0] = seq
            overruns[m, 1] = late
            overruns[m, 2] = rtt
        stats[3] += 1
    for i in range(nb):
        rec[(row + i) % size, rtt_col] = rtt
    code = check_frame(rx, length, MEASURE, seq, nb, n_out)
    if code != 0:
        if code == BAD_SEQ:
            info[0] = (np.int64(rx[6]) | (np.int64(rx[7]) << 8) | (np.int64(rx[8]) << 16)
                       | (np.int64(rx[9]) << 24))
        elif code == DEVICE_ERROR:
            get_values(rx, 1, meas, scratch)
            info[0] = meas[0]
            info[1] = rx[5]
        elif code == BAD_TYPE:
            info[0] = rx[2]
        elif code == BAD_SHAPE:
            info[0] = rx[3]
            info[1] = rx[4]
        return _CHECK_TO_FAULT[code]
    status = rx[5]
    if status & _BAD_STATUS:
        info[0] = status
        return F_DEVICE_STATUS
    get_values(rx, nb * n_out, meas, scratch)
    for s in range(nb):
        for i in range(n_out):
            v = meas[s * n_out + i]
            if not np.isfinite(v):
                info[0] = i
                info[1] = v
                info[2] = seq + s + 1
                return F_SENSOR_NAN
            if v < ylo[i] or v > yhi[i]:
                info[0] = i
                info[1] = v
                info[2] = seq + s + 1
                return F_SENSOR_RANGE
            if stuck_n > 0:
                if v == y[i]:
                    stuck_count[i] += 1
                    if stuck_count[i] >= stuck_n:
                        info[0] = i
                        info[1] = v
                        info[2] = stuck_count[i]
                        return F_SENSOR_STUCK
                else:
                    stuck_count[i] = 0
            y[i] = v
        if s < nb - 1:
            r = (row + s + 1) % size
            for i in range(n_out):
                rec[r, y_col + i] = y[i]
    return F_NONE

