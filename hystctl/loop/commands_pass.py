"""The first pass of a run whose controller reads no plant output: every command, limited.

A pure feedforward (``reads_outputs=False`` in its
:class:`~hystctl.loop.compiled.CompiledController`) computes its commands from the reference
alone, so its run is two passes: :func:`commands` here, then the plant over the applied inputs
(:mod:`hystctl.loop.plant_pass`). Per sample ``k`` it does what
:func:`hystctl.loop.template.run` does before the plant's update: the controller's step, the
inputs built from the commands and the exogenous signals, the slew limit and then the range
(:func:`hystctl.loop.limits.slew_and_clip`). The same operations on the same values: the same
samples, bit for bit (``tests/unit/loop/test_open_loop_pass.py``). It is faster than the
per-sample loop (piezo twin + ``crpi_split``: 87 against 80 ns a sample,
``benchmarks/breakdown_piezo_loop.py``): the controller's and the plant's chains of dependent
operations, and their data-dependent branches, are not interleaved sample by sample.

Like :mod:`hystctl.loop.template` this is a template: :mod:`hystctl.loop.compiled` writes a copy
per controller step (the line marked ``# PARTS`` replaced by its import), compiled once for every
plant it drives. The step is handed outputs of NaN: a step that reads them after all gives NaN
commands, which the range sends to the lower limit -- wrong, never plausible.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.inputs import plant_inputs
from hystctl.loop.limits import slew_and_clip
from hystctl.loop.local import local_array
from hystctl.loop.nulls import null_step as controller_step  # PARTS

__all__ = ["commands"]


@njit(cache=True)
def commands(ref, exo, cmd_to_in, lo, hi, slew, u_last, cs, cp, sizes, us):
    """Every sample's plant inputs as the per-sample loop applies them; returns
    ``(us, controller state, u_last)``.

    Parameters
    ----------
    ref, exo, cmd_to_in, lo, hi, slew, u_last, cs, cp, sizes
        As :func:`hystctl.loop.template.run` takes them (``cs`` is copied).
    us : ndarray, shape (n, n_in)
        Where the applied inputs are written (returned).
    """
    n = ref.shape[0]
    n_in = len(sizes[0])
    n_out = len(sizes[1])
    cs = cs.copy()
    y = local_array(sizes[1])
    for i in range(n_out):
        y[i] = np.nan  # never read by such a controller: wrong commands if it did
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
    csb, refb = borrow(cs), borrow(ref)
    cpb = borrow_tuple(cp)
    for k in range(n):
        controller_step(refb, k, y, csb, cpb, c)
        plant_inputs(u, c, exo, k, cmd_to_in)
        slew_and_clip(u, ul, lol, hil, sll)
        for i in range(n_in):
            us[k, i] = u[i]
    u_out = np.empty(n_in)
    for i in range(n_in):
        u_out[i] = ul[i]
    return us, cs, u_out
