"""Per-sample inverses of the CRPI model's parts (piezo eqs. 14–21), compiled to be inlined.

Three steps with explicit state (flat float arrays, offsets documented per function), the
building blocks of the piezo compensator (:mod:`hystctl.controllers.crpi_ff`):

:func:`rdpi_forward_step`
    one sample of the rate-dependent PI model (eq. 6; a classical PI model is the case
    ``k = 0``), advancing its operator states: what the compensator's model predicts.
:func:`rdpi_inverse_step`
    the analytic inverse of eqs. 19–21 at one sample, with the rate taken from the zero-rate
    PI inverse of the target (eqs. 16–18 at the weights ``a``), exactly as
    :func:`hystctl.inverse.analytic.rdpi_analytic` (tested equal to 1e-12). The rate of the
    inverse's own previous output is *not* used: it closes a loop that diverges (see that
    module). Eq. 14 for ``H1``; eq. 15 for ``H2`` (on the negated model: a load lowers the
    displacement, so ``-H2`` is the increasing map that eqs. 16–18 invert).
:func:`crpi_solve_u`
    beyond the paper: the exact voltage ``u`` with ``H1[u](k) + lambda(u, F(k)) = target``
    for a known (commanded or measured) load, the coupling included, at the analytic inverse's
    rate estimate (see the function for why not the implicit rate).

Forward state of an RDPI part (``m`` operators), at offset ``o`` of the array ``st``::

    st[o : o+m]    operator states p_i        st[o+m]  previous input   st[o+m+1]  previous rate

The analytic inverse adds, at ``o + m + 2``: the zero-rate inverse's states ``q0`` (m), its
previous output and rate (2), and 3 m scratch values (``w``, cumulative sums, ``q``): its part
of the array has ``5 m + 4`` values (:func:`inverse_size`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.models.network import network_eval_du
from hystctl.models.rdpi import rate_step
from hystctl.operators import play_step

__all__ = ["inverse_size", "rdpi_forward_step", "rdpi_inverse_step", "crpi_solve_u"]


def inverse_size(m: int) -> int:
    """Length of an RDPI part's state with the analytic inverse's extras (module docstring)."""
    return 5 * m + 4


@njit(inline="always", cache=True)
def rdpi_forward_step(u, st, o, r, k, a, bias, dt, alpha):
    """Eq. 6 at one sample: the output for input ``u``; advances ``st[o:o+m+2]``."""
    m = r.shape[0]
    up = st[o + m]
    d = rate_step(u, up, st[o + m + 1], dt, alpha)
    acc = bias
    for i in range(m):
        p = play_step(u, r[i], st[o + i])
        st[o + i] = p
        acc += (k[i] * d + a[i]) * p
    st[o + m] = u
    st[o + m + 1] = d
    return acc


@njit(inline="always", cache=True)
def rdpi_inverse_step(z, st, o, r, k, a, bias, dt, alpha, r0, w0):
    """Eqs. 19–21 at one sample: the input for target ``z``; advances the part's state.

    ``r0``, ``w0``: the zero-rate inverse's thresholds and weights (eqs. 16–18 at ``a``).
    Returns NaN (state untouched beyond the rate estimator) where a cumulative dynamic weight
    sum is <= 0 (no inverse at that rate).
    """
    m = r.shape[0]
    x = z - bias
    oq0 = o + m + 2
    ow = o + 2 * m + 4
    ocw = ow + m
    oq = ocw + m
    us = 0.0
    for i in range(m):
        q0 = play_step(x, r0[i], st[oq0 + i])
        st[oq0 + i] = q0
        us += w0[i] * q0
    dh = rate_step(us, st[oq0 + m], st[oq0 + m + 1], dt, alpha)
    st[oq0 + m] = us
    st[oq0 + m + 1] = dh
    acc = 0.0
    for i in range(m):
        w = k[i] * dh + a[i]
        st[ow + i] = w
        acc += w
        st[ocw + i] = acc
        if acc <= 0.0:
            return np.nan
    # forward operator states -> consistent inverse states at the current weights
    tail = 0.0
    for i in range(m - 1, -1, -1):
        st[oq + i] = st[ocw + i] * st[o + i] + tail
        tail += st[ow + i] * st[o + i]
    u = 0.0
    wr = 0.0
    for i in range(m):
        wr += st[ow + i] * r[i]
        if i == 0:
            ri = 0.0
            wi = 1.0 / st[ow]  # eq. 20
        else:
            ri = st[ocw + i] * r[i] - wr  # eq. 19
            wi = -st[ow + i] / (st[ocw + i] * st[ocw + i - 1])  # eq. 21
        u += wi * play_step(x, ri, st[oq + i])
    for i in range(m):
        st[o + i] = play_step(u, r[i], st[o + i])
    d = rate_step(u, st[o + m], st[o + m + 1], dt, alpha)
    st[o + m] = u
    st[o + m + 1] = d
    return u


@njit(inline="always", cache=True)
def crpi_solve_u(target, f, guess, st, o, r, k, a, bias, dt, alpha, r0, w0, w_in, b_in, w_out,
                 b_out, xo, xs, yo, ys, use_net, u_lo, u_hi):
    """``u`` in ``[u_lo, u_hi]`` with ``H1[u] + lambda(u, f) = target`` exactly (docstring).

    The rate in ``H1``'s weights is the one the analytic inverse uses (the rate of the zero-rate
    PI inverse of the target, :func:`rdpi_inverse_step`), so the weights are fixed within the
    sample; the equation in ``u`` is then the exact sum of the operators at their true states
    and the network, solved by Newton steps inside an expanding bracket around ``guess``
    (bisection whenever a step leaves it). The fully implicit solve, with the rate of ``u``
    itself, is the loop DESIGN.md reports diverging; it is not used. Advances the state as
    :func:`rdpi_inverse_step`. Where the target lies beyond the limits the limit is returned.
    """
    m = r.shape[0]
    x = target - bias
    oq0 = o + m + 2
    us = 0.0
    for i in range(m):
        q0 = play_step(x, r0[i], st[oq0 + i])
        st[oq0 + i] = q0
        us += w0[i] * q0
    dh = rate_step(us, st[oq0 + m], st[oq0 + m + 1], dt, alpha)
    st[oq0 + m] = us
    st[oq0 + m + 1] = dh
    u = min(max(guess, u_lo), u_hi) if guess == guess else 0.5 * (u_lo + u_hi)
    lo = u_lo
    hi = u_hi
    for _ in range(80):
        g = bias - target
        dg = 0.0
        for i in range(m):
            s = st[o + i]
            p = play_step(u, r[i], s)
            w = k[i] * dh + a[i]
            g += w * p
            if p != s or r[i] == 0.0:
                dg += w
        if use_net:
            lam, dl = network_eval_du(u, f, w_in, b_in, w_out, b_out, xo, xs, yo, ys)
            g += lam
            dg += dl
        if g == 0.0:
            break
        if g < 0.0:
            lo = max(lo, u)
        else:
            hi = min(hi, u)
        if hi - lo <= 1e-13 * (1.0 + abs(u)):
            break
        un = u - g / dg if dg > 0.0 else 0.5 * (lo + hi)
        if not (lo < un < hi):
            un = 0.5 * (lo + hi)
        if abs(un - u) <= 1e-15 * (1.0 + abs(u)):
            u = un
            break
        u = un
    for i in range(m):
        st[o + i] = play_step(u, r[i], st[o + i])
    d = rate_step(u, st[o + m], st[o + m + 1], dt, alpha)
    st[o + m] = u
    st[o + m + 1] = d
    return u
