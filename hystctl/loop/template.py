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
cost more than the steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.limits import slew_and_clip
from hystctl.loop.nulls import null_output as plant_output  # PARTS
from hystctl.loop.nulls import null_step as controller_step  # PARTS
from hystctl.loop.nulls import null_update as plant_update  # PARTS

__all__ = ["run"]


@njit(cache=True)
def run(ref, exo, noise, cmd_to_in, lo, hi, slew, u_last, ps, pp, cs, cp, n_out, n_cmd):
    """Run ``len(ref)`` samples; returns ``(U, Y, plant state, controller state, u_last)``.

    Parameters
    ----------
    ref : ndarray, shape (n, n_ref)
        References of the controller, in the plant's output units.
    exo : ndarray, shape (n, n_in)
        Exogenous plant inputs (a drive, a load profile); commanded inputs are overwritten.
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
    n_out, n_cmd : int
        Plant outputs and controller commands.
    """
    n = ref.shape[0]
    n_in = exo.shape[1]
    us = np.empty((n, n_in))
    ys = np.empty((n, n_out))
    ps = ps.copy()
    cs = cs.copy()
    u_last = u_last.copy()
    y = np.zeros(n_out)
    c = np.zeros(max(n_cmd, 1))
    u = np.zeros(n_in)
    psb, csb, yb, cb, ub = borrow(ps), borrow(cs), borrow(y), borrow(c), borrow(u)
    refb, noiseb = borrow(ref), borrow(noise)
    ulb, lob, hib, slewb = borrow(u_last), borrow(lo), borrow(hi), borrow(slew)
    ppb, cpb = borrow_tuple(pp), borrow_tuple(cp)
    # the commands are the plant's first inputs in order (the usual case): the controller
    # writes them into the inputs directly, one copy fewer on the loop's path
    direct = 0 < n_cmd <= n_in
    for j in range(n_cmd):
        direct = direct and cmd_to_in[j] == j
    out = ub[:n_cmd] if direct else cb
    # a commanded input's column of exo is never read (the loop's caller leaves it unfilled)
    first_exo = n_cmd if direct else 0
    for k in range(n):
        plant_output(psb, ppb, noiseb, k, yb)
        for i in range(first_exo, n_in):
            ub[i] = exo[k, i]
        controller_step(refb, k, yb, csb, cpb, out)
        if not direct:
            for j in range(n_cmd):
                ub[cmd_to_in[j]] = cb[j]
        # slew first, range last (the one compiled clip of every loop, hystctl.loop.limits)
        slew_and_clip(ub, ulb, lob, hib, slewb)
        for i in range(n_in):
            us[k, i] = ub[i]
        plant_update(ub, psb, ppb)
        for i in range(n_out):
            ys[k, i] = yb[i]
    return us, ys, ps, cs, u_last
