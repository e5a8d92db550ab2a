"""The actuator limits of every loop, compiled once: slew rate first, range last.

Every path that drives a plant's inputs goes through :func:`slew_and_clip`: the simulated
closed loop (:mod:`hystctl.loop.template`) and the paced real-time loop of a rig
(:mod:`hystctl.rig.host_template`). Per input ``i`` and sample ``k``::

    v = clip(u_i(k), u_i(k-1) - slew_i, u_i(k-1) + slew_i)     largest change per sample
    v = clip(v, lo_i, hi_i)                                    the range: the hard limit, last

so whatever the previous value was, the applied value is inside the range. A NaN command is
sent to ``lo`` (``not v >= lo`` is true for NaN): a controller that fails numerically drives the
actuator to its lower limit, never past it. (The rig loop refuses a non-finite command before
this clip and goes to its safe value.)
"""

from __future__ import annotations

from numba import njit

__all__ = ["slew_and_clip"]


@njit(inline="always", cache=True)
def slew_and_clip(u, u_last, lo, hi, slew):
    """Limit ``u`` in place (module docstring) and set ``u_last`` to the applied values.

    Parameters
    ----------
    u : ndarray, shape (n_in,)
        The inputs wanted at this sample, in input units; overwritten with the applied ones.
    u_last : ndarray, shape (n_in,)
        The inputs applied at the previous sample; overwritten with this sample's.
    lo, hi : ndarray, shape (n_in,)
        The range of every input (input units).
    slew : ndarray, shape (n_in,)
        Largest change per sample (input units; ``inf``: none).
    """
    for i in range(u.shape[0]):
        v = u[i]
        if v > u_last[i] + slew[i]:
            v = u_last[i] + slew[i]
        elif v < u_last[i] - slew[i]:
            v = u_last[i] - slew[i]
        if not v >= lo[i]:  # also a NaN command: never past the limits
            v = lo[i]
        elif v > hi[i]:
            v = hi[i]
        u[i] = v
        u_last[i] = v
