"""The second pass of a run whose controller reads no plant output: the plant over given inputs.

After :mod:`hystctl.loop.commands_pass` has computed every applied input, :func:`drive` runs
the plant over them: per sample ``k`` the output measured before ``u(k)`` acts (``noise[k]``),
then the update under ``u(k)``, as :func:`hystctl.loop.template.run` does (the same samples,
bit for bit). ``y`` and ``u`` are arrays in the loop's frame (:mod:`hystctl.loop.local`).

A template, as :mod:`hystctl.loop.template`: :mod:`hystctl.loop.compiled` writes a copy per
plant (the lines marked ``# PARTS`` replaced by its steps' imports), compiled once for every
controller that drives it this way and for runs without a controller.
"""

from __future__ import annotations

from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.local import local_array
from hystctl.loop.nulls import null_output as plant_output  # PARTS
from hystctl.loop.nulls import null_update as plant_update  # PARTS

__all__ = ["drive"]


@njit(cache=True)
def drive(us, noise, ps, pp, sizes, ys):
    """The plant's outputs under the inputs ``us``; returns ``(ys, plant state)``.

    Parameters
    ----------
    us : ndarray, shape (n, n_in)
        The inputs applied at every sample (input units), as limited by the first pass.
    noise : ndarray, shape (n, n_noise)
        Standard-normal sensor noise (the plant scales it).
    ps : ndarray
        Plant state (copied).
    pp : tuple
        Plant parameters.
    sizes : tuple of two tuples
        Tuples of ``n_in`` and ``n_out`` items (the first two of
        :func:`hystctl.loop.template.run`'s: a plant's pass does not depend on the number of
        commands, so it is compiled once per plant).
    ys : ndarray, shape (n, n_out)
        Where the measured outputs are written (returned).
    """
    n = us.shape[0]
    n_in = len(sizes[0])
    n_out = len(sizes[1])
    ps = ps.copy()
    y = local_array(sizes[1])
    u = local_array(sizes[0])
    psb, noiseb, usb = borrow(ps), borrow(noise), borrow(us)
    ppb = borrow_tuple(pp)
    for k in range(n):
        plant_output(psb, ppb, noiseb, k, y)
        for i in range(n_out):
            ys[k, i] = y[i]
        for i in range(n_in):
            u[i] = usb[k, i]
        # last: no store between the plant's new state and its next output reading it
        plant_update(u, psb, ppb)
    return ys, ps
