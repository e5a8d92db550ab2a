"""Length and width of a hysteresis loop (piezo paper Fig. 4: "the length", "the maximum width").

For a record in which the input rises to its peak and falls back (one major or minor loop,
e.g. ``u = 50 sin(2 pi f t)`` on ``[0, T/2]``):

* the **length** is the input's extent, ``max(v) - min(v)`` (input units: V);
* the **width** at an input level is the vertical gap between the falling and the rising
  branch there, ``|y_fall(v) - y_rise(v)|``; the **maximum width** is its largest value over
  the levels both branches cover (output units).

The rising branch is the record up to the input's peak, the falling branch from the peak to the
input's minimum after it; each is interpolated on a common grid of levels (an input that
pauses or turns back within a branch is sorted by level first, which keeps the outer
envelope). No fitting, no thinning: every sample is used.
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError

__all__ = ["loop_length", "loop_width", "loop_widths", "last_closed_loop"]


def loop_length(v) -> float:
    """``max(v) - min(v)``: the input extent of a loop (input units)."""
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        raise InputError("loop_length: empty input")
    return float(v.max() - v.min())


def loop_widths(v, y, n_levels: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """The gap ``y_fall - y_rise`` on a grid of input levels.

    Parameters
    ----------
    v : array_like, shape (n,)
        Input samples (e.g. applied voltage in V), rising to one peak and falling.
    y : array_like, shape (n,)
        Output samples (e.g. displacement).
    n_levels : int
        Grid points over the levels both branches cover.

    Returns
    -------
    levels : ndarray, shape (n_levels,)
    gap : ndarray, shape (n_levels,)
        Falling minus rising branch (positive for a counter-clockwise loop).
    """
    v = np.asarray(v, dtype=float)
    y = np.asarray(y, dtype=float)
    if v.shape != y.shape or v.ndim != 1 or v.size < 4:
        raise InputError(f"loop_widths: expected two 1-D arrays of equal length >= 4, got "
                         f"{v.shape} and {y.shape}")
    i = int(np.argmax(v))
    j = i + int(np.argmin(v[i:]))
    if i < 1 or j - i < 1:
        raise InputError("loop_widths: the input must rise to a peak and fall after it")
    rv, ry = v[: i + 1], y[: i + 1]
    fv, fy = v[i : j + 1], y[i : j + 1]
    lo = max(rv.min(), fv.min())
    hi = v[i]
    levels = np.linspace(lo, hi, n_levels)
    o1 = np.argsort(rv, kind="stable")
    o2 = np.argsort(fv, kind="stable")
    rise = np.interp(levels, rv[o1], ry[o1])
    fall = np.interp(levels, fv[o2], fy[o2])
    return levels, fall - rise


def loop_width(v, y, n_levels: int = 400) -> float:
    """Maximum ``|y_fall - y_rise|`` over the input levels (:func:`loop_widths`)."""
    _, gap = loop_widths(v, y, n_levels)
    return float(np.max(np.abs(gap)))


def last_closed_loop(v, y, period: int) -> tuple[np.ndarray, np.ndarray]:
    """The last period of a periodic record, from the input's minimum to the next, closed.

    A loop driven to steady state (a half-sine repeated, piezo Fig. 4a) closes: its branches
    overlap on the loop's whole input range, so :func:`loop_width` measures the loop and not
    the ends of a curve that never came back.

    Parameters
    ----------
    v, y : array_like, shape (n,)
        Input and output samples, at least two periods.
    period : int
        Samples per period.

    Returns
    -------
    v, y : ndarray, shape (period + 1,)
        From the input's minimum in the second-to-last period, one period on.
    """
    v = np.asarray(v, dtype=float)
    y = np.asarray(y, dtype=float)
    n_per = v.size // period
    if n_per < 2 or v.shape != y.shape:
        raise InputError(f"last_closed_loop: need two 1-D arrays of equal length and at least "
                         f"two periods of {period} samples, got {v.shape} and {y.shape}")
    a = (n_per - 2) * period
    start = a + int(np.argmin(v[a:a + period]))
    end = min(start + period + 1, v.size)
    return v[start:end], y[start:end]

