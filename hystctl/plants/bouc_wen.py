"""The Bouc–Wen hysteresis step (first order, n = 1), exact along a monotone input path.

The piezo twin's hysteresis was a Bouc–Wen model until it was replaced by a Preisach stage
with return-point memory (:mod:`hystctl.plants.piezo_twin`): a first-order Bouc–Wen loop
ratchets under a biased periodic input. The step stays for plants and tests that want a
differential hysteresis that is not a Prandtl–Ishlinskii model.
With exponent ``n = 1`` (Low & Guo 1995; Rakotondrabe 2011 for piezo stacks)::

    x = d v - h,        dh/dt = A dv/dt - beta |dv/dt| h - gamma dv/dt |h|,    A = alpha d

Rate-independent: along a monotone input path ``h`` depends only on ``v``, with
``dh/dv = A - c h``, ``c = beta s + gamma sgn(h)`` and ``s = sgn(dv)``. For fixed signs this
is linear in ``h`` and has the closed form

.. math:: h(v + \\Delta v) = A/c + (h - A/c)\\, e^{-c\\, \\Delta v}   \\quad (c \\ne 0)

(``h + A Delta v`` for ``c = 0``). When ``h`` crosses zero inside the step (``sgn(h)`` and so
``c`` change there) the step is split at the crossing, ``Delta v* = -ln(A / (A - c h)) / c``,
and continued with the other ``c``. So :func:`bw_step` is *exact* for any input increment on
which the input moves one way, as the twin's first-order amplifier output does within a
sample. For ``A > 0`` and ``beta + gamma > 0`` the loop is bounded, ``|h| <= A / (beta -
|gamma|)`` at most, and ``h`` crosses zero at most once per step.

:func:`bw_step` is compiled (inlined into the twin's compiled update); :func:`bw_step_py` is
the same closed form in plain Python for the twin's reference step. The closed form is checked
against a fine Runge–Kutta integration of the ODE in ``tests/unit/plants/test_piezo_twin.py``.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["bw_step", "bw_step_py"]


@njit(inline="always", cache=True)
def bw_step(h: float, dv: float, a: float, beta: float, gamma: float) -> float:
    """Bouc–Wen state after the input moves by ``dv`` (one way), exact (module docstring).

    Parameters
    ----------
    h : float
        Hysteretic state before the step (output units).
    dv : float
        Input increment (input units); the input moves monotonically by it.
    a : float
        ``A = alpha d`` (output units per input unit), > 0.
    beta, gamma : float
        Shape parameters (1 / input unit).

    Returns
    -------
    float
        ``h`` after the step.
    """
    if dv == 0.0:
        return h
    s = 1.0 if dv > 0.0 else -1.0
    rem = dv
    for _ in range(3):
        # sgn(h); at h = 0 the state moves the way the input pushes it (A > 0)
        sh = s if h == 0.0 else (1.0 if h > 0.0 else -1.0)
        c = beta * s + gamma * sh
        if c == 0.0:
            hn = h + a * rem
        else:
            hs = a / c
            hn = hs + (h - hs) * math.exp(-c * rem)
        if (h > 0.0 and hn < 0.0) or (h < 0.0 and hn > 0.0):
            # h crosses zero inside the step: go to the crossing, continue with the other c
            if c == 0.0:
                dstar = -h / a
            else:
                dstar = -math.log(a / (a - c * h)) / c
            rem -= dstar
            h = 0.0
            continue
        return hn
    return h


def bw_step_py(h: float, dv: float, a: float, beta: float, gamma: float) -> float:
    """:func:`bw_step` in plain Python (the twin's reference step)."""
    if dv == 0.0:
        return h
    s = 1.0 if dv > 0.0 else -1.0
    rem = dv
    for _ in range(3):
        sh = s if h == 0.0 else math.copysign(1.0, h)
        c = beta * s + gamma * sh
        if c == 0.0:
            hn = h + a * rem
        else:
            hn = a / c + (h - a / c) * math.exp(-c * rem)
        if h * hn < 0.0:
            dstar = -h / a if c == 0.0 else -math.log(a / (a - c * h)) / c
            rem -= dstar
            h = 0.0
            continue
        return hn
    return h
