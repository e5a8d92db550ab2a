"""Feedforward of a Bouc–Wen oscillator: the hysteresis inverse inside a dynamic inversion.

In the benchmark form (:mod:`hystctl.models.bouc_wen_oscillator`, eqs. O1-O2) the
displacement is a *flat output*: along a desired path ``x = r(t)`` the restoring force obeys
(O2) with ``x' = r'``, which is rate independent, ``dz/dx = alpha - beta (gamma sgn(r')
|z|^(nu-1) z + delta |z|^nu)``, so ``z`` follows from the path alone, and (O1) gives the force
that produces it::

    u(t) = m r'' + c r' + k r + z[r](t)                                            (F1)

No zero dynamics are left to go unstable (the model's only internal state is ``z``, bounded
along any bounded path), so the inverse is exact and stable for every reference the model can
follow. Discretely, the reference samples are upsampled band-limited to the integration grid
(``fine_input``), ``r'`` and ``r''`` taken by central differences there, ``z`` integrated in
``x`` by RK4 over each fine step (four steps), and the held command ``u(k)`` is the mean of
(F1) over ``[t_k, t_{k+1})``: the sample's command reaches the output at ``t_{k+1}``, so the
reference is needed one sample ahead (preview 1) and the whole record is known in advance
(an offline feedforward of a planned trajectory). The twin then tracks ``r`` to the error of
holding ``u`` over a sample (``O(Ts^2)`` in the acceleration term).

The piezo form (O3-O4) is flat too: along ``x = r`` the mode asks for the piezo force
``w = d u - h = (m r'' + c r' + k r) / k``; with the input held over a sample, ``h`` jumps at
``t_k`` with the input (eq. O4 in ``u``) and ``w`` is constant over the sample, so ``u(k)``
solves ``d u - h(u; u(k-1), h(k-1)) = mean of w over [t_k, t_{k+1})`` exactly (a scalar
monotone equation when the hysteresis is invertible, solved by bracketed secant steps to
1e-12 of the input's scale): the hysteresis inverse inside the dynamic inversion.

Per-sample inverse (a controller's step)
----------------------------------------
:func:`flat_feedforward` needs the whole record. :func:`osc_inverse_step` inverts the
*discretized* model one sample at a time, as a feedforward controller runs it: from the model's
state ``s(k) = [x, x', z or h, u_prev]`` it finds the held input ``u(k)`` in ``[lo, hi]`` with::

    X(s(k), u(k)) = r(k + 1)                                                       (F2)

``X`` the displacement one sample on under ``u`` held (:func:`~hystctl.models.
bouc_wen_oscillator.osc_hold`, the steps of the model's ``hold`` simulation), and advances the
state with that ``u``. The held input reaches the displacement at ``t_{k+1}`` (the discretized
mode has relative degree one), so the reference is needed one sample ahead (preview 1), and the
model driven by these inputs gives ``x(t_{k+1}) = r(k + 1)`` to rounding whenever the solution
lies inside the limits (outside them the limit is returned and the state follows it).

``X`` increases with ``u`` (the force enters the acceleration with the gain ``1/m``, or
``k/m`` times ``d u - h(u)``, increasing where the piezo hysteresis is invertible), so (F2) has
one root; it is found by secant steps from ``u(k-1)``, the first with the model's small-signal
slope (``slope``), then by Illinois (bracketed secant) steps once the root is bracketed, to
rounding of the displacement. What is left free is the zero dynamics of the discretized mode:
with the displacement pinned at the samples, the velocity evolves by the mode's sampling zero
(about ``-(1 - zeta omega_n Ts / 1.5)`` for a damped mode sampled fast, Astrom, Hagander and
Sternby 1984), inside the unit circle for ``c > 0``: the inverse is stable, and a kink of the
reference (a triangle's reversal) rings in the command at half the sample rate, decaying by
that factor per sample.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.models.bouc_wen_oscillator import (
    FORM_CODE,
    BoucWenOscillator,
    _jump,
    fine_input,
    osc_hold,
    osc_simulate_py,
)

__all__ = ["flat_feedforward", "osc_inverse_step", "osc_inverse_step_py", "input_slope",
           "MAX_SOLVE"]

#: most evaluations of ``X`` a sample's solve (F2) makes
MAX_SOLVE = 100
_EPS = 2.220446049250313e-16


@njit(cache=True)
def _z_along(rf, p, z0):
    """``z`` at every fine point along ``x = rf`` (eq. O2 in ``x``, RK4, 4 steps per point)."""
    alpha, beta, gamma, delta, nu = p[3], p[4], p[5], p[6], p[7]
    out = np.empty(rf.shape[0])
    z = z0
    out[0] = z
    for i in range(1, rf.shape[0]):
        dx = rf[i] - rf[i - 1]
        if dx != 0.0:
            s = 1.0 if dx > 0.0 else -1.0
            hh = dx / 4.0
            for _ in range(4):
                q = z
                k1 = alpha - beta * (gamma * s * abs(q) ** (nu - 1.0) * q + delta * abs(q) ** nu)
                q = z + 0.5 * hh * k1
                k2 = alpha - beta * (gamma * s * abs(q) ** (nu - 1.0) * q + delta * abs(q) ** nu)
                q = z + 0.5 * hh * k2
                k3 = alpha - beta * (gamma * s * abs(q) ** (nu - 1.0) * q + delta * abs(q) ** nu)
                q = z + hh * k3
                k4 = alpha - beta * (gamma * s * abs(q) ** (nu - 1.0) * q + delta * abs(q) ** nu)
                z = z + hh * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        out[i] = z
    return out


def flat_feedforward(model: BoucWenOscillator, r, dt: float, *, z0: float = 0.0) -> np.ndarray:
    """The held force that makes ``model`` follow ``r`` (module docstring, eq. F1).

    Parameters
    ----------
    model : BoucWenOscillator
        Benchmark form.
    r : array_like, shape (n,)
        Desired displacement at the samples [m]; ``r[0]`` should be the state at rest (the
        first samples of a run from rest start at 0).
    dt : float
        Sample time [s].
    z0 : float
        Restoring force at ``t_0`` [N] (0 at rest).

    Returns
    -------
    u : ndarray, shape (n,)
        ``u(k)`` to hold over ``[t_k, t_{k+1})``; ``x(t_{k+1})`` then follows ``r(k+1)``.

    Raises
    ------
    InputError
        The piezo form, or a reference that is not finite.
    """
    r = np.ascontiguousarray(r, dtype=float)
    if r.ndim != 1 or r.size < 3 or not np.all(np.isfinite(r)):
        raise InputError("flat_feedforward: the reference must be 1-D, finite, >= 3 samples")
    N = model.substeps
    h = dt / N
    rf = fine_input(r, N, "bandlimited" if N > 1 else "linear")
    ext = np.concatenate([[2 * rf[0] - rf[1]], rf, [2 * rf[-1] - rf[-2]]])
    v = (ext[2:] - ext[:-2]) / (2.0 * h)
    a = (ext[2:] - 2.0 * ext[1:-1] + ext[:-2]) / (h * h)
    if model.form == "benchmark":
        z = _z_along(rf, model.params(), float(z0))
        uc = model.m * a + model.c * v + model.k * rf + z
    else:
        uc = (model.m * a + model.c * v + model.k * rf) / model.k
    # mean over each sample's interval (trapezoid over its N + 1 fine points)
    seg = uc[: r.size * N + 1]
    w = np.full(N + 1, 1.0 / N)
    w[0] = w[-1] = 0.5 / N
    idx = np.arange(r.size)[:, None] * N + np.arange(N + 1)[None, :]
    mean = seg[idx] @ w
    if model.form == "benchmark":
        return mean
    if not model.d > 0.0:
        raise InputError(f"flat_feedforward: the piezo form needs d > 0, got {model.d:g}")
    return _piezo_inputs(mean, model.params(), float(z0))


@njit(cache=True)
def _gap(p, h, u_prev, target, u):
    """``d u - h(u) - target``: ``h`` after the held input jumps from ``u_prev`` to ``u``."""
    return p[8] * u - _jump(p, h, u - u_prev) - target


@njit(cache=True)
def _piezo_inputs(wbar, p, h0):
    """``u(k)`` with ``d u - h(u) = wbar(k)``, ``h`` jumping with the held input (eq. O4)."""
    d = p[8]
    out = np.empty(wbar.shape[0])
    u_prev = 0.0
    h = h0
    for k in range(wbar.shape[0]):
        target = wbar[k]
        # bracket from the linear guess, then Illinois (bracketed secant) steps
        scale = abs(target / d) + abs(u_prev) + 1e-12
        a = u_prev
        ga = _gap(p, h, u_prev, target, a)
        step = (target - (d * u_prev - h)) / d
        b = u_prev + (step if step != 0.0 else scale * 1e-9)
        gb = _gap(p, h, u_prev, target, b)
        grow = 0
        while ga * gb > 0.0 and grow < 60:
            b = u_prev + 2.0 * (b - u_prev)
            gb = _gap(p, h, u_prev, target, b)
            grow += 1
        side = 0
        for _ in range(200):
            if gb == 0.0 or abs(b - a) <= 1e-12 * scale:
                break
            c = b - gb * (b - a) / (gb - ga)
            gc = _gap(p, h, u_prev, target, c)
            if gc * gb < 0.0:
                a, ga = b, gb
                side = 0
            else:
                ga *= 0.5 if side == 1 else 1.0
                side = 1
            b, gb = c, gc
        out[k] = b
        h = _jump(p, h, b - u_prev)
        u_prev = b
    return out


def input_slope(model: BoucWenOscillator, dt: float) -> float:
    """``dX/du`` at rest: the next displacement's small-signal gain, the first secant step of
    :func:`osc_inverse_step` (a positive number; any would do, the secant corrects it)."""
    form, p = FORM_CODE[model.form], model.params()
    du = 1e-3
    x1 = osc_hold(form, p, 0.0, 0.0, 0.0, 0.0, du, model.substeps, float(dt))[0]
    slope = float(x1) / du
    if not (np.isfinite(slope) and slope > 0.0):
        raise InputError(f"{model.kind}: the next displacement does not increase with the "
                         f"input at rest (dX/du = {slope:.4g}); the model has no inverse")
    return slope


@njit(cache=True)
def osc_inverse_step(form, p, st, r, lo, hi, substeps, dt, slope):
    """The held input that puts the model's next displacement on ``r`` (eq. F2, compiled).

    Parameters
    ----------
    form : int
        0 benchmark, 1 piezo.
    p : ndarray, shape (9,)
        The model's parameters (:meth:`BoucWenOscillator.params`).
    st : ndarray, shape (4,)
        ``[x, x', z or h, u_prev]`` at ``t_k``; advanced in place to ``t_{k+1}`` under the
        returned input.
    r : float
        The displacement wanted at ``t_{k+1}`` (output units).
    lo, hi : float
        The input's limits (input units).
    substeps : int
        RK4 steps per sample (the model's).
    dt : float
        Sample time [s].
    slope : float
        ``dX/du`` at rest (:func:`input_slope`), > 0.

    Returns
    -------
    float
        ``u(k)`` in ``[lo, hi]``.
    """
    x0, v0, z0, up = st[0], st[1], st[2], st[3]
    tol = 4.0 * _EPS * (abs(r) + abs(x0)) + 1e-300
    a = min(max(up, lo), hi)
    ga = osc_hold(form, p, x0, v0, z0, up, a, substeps, dt)[0] - r
    best, gbest = a, ga
    n = 1
    if abs(ga) > tol:
        b = min(max(a - ga / slope, lo), hi)
        gb = osc_hold(form, p, x0, v0, z0, up, b, substeps, dt)[0] - r
        n += 1
        side = 0
        while n < MAX_SOLVE:
            if abs(gb) < abs(gbest):
                best, gbest = b, gb
            if abs(gb) <= tol or b == a:
                break
            if ga * gb > 0.0:
                # not bracketed yet: a root beyond a limit is the limit
                if (b == hi and gb < 0.0) or (b == lo and gb > 0.0):
                    break
                c = b - gb * (b - a) / (gb - ga) if gb != ga else b - gb / slope
                a, ga = b, gb
                side = 0
            else:
                c = b - gb * (b - a) / (gb - ga)
            c = min(max(c, lo), hi)
            gc = osc_hold(form, p, x0, v0, z0, up, c, substeps, dt)[0] - r
            n += 1
            if ga * gb < 0.0:
                # bracketed: Illinois keeps the root between a and b
                if gc * gb < 0.0:
                    a, ga = b, gb
                    side = 0
                else:
                    if side == 1:
                        ga *= 0.5
                    side = 1
            b, gb = c, gc
            if abs(b - a) <= 4.0 * _EPS * (abs(a) + abs(b)):
                if abs(gb) < abs(gbest):
                    best, gbest = b, gb
                break
    x, v, z = osc_hold(form, p, x0, v0, z0, up, best, substeps, dt)
    st[0] = x
    st[1] = v
    st[2] = z
    st[3] = best
    return best


def osc_inverse_step_py(form, p, st, r, lo, hi, substeps, dt, slope):
    """Plain-Python transcription of :func:`osc_inverse_step` (the same steps, ``X`` by
    :func:`~hystctl.models.bouc_wen_oscillator.osc_simulate_py`); returns ``(u, state)``."""
    st = [float(q) for q in st]
    r, lo, hi, slope = float(r), float(lo), float(hi), float(slope)

    def X(u):
        _, s1 = osc_simulate_py(form, p, [u] * (substeps + 1), False, substeps, dt, st)
        return s1

    def g(u):
        return float(X(u)[0]) - r

    tol = 4.0 * _EPS * (abs(r) + abs(st[0])) + 1e-300
    a = min(max(st[3], lo), hi)
    ga = g(a)
    best, gbest, n = a, ga, 1
    if abs(ga) > tol:
        b = min(max(a - ga / slope, lo), hi)
        gb, n, side = g(b), n + 1, 0
        while n < MAX_SOLVE:
            if abs(gb) < abs(gbest):
                best, gbest = b, gb
            if abs(gb) <= tol or b == a:
                break
            if ga * gb > 0.0:
                if (b == hi and gb < 0.0) or (b == lo and gb > 0.0):
                    break
                c = b - gb * (b - a) / (gb - ga) if gb != ga else b - gb / slope
                a, ga, side = b, gb, 0
            else:
                c = b - gb * (b - a) / (gb - ga)
            c = min(max(c, lo), hi)
            gc, n = g(c), n + 1
            if ga * gb < 0.0:
                if gc * gb < 0.0:
                    a, ga, side = b, gb, 0
                else:
                    if side == 1:
                        ga *= 0.5
                    side = 1
            b, gb = c, gc
            if abs(b - a) <= 4.0 * _EPS * (abs(a) + abs(b)):
                if abs(gb) < abs(gbest):
                    best, gbest = b, gb
                break
    s1 = X(best)
    return best, np.array([s1[0], s1[1], s1[2], best])
