"""The project's compiled controller step on given references and measurements (a template).

Copied per controller by :func:`hystctl.loop.compiled.specialise` (its ``# PARTS`` line
replaced by the import of the controller's ``@njit(inline="always")`` step), as the simulated
loop (:mod:`hystctl.loop.template`) and the paced rig loop (:mod:`hystctl.rig.host_template`)
are: what this runs is the step those loops inline, followed by the same slew-and-clip
(:func:`hystctl.loop.limits.slew_and_clip`). The measurements are given instead of simulated,
so the generated C can be compared with it on any sequence (:mod:`hystctl.codegen.check`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.loop.limits import slew_and_clip
from hystctl.loop.nulls import null_step as controller_step  # PARTS

__all__ = ["run"]


@njit(cache=True)
def run(ref, ys, cs, cp, lo, hi, slew, u_last, n_cmd):
    """The commands for ``ref[k]`` and ``ys[k]``, ``k = 0 .. n-1``, from state ``cs``.

    Parameters
    ----------
    ref : ndarray, shape (n, n_ref)
        What the controller is handed (``r(k + preview)``).
    ys : ndarray, shape (n, n_out)
        The measured outputs ``y(k)``.
    cs, cp : ndarray, tuple
        The controller's state (copied) and parameters.
    lo, hi, slew, u_last : ndarray, shape (n_cmd,)
        The commands' limits, largest change per sample, and the last applied commands.

    Returns
    -------
    u : ndarray, shape (n, n_cmd)
        The applied commands.
    finite : ndarray of bool, shape (n,)
        Whether the controller's commands were finite (before the clip).
    cs : ndarray
        The final state.
    """
    n = ref.shape[0]
    out = np.empty((n, n_cmd))
    finite = np.ones(n, dtype=np.bool_)
    cs = cs.copy()
    u_last = u_last.copy()
    y = np.zeros(ys.shape[1])
    c = np.zeros(max(n_cmd, 1))
    u = np.zeros(n_cmd)
    csb, yb, cb, ub, ulb = borrow(cs), borrow(y), borrow(c), borrow(u), borrow(u_last)
    refb, lob, hib, slewb = borrow(ref), borrow(lo), borrow(hi), borrow(slew)
    cpb = borrow_tuple(cp)
    for k in range(n):
        for i in range(ys.shape[1]):
            yb[i] = ys[k, i]
        controller_step(refb, k, yb, csb, cpb, cb)
        for j in range(n_cmd):
            ub[j] = cb[j]
            if not np.isfinite(cb[j]):
                finite[k] = False
        slew_and_clip(ub, ulb, lob, hib, slewb)
        for j in range(n_cmd):
            out[k, j] = ub[j]
    return out, finite, cs
