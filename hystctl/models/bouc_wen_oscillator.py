"""Bouc–Wen oscillator: hysteresis *inside* a mass-spring-damper (two forms).

Benchmark form (Noël and Schoukens, *Hysteretic benchmark with a dynamic nonlinearity*,
Workshop on Nonlinear System Identification Benchmarks, 2016, eqs. 1-2; force ``u`` [N] in,
displacement ``x`` [m] out)::

    m x'' + c x' + k x + z = u                                                     (O1)
    z' = alpha x' - beta (gamma |x'| |z|^(nu-1) z + delta x' |z|^nu)               (O2)

Piezo form (the standard dynamic piezo model: Adriaens, de Koning and Banning 2000;
Rakotondrabe 2011; voltage ``u`` [V] in, displacement ``x`` out)::

    m x'' + c x' + k x = k (d u - h)                                               (O3)
    h' = alpha d u' - beta |u'| h - gamma u' |h|                                   (O4)

Identifiability: in (O2) ``beta`` multiplies ``gamma`` and ``delta``, so only ``beta gamma`` and
``beta delta`` are determined by data; ``beta`` is a normalization (the fit keeps the value it
is given). In (O3-O4) ``alpha d``, ``beta``, ``gamma``, ``d`` and the modal ``k/m``, ``c/m``
are determined; ``k`` and ``m`` only as their ratio (the fit fixes ``m``).

Discretization
--------------
Sample ``k`` is measured at ``t_k = k Ts`` before the input of that sample acts:
``y(k) = x(t_k)`` (no feed-through, the loop's contract, ``docs/parts.md``). Between two
samples the state is integrated by classical Runge–Kutta (RK4) with ``substeps`` steps of
``h = Ts / substeps``. The input inside a sample is one of

``hold``
    ``u(t) = u(k)`` on ``[t_k, t_{k+1})``: what a DAC does, causal, the twin's loop. In the
    piezo form the jump of ``u`` at ``t_k`` moves ``h`` by (O4) integrated over the jump in
    ``u`` (``dh/du = alpha d - beta sgn(du) h - gamma |h|``, rate independent; RK4 in ``u``).
``linear``
    the straight line from ``u(k)`` to ``u(k+1)``: a record read offline.
``bandlimited``
    the record upsampled by ``substeps`` with a windowed-sinc interpolator
    (:func:`fine_input`), linear between the fine points: for a band-limited input sampled
    without aliasing, as the benchmark's multisine (its generator integrates the multisine
    computed at the 15 kHz integration rate, not a held 750 Hz signal).

``output_filter: decimate`` reads the fine trajectory through the benchmark's measurement
chain (``scipy.signal.decimate``, FIR, zero phase, in the prime factors of ``substeps``)
instead of sampling ``x(t_k)``: the benchmark's data were low-pass filtered that way.

State ``[x, x', z or h, u_prev]`` (``u_prev`` the input before the first sample, 0 at rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, Signal

__all__ = ["BoucWenOscillator", "FORMS", "INTERPOLATIONS",
           "BENCHMARK", "osc_simulate", "osc_simulate_py", "osc_hold", "osc_hold_step",
           "fine_input", "decimate_output", "MAX_SUBSTEPS", "FORM_CODE"]

#: the two forms (module docstring)
FORMS = ("benchmark", "piezo")
FORM_CODE = {"benchmark": 0, "piezo": 1}
#: how the input is taken inside a sample
INTERPOLATIONS = ("hold", "linear", "bandlimited")
#: most RK4 steps per sample
MAX_SUBSTEPS = 1000
#: the benchmark system's published parameters (Noël and Schoukens 2016, Table 1)
BENCHMARK = {"m": 2.0, "c": 10.0, "k": 5.0e4, "alpha": 5.0e4, "beta": 1.0e3, "gamma": 0.8,
             "delta": -1.1, "nu": 1.0}
#: RK4 steps in ``u`` across a held input's jump (piezo form, ``hold``)
_JUMP_STEPS = 8
#: half-length of the windowed-sinc interpolator of ``bandlimited``, in samples, and its
#: Kaiser window's beta: about -120 dB stop band, well beyond a 16-bit record
_SINC_HALF = 24
_SINC_BETA = 12.0


@njit(inline="always", cache=True)
def _pow_abs(a, nu):
    if nu == 1.0:
        return a
    if a > 0.0:
        return math.exp(nu * math.log(a))
    return 0.0


@njit(inline="always", cache=True)
def _deriv(form, p, x, v, z, u, du):
    """``(x', v', z')`` of (O1-O2) (form 0) or (O3-O4) (form 1); ``du`` is ``u'``."""
    m, c, k, alpha, beta, gamma, delta, nu, d = p[0], p[1], p[2], p[3], p[4], p[5], p[6], \
        p[7], p[8]
    if form == 0:
        a = (u - c * v - k * x - z) / m
        az = abs(z)
        if nu == 1.0:  # the benchmark's exponent: no power at all
            dz = alpha * v - beta * (gamma * abs(v) * z + delta * v * az)
        else:
            zn = _pow_abs(az, nu)
            # |z|^(nu-1) z = sgn(z) |z|^nu: one power per evaluation
            dz = alpha * v - beta * (gamma * abs(v) * (zn if z >= 0.0 else -zn)
                                     + delta * v * zn)
    else:
        a = (k * (d * u - z) - c * v - k * x) / m
        dz = alpha * d * du - beta * abs(du) * z - gamma * du * abs(z)
    return v, a, dz


@njit(cache=True)
def _jump(p, hz, du):
    """``h`` after a held input jumps by ``du`` (piezo form: (O4) integrated in ``u``)."""
    if du == 0.0:
        return hz
    alpha, beta, gamma, d = p[3], p[4], p[5], p[8]
    s = 1.0 if du > 0.0 else -1.0
    dd = du / _JUMP_STEPS
    for _ in range(_JUMP_STEPS):
        k1 = alpha * d - beta * s * hz - gamma * abs(hz)
        h2 = hz + 0.5 * dd * k1
        k2 = alpha * d - beta * s * h2 - gamma * abs(h2)
        h3 = hz + 0.5 * dd * k2
        k3 = alpha * d - beta * s * h3 - gamma * abs(h3)
        h4 = hz + dd * k3
        k4 = alpha * d - beta * s * h4 - gamma * abs(h4)
        hz = hz + dd * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    return hz


@njit(inline="always", cache=True)
def _rk4(form, p, x, v, z, ua, ub, du, h):
    """One classical RK4 step of length ``h``, the input linear from ``ua`` to ``ub``."""
    um = 0.5 * (ua + ub)
    a1, b1, c1 = _deriv(form, p, x, v, z, ua, du)
    a2, b2, c2 = _deriv(form, p, x + 0.5 * h * a1, v + 0.5 * h * b1, z + 0.5 * h * c1, um, du)
    a3, b3, c3 = _deriv(form, p, x + 0.5 * h * a2, v + 0.5 * h * b2, z + 0.5 * h * c2, um, du)
    a4, b4, c4 = _deriv(form, p, x + h * a3, v + h * b3, z + h * c3, ub, du)
    return (x + h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0,
            v + h * (b1 + 2.0 * b2 + 2.0 * b3 + b4) / 6.0,
            z + h * (c1 + 2.0 * c2 + 2.0 * c3 + c4) / 6.0)


@njit(inline="always", cache=True)
def _crossing(form, v0, z0, v1, z1):
    """Fraction of a step at which a kink of the right-hand side is met (1: none).

    The right-hand sides have kinks where ``x'`` (the ``|x'|`` of O2) or ``z`` / ``h``
    (``|z|^nu``, ``|h|``) change sign. RK4 across a kink loses its order (the error of a step
    there is O(h^2)), so the step is split where the linear interpolant of the variable
    vanishes: the remaining error is O(h^4) per kink, and kinks come per period, not per step.
    """
    tau = 1.0
    if form == 0 and v0 * v1 < 0.0:
        tau = min(tau, v0 / (v0 - v1))
    if z0 * z1 < 0.0:
        tau = min(tau, z0 / (z0 - z1))
    return tau


@njit(cache=True)
def osc_simulate(form, p, uf, linear, substeps, dt, state, fine):
    """Integrate the oscillator over a fine input (compiled; module docstring).

    Parameters
    ----------
    form : int
        0 benchmark (O1-O2), 1 piezo (O3-O4).
    p : ndarray, shape (9,)
        ``m, c, k, alpha, beta, gamma, delta, nu, d`` (unused ones ignored).
    uf : ndarray, shape (n * substeps + 1,)
        The input at ``t_0 + i h``; with ``linear`` false the value at a step's start is held
        over the step.
    linear : bool
        Interpolate linearly between fine points (else hold).
    substeps : int
        RK4 steps per sample.
    dt : float
        Sample time ``Ts`` [s].
    state : ndarray, shape (4,)
        ``[x, x', z or h, u_prev]`` at ``t_0`` (copied).
    fine : bool
        Also return ``x`` at every fine point (for :func:`decimate_output`).

    Returns
    -------
    y : ndarray, shape (n,)
        ``x(t_k)``.
    xf : ndarray, shape (n * substeps,) or (0,)
    state : ndarray, shape (4,)
        At ``t_n``.
    """
    n = (uf.shape[0] - 1) // substeps
    h = dt / substeps
    y = np.empty(n)
    xf = np.empty(n * substeps if fine else 0)
    x = state[0]
    v = state[1]
    z = state[2]
    u_prev = state[3]
    for k in range(n):
        y[k] = x
        for j in range(substeps):
            i = k * substeps + j
            if fine:
                xf[i] = x
            u0 = uf[i]
            if linear:
                u1 = uf[i + 1]
            else:
                u1 = u0
                if form == 1 and u0 != u_prev:
                    z = _jump(p, z, u0 - u_prev)
            du = (u1 - u0) / h
            xn, vn, zn = _rk4(form, p, x, v, z, u0, u1, du, h)
            tau = _crossing(form, v, z, vn, zn)
            if tau < 1.0:
                ut = u0 + tau * (u1 - u0)
                xt, vt, zt = _rk4(form, p, x, v, z, u0, ut, du, tau * h)
                xn, vn, zn = _rk4(form, p, xt, vt, zt, ut, u1, du, (1.0 - tau) * h)
            x = xn
            v = vn
            z = zn
            u_prev = u1
    out = np.empty(4)
    out[0] = x
    out[1] = v
    out[2] = z
    out[3] = u_prev
    return y, xf, out


@njit(cache=True)
def osc_hold(form, p, x, v, z, u_prev, u, substeps, dt):
    """``(x, x', z or h)`` one sample on from ``(x, x', z)`` under a held input ``u`` (the
    previous sample's ``u_prev``): the ``hold`` steps of :func:`osc_simulate`, allocation free
    (the twin's update and the per-sample inverse of :mod:`hystctl.inverse.bouc_wen_oscillator`)."""
    h = dt / substeps
    if form == 1 and u != u_prev:
        z = _jump(p, z, u - u_prev)
    for _ in range(substeps):
        xn, vn, zn = _rk4(form, p, x, v, z, u, u, 0.0, h)
        tau = _crossing(form, v, z, vn, zn)
        if tau < 1.0:
            xt, vt, zt = _rk4(form, p, x, v, z, u, u, 0.0, tau * h)
            xn, vn, zn = _rk4(form, p, xt, vt, zt, u, u, 0.0, (1.0 - tau) * h)
        x, v, z = xn, vn, zn
    return x, v, z


@njit(cache=True)
def osc_hold_step(form, p, u, st, substeps, dt):
    """Advance ``st = [x, x', z or h, u_prev]`` in place by one sample under a held ``u``."""
    x, v, z = osc_hold(form, p, st[0], st[1], st[2], st[3], u, substeps, dt)
    st[0] = x
    st[1] = v
    st[2] = z
    st[3] = u


def osc_simulate_py(form, p, uf, linear, substeps, dt, state):
    """Plain-Python reference of :func:`osc_simulate` (same steps, no numba; ``y`` only)."""
    m, c, k, alpha, beta, gamma, delta, nu, d = (float(q) for q in p)

    def powa(a, e):
        return a if e == 1.0 else (a ** e if a > 0.0 else 0.0)

    def deriv(x, v, z, u, du):
        if form == 0:
            a = (u - c * v - k * x - z) / m
            dz = alpha * v - beta * (gamma * abs(v) * powa(abs(z), nu - 1.0) * z
                                     + delta * v * powa(abs(z), nu))
        else:
            a = (k * (d * u - z) - c * v - k * x) / m
            dz = alpha * d * du - beta * abs(du) * z - gamma * du * abs(z)
        return v, a, dz

    def jump(hz, du):
        s = 1.0 if du > 0.0 else -1.0
        dd = du / _JUMP_STEPS

        def f(q):
            return alpha * d - beta * s * q - gamma * abs(q)
        for _ in range(_JUMP_STEPS):
            k1 = f(hz)
            k2 = f(hz + 0.5 * dd * k1)
            k3 = f(hz + 0.5 * dd * k2)
            k4 = f(hz + dd * k3)
            hz = hz + dd * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        return hz

    def rk4(x, v, z, ua, ub, du, h):
        um = 0.5 * (ua + ub)
        a1 = deriv(x, v, z, ua, du)
        a2 = deriv(x + 0.5 * h * a1[0], v + 0.5 * h * a1[1], z + 0.5 * h * a1[2], um, du)
        a3 = deriv(x + 0.5 * h * a2[0], v + 0.5 * h * a2[1], z + 0.5 * h * a2[2], um, du)
        a4 = deriv(x + h * a3[0], v + h * a3[1], z + h * a3[2], ub, du)
        return (x + h * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]) / 6.0,
                v + h * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]) / 6.0,
                z + h * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]) / 6.0)

    uf = [float(q) for q in uf]
    n = (len(uf) - 1) // substeps
    h = dt / substeps
    x, v, z, u_prev = (float(q) for q in state)
    y = []
    for kk in range(n):
        y.append(x)
        for j in range(substeps):
            i = kk * substeps + j
            u0 = uf[i]
            if linear:
                u1 = uf[i + 1]
            else:
                u1 = u0
                if form == 1 and u0 != u_prev:
                    z = jump(z, u0 - u_prev)
            du = (u1 - u0) / h
            xn, vn, zn = rk4(x, v, z, u0, u1, du, h)
            tau = 1.0
            if form == 0 and v * vn < 0.0:
                tau = min(tau, v / (v - vn))
            if z * zn < 0.0:
                tau = min(tau, z / (z - zn))
            if tau < 1.0:
                ut = u0 + tau * (u1 - u0)
                xt, vt, zt = rk4(x, v, z, u0, ut, du, tau * h)
                xn, vn, zn = rk4(xt, vt, zt, ut, u1, du, (1.0 - tau) * h)
            x, v, z = xn, vn, zn
            u_prev = u1
    return np.array(y), np.array([x, v, z, u_prev])


