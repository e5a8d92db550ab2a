"""The exact numerical inverse of the Bouc–Wen model, and when it exists.

Per sample the model (:mod:`hystctl.models.bouc_wen`, eq. B2, with its RK4 substeps) maps the
input ``u`` to ``f(u) = kx u + kw W(w_prev, u - u_prev) + b``, a continuous function of ``u``
(smooth away from ``u = u_prev``). :func:`solve_step` brackets the root from the previous input
(steps doubling from the estimate with the slope ``kx + kw rho B(w_prev)``) and closes it with
Newton steps kept inside the bracket (bisection when a step leaves it) on the forward map's own
arithmetic, until the bracket is a few ulps wide. The state then advances with the forward
step, so ``forward(inverse(z)) = z`` to rounding for any history, and when the model is
increasing (:func:`check_bouc_wen`) the input is recovered, ``inverse(forward(u)) = u``.
"""

from __future__ import annotations

from numba import njit

from hystctl.errors import NotInvertibleError
from hystctl.models.bouc_wen import BoucWenModel, bw_advance, bw_bracket, bw_step

__all__ = ["check_bouc_wen", "solve_step", "solve_sequence"]

_EPS = 2.220446049250313e-16


def check_bouc_wen(model: BoucWenModel) -> None:
    """Raise :class:`NotInvertibleError` unless ``dy/du > 0`` for every history.

    ``dy/du = kx + kw rho B`` with ``B`` in ``[0, max(1, 2 sigma)]`` (module docstring of
    :mod:`hystctl.models.bouc_wen`); the message names the bound that fails.
    """
    kx, kw, rho, sigma = model.kx, model.kw, model.rho, model.sigma
    bmax = max(1.0, 2.0 * sigma)
    if not kx > 0.0:
        raise NotInvertibleError(
            f"bouc_wen: not invertible: kx = {kx:.6g} <= 0, so once the hysteretic state "
            "saturates (|w| -> 1, moving with the input) the output stops rising (or falls) "
            "with the input; the model needs kx > 0"
        )
    worst = kx + kw * rho * bmax
    if not worst > 0.0:
        raise NotInvertibleError(
            f"bouc_wen: not invertible: right after a reversal the slope dy/du = kx + kw rho "
            f"max(1, 2 sigma) = {kx:.6g} + ({kw:.6g})({rho:.6g})({bmax:.6g}) = {worst:.6g} "
            "<= 0, so the output moves against the input there and no inverse exists"
        )


@njit(cache=True)
def _f(u, u_prev, w_prev, kx, kw, rho, sigma, n, b, substeps):
    return kx * u + kw * bw_advance(w_prev, u - u_prev, rho, sigma, n, substeps) + b


@njit(inline="always", cache=True)
def solve_step(target, st, kx, kw, rho, sigma, n, b, substeps, scale):
    """Input ``u`` whose output is ``target``; advances ``st = [u_prev, w]`` in place.

    Parameters
    ----------
    target : float
        Desired output.
    st : ndarray, shape (2,)
        State before the sample (overwritten with the state after it).
    kx, kw, rho, sigma, n, b : float
        The model's parameters (eq. B2).
    substeps : int
        RK4 steps per sample.
    scale : float
        Typical input range (> 0), for the first bracket step.

    Returns
    -------
    u : float
        NaN when no bracket was found (the model does not reach the target).
    """
    u0 = st[0]
    w0 = st[1]
    f0 = kx * u0 + kw * w0 + b
    if f0 == target:
        bw_step(u0, st, kx, kw, rho, sigma, n, b, substeps)
        return u0
    up = f0 < target
    s = 1.0 if up else -1.0
    slope = kx + kw * rho * bw_bracket(w0, s, sigma, n)
    step = abs((target - f0) / slope) if slope > 0.0 else 1e-3 * scale
    step = step * 1.01 + 1e-12 * scale
    lo = u0
    hi = u0
    found = False
    for _ in range(200):
        if up:
            lo = hi
            hi = hi + step
            if _f(hi, u0, w0, kx, kw, rho, sigma, n, b, substeps) >= target:
                found = True
                break
        else:
            hi = lo
            lo = lo - step
            if _f(lo, u0, w0, kx, kw, rho, sigma, n, b, substeps) <= target:
                found = True
                break
        step *= 2.0
    if not found:
        return float("nan")
    x = hi if up else lo
    for _ in range(200):
        fx = _f(x, u0, w0, kx, kw, rho, sigma, n, b, substeps)
        if fx == target:
            break
        if fx < target:
            lo = x
        else:
            hi = x
        if hi - lo <= 4.0 * _EPS * max(1.0, abs(x)):
            break
        w_end = bw_advance(w0, x - u0, rho, sigma, n, substeps)
        d = kx + kw * rho * bw_bracket(w_end, 1.0 if x > u0 else -1.0, sigma, n)
        xn = x - (fx - target) / d if d > 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if xn == x:
            break
        x = xn
    bw_step(x, st, kx, kw, rho, sigma, n, b, substeps)
    return x


@njit(cache=True)
def solve_sequence(z, st, kx, kw, rho, sigma, n, b, substeps, scale):
    """:func:`solve_step` over a target sequence (``st`` is copied).

    Returns
    -------
    u : ndarray, shape (n,)
    st : ndarray, shape (2,)
    bad : int
        First sample without a solution (-1: none).
    """
    out = z.copy()
    st = st.copy()
    for k in range(z.shape[0]):
        x = solve_step(z[k], st, kx, kw, rho, sigma, n, b, substeps, scale)
        if x != x:
            return out, st, k
        out[k] = x
    return out, st, -1
