"""The exact numerical inverse of the generalized PI model, and when it exists.

For fixed play states the model (:mod:`hystctl.models.gpi`, eq. G1) is a continuous,
piecewise-polynomial function of the input, with breakpoints at ``s_i +- r_i``.
:func:`solve_step` brackets the root from the previous solution (steps doubling from the
Newton estimate) and closes the bracket with Newton steps kept inside it (bisection when a step
leaves it) on the forward model's own arithmetic (:func:`hystctl.models.gpi.gpi_eval`), until
the bracket is a few ulps wide: a root of the true ``f`` to rounding. The states then advance
with the forward step, so ``forward(inverse(z)) = z`` to rounding for any history.

The solve needs ``f`` increasing; :func:`check_gpi` is the test (the worst-case slope of
:meth:`~hystctl.models.gpi.GPIModel.min_slope` on the input range). A target beyond a fold
outside that range returns the input closest to it that the bracket reached, and
:func:`solve_sequence` reports the sample where no bracket was found.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.gpi import GPIModel, gpi_eval, gpi_step

__all__ = ["check_gpi", "solve_step", "solve_sequence", "gpi_range"]

_EPS = 2.220446049250313e-16


def gpi_range(model: GPIModel, input_range=None) -> tuple[float, float]:
    """The interval invertibility is checked on: ``input_range``, else the model's own.

    Raises
    ------
    InputError
        A nonlinear input term (degree >= 2) and no range to check it on.
    """
    if input_range is not None:
        lo, hi = (float(x) for x in input_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"input_range: expected (lo, hi) with lo < hi, got {input_range!r}")
        return lo, hi
    if model.input_range is not None:
        return model.input_range
    if model.degree == 1:
        return (-1.0, 1.0)  # the slope does not depend on u
    raise InputError(
        "gpi: the model has no input_range and its input term is nonlinear (degree "
        f"{model.degree}), so its slope depends on the input: give the input range to check "
        "invertibility on (--input-range LO,HI), or add input_range: [lo, hi] to the model file"
    )


def check_gpi(model: GPIModel, input_range=None) -> None:
    """Raise :class:`NotInvertibleError` unless the model increases on the range, any history.

    The message names the operator whose cumulative weight sum is the smallest and the input
    where the polynomial's slope is the smallest.
    """
    lo, hi = gpi_range(model, input_range)
    cw = np.cumsum(model.weights)
    i = int(np.argmin(cw))
    w_min = float(cw[i])
    first_free = model.thresholds[0] > 0.0
    if first_free and w_min > 0.0:
        w_min, i = 0.0, -1
    p_min, u_at = model.poly_slope_min(lo, hi)
    slope = p_min + w_min
    if slope > 0.0:
        return
    ops = ("no operator moving (the first threshold is positive, so right after a reversal "
           "every play holds)" if i < 0 else
           f"operators 1..{i + 1} moving (cumulative weight sum w_1 + ... + w_{i + 1} = "
           f"{cw[i]:.6g}, r_{i + 1} = {model.thresholds[i]:g})")
    raise NotInvertibleError(
        f"gpi: not invertible on the input range [{lo:g}, {hi:g}]: the worst-case slope dy/du "
        f"is {slope:.6g} <= 0 -- the input term's slope P'(u) = {p_min:.6g} at u = {u_at:.6g} "
        f"with {ops}; the model folds back there for some history, so no inverse exists "
        "(identify with constraint='invertible', or check a narrower range)"
    )


@njit(inline="always", cache=True)
def solve_step(target, v0, r, w, c, b, s, scale):
    """Input ``v`` whose output is ``target``; advances the play states ``s`` in place.

    Parameters
    ----------
    target : float
        Desired output.
    v0 : float
        Starting guess (the previous solution; NaN: 0).
    r, w : ndarray, shape (m,)
        Thresholds and weights.
    c : ndarray, shape (d,)
        Polynomial coefficients ``c_1 .. c_d``.
    b : float
        Output offset.
    s : ndarray, shape (m,)
        Play states before the sample; overwritten with the states after it.
    scale : float
        Typical input range (> 0): the first bracket step is ``1e-3 scale`` at most.

    Returns
    -------
    v : float
        NaN when no bracket was found (the target is beyond a fold of the model).
    """
    v = v0 if v0 == v0 else 0.0
    f, df = gpi_eval(v, r, w, c, b, s)
    if f == target:
        gpi_step(v, r, w, c, b, s)
        return v
    up = f < target
    lo = v
    hi = v
    flo = f
    fhi = f
    step = (target - f) / df if df > 0.0 else 1e-3 * scale
    step = abs(step) * 1.01 + 1e-12 * scale
    found = False
    for _ in range(200):
        if up:
            lo, flo = hi, fhi
            hi = hi + step
            fhi = gpi_eval(hi, r, w, c, b, s)[0]
            if fhi >= target:
                found = True
                break
        else:
            hi, fhi = lo, flo
            lo = lo - step
            flo = gpi_eval(lo, r, w, c, b, s)[0]
            if flo <= target:
                found = True
                break
        step *= 2.0
    if not found:
        return np.nan
    x = hi if up else lo
    # Newton inside the bracket, bisection when a step leaves it
    for _ in range(200):
        fx, dfx = gpi_eval(x, r, w, c, b, s)
        if fx == target:
            break
        if fx < target:
            lo = x
        else:
            hi = x
        if hi - lo <= 4.0 * _EPS * max(1.0, abs(x)):
            break
        xn = x - (fx - target) / dfx if dfx > 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if xn == x:
            break
        x = xn
    gpi_step(x, r, w, c, b, s)
    return x


@njit(cache=True)
def solve_sequence(z, r, w, c, b, s, scale, v0):
    """:func:`solve_step` over a target sequence (``s`` is copied).

    Returns
    -------
    v : ndarray, shape (n,)
    s : ndarray, shape (m,)
    bad : int
        First sample without a solution (-1: none).
    """
    out = np.empty(z.shape[0])
    s = s.copy()
    v = v0
    for k in range(z.shape[0]):
        x = solve_step(z[k], v, r, w, c, b, s, scale)
        if x != x:
            return out, s, k
        out[k] = x
        v = x
    return out, s, -1
