"""A sample's plant inputs from the controller's commands and the exogenous signals.

Both compiled paths of a run build them the same way, sample by sample: the per-sample loop
(:mod:`hystctl.loop.template`) and the first pass of a feedforward's run
(:mod:`hystctl.loop.commands_pass`). Every input is its command when a command drives it
(``cmd_to_in[j] == i``), else its exogenous signal ``exo[k, i]`` (a drive, a load profile); a
commanded input's column of ``exo`` is never read.
"""

from __future__ import annotations

from numba import njit

__all__ = ["plant_inputs"]


@njit(inline="always", cache=True)
def plant_inputs(u, c, exo, k, cmd_to_in):
    """``u[:]`` = sample ``k``'s plant inputs (module docstring), before the limits.

    Parameters
    ----------
    u : ndarray, shape (n_in,)
        Written.
    c : ndarray, shape (n_cmd,)
        The controller's commands at ``k``.
    exo : ndarray, shape (n, n_in)
        Exogenous plant inputs.
    k : int
        The sample.
    cmd_to_in : ndarray of int, shape (n_cmd,)
        Plant input index of each command.
    """
    for i in range(u.shape[0]):
        commanded = False
        for j in range(c.shape[0]):
            if cmd_to_in[j] == i:
                u[i] = c[j]
                commanded = True
        if not commanded:
            u[i] = exo[k, i]
