"""The exact inverse of the discrete Preisach model, and when it exists.

Notation of :mod:`hystctl.models.preisach`: ``K`` bands of width ``h`` from ``lo``, hysteron
``(i, j)`` with state ``g_ij``, band ramps ``rho_i``. For fixed states, the output one sample
ahead as a function of the input ``u`` is

.. math:: f(u) = b + \\sum_{j \\le i} w_{ij}\\, \\mathrm{clip}(g_{ij}, \\rho_i(u), \\rho_j(u))

With ``transition = 1`` the ramps tile the range, so inside band ``l`` (``u = lo + (l + x) h``,
``x`` in [0, 1]) only ``rho_l = x`` is between 0 and 1 and (eqs. P2, P3)

.. math:: f_l(x) = c_l + w_{ll} x + \\sum_{j<l} w_{lj} \\max(x, g_{lj})
                   + \\sum_{i>l} w_{il} \\min(x, g_{il})                              (I1)

with ``c_l`` independent of ``x``: piecewise linear, breakpoints at the states of row ``l``
and column ``l`` of the triangle. Its slope is ``w_ll`` plus any subset of those weights, so
``f`` is strictly increasing for every history iff (sufficient, and necessary when a history
can make every negative weight of the row and column active)

.. math:: w_{ll} + \\sum_{j<l} \\min(w_{lj}, 0) + \\sum_{i>l} \\min(w_{il}, 0) > 0
          \\quad \\text{for every level } l                                           (I2)

which for non-negative weights (the identified ones) is ``w_ll > 0``. :func:`solve_step`
finds the band by bisection on the band edges (``f`` at the edges is non-decreasing in ``l``)
and then walks the pieces of (I1) from ``x = 0``, solving the linear piece that holds the
target: exact to rounding, ``O(m log K + K^2)`` per sample, no iteration to converge. The
states then advance with the forward step itself, so ``forward(inverse(z)) = z`` to rounding.

A target below ``b`` or above ``b + sum w`` (outside what any input gives: every hysteron off
or on) returns the grid's edge ``lo`` or ``hi``: the output closest to it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import NotInvertibleError
from hystctl.models.preisach import PreisachModel, preisach_step

__all__ = ["check_preisach", "solve_step", "solve_sequence", "edge_output"]


def check_preisach(model: PreisachModel) -> None:
    """Raise :class:`NotInvertibleError` unless (I2) holds and the hysterons tile the bands.

    The message names the reason: a transition below 1 (flat output between switching bands;
    piecewise constant for ideal relays) or the first level whose slope can vanish.
    """
    t = model.transition
    if t < 1.0:
        what = ("ideal relays (transition 0): the output is piecewise constant in the input"
                if t == 0.0 else
                f"transition {t:g} < 1: the hysterons switch over only part of each band, so "
                "the output is flat between the switching parts")
        raise NotInvertibleError(
            f"preisach: not invertible: {what}, and a target between two of its values is "
            "reached by no input (or by a whole interval of them); the exact inverse needs "
            "transition 1 (hysterons that switch across their whole band)"
        )
    W = model.matrix()
    K = model.n_levels
    L = model.levels
    for lvl in range(K):
        row = W[lvl, :lvl]
        col = W[lvl + 1:, lvl]
        worst = W[lvl, lvl] + np.minimum(row, 0.0).sum() + np.minimum(col, 0.0).sum()
        if not worst > 0.0:
            detail = (f"its diagonal weight mu(L, L) = {W[lvl, lvl]:.6g}"
                      if (row >= 0).all() and (col >= 0).all() else
                      f"diagonal weight {W[lvl, lvl]:.6g} plus the negative weights of its row "
                      f"and column = {worst:.6g}")
            raise NotInvertibleError(
                f"preisach: not invertible: level {lvl + 1} of {K} (band centred at "
                f"u = {L[lvl]:.6g}): {detail} <= 0, so the output can stay flat (or fall) while "
                "the input crosses that band; every level needs a positive reversible "
                "(diagonal) weight (identify with constraint='invertible')"
            )


@njit(inline="always", cache=True)
def edge_output(l_edge, w, b, g, n_levels):
    """``f`` at the lower edge of band ``l_edge`` (``u = lo + l_edge h``; ``l_edge = K``: hi)."""
    acc = b
    q = 0
    for i in range(n_levels):
        for j in range(i + 1):
            if i < l_edge:
                acc += w[q]
            elif j < l_edge:
                acc += w[q] * g[q]
            q += 1
    return acc


@njit(inline="always", cache=True)
def _idx(i, j):
    return i * (i + 1) // 2 + j


@njit(inline="always", cache=True)
def _band_solve(target, f0, lvl, w, g, n_levels):
    # walk the pieces of (I1) from x = 0 with value f0 = f_l(0); the root of the piece that
    # holds the target
    x0 = 0.0
    v0 = f0
    for _ in range(n_levels + 2):
        slope = w[_idx(lvl, lvl)]
        nxt = 1.0
        for j in range(lvl):
            q = _idx(lvl, j)
            s = g[q]
            if s <= x0:
                slope += w[q]
            elif s < nxt:
                nxt = s
        for i in range(lvl + 1, n_levels):
            q = _idx(i, lvl)
            s = g[q]
            if s > x0:
                slope += w[q]
                if s < nxt:
                    nxt = s
        v1 = v0 + slope * (nxt - x0)
        if v1 >= target or nxt >= 1.0:
            if slope > 0.0:
                x = x0 + (target - v0) / slope
                return min(max(x, x0), nxt)
            return x0
        x0 = nxt
        v0 = v1
    return x0


@njit(inline="always", cache=True)
def solve_step(target, lo, h, w, b, g, rho):
    """Input ``u`` whose output is ``target``; advances the states ``g`` in place (forward step).

    Parameters
    ----------
    target : float
        Desired output, output units.
    lo, h : float
        Grid start and band width, input units (transition 1).
    w : ndarray, shape (m,)
        Hysteron weights, satisfying (I2).
    b : float
        Output offset.
    g : ndarray, shape (m,)
        Hysteron states before this sample; overwritten with the states after it.
    rho : ndarray, shape (K,)
        Scratch.

    Returns
    -------
    u : float
        Input units; ``lo`` or ``lo + K h`` for a target beyond the model's reach.
    """
    n_levels = rho.shape[0]
    f_lo = b
    f_hi = edge_output(n_levels, w, b, g, n_levels)
    if target <= f_lo:
        u = lo
    elif target >= f_hi:
        u = lo + n_levels * h
    else:
        # band l with f(edge l) <= target < f(edge l + 1)
        a = 0
        c = n_levels
        fa = f_lo
        while c - a > 1:
            mid = (a + c) // 2
            fm = edge_output(mid, w, b, g, n_levels)
            if fm <= target:
                a = mid
                fa = fm
            else:
                c = mid
        x = _band_solve(target, fa, a, w, g, n_levels)
        u = lo + (a + x) * h
    preisach_step(u, lo, h, 1.0, w, b, g, rho)
    return u


@njit(cache=True)
def solve_sequence(z, lo, h, w, b, g, n_levels):
    """:func:`solve_step` over a whole target sequence (``g`` is copied).

    Returns
    -------
    u : ndarray, shape (n,)
    g : ndarray, shape (m,)
        Final hysteron states.
    """
    out = np.empty(z.shape[0])
    g = g.copy()
    rho = np.empty(n_levels)
    for k in range(z.shape[0]):
        out[k] = solve_step(z[k], lo, h, w, b, g, rho)
    return out, g
