"""The generic compiled closed loop: one plant step and one controller step per sample.

This module is the *template* of every compiled loop. :mod:`hystctl.loop.compiled` writes a
copy of it per (plant, controller) pair, with the line marked ``# PARTS`` replaced by the
imports of that pair's compiled steps, so that numba compiles the steps inline into the loop
and caches the result on disk (a loop taking the steps as arguments can be neither inlined as
well nor cached). As written here it runs the null plant with the null controller.

The part interface (``docs/parts.md``), all compiled with ``@njit(inline="always")``::

    plant_output(state, params, noise, k, y)     y[:] = the plant's outputs at sample k,
                                                 measured before u(k) acts (noise[k, :])
    controller_step(ref, k, y, state, params, out)
                                                 out[:] = the commands from ref[k, :], y
    plant_update(u, state, params)               advance the plant's state by one sample
                                                 under the inputs u

``state`` is a flat float array updated in place; ``params`` a tuple of numbers and arrays.
Per sample ``k``: measure ``y(k)``, build the plant inputs (exogenous signals ``exo[k]``,
commanded ones replaced by the commands the controller computes), limit every input's slew rate
(``|u(k) - u(k-1)| <= slew`` per sample) and then clip it to its range ``[lo, hi]`` (the hard
limit, last: the safety net of a real rig), apply them for one sample. Every array the steps
receive is a borrowed view (:mod:`hystctl.loop.borrow`): reference counting per sample would
cost more than the steps. ``y``, the commands and the inputs are arrays in the loop's own frame
of sizes fixed at compilation (:mod:`hystctl.loop.local`): in registers, the values pass from
the sensor through the controller and the limits to the plant without a trip through memory.
The results of a sample are stored before the plant's update, so that nothing is stored
between the plant's new state and its next output reading it (the compiler passes it on in
registers).

A controller whose commands do not depend on the plant's outputs (``reads_outputs=False`` in
its :class:`~hystctl.loop.compiled.CompiledController`: a pure feedforward) does not run here:
its run is two passes, every command first (:mod:`hystctl.loop.commands_pass`), then the plant
over them (:mod:`hystctl.loop.plant_pass`), with the samples of this loop bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.inputs import plant_inputs
from hystctl.loop.limits import slew_and_clip
from hystctl.loop.local import local_array
from hystctl.loop.nulls import null_output as plant_output  # PARTS
from hystctl.loop.nulls import null_step as controller_step  # PARTS
from hystctl.loop.nulls import null_update as plant_update  # PARTS

__all__ = ["run"]


@njit(cache=True)
def run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, sizes, us, ys):
    """Run ``len(ref)`` samples; returns ``(U, Y, plant state, controller state, u_last)``.

    Parameters
    ----------
    ref : ndarray, shape (n, n_ref)
        References of the controller, in the plant's output units.
    exo : ndarray, shape (n, n_in)
        Exogenous plant inputs (a drive, a load profile); commanded inputs are never read.
    noise : ndarray, shape (n, n_noise)
        Standard-normal sensor noise (the plant scales it).
    cmd_to_in : ndarray of int, shape (n_cmd,)
        Plant input index of each command.
    lo, hi, slew : ndarray, shape (n_in,)
        Input limits (input units) and largest change per sample (``inf``: none).
    u_last : ndarray, shape (n_in,)
        Inputs applied at the previous sample (the slew limit's start).
    ps, cs : ndarray
        Plant and controller state (copied; the inputs are not modified).
    pp, cp : tuple
        Plant and controller parameters.
    sizes : tuple of three tuples
        Tuples of ``n_in``, ``n_out`` and ``n_cmd`` items (plant inputs, plant outputs,
        controller commands; the items are not read): their lengths are constants of the
        compiled loop, which keeps the inputs, outputs and commands in registers
        (:mod:`hystctl.loop.local`).
    us, ys : ndarray, shape (n, n_in) and (n, n_out)
        Where the applied inputs and the measured outputs are written (returned). Allocated
        by the caller with numpy, which asks the kernel for huge pages for large arrays: a
        run of 1M samples takes about four times fewer page faults than with arrays
        allocated here (measured: 1.4 against 5.5 ns a sample for the two).
    """
    n = ref.shape[0]
    n_in = len(sizes[0])
    n_out = len(sizes[1])
    ps = ps.copy()
    cs = cs.copy()
    # inputs, outputs, commands, limits: in the loop's frame, indexed by constants only
    y = local_array(sizes[1])
    c = local_array(sizes[2])
    u = local_array(sizes[0])
    ul = local_array(sizes[0])
    lol = local_array(sizes[0])
    hil = local_array(sizes[0])
    sll = local_array(sizes[0])
    for i in range(n_in):
        ul[i] = u_last[i]
        lol[i] = lo[i]
        hil[i] = hi[i]
        sll[i] = slew[i]
    psb, csb = borrow(ps), borrow(cs)
    refb, noiseb = borrow(ref), borrow(noise)
    ppb, cpb = borrow_tuple(pp), borrow_tuple(cp)
    for k in range(n):
        plant_output(psb, ppb, noiseb, k, y)
        controller_step(refb, k, y, csb, cpb, c)
        # every input: its command if commanded, else its exogenous signal (a commanded
        # input's column of exo is left unfilled by the loop's caller and never read)
        plant_inputs(u, c, exo, k, cmd_to_in)
        # slew first, range last (the one compiled clip of every loop, hystctl.loop.limits)
        slew_and_clip(u, ul, lol, hil, sll)
        for i in range(n_in):
            us[k, i] = u[i]
        for i in range(n_out):
            ys[k, i] = y[i]
        # last: no store between the plant's new state and its next output reading it
        plant_update(u, psb, ppb)
    u_out = np.empty(n_in)
    for i in range(n_in):
        u_out[i] = ul[i]
    return us, ys, ps, cs, u_out