def _sinc_kernel(up: int) -> np.ndarray:
    """Kaiser-windowed sinc interpolator for upsampling by ``up`` (unit gain at the samples)."""
    from scipy.signal import firwin

    taps = firwin(2 * _SINC_HALF * up + 1, 1.0 / up, window=("kaiser", _SINC_BETA))
    return taps * up


def fine_input(u: np.ndarray, substeps: int, interpolation: str,
               u_next: float | None = None) -> np.ndarray:
    """The input at every RK4 point ``t_0 + i Ts / substeps``, ``i = 0 .. n substeps``.

    ``hold`` repeats each sample; ``linear`` joins the samples by straight lines;
    ``bandlimited`` upsamples with a Kaiser-windowed sinc (``2 * 24`` samples long, beta 12),
    the record continued by its end values. The point after the last sample is ``u_next``
    (default: the last sample held).
    """
    u = np.ascontiguousarray(u, dtype=float)
    n = u.size
    last = float(u[-1]) if u_next is None else float(u_next)
    if interpolation == "hold":
        return np.concatenate([np.repeat(u, substeps), [last]])
    ext = np.concatenate([u, [last]])
    if interpolation == "linear" or substeps == 1:
        t = np.arange(n * substeps + 1) / substeps
        return np.interp(t, np.arange(n + 1), ext)
    from scipy.signal import upfirdn

    pad = _SINC_HALF + 1
    ext = np.concatenate([np.full(pad, ext[0]), ext, np.full(pad, ext[-1])])
    taps = _sinc_kernel(substeps)
    full = upfirdn(taps, ext, up=substeps)
    delay = (taps.size - 1) // 2
    start = delay + pad * substeps
    return np.ascontiguousarray(full[start:start + n * substeps + 1])


