"""The per-frame kernel of ``hystctl emulate`` for one simulated plant (a template).

Copied per plant by :func:`hystctl.loop.compiled.specialise`, its ``# PARTS`` lines replaced
by the imports of the plant's compiled ``output`` and ``update`` steps: the emulator steps the
very kernels the simulations run (``@njit(inline="always")``, inlined and cached), never a
re-implementation. As written it serves the null plant.

Per sample of a command frame, in the simulated loop's order: the command (clipped to the
plant's own input limits, as an amplifier would, with the ``clipped`` status bit when it had to)
is applied for one sample, ``update``, then the output the host reads before its next command,
``output``, with the sensor noise of that sample.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.nulls import null_output as plant_output  # PARTS
from hystctl.loop.nulls import null_update as plant_update  # PARTS
from hystctl.rig.frames import COMMAND, MEASURE, OK, ST_CLIPPED, check_frame, get_values, put_frame

__all__ = ["serve_command", "measure"]


@njit(cache=True)
def measure(ps, pp, noise, row, y):
    """``y[:] = output(state)`` with the noise of ``noise[row]`` (the hello's ``y(0)``)."""
    plant_output(ps, pp, noise, row, y)


@njit(cache=True)
def serve_command(rx, nrx, k, n_in, ps, pp, noise, row0, lo, hi, u, y, vals, meas, scratch,
                  tx, hold, held, force, force_value):
    """Answer the command frame in ``rx[:nrx]`` whose first sample is ``k``.

    Parameters
    ----------
    ps, pp : ndarray, tuple
        The plant's state (advanced in place) and parameters.
    noise : ndarray, shape (L, n_noise)
        Sensor noise; row ``row0 + i + 1`` is that of the output after sample ``k + i``.
    lo, hi : ndarray, shape (n_in,)
        The plant's input limits.
    u, y : ndarray
        The applied inputs (held) and the outputs (scratch).
    hold : bool
        A stuck sensor: report ``held`` (the last reading, kept here) instead of the outputs.
    force : bool
        A sensor out of range: report ``force_value`` as the first output.

    Returns
    -------
    code, ntx, n, status : int
        A :func:`hystctl.rig.frames.check_frame` result (``OK``: ``tx[:ntx]`` is the reply),
        the frame's samples and the reply's status.
    """
    code = check_frame(rx, nrx, COMMAND, k, -1, n_in)
    if code != OK:
        return code, 0, 0, 0
    n = np.int64(rx[3])
    n_out = y.shape[0]
    get_values(rx, n * n_in, vals, scratch)
    status = 0
    psb, ub, yb = borrow(ps), borrow(u), borrow(y)
    noiseb = borrow(noise)
    ppb = borrow_tuple(pp)
    for s in range(n):
        for i in range(n_in):
            v = vals[s * n_in + i]
            if not v >= lo[i]:
                v = lo[i]
                status |= ST_CLIPPED
            elif v > hi[i]:
                v = hi[i]
                status |= ST_CLIPPED
            ub[i] = v
        plant_update(ub, psb, ppb)
        plant_output(psb, ppb, noiseb, row0 + s + 1, yb)
        for i in range(n_out):
            if hold:
                meas[s * n_out + i] = held[i]
            else:
                meas[s * n_out + i] = yb[i]
                held[i] = meas[s * n_out + i]
        if force:
            meas[s * n_out] = force_value
    ntx = put_frame(tx, MEASURE, n, n_out, status, k, meas, scratch)
    return OK, ntx, n, status
