"""Compiled per-sample inversion of play-operator models: exact, explicit state.

For a model whose output at sample ``k`` is

.. math:: f(v) = g_1 v^3 + g_2 v + g_3 + \\sum_i a_i\\, P_{r_i}(v; s_i)

where ``P`` is the symmetric (piezo eq. 4) or one-sided (DEA eq. 3) play step from the
previous operator states ``s_i``, :func:`solve_step` finds the input ``v`` with
``f(v) = target``. With the solution found, the operator states advance exactly as the forward
model would advance them, so ``forward(inverse(z)) = z`` to rounding for any history.

Method
------
For fixed states each operator is piecewise linear in ``v`` with breakpoints
``L_i = s_i - r_i`` (symmetric) or ``L_i = s_i`` (one-sided) and ``U_i = s_i + r_i``::

    v <= L_i:        P = v + r_i (symmetric) or v (one-sided)   slope 1
    L_i <= v <= U_i: P = s_i                                    slope 0
    v >= U_i:        P = v - r_i                                slope 1

so between breakpoints ``f`` is the cubic ``g1 v^3 + c1 v + c0`` with known coefficients.
:func:`solve_step` computes, in one pass over the operators, the coefficients of the piece
that starts at the previous solution ``v0`` in the direction of the target, and solves that
piece (one division for a PI model, typically two scalar Halley steps on the cubic for an
MPIM). Only when the root lies beyond the piece's far breakpoint does it walk on to the next
piece (at most two mode changes per operator). This is exact -- the root of the true ``f`` to
rounding -- and typically costs two passes over the operators per sample (one for the piece,
one to advance the states). Anything unexpected (a model that is not increasing, no root
within the walk) falls back to :func:`solve_bracketed`: an expanding bracket with safeguarded
Newton steps.

Continuation from the previous sample
-------------------------------------
:func:`solve_step_near` is :func:`solve_step` for a plant's per-sample solve, where the target
moves little from one sample to the next. On the piece next to the previous solution ``v``,
``d = x - v`` solves ``p1 d + b d^2 + g1 d^3 = delta`` (``p1 = f'(v)`` on the piece,
``b = 3 g1 v``, ``delta = target - f(v)``), and its root is the reversion of that series
(Lagrange inversion): with ``t = delta / p1``, ``beta = b / p1``, ``gamma = g1 / p1``,

.. math:: d = t + \\sum_{k \\ge 2} a_k t^k,\\quad a_k = \\frac{1}{k} [x^{k-1}]
          (1 + \\beta x + \\gamma x^2)^{-k}

(``a_2 = -beta``, ``a_3 = 2 beta^2 - gamma``, ... to ``a_9``, :func:`_series`). With
``rho = 1 / w``, ``w = max(1, 2 (|beta| + |gamma|))``, ``|1 + beta x + gamma x^2| >= 1/2`` on
``|x| = rho``, so Cauchy's estimate gives ``|a_k t^k| <= (rho / k) q^k`` with
``q = 2 |t| w``: for ``q <= 1/2`` the terms after ``t^9`` add up to at most ``q^10 / (5 w)``,
and the series is taken when that is below ``eps / 4 * max(1, |x|)`` (the stopping rule of
the Halley steps) and ``x`` lies on the piece. Both directions' coefficients depend only on
the previous solution and the operator states, so they are computed before the target is
known; once it is, the root costs one subtraction, one product and a polynomial of degree 9
(Estrin's scheme). Anything else (a step too large for the bound, a root beyond the piece's
breakpoint, a slope that is not positive) is :func:`solve_step`. The root is the piece's, to
rounding, as the Halley steps find it: the two agree to a few units in the last place.

The solve needs ``f`` increasing; :func:`hystctl.inverse.check_invertible` checks that before
a model is inverted. If ``f`` is not monotone the result is still a root, but not necessarily
the one the forward model would produce.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.operators import op_step

__all__ = ["eval_step", "solve_step", "solve_step_inline", "solve_step_near", "solve_bracketed",
           "solve_sequence"]

_EPS = 2.220446049250313e-16


_op = op_step  # the operator step of hystctl.operators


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
        # slope 1 when the operator is pushed by the input (p moves with v), else 0; a zero
        # threshold operator is always pushed
        if p != s[i] or r[i] == 0.0:
            df += a[i]
    return f, df


@njit(cache=True)
def _extremum(lo, hi, r, a, g1, g2, g3, s, one_sided, sign):
    """Input in ``[lo, hi]`` where ``sign * f`` is largest (golden-section search).

    Used when the target lies beyond a fold of the model for the present history (possible
    outside the range on which :func:`hystctl.inverse.check_invertible` checked the model):
    the answer is the fold itself, the output closest to the target that the model can give,
    instead of an unbounded bracket.
    """
    g = 0.6180339887498949
    x1 = hi - g * (hi - lo)
    x2 = lo + g * (hi - lo)
    f1 = sign * eval_step(x1, r, a, g1, g2, g3, s, one_sided)[0]
    f2 = sign * eval_step(x2, r, a, g1, g2, g3, s, one_sided)[0]
    for _ in range(200):
        if hi - lo <= 4.0 * _EPS * max(1.0, abs(lo)):
            break
        if f1 < f2:
            lo = x1
            x1 = x2
            f1 = f2
            x2 = lo + g * (hi - lo)
            f2 = sign * eval_step(x2, r, a, g1, g2, g3, s, one_sided)[0]
        else:
            hi = x2
            x2 = x1
            f2 = f1
            x1 = hi - g * (hi - lo)
            f1 = sign * eval_step(x1, r, a, g1, g2, g3, s, one_sided)[0]
    return 0.5 * (lo + hi)


@njit(cache=True)
def _rising_side(v0, r, a, g1, g2, g3, s, one_sided, scale):
    """Nearest side of ``v0`` on which the model rises, and how far: ``(side, d)``.

    Called when ``f`` falls at ``v0``: ``f'(v0 + side * d) > 0`` for the smallest ``d`` of
    ``0.01 * scale * 2**k`` (both sides tried at each ``k``); ``side = 0`` when neither side
    rises within ``2**60`` steps.
    """
    d = 0.01 * scale
    for _ in range(60):
        if eval_step(v0 - d, r, a, g1, g2, g3, s, one_sided)[1] > 0.0:
            return -1.0, d
        if eval_step(v0 + d, r, a, g1, g2, g3, s, one_sided)[1] > 0.0:
            return 1.0, d
        d *= 2.0
    return 0.0, d


@njit(cache=True)
def _beyond_fold(target, v0, d, r, a, g1, g2, g3, s, one_sided, scale, sign):
    """Answer of :func:`solve_bracketed` when ``v0`` lies beyond a fold of the model.

    ``sign = 1``: ``f(v0) < target``, ``f`` falls at ``v0`` and rises at ``v0 - d``: the
    model's largest output for this history is a maximum in ``[v0 - d, v0]`` (typically at
    ``v0`` itself, the previous sample's answer to a target beyond the model's reach). It is
    located by golden section; if the target lies beyond it, the fold is the answer (the
    closest output the model can give, as in :func:`solve_bracketed`), otherwise the root on
    the rising branch below it. ``sign = -1`` is the mirror image: ``f(v0) > target``, a
    minimum in ``[v0, v0 + d]``, the root on the rising branch above it. Without this the
    bracket expansion would run away from the fold, doubling its steps, to ~1e58.
    """
    lo_x, hi_x = (v0 - d, v0) if sign > 0.0 else (v0, v0 + d)
    x = _extremum(lo_x, hi_x, r, a, g1, g2, g3, s, one_sided, sign)
    fx = eval_step(x, r, a, g1, g2, g3, s, one_sided)[0]
    if sign * (fx - target) <= 0.0:
        return x
    # the target is within reach: bracket the root on the rising branch, between x and c
    c = v0 - sign * d
    fc = eval_step(c, r, a, g1, g2, g3, s, one_sided)[0]
    step = 0.01 * scale
    n = 0
    while sign * (fc - target) >= 0.0 and n < 200:
        c = c - sign * step
        step *= 2.0
        fc = eval_step(c, r, a, g1, g2, g3, s, one_sided)[0]
        n += 1
    lo, hi = (c, x) if sign > 0.0 else (x, c)
    for _ in range(200):
        v = 0.5 * (lo + hi)
        f = eval_step(v, r, a, g1, g2, g3, s, one_sided)[0]
        if f == target or hi - lo <= 4.0 * _EPS * max(1.0, abs(v)):
            return v
        if f < target:  # the bracket lies on a rising branch
            lo = v
        else:
            hi = v
    return 0.5 * (lo + hi)

@njit(cache=True)
def solve_bracketed(target, v0, r, a, g1, g2, g3, s, one_sided, scale):
    """Input ``v`` with ``f(v) = target`` by bracket + safeguarded Newton; ``s`` is NOT advanced.

    The robust fallback of :func:`solve_step`: expand a bracket from ``v0`` with doubling
    steps (first step ``0.01 * scale``), then Newton steps kept inside the bracket (bisection
    when Newton leaves it) until the bracket is a few ulps wide.
    """
    step = 0.01 * scale
    lo = v0
    hi = v0
    flo, dlo = eval_step(lo, r, a, g1, g2, g3, s, one_sided)
    fhi = flo
    # Expand downwards while f(lo) > target, upwards while f(hi) < target. If f turns back
    # after it has moved the right way, the model folds (possible outside the range that
    # check_invertible verified): the fold is found by golden section; if the target lies
    # beyond it, the fold itself is the answer (the closest output the model can give),
    # otherwise the root on the near side of the fold is bracketed as usual.
    went = False
    n = 0
    while flo > target and n < 200:
        before, fbefore = hi, fhi
        hi, fhi = lo, flo
        lo = lo - step
        step *= 2.0
        flo, dlo = eval_step(lo, r, a, g1, g2, g3, s, one_sided)
        n += 1
        if flo < fhi:
            went = True
        elif went:
            x = _extremum(lo, before, r, a, g1, g2, g3, s, one_sided, -1.0)
            fx = eval_step(x, r, a, g1, g2, g3, s, one_sided)[0]
            if fx > target:
                return x
            lo, flo = x, fx
            break
        elif n == 1:
            # f rose on the first step down: v0 is on a falling branch. Past a maximum the
            # walk down goes on through it; before a minimum (the model rises above v0) the
            # answer is that minimum, or the root on the rising branch above it
            side, d = _rising_side(hi, r, a, g1, g2, g3, s, one_sided, scale)
            if side > 0.0:
                return _beyond_fold(target, hi, d, r, a, g1, g2, g3, s, one_sided, scale,
                                    -1.0)
            if side == 0.0:
                return hi
    step = 0.01 * scale
    went = False
    n = 0
    while fhi < target and n < 200:
        before, fbefore = lo, flo
        lo, flo = hi, fhi
        hi = hi + step
        step *= 2.0
        fhi, dlo = eval_step(hi, r, a, g1, g2, g3, s, one_sided)
        n += 1
        if fhi > flo:
            went = True
        elif went:
            x = _extremum(before, hi, r, a, g1, g2, g3, s, one_sided, 1.0)
            fx = eval_step(x, r, a, g1, g2, g3, s, one_sided)[0]
            if fx < target:
                return x
            lo, flo, hi, fhi = before, fbefore, x, fx
            break
        elif n == 1:
            # f fell on the first step up: v0 is on a falling branch, past a maximum (the
            # model rises below v0: typically v0 is the maximum itself, the previous
            # sample's answer to a target beyond reach) or before a minimum (the walk up
            # goes on through it)
            side, d = _rising_side(lo, r, a, g1, g2, g3, s, one_sided, scale)
            if side < 0.0:
                return _beyond_fold(target, lo, d, r, a, g1, g2, g3, s, one_sided, scale,
                                    1.0)
            if side == 0.0:
                return lo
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
        if hi - lo <= 4.0 * _EPS * max(1.0, abs(v)):
            break
        vn = v - (f - target) / df if df > 0.0 else 0.5 * (lo + hi)
        if not (lo < vn < hi):
            vn = 0.5 * (lo + hi)
        if vn == v:
            break
        v = vn
    return v


@njit(inline="always", cache=True)
def _piece(v, up, r, a, g1, g2, s, one_sided):
    # coefficients (c1 without g3) of f on the piece next to v in the direction `up`, and
    # the piece's far edge (the nearest breakpoint in that direction)
    c1 = g2
    c0 = 0.0
    edge = np.inf if up else -np.inf
    for i in range(r.shape[0]):
        ri = r[i]
        si = s[i]
        lo_b = si if one_sided else si - ri
        hi_b = si + ri
        if up:
            if v >= hi_b:
                c1 += a[i]
                c0 -= a[i] * ri
            elif v >= lo_b:
                c0 += a[i] * si
                edge = min(edge, hi_b)
            else:
                c1 += a[i]
                if not one_sided:
                    c0 += a[i] * ri
                edge = min(edge, lo_b)
        else:
            if v <= lo_b:
                c1 += a[i]
                if not one_sided:
                    c0 += a[i] * ri
            elif v <= hi_b:
                c0 += a[i] * si
                edge = max(edge, lo_b)
            else:
                c1 += a[i]
                c0 -= a[i] * ri
                edge = max(edge, hi_b)
    return c1, c0, edge


@njit(inline="always", cache=True)
def _pieces(v, r, a, g2, s, one_sided):
    # _piece for both directions in one pass. The modes differ only for operators whose
    # breakpoint is exactly v -- the usual case, since a pushed operator's state sits at the
    # previous solution.
    c1u = g2
    c0u = 0.0
    c1d = g2
    c0d = 0.0
    eu = np.inf
    ed = -np.inf
    for i in range(r.shape[0]):
        ri = r[i]
        si = s[i]
        ai = a[i]
        lo_b = si if one_sided else si - ri
        hi_b = si + ri
        low_c0 = 0.0 if one_sided else ai * ri
        if v > hi_b:
            c1u += ai
            c0u -= ai * ri
            c1d += ai
            c0d -= ai * ri
            ed = max(ed, hi_b)
        elif v == hi_b:
            c1u += ai
            c0u -= ai * ri
            if lo_b == hi_b:
                c1d += ai
                c0d += low_c0
            else:
                c0d += ai * si
                ed = max(ed, lo_b)
        elif v > lo_b:
            c0u += ai * si
            c0d += ai * si
            eu = min(eu, hi_b)
            ed = max(ed, lo_b)
        elif v == lo_b:
            c0u += ai * si
            eu = min(eu, hi_b)
            c1d += ai
            c0d += low_c0
        else:
            c1u += ai
            c0u += low_c0
            c1d += ai
            c0d += low_c0
            eu = min(eu, lo_b)
    return c1u, c0u, eu, c1d, c0d, ed


@njit(inline="always", cache=True)
def _cubic_on(target, x0, xa, xb, g1, c1, c0):
    # root of g1 x^3 + c1 x + c0 = target on [xa, xb] (xa < xb, f(xa) <= target <= f(xb)),
    # Halley steps from x0 kept inside the bracket (bisection when a step leaves it); NaN if
    # it does not converge. After a step dx Halley's error is about K |dx|^3 with
    # K = (f2 / 2 f1)^2 + |g1 / f1| (f1, f2 the first and second derivatives): stop when that
    # is below rounding, which saves the last confirming iteration (typically two steps from
    # the previous sample's solution).
    x = x0
    for _ in range(100):
        f = c0 + x * (c1 + g1 * x * x) - target
        if f == 0.0:
            return x
        if f < 0.0:
            xa = x
        else:
            xb = x
        df = c1 + 3.0 * g1 * x * x
        if df > 0.0:
            d2 = 6.0 * g1 * x
            den = 2.0 * df * df - f * d2
            dx = 2.0 * f * df / den if den > 0.0 else f / df
            xn = x - dx
            h = d2 / (2.0 * df)
            adx = abs(dx)
            if (h * h + abs(g1 / df)) * adx * adx * adx <= 0.25 * _EPS * max(1.0, abs(xn)):
                if xa <= xn <= xb:
                    return xn
        else:
            xn = 0.5 * (xa + xb)
        if not (xa < xn < xb):
            xn = 0.5 * (xa + xb)
        if xb - xa <= 4.0 * _EPS * max(1.0, abs(x)) or xn == x:
            return xn
        x = xn
    return np.nan


@njit(inline="always", cache=True)
def _cubic_open(target, x, up, g1, c1, c0):
    # root of g1 x^3 + c1 x + c0 = target beyond x (upward if `up`), on an unbounded piece:
    # Newton steps until the root is bracketed, then _cubic_on; NaN if the cubic stops rising
    f = c0 + x * (c1 + g1 * x * x) - target
    for _ in range(100):
        df = c1 + 3.0 * g1 * x * x
        if df <= 0.0:
            return np.nan
        xn = x - f / df
        fn = c0 + xn * (c1 + g1 * xn * xn) - target
        if (fn >= 0.0) if up else (fn <= 0.0):
            if up:
                return _cubic_on(target, xn, x, xn, g1, c1, c0)
            return _cubic_on(target, xn, xn, x, g1, c1, c0)
        if abs(fn) >= abs(f):
            return np.nan
        x = xn
        f = fn
    return np.nan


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
    m = r.shape[0]
    v = v0 if np.isfinite(v0) else 0.0
    tgt = target - g3
    # one pass: coefficients of the pieces on both sides of v
    c1u, c0u, eu, c1d, c0d, ed = _pieces(v, r, a, g2, s, one_sided)
    f0 = c0u + v * (c1u + g1 * v * v)
    x = np.nan
    if f0 == tgt:
        x = v
    else:
        up = f0 < tgt
        if up:
            c1, c0, e = c1u, c0u, eu
        else:
            c1, c0, e = c1d, c0d, ed
        for _ in range(2 * m + 2):
            if np.isfinite(e):
                fe = c0 + e * (c1 + g1 * e * e)
                if (fe >= tgt) if up else (fe <= tgt):
                    if g1 == 0.0:
                        if c1 > 0.0:
                            x = min(max((tgt - c0) / c1, min(v, e)), max(v, e))
                    elif up:
                        x = _cubic_on(tgt, v, v, e, g1, c1, c0)
                    else:
                        x = _cubic_on(tgt, v, e, v, g1, c1, c0)
                    break
                v = e
                c1, c0, e = _piece(v, up, r, a, g1, g2, s, one_sided)
            else:
                # last piece, unbounded
                if g1 == 0.0:
                    if c1 > 0.0:
                        x = (tgt - c0) / c1
                    break
                x = _cubic_open(tgt, v, up, g1, c1, c0)
                break
    if not np.isfinite(x):
        x = solve_bracketed(target, v0, r, a, g1, g2, g3, s, one_sided, scale)
    for i in range(m):
        s[i] = _op(x, r[i], s[i], one_sided)
    return x


#: :func:`solve_step` compiled to be inlined into a compiled loop (measured on the DEA twin +
#: DIHC + PI loop: 1.3e7 samples/s calling it, 1.5e7 inlined; the price is a few seconds more
#: compilation, once, since the loops are cached). A plant's per-sample solve is
#: :func:`solve_step_near`.
solve_step_inline = njit(inline="always", cache=True)(solve_step.py_func)


@njit(inline="always", cache=True)
def _series(p1, b, g1):
    # the inverse series of p1 d + b d^2 + g1 d^3 = delta (module docstring): 1/p1, a_2..a_9
    # and w of the truncation bound
    inv = 1.0 / p1
    be = b * inv
    ga = g1 * inv
    b2 = be * be
    g2 = ga * ga
    a2 = -be
    a3 = 2.0 * b2 - ga
    a4 = be * (-5.0 * b2 + 5.0 * ga)
    a5 = b2 * (14.0 * b2 - 21.0 * ga) + 3.0 * g2
    a6 = be * (b2 * (-42.0 * b2 + 84.0 * ga) - 28.0 * g2)
    a7 = b2 * (b2 * (132.0 * b2 - 330.0 * ga) + 180.0 * g2) - 12.0 * g2 * ga
    a8 = be * (b2 * (b2 * (-429.0 * b2 + 1287.0 * ga) - 990.0 * g2) + 165.0 * g2 * ga)
    a9 = (b2 * (b2 * (b2 * (1430.0 * b2 - 5005.0 * ga) + 5005.0 * g2) - 1430.0 * g2 * ga)
          + 55.0 * g2 * g2)
    w = max(1.0, 2.0 * (abs(be) + abs(ga)))
    return inv, a2, a3, a4, a5, a6, a7, a8, a9, w


@njit(inline="always", cache=True)
def _series_root(delta, c, v):
    # v + d for f(v + d) - f(v) = delta on one piece, by the series c = _series(...), and
    # whether its truncation is below eps / 4 * max(1, |x|) (module docstring)
    inv, a2, a3, a4, a5, a6, a7, a8, a9, w = c
    t = delta * inv
    t2 = t * t
    t4 = t2 * t2
    lo = (1.0 + a2 * t) + t2 * (a3 + a4 * t)
    hi = (a5 + a6 * t) + t2 * (a7 + a8 * t)
    x = v + t * (lo + t4 * (hi + t4 * a9))
    q = 2.0 * abs(t) * w
    q2 = q * q
    q4 = q2 * q2
    return x, q <= 0.5 and q4 * q4 * q2 <= 1.25 * _EPS * max(1.0, abs(x)) * w


@njit(inline="always", cache=True)
def solve_step_near(target, v0, r, a, g1, g2, g3, s, one_sided, scale):
    """:func:`solve_step` continued from the previous sample: the per-sample solve of a plant.

    Same arguments, result and state update as :func:`solve_step` (``v0`` the previous
    solution, ``s`` the states it left). On the piece next to ``v0`` in the target's
    direction the root is the inverse series of that piece's cubic (module docstring,
    "Continuation from the previous sample"), whose coefficients do not depend on the target;
    when its truncation bound or the piece's breakpoint does not allow it, :func:`solve_step`
    (called, not inlined: it is rare).
    """
    v = v0
    c1u, c0u, eu, c1d, c0d, ed = _pieces(v, r, a, g2, s, one_sided)
    # f(v) on either piece (equal up to rounding) and both series, before the target is used
    fu = g3 + c0u + v * (c1u + g1 * v * v)
    fd = g3 + c0d + v * (c1d + g1 * v * v)
    p1u = c1u + 3.0 * g1 * v * v
    p1d = c1d + 3.0 * g1 * v * v
    cu = _series(p1u, 3.0 * g1 * v, g1)
    cd = _series(p1d, 3.0 * g1 * v, g1)
    up = fu < target
    if up:
        x, ok = _series_root(target - fu, cu, v)
        ok = ok and p1u > 0.0 and x <= eu
    else:
        x, ok = _series_root(target - fd, cd, v)
        ok = ok and p1d > 0.0 and x >= ed
    if not ok:
        return solve_step(target, v0, r, a, g1, g2, g3, s, one_sided, scale)
    for i in range(r.shape[0]):
        s[i] = _op(x, r[i], s[i], one_sided)
    return x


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