def decimate_output(xf: np.ndarray, substeps: int) -> np.ndarray:
    """The fine trajectory read through the benchmark's chain: ``scipy.signal.decimate``
    (FIR, zero phase) by each prime factor of ``substeps``, largest last."""
    from scipy.signal import decimate

    y = np.asarray(xf, dtype=float)
    for q in _prime_factors(substeps):
        y = decimate(y, q, ftype="fir", zero_phase=True)
    return y


def _prime_factors(n: int) -> list[int]:
    out, f = [], 2
    while n > 1:
        while n % f == 0:
            out.append(f)
            n //= f
        f += 1
    return out


_PARAMS = ("m", "c", "k", "alpha", "beta", "gamma", "delta", "nu", "d")
#: a key the model file must write (the class has the benchmark's value)
_REQUIRED = {"file": {"required": True}}


@dataclass
class BoucWenOscillator(HysteresisModel):
    """Bouc–Wen oscillator (module docstring, eqs. O1-O4).

    Attributes
    ----------
    form : {"benchmark", "piezo"}
    m : float
        Mass [kg] (piezo form: the modal mass, any unit consistent with ``k``).
    c : float
        Viscous damping [N s/m].
    k : float
        Linear stiffness [N/m].
    alpha, beta, gamma, delta, nu : float
        Bouc–Wen parameters: (O2) ``alpha`` [N/m], ``beta`` [1/m], ``gamma``, ``delta``
        [-], ``nu`` [-] (``>= 1``); (O4) ``alpha`` [-], ``beta``, ``gamma`` [1/V].
    d : float
        Piezo form: the piezoelectric coefficient, output units per input unit.
    substeps : int
        RK4 steps per sample.
    interpolation : {"hold", "linear", "bandlimited"}
        The input inside a sample.
    output_filter : {"none", "decimate"}
        ``x(t_k)``, or the fine trajectory through :func:`decimate_output`.
    """

    kind: ClassVar[str] = "bouc_wen_oscillator"
    needs_dt: ClassVar[bool] = True

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    direction: Literal["forward"] = "forward"
    input: Signal = field(default_factory=lambda: Signal("u", "N"))
    output: Signal = field(default_factory=lambda: Signal("y", "m"))
    notes: str = ""
    form: Literal["benchmark", "piezo"] = "benchmark"
    m: float = field(default=BENCHMARK["m"], metadata={"file": dict(required=True, gt=0)})
    c: float = field(default=BENCHMARK["c"], metadata={"file": dict(required=True, ge=0)})
    k: float = field(default=BENCHMARK["k"], metadata={"file": dict(required=True, gt=0)})
    alpha: float = field(default=BENCHMARK["alpha"], metadata=_REQUIRED)
    beta: float = field(default=BENCHMARK["beta"], metadata=_REQUIRED)
    gamma: float = field(default=BENCHMARK["gamma"], metadata=_REQUIRED)
    delta: float = field(default=BENCHMARK["delta"], metadata={"file": dict(default=0.0)})
    nu: float = BENCHMARK["nu"]
    d: float = 1.0
    substeps: int = field(default=20, metadata={"file": dict(ge=1, le=MAX_SUBSTEPS)})
    interpolation: Literal["hold", "linear", "bandlimited"] = "hold"
    output_filter: Literal["none", "decimate"] = "none"

    def __post_init__(self) -> None:
        where = self.kind
        for name in _PARAMS:
            try:
                val = float(getattr(self, name))
            except (TypeError, ValueError):
                raise InputError(f"{where}.{name}: expected a number, got "
                                 f"{getattr(self, name)!r}") from None
            if not math.isfinite(val):
                raise InputError(f"{where}.{name}: must be a finite number")
            setattr(self, name, val)
        if self.form not in FORMS:
            raise InputError(f"{where}.form: {self.form!r}; valid: {', '.join(FORMS)}")
        if not (self.m > 0.0 and self.k > 0.0 and self.c >= 0.0):
            raise InputError(f"{where}: need m > 0, k > 0 and c >= 0 (a passive, stable "
                             f"oscillator), got m = {self.m:g}, c = {self.c:g}, k = {self.k:g}")
        if not self.nu >= 1.0:
            raise InputError(f"{where}.nu: the exponent must be >= 1, got {self.nu:g}")
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps or not (
                1 <= int(self.substeps) <= MAX_SUBSTEPS):
            raise InputError(f"{where}.substeps: expected an integer in [1, {MAX_SUBSTEPS}], "
                             f"got {self.substeps!r}")
        self.substeps = int(self.substeps)
        if self.interpolation not in INTERPOLATIONS:
            raise InputError(f"{where}.interpolation: {self.interpolation!r}; valid: "
                             f"{', '.join(INTERPOLATIONS)}")
        if self.output_filter not in ("none", "decimate"):
            raise InputError(f"{where}.output_filter: {self.output_filter!r}; valid: none, "
                             "decimate")
        if self.direction != "forward":
            raise InputError(f"{where}.direction: only 'forward' (input -> displacement)")
        self.thresholds = np.zeros(0)
        self.weights = np.zeros(0)

    # -- description ---------------------------------------------------------------------
    @property
    def n_operators(self) -> int:
        """No operators (0)."""
        return 0

    @property
    def n_parameters(self) -> int:
        """Parameters the data determine: benchmark form 7 (``m, c, k, alpha, beta gamma,
        beta delta, nu``), piezo form 6 (``k/m, c/m, alpha, beta, gamma, d``)."""
        return 7 if self.form == "benchmark" else 6

    def params(self) -> np.ndarray:
        """``[m, c, k, alpha, beta, gamma, delta, nu, d]``: the compiled kernel's ``p``."""
        return np.array([getattr(self, n) for n in _PARAMS], dtype=float)

    def natural_frequency(self) -> float:
        """Small-amplitude natural frequency [Hz]: ``sqrt((k + alpha) / m) / 2 pi`` (benchmark:
        ``z ~ alpha x`` near rest) or ``sqrt(k / m) / 2 pi`` (piezo)."""
        stiff = self.k + self.alpha if self.form == "benchmark" else self.k
        return math.sqrt(max(stiff, self.k) / self.m) / (2.0 * math.pi)

    def check_inverse(self, input_range=None) -> None:
        """Raise :class:`~hystctl.errors.NotInvertibleError` unless the next displacement
        under a held input increases with that input for every history (the per-sample
        inverse of :mod:`hystctl.inverse.bouc_wen_oscillator` needs it).

        Benchmark form: always (the held force enters the acceleration with the gain
        ``1/m > 0``). Piezo form: the mode's forcing ``w = d u - h(u)`` must increase with the
        held input; ``dw/du = d (1 - alpha) + beta sgn(du) h + gamma |h|`` (eq. O4 in ``u``)
        with ``|h| <= alpha d / (beta + gamma)``, so ``d > 0``, ``alpha < 1``, ``beta + gamma
        > 0`` and ``(1 - alpha)(beta + gamma) > alpha (beta - gamma)`` (``h`` against the
        motion at its bound).
        """
        from hystctl.errors import NotInvertibleError

        if self.form == "benchmark":
            return
        a, b, g, d = self.alpha, self.beta, self.gamma, self.d
        if not (d > 0.0 and a < 1.0 and b + g > 0.0
                and (1.0 - a) * (b + g) > a * (b - g)):
            raise NotInvertibleError(
                f"{self.kind} (piezo form): d u - h(u) does not increase with the input for "
                f"every history (d = {d:g}, alpha = {a:g}, beta = {b:g}, gamma = {g:g}; needs "
                "d > 0, alpha < 1, beta + gamma > 0 and (1 - alpha)(beta + gamma) > "
                "alpha (beta - gamma)); it has no inverse")

    # -- simulation ----------------------------------------------------------------------
    def simulate(self, u, dt: float, state=None, *, u_next: float | None = None):
        """``(y, state)`` over the input ``u`` at sample time ``dt`` (validated ``predict``)."""
        u = np.ascontiguousarray(u, dtype=float)
        st = np.zeros(4) if state is None else np.ascontiguousarray(state, dtype=float)
        uf = fine_input(u, self.substeps, self.interpolation, u_next)
        decim = self.output_filter == "decimate" and self.substeps > 1
        y, xf, st = osc_simulate(FORM_CODE[self.form], self.params(), uf,
                                 self.interpolation != "hold", self.substeps, float(dt), st,
                                 decim)
        if decim:
            y = decimate_output(xf, self.substeps)
        return y, st

    # -- HysteresisModel hooks -----------------------------------------------------------
    def _initial_state(self, u0: float, convention) -> np.ndarray:
        if isinstance(convention, str):
            if convention == "zero":
                return np.zeros(4)
            if convention == "input":
                return self.rest_state(float(u0))
            raise InputError(f"initial state: unknown convention {convention!r}; valid: 'zero' "
                             "(at rest, no input), 'input' (at rest under the first input) or "
                             "[x, x', z, u_prev]")
        s = np.array(convention, dtype=float).ravel()
        if s.shape != (4,) or not np.all(np.isfinite(s)):
            raise InputError("initial state: expected [x, x', z (or h), u_prev], 4 finite values")
        return s

    def rest_state(self, u0: float) -> np.ndarray:
        """At rest under a constant input ``u0``: piezo form, ``h`` after the input rose from 0
        to ``u0`` (eq. O4 in ``u``); benchmark form, on the initial stiffness ``k + alpha``
        (``z = alpha x``, exact to first order in ``u0``)."""
        if self.form == "piezo":
            h = float(_jump(self.params(), 0.0, float(u0)))
            return np.array([self.d * u0 - h, 0.0, h, u0])
        x = u0 / (self.k + self.alpha) if self.k + self.alpha > 0.0 else 0.0
        return np.array([x, 0.0, self.alpha * x, u0])

    def _predict(self, u, dt, state):
        return self.simulate(u, float(dt), state)

    def _params(self) -> dict[str, Any]:
        """Every field of the kind's own; the piezo form has no ``delta`` and ``nu``."""
        d = super()._params()
        if self.form == "piezo":
            del d["delta"], d["nu"]
        return d
