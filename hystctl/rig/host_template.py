"""The command kernel of the paced rig loop with a compiled controller step (a template).

Like :mod:`hystctl.loop.template`, this module is copied per controller by
:func:`hystctl.loop.compiled.specialise`, its ``# PARTS`` line replaced by the import of the
controller's ``@njit(inline="always")`` step, so the real-time loop inlines and caches the very
step the simulations run. As written it runs the null controller.

Per cycle ``k`` (one call from :mod:`hystctl.rig.paced`): the controller's commands from
``ref_c[k]`` (``r(k + preview)``, :func:`hystctl.loop.previewed`) and the measurement
``y(k)``, the other inputs from their signals, the compiled slew-and-clip of every loop and
the float32 rounding kept inside the limits (:func:`hystctl.rig.kernels.apply_commands`), the
row recorded (with ``ref[k]``), the command frame written.
The other kernels of the loop (:func:`command_python`, :func:`command_open`, :func:`reply`)
are compiled here too, so that the generated module's fingerprint covers every kernel the
loop runs.
"""

from __future__ import annotations

from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.nulls import null_step as controller_step  # PARTS
from hystctl.rig.frames import COMMAND, put_frame
from hystctl.rig.kernels import (
    F_NONE,
    accept,
    apply_commands,
    command_drive,
    command_given,
    record_row,
)

__all__ = ["command", "command_python", "command_open", "reply"]


@njit(cache=True)
def command(k, seq, t, ref, ref_c, n_ref, exo, cmd_to_in, lo, hi, slew, u_last, u, u_prev, y, c,
            cs, cp, vals, scratch, tx, rec, row, info):
    """The command frame of cycle ``k`` into ``tx``; returns ``(fault code, frame length)``.

    Parameters
    ----------
    k : int
        Sample index in the phase's signals.
    seq : int
        The frame's sequence number (samples since the hello).
    t : float
        The cycle's measured start [s since the first deadline], recorded as ``t``.
    ref : ndarray, shape (n, n_ref)
        References, in the plant's output units (recorded as ``r``).
    ref_c : ndarray, shape (n, n_ref)
        What the controller is handed: ``ref`` itself, or ``r(k + preview)`` for a controller
        that knows the reference in advance (``Controller.preview``).
    exo : ndarray, shape (n, n_in)
        Signals of every input (commanded ones overwritten).
    cmd_to_in : ndarray of int, shape (n_cmd,)
        Plant input index of each command.
    lo, hi, slew : ndarray, shape (n_in,)
        The actuator limits (input units; slew per sample).
    u_last, u, u_prev : ndarray, shape (n_in,)
        Inputs applied at the last sample (updated), this sample's, scratch.
    y : ndarray, shape (n_out,)
        The measurement ``y(k)``.
    c : ndarray, shape (n_cmd,)
        The controller's commands (scratch).
    cs, cp : ndarray, tuple
        The controller's state (updated in place) and parameters.
    vals, scratch, tx : ndarray
        Frame values (float32), a float32 cell, the frame's bytes.
    rec, row : ndarray, int
        The record and the row of sample ``k``.
    info : ndarray, shape (4,)
        A fault's details.
    """
    csb, cb, yb = borrow(cs), borrow(c), borrow(y)
    refb = borrow(ref_c)
    cpb = borrow_tuple(cp)
    controller_step(refb, k, yb, csb, cpb, cb)
    code = apply_commands(k, exo, c, cmd_to_in, c.shape[0], lo, hi, slew, u_last, u, u_prev,
                          vals, 0, info)
    if code != F_NONE:
        return code, 0
    record_row(rec, row, t, ref, k, n_ref, u, y)
    return F_NONE, put_frame(tx, COMMAND, 1, u.shape[0], 0, seq, vals, scratch)


@njit(cache=True)
def command_python(k, seq, t, c, ref, n_ref, exo, cmd_to_in, lo, hi, slew, u_last, u, u_prev,
                   y, vals, scratch, tx, rec, row, info):
    """:func:`hystctl.rig.kernels.command_given`: the commands of a Python controller."""
    return command_given(k, seq, t, c, ref, n_ref, exo, cmd_to_in, lo, hi, slew, u_last, u,
                         u_prev, y, vals, scratch, tx, rec, row, info)


@njit(cache=True)
def command_open(k, seq, nb, t, dt, c, cmd_to_in, ref, exo, lo, hi, slew, u_last, u, u_prev,
                 y, vals, scratch, tx, rec, row, size, info):
    """:func:`hystctl.rig.kernels.command_drive`: a frame of an open-loop drive."""
    return command_drive(k, seq, nb, t, dt, c, cmd_to_in, ref, exo, lo, hi, slew, u_last, u,
                         u_prev, y, vals, scratch, tx, rec, row, size, info)


@njit(cache=True)
def reply(rx, length, seq, nb, late, rtt, period, y, ylo, yhi, stuck_n, stuck_count, meas,
          scratch, rec, row, size, rtt_col, y_col, stats, hist_late, hist_rtt, overruns, info):
    """:func:`hystctl.rig.kernels.accept`: the reply's checks, measurements and timing."""
    return accept(rx, length, seq, nb, late, rtt, period, y, ylo, yhi, stuck_n, stuck_count,
                  meas, scratch, rec, row, size, rtt_col, y_col, stats, hist_late, hist_rtt,
                  overruns, info)
