"""Per-sample inverses of the CRPI model's parts (piezo eqs. 14–21), compiled to be inlined.

Three steps with explicit state (flat float arrays, offsets documented per function), the
building blocks of the piezo compensator (:mod:`hystctl.controllers.crpi_ff`):

:func:`rdpi_forward_step`
    one sample of the rate-dependent PI model (eq. 6; a classical PI model is the case
    ``k = 0``), advancing its operator states: what the compensator's model predicts.
:func:`rdpi_inverse_step`
    the analytic inverse of eqs. 19–21 at one sample, with the rate taken from the zero-rate
    PI inverse of the target (eqs. 16–18 at the weights ``a``), as
    :func:`hystctl.inverse.analytic.rdpi_analytic` (tested equal to 1e-9). The rate of the
    inverse's own previous output is *not* used: it closes a loop that diverges (see that
    module). Eq. 14 for ``H1``; eq. 15 for ``H2`` (on the negated model: a load lowers the
    displacement, so ``-H2`` is the increasing map that eqs. 16–18 invert).

    How it is computed: the inverse PI of eqs. 19–21, its states made consistent with the
    forward operators at this sample's weights, *is* the exact inverse of the forward PI at
    those weights from those states (eqs. 16–18 invert a PI model exactly). So the compiled
    step walks the forward PI's linear pieces from the last input instead of building the m
    inverse thresholds and weights: operator ``i`` starts to move once the input passes
    ``s_i + r_i`` (upwards) or ``s_i - r_i`` (downwards), and these points come in index order
    (the plays of one input from the zero state are 1-Lipschitz in the threshold), so the
    slope after ``i`` operators is eq. 19's cumulative sum ``W_i``; the root is reached after
    the engaged operators, with one division instead of m. The same voltage as eqs. 19–21
    to 3e-13 V (the plain-Python twin evaluates them as printed; tested), 25 % less time per
    call, and compact enough to inline twice (``H1``, ``H2``) without a long compilation (the
    generic :func:`hystctl.inverse.kernels.solve_step_inline` does the same job, but inlined
    twice it tripled the loop's compile time, 8 -> 24 s of CPU, and ran no faster).
:func:`rdpi_inverse_step_pre`
    the same step with the model's constants precomputed by the caller (``1 / dt``, the
    cumulative sums of ``a`` and ``k``, the target less the bias) and the sums over the last
    sample's states taken before the rate: what the piezo compensator's compiled step runs
    (same voltage to rounding, tested against the plain transcription), and what its
    generated C computes, in the same order (``hystctl/codegen/templates/crpi.c.j2``).
:func:`pi_inverse_step_pre`
    the same for a rate-free part (every slope 0, the piezo load model): the rate estimate
    changes nothing there for any finite rate, so it is not computed (bit for bit the same
    voltage, tested). :func:`rate_bounds` gives both steps' no-inverse test as two bounds on
    the rate, computed once.
:func:`crpi_solve_u`
    beyond the paper: the exact voltage ``u`` with ``H1[u](k) + lambda(u, F(k)) = target``
    for a known (commanded or measured) load, the coupling included, at the analytic inverse's
    rate estimate (see the function for why not the implicit rate).

Each step has a plain-Python twin (``*_py``: the same equations written for reading, on the
same state layout), the reference the compiled steps are tested against to 1e-12 and what
:meth:`hystctl.controllers.crpi_ff.CRPICompensator.step` runs. The exact solve's twin finds the
root by bisection to the last bit instead of Newton steps: the same root of a monotone
equation, reached another way.

Forward state of an RDPI part (``m`` operators), at offset ``o`` of the array ``st``::

    st[o : o+m]    operator states p_i        st[o+m]  previous input   st[o+m+1]  previous rate

The analytic inverse adds, at ``o + m + 2``: the zero-rate inverse's states ``q0`` (m) and
its previous output and rate (2): its part of the array has ``2 m + 4`` values
(:func:`inverse_size`). The inverse operators' states are not kept: every sample they are
made consistent with the forward states at that sample's weights (eqs. 19–21 need that, the
weights change with the rate).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hystctl.models.network import network_eval_du, network_eval_py
from hystctl.models.rdpi import rate_step
from hystctl.operators import play_step

__all__ = ["inverse_size", "rdpi_forward_step", "zero_rate_rate", "rdpi_inverse_step",
           "rdpi_inverse_step_pre", "pi_inverse_step_pre", "rate_bounds", "crpi_solve_u",
           "rdpi_forward_step_py", "rdpi_inverse_step_py", "crpi_solve_u_py"]


def rate_bounds(ca, ck) -> tuple[float, float]:
    """``(lo, hi)``: the rates ``dh`` with no inverse are exactly ``dh <= lo`` or ``dh >= hi``.

    ``ca``, ``ck``: the cumulative sums of ``a`` and ``k``. Some cumulative dynamic weight is
    ``W_i = ca_i + ck_i dh <= 0`` (eq. 19; no inverse at this rate) exactly where the loop over
    the operators in double finds one: each test, rounding included, is monotone in ``dh``
    (non-decreasing for ``ck_i > 0``, non-increasing for ``ck_i < 0``), so it holds on
    ``dh <= t_i`` or on ``dh >= t_i``, ``t_i`` the last double where it does; ``lo`` is the
    largest ``t_i`` of the first kind, ``hi`` the smallest of the second, NaN where there is
    none (every comparison with NaN is false, as the loop's at a NaN rate). ``ca_i > 0``
    (:func:`hystctl.inverse.check.check_pi_weights`), so ``ck_i = 0`` never fails.
    """
    lo = hi = math.nan
    for c0, c1 in zip(np.asarray(ca, dtype=np.float64), np.asarray(ck, dtype=np.float64),
                      strict=True):
        if c1 == 0.0:
            continue
        up = c1 < 0.0  # the test holds above t

        def fails(dh, c0=c0, c1=c1):
            return bool(c0 + c1 * np.float64(dh) <= 0.0)

        t = np.float64(-c0 / c1)  # within a few ulps of the boundary; stepped onto it
        inward = np.inf if up else -np.inf  # the direction the test holds in
        while not fails(t) and not math.isinf(t):
            t = np.nextafter(t, inward)
        while not math.isinf(t) and fails(np.nextafter(t, -inward)):
            t = np.nextafter(t, -inward)
        t = float(t)
        if up:
            hi = t if math.isnan(hi) else min(hi, t)
        else:
            lo = t if math.isnan(lo) else max(lo, t)
    return lo, hi


def inverse_size(m: int) -> int:
    """Length of an RDPI part's state with the analytic inverse's extras (module docstring)."""
    return 2 * m + 4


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
def zero_rate_rate(x, st, o, m, dt, alpha, r0, w0):
    """The rate estimate both inverses use [1/s of the input]: the rate of the zero-rate PI
    inverse of the target ``x`` (eqs. 16-18 at the weights ``a``: thresholds ``r0``, weights
    ``w0``), which needs none of the inverse's own outputs; advances its part of the state."""
    oq0 = o + m + 2
    us = 0.0
    for i in range(m):
        q0 = play_step(x, r0[i], st[oq0 + i])
        st[oq0 + i] = q0
        us += w0[i] * q0
    dh = rate_step(us, st[oq0 + m], st[oq0 + m + 1], dt, alpha)
    st[oq0 + m] = us
    st[oq0 + m + 1] = dh
    return dh


@njit(inline="always", cache=True)
def rdpi_inverse_step(z, st, o, r, k, a, bias, dt, alpha, r0, w0):
    """Eqs. 19–21 at one sample: the input for target ``z``; advances the part's state.

    ``r0``, ``w0``: the zero-rate inverse's thresholds and weights (eqs. 16–18 at ``a``).
    Returns NaN (state untouched beyond the rate estimator) where a cumulative dynamic weight
    sum is <= 0 (no inverse at that rate). Computed as the forward PI's piece walk (module
    docstring): one division.
    """
    m = r.shape[0]
    x = z - bias
    dh = zero_rate_rate(x, st, o, m, dt, alpha, r0, w0)
    # the dynamic weights w_i = k_i dh + a_i (eq. 6): every cumulative sum must be > 0 (the
    # inverse of eqs. 19-21 exists); f0 = the forward PI at the last input
    cw = 0.0
    f0 = 0.0
    for i in range(m):
        w = k[i] * dh + a[i]
        cw += w
        if cw <= 0.0:
            return np.nan
        f0 += w * st[o + i]
    v = st[o + m]  # the last input: every operator's state is consistent with it
    if v != v:
        v = 0.0  # before the first sample: at rest
    d = 1.0 if x >= f0 else -1.0
    gap = d * (x - f0)
    slope = 0.0
    for i in range(m):
        # operator i moves once the input passes s_i + d r_i: in index order (plays of one
        # input are 1-Lipschitz in r), so the slope grows by the cumulative sums W_i
        e = st[o + i] + d * r[i]
        run = d * (e - v)
        if slope > 0.0 and slope * run >= gap:
            break
        gap -= slope * run
        v = e
        slope += k[i] * dh + a[i]
    u = v + d * gap / slope
    for i in range(m):
        st[o + i] = play_step(u, r[i], st[o + i])
    rd = rate_step(u, st[o + m], st[o + m + 1], dt, alpha)
    st[o + m] = u
    st[o + m + 1] = rd
    return u


@njit(inline="always", cache=True)
def _rate_inv(u, u_prev, d_prev, inv_dt, alpha):
    # rate_step with the sample time's reciprocal (1 / dt) precomputed: a multiply where
    # rate_step divides (the same rate to one rounding)
    if u_prev != u_prev:
        return 0.0
    return d_prev + alpha * ((u - u_prev) * inv_dt - d_prev)


@njit(inline="always", cache=True)
def rdpi_inverse_step_pre(x, st, o, r, k, a, inv_dt, alpha, r0, w0, ca, ck, dh_lo, dh_hi):
    """:func:`rdpi_inverse_step` with per-model constants precomputed (a controller's params).

    ``x``: the target minus the model's bias (the caller subtracts the bias from the parts of
    the target it knows first); ``inv_dt = 1 / dt``; ``ca``, ``ck``: the cumulative sums of
    ``a`` and ``k``, so the cumulative dynamic weight ``W_i = ca_i + ck_i dh`` (eq. 19) and
    the forward PI at the last input ``sum_i a_i p_i + dh sum_i k_i p_i`` need no running sum
    after the rate ``dh`` is known: the sums over the states start before it (they need only
    the last sample's states), which shortens the sample-to-sample chain. The same voltage to
    rounding. ``dh_lo``, ``dh_hi``: :func:`rate_bounds` of ``ca``, ``ck``: the rates with no
    inverse, two comparisons for the loop over the operators' ``W_i <= 0`` (the same verdict).
    """
    m = r.shape[0]
    fa = 0.0
    fk = 0.0
    oq0 = o + m + 2
    us = 0.0
    for i in range(m):
        s = st[o + i]
        fa += a[i] * s
        fk += k[i] * s
        q0 = play_step(x, r0[i], st[oq0 + i])
        st[oq0 + i] = q0
        us += w0[i] * q0
    dh = _rate_inv(us, st[oq0 + m], st[oq0 + m + 1], inv_dt, alpha)
    st[oq0 + m] = us
    st[oq0 + m + 1] = dh
    if dh <= dh_lo or dh >= dh_hi:
        return np.nan  # some W_i <= 0: no inverse at this rate (eqs. 19-21; rate_bounds)
    f0 = fa + dh * fk
    # the walk of rdpi_inverse_step, one loop per direction d = +-1: the same operations (a
    # product by d = +-1 is a sign change, exact), without the products by d per operator;
    # its first step taken before the loop: from slope 0 it cannot stop there, and its
    # gap -= 0 * run leaves the gap as it is (run is finite), so the last input is not needed,
    # and after it the slope is some W_i > 0 (or NaN), so the loop's stop needs no test of it
    if x >= f0:
        gap = x - f0
        v = st[o] + r[0]  # operator 0 (r = 0) always moves (module docstring)
        slope = ca[0] + ck[0] * dh
        for i in range(1, m):
            e = st[o + i] + r[i]
            run = e - v
            if slope * run >= gap:
                break
            gap -= slope * run
            v = e
            slope = ca[i] + ck[i] * dh
        u = v + gap / slope
    else:
        gap = -(x - f0)
        v = st[o] - r[0]  # operator 0 (r = 0) always moves (module docstring)
        slope = ca[0] + ck[0] * dh
        for i in range(1, m):
            e = st[o + i] - r[i]
            run = -(e - v)
            if slope * run >= gap:
                break
            gap -= slope * run
            v = e
            slope = ca[i] + ck[i] * dh
        u = v + -gap / slope
    for i in range(m):
        st[o + i] = play_step(u, r[i], st[o + i])
    rd = _rate_inv(u, st[o + m], st[o + m + 1], inv_dt, alpha)
    st[o + m] = u
    st[o + m + 1] = rd
    return u


@njit(inline="always", cache=True)
def pi_inverse_step_pre(x, st, o, r, a, inv_dt, alpha, ca):
    """:func:`rdpi_inverse_step_pre` of a rate-independent part (every slope ``k_i = 0``).

    The same voltage for every finite rate estimate: with ``k = 0`` the sum ``fk`` is ``+0``,
    ``f0 = fa + dh * 0 = fa`` and ``W_i = ca_i + 0 * dh = ca_i`` exactly (``fa`` is never
    ``-0``, ``ca_i > 0``), and no ``W_i`` fails, so the rate is not needed: the zero-rate
    inverse that estimates it (its states at ``o + m + 2`` are left as they are) and the
    products by it are skipped. (An infinite rate, which needs a target near 1e308, would
    give NaN there: 0 * inf.)
    """
    m = r.shape[0]
    fa = 0.0
    for i in range(m):
        fa += a[i] * st[o + i]
    f0 = fa
    # the walk of rdpi_inverse_step_pre, its first step before the loop (see there)
    if x >= f0:
        gap = x - f0
        v = st[o] + r[0]  # operator 0 (r = 0) always moves (module docstring)
        slope = ca[0]
        for i in range(1, m):
            e = st[o + i] + r[i]
            run = e - v
            if slope * run >= gap:
                break
            gap -= slope * run
            v = e
            slope = ca[i]
        u = v + gap / slope
    else:
        gap = -(x - f0)
        v = st[o] - r[0]  # operator 0 (r = 0) always moves (module docstring)
        slope = ca[0]
        for i in range(1, m):
            e = st[o + i] - r[i]
            run = -(e - v)
            if slope * run >= gap:
                break
            gap -= slope * run
            v = e
            slope = ca[i]
        u = v + -gap / slope
    for i in range(m):
        st[o + i] = play_step(u, r[i], st[o + i])
    rd = _rate_inv(u, st[o + m], st[o + m + 1], inv_dt, alpha)
    st[o + m] = u
    st[o + m + 1] = rd
    return u


@njit(inline="always", cache=True)
def crpi_solve_u(target, f, guess, st, o, r, k, a, bias, dt, alpha, r0, w0, na, nb, nc, nw, nd,
                 nkp, nkb, use_net, u_lo, u_hi):
    """``u`` in ``[u_lo, u_hi]`` with ``H1[u] + lambda(u, f) = target`` exactly (docstring).

    The rate in ``H1``'s weights is the one the analytic inverse uses (the rate of the zero-rate
    PI inverse of the target, :func:`rdpi_inverse_step`), so the weights are fixed within the
    sample; the equation in ``u`` is then the exact sum of the operators at their true states
    and the network, solved by Newton steps inside an expanding bracket around ``guess``
    (bisection whenever a step leaves it). The fully implicit solve, with the rate of ``u``
    itself, is a loop that diverges (loop gain about 3 on the Table 2 weights); it is not used.
    Advances the state as :func:`rdpi_inverse_step`. Where the target lies beyond the limits
    the limit is returned.
    """
    m = r.shape[0]
    x = target - bias
    dh = zero_rate_rate(x, st, o, m, dt, alpha, r0, w0)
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
            lam, dl = network_eval_du(u, f, na, nb, nc, nw, nd, nkp, nkb)
            g += lam
            dg += dl
        if g == 0.0:
            break
        if g < 0.0:
            lo = max(lo, u)
        else:
            hi = min(hi, u)
        if hi - lo <= 4.5e-16 * (1.0 + abs(u)):
            break  # the bracket is down to rounding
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


# -- the plain-Python twins (module docstring) ---------------------------------------------------
def _play(x: float, r: float, s: float) -> float:
    # piezo eq. 4: the play operator's output for input x, threshold r, previous output s
    return max(x - r, min(x + r, s))


def _rate(u: float, u_prev: float, d_prev: float, dt: float, alpha: float) -> float:
    # backward difference through the first-order filter of hystctl.models.rdpi.rate_step;
    # 0 before the first sample
    if math.isnan(u_prev):
        return 0.0
    return d_prev + alpha * ((u - u_prev) / dt - d_prev)


def rdpi_forward_step_py(u, st, o, r, k, a, bias, dt, alpha) -> float:
    """:func:`rdpi_forward_step` in plain Python (eq. 6)."""
    m = len(r)
    d = _rate(u, st[o + m], st[o + m + 1], dt, alpha)
    z = bias
    for i in range(m):
        st[o + i] = _play(u, r[i], st[o + i])
        z += (k[i] * d + a[i]) * st[o + i]
    st[o + m] = u
    st[o + m + 1] = d
    return z


def _zero_rate_rate(x, st, o, m, dt, alpha, r0, w0) -> float:
    # the rate estimate of both inverses: the rate of the zero-rate PI inverse of the target
    # (eqs. 16-18 at the weights a), which needs none of the inverse's own outputs
    oq0 = o + m + 2
    us = 0.0
    for i in range(m):
        st[oq0 + i] = _play(x, r0[i], st[oq0 + i])
        us += w0[i] * st[oq0 + i]
    dh = _rate(us, st[oq0 + m], st[oq0 + m + 1], dt, alpha)
    st[oq0 + m] = us
    st[oq0 + m + 1] = dh
    return dh


def _applied(u, st, o, r, dt, alpha) -> None:
    m = len(r)
    for i in range(m):
        st[o + i] = _play(u, r[i], st[o + i])
    d = _rate(u, st[o + m], st[o + m + 1], dt, alpha)
    st[o + m] = u
    st[o + m + 1] = d


def rdpi_inverse_step_py(z, st, o, r, k, a, bias, dt, alpha, r0, w0) -> float:
    """:func:`rdpi_inverse_step` in plain Python: eqs. 19-21 as printed; NaN without inverse."""
    m = len(r)
    x = z - bias
    dh = _zero_rate_rate(x, st, o, m, dt, alpha, r0, w0)
    w = [k[i] * dh + a[i] for i in range(m)]  # the dynamic weights at this rate (eq. 6)
    cw = []
    total = 0.0
    for i in range(m):
        total += w[i]
        cw.append(total)
        if total <= 0.0:
            return float("nan")
    # the inverse operators' states consistent with the forward ones at these weights
    p = [st[o + i] for i in range(m)]
    q = [cw[i] * p[i] + sum(w[j] * p[j] for j in range(i + 1, m)) for i in range(m)]
    u = 0.0
    for i in range(m):
        if i == 0:
            ri, wi = 0.0, 1.0 / w[0]  # eq. 20
        else:
            ri = cw[i] * r[i] - sum(w[j] * r[j] for j in range(i + 1))  # eq. 19
            wi = -w[i] / (cw[i] * cw[i - 1])  # eq. 21
        u += wi * _play(x, ri, q[i])
    _applied(u, st, o, r, dt, alpha)
    return u


def crpi_solve_u_py(target, f, guess, st, o, r, k, a, bias, dt, alpha, r0, w0, net, use_net,
                    u_lo, u_hi) -> float:
    """:func:`crpi_solve_u` in plain Python: the root by bisection on ``[u_lo, u_hi]``.

    ``net``: the network's coefficients (:meth:`CouplingNetwork.loop_coefficients`); ``guess`` is
    not needed by bisection (kept for the same signature).
    """
    m = len(r)
    dh = _zero_rate_rate(target - bias, st, o, m, dt, alpha, r0, w0)

    def g(u):
        # H1 at u from the present operator states, at this sample's weights, plus lambda
        z = bias + sum((k[i] * dh + a[i]) * _play(u, r[i], st[o + i]) for i in range(m))
        if use_net:
            z += network_eval_py(u, f, *net)
        return z - target

    lo, hi = float(u_lo), float(u_hi)
    if g(lo) >= 0.0:
        u = lo
    elif g(hi) <= 0.0:
        u = hi
    else:
        while True:
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if g(mid) < 0.0:
                lo = mid
            else:
                hi = mid
        u = lo if abs(g(lo)) <= abs(g(hi)) else hi
    _applied(u, st, o, r, dt, alpha)
    return u
