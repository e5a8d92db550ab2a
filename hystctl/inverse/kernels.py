"""Compiled per-sample inversion of play-operator models: exact, bracketed, explicit state.

For a model whose output at sample ``k`` is

.. math:: f(v) = g_1 v^3 + g_2 v + g_3 + \\sum_i a_i\\, P_{r_i}(v; s_i)

where ``P`` is the symmetric (piezo eq. 4) or one-sided (DEA eq. 3) play step from the
previous operator states ``s_i``, :func:`solve_step` finds the input ``v`` with
``f(v) = target``: an expanding bracket from the previous solution, then Newton steps kept
inside the bracket (bisection when Newton leaves it). ``f`` is piecewise smooth (breakpoints
at ``s_i``, ``s_i ± r_i``), so Newton is exact on linear pieces and quadratic elsewhere; the
loop stops when the bracket is a few ulps wide. With the solution found, the operator states
advance exactly as the forward model would advance them, so ``forward(inverse(z)) = z`` to
rounding for any history.

The solve needs ``f`` increasing on the bracket; :func:`hystctl.inverse.check_invertible`
checks that before a model is inverted. If ``f`` is not monotone the result is still a root
within the bracket, but not necessarily the one the forward model would produce.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["eval_step", "solve_step", "solve_sequence"]


@njit(inline="always", cache=True)
def _op(v, r, s, one_sided):
    if one_sided:
        return max(v - r, min(v, s))
    return max(v - r, min(v + r, s))


@njit(cache=True)
def eval_step(v, r, a, g1, g2, g3, s, one_sided):
    """Model output at input ``v`` for operator states ``s`` (not modified), and ``df/dv``.

    Returns
    -------
    f, df : float
    """
    f = g3 + v * (g2 + g1 * v * v)
    df = g2 + 3.0 * g1 * v * v
    for i in range(r.shape[0]):
        p = _op(v, r[i], s[i], one_sided)
        f += a[i] * p
        # slope 1 when the operator is pushed by the input (p moves with v), else 0
        if p != s[i] or (one_sided and r[i] == 0.0):
            df += a[i]
        elif not one_sided and r[i] == 0.0:
            df += a[i]
    return f, df


@njit(cache=True)
def solve_step(target, v0, r, a, g1, g2, g3, s, one_sided, scale):
    """Input ``v`` with ``f(v) = target``; advances ``s`` in place to the new states.

    Parameters
    ----------
    target : float
        Desired model output.
    v0 : float
        Starting guess (the previous solution).
    r, a : ndarray, shape (m,)
        Thresholds and weights.
    g1, g2, g3 : float
        Cubic, linear and constant terms (0, 0, bias for a PI model).
    s : ndarray, shape (m,)
        Operator states before this sample; overwritten with the states after it.
    one_sided : bool
        One-sided (DEA eq. 3) or symmetric (piezo eq. 4) operators.
    scale : float
        Typical size of the input range, sets the first bracket step (> 0).

    Returns
    -------
    v : float
    """
    step = 0.01 * scale
    lo = v0
    hi = v0
    flo, dlo = eval_step(lo, r, a, g1, g2, g3, s, one_sided)
    fhi = flo
    # expand the bracket until f(lo) <= target <= f(hi)
    n = 0
    while flo > target and n < 200:
        hi = lo
        fhi = flo
        lo = lo - step
        step *= 2.0
        flo, dlo = eval_step(lo, r, a, g1, g2, g3, s, one_sided)
        n += 1
    step = 0.01 * scale
    n = 0
    while fhi < target and n < 200:
        lo = hi
        flo = fhi
        hi = hi + step
        step *= 2.0
        fhi, dlo = eval_step(hi, r, a, g1, g2, g3, s, one_sided)
        n += 1
    v = v0
    if v < lo or v > hi:
        v = 0.5 * (lo + hi)
    for _ in range(200):
        f, df = eval_step(v, r, a, g1, g2, g3, s, one_sided)
        if f == target:
            break
        if f < target:
            lo = v
        else:
            hi = v
        if hi - lo <= 4.0 * 2.220446049250313e-16 * max(1.0, abs(v)):
            break
        vn = v - (f - target) / df if df > 0.0 else 0.5 * (lo + hi)
        if not (lo < vn < hi):
            vn = 0.5 * (lo + hi)
        if vn == v:
            break
        v = vn
    for i in range(r.shape[0]):
        s[i] = _op(v, r[i], s[i], one_sided)
    return v


@njit(cache=True)
def solve_sequence(target, r, a, g1, g2, g3, s, one_sided, scale, v0):
    """:func:`solve_step` over a whole sequence.

    Returns
    -------
    v : ndarray, shape (n,)
    s : ndarray, shape (m,)
        Final operator states (a copy; the input is not modified).
    """
    n = target.shape[0]
    out = np.empty(n)
    s = s.copy()
    v = v0
    for k in range(n):
        v = solve_step(target[k], v, r, a, g1, g2, g3, s, one_sided, scale)
        out[k] = v
    return out, s
