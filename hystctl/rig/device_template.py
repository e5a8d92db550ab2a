"""The device-side control loop of ``hystctl emulate`` for one simulated plant (a template).

Copied per plant by :func:`hystctl.loop.compiled.specialise`, its ``# PARTS`` lines replaced
by the imports of the plant's compiled ``output`` and ``update`` (as
:mod:`hystctl.rig.emulator_template`), and cached on disk: the generated controller's step
and the clock are called through their addresses (:mod:`hystctl.rig.ccall`), which are
arguments, not constants of the compiled code.

Per sample ``k`` of a block, in a device's order (docs/rig_protocol.md, device-side control):
the plant's ``output`` with the sensor noise of sample ``k`` is ``y(k)``, rounded to float32
(the reading the D frame reports: the step sees exactly what the host records, as a device's
step sees its ADC's reading), ``NAME_step(r(k + preview), y(k))`` is ``u(k)``
(limits, slew and safe value inside it), the amplifier's own range, ``update``; then the
device's clock: the sample's lateness is the time it was applied minus its due time
``t0 + k Ts`` (0 when computed ahead: the emulator runs a block's samples in one burst at the
block's due time, a device applies each at its tick), an overrun when it is ``Ts`` or more.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.nulls import null_output as plant_output  # PARTS
from hystctl.loop.nulls import null_update as plant_update  # PARTS
from hystctl.rig.ccall import CLOCK_MONOTONIC, call_clock, call_step
from hystctl.rig.frames import ST_CLIPPED, ST_FAULT, ST_OVERRUN, ST_SAFE

__all__ = ["measure", "block"]


@njit(cache=True)
def measure(ps, pp, noise, row, y):
    """``y[:] = output(state)`` with the noise of ``noise[row]`` (the hello's ``y(0)``)."""
    plant_output(ps, pp, noise, row, y)


@njit(cache=True)
def block(step_fn, clock_fn, state, ref, r0, n, noise, row0, exo, cmd_to_in, lo, hi, ps, pp,
          rb, yb, cb, u, y, t0_ns, k0, dt_ns, ts, out):
    """Samples ``k0 .. k0 + n - 1`` of the device's loop; ``(samples done, status bits)``.

    Parameters
    ----------
    step_fn, clock_fn : int
        Addresses of ``NAME_step`` and ``clock_gettime``.
    state : ndarray of uint8
        ``NAME_state`` (advanced in place).
    ref : ndarray, shape (N, n_ref)
        The references the host sent; row ``r0 + s`` is sample ``k0 + s``'s.
    noise : ndarray, shape (L, n_noise)
        Row ``row0 + s`` is the sensor noise of sample ``k0 + s``.
    exo : ndarray, shape (n_in,)
        The inputs the controller does not command (the plant's rest).
    lo, hi : ndarray, shape (n_in,)
        The plant's own input range (the amplifier's; the step is inside it already).
    ps, pp : ndarray, tuple
        The plant's state (advanced) and parameters.
    rb, yb, cb : ndarray
        ``r``, ``y`` and ``u`` of the step, in the controller's precision.
    u, y : ndarray, shapes (n_in,), (n_out,)
        The applied inputs and the outputs (the last sample's, on return).
    t0_ns, dt_ns : int
        The clock of sample 0 (CLOCK_MONOTONIC, ns) and ``Ts`` [ns].
    ts : ndarray of int64, shape (2,)
        Scratch for ``clock_gettime``.
    out : ndarray of float32, shape (>= n * (n_out + n_in + 2),)
        Per sample: ``y(k)``, ``u(k)``, lateness [us], status bits: a D frame's values.

    Returns
    -------
    done, status : int
        Samples run (fewer than ``n`` when the step returned a fault: its sample is the last,
        at the safe value), and the OR of their status bits.
    """
    n_in = u.shape[0]
    n_out = y.shape[0]
    n_ref = rb.shape[0]
    width = n_out + n_in + 2
    psb, ub, yv = borrow(ps), borrow(u), borrow(y)
    noiseb = borrow(noise)
    ppb = borrow_tuple(pp)
    st_p, r_p, y_p, c_p, ts_p = (state.ctypes.data, rb.ctypes.data, yb.ctypes.data,
                                 cb.ctypes.data, ts.ctypes.data)
    status = 0
    for s in range(n):
        k = k0 + s
        plant_output(psb, ppb, noiseb, row0 + s, yv)
        for i in range(n_out):
            yb[i] = np.float32(yv[i])  # the reading the D frame reports, as the ADC's
        for j in range(n_ref):
            rb[j] = ref[r0 + s, j]
        code = call_step(step_fn, st_p, r_p, y_p, c_p)
        flags = 0
        for i in range(n_in):
            ub[i] = exo[i]
        for j in range(cmd_to_in.shape[0]):
            ub[cmd_to_in[j]] = cb[j]
        for i in range(n_in):
            if not ub[i] >= lo[i]:
                ub[i] = lo[i]
                flags |= ST_CLIPPED
            elif ub[i] > hi[i]:
                ub[i] = hi[i]
                flags |= ST_CLIPPED
        plant_update(ub, psb, ppb)
        call_clock(clock_fn, CLOCK_MONOTONIC, ts_p)
        late = ts[0] * 1000000000 + ts[1] - (t0_ns + k * dt_ns)
        if late < 0:
            late = 0
        if late >= dt_ns:
            flags |= ST_OVERRUN
        if code != 0:
            flags |= ST_FAULT | ST_SAFE
        base = s * width
        for i in range(n_out):
            out[base + i] = yb[i]
        for i in range(n_in):
            out[base + n_out + i] = ub[i]
        out[base + n_out + n_in] = late / 1000.0
        out[base + n_out + n_in + 1] = flags
        status |= flags
        if code != 0:
            return s + 1, status
    return n, status
