"""LuGre friction model (and the Dahl model, its special case): displacement in, force out.

Canudas de Wit, Olsson, Åström and Lischinsky (IEEE Trans. Autom. Control 40(3), 1995): the
contact is a bristle of mean deflection ``z``; with the velocity ``v = dx/dt``::

    dz/dt = v - sigma0 |v| z / g(v),   g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2)        (L1)
    F = sigma0 z + sigma1 dz/dt + sigma2 v + b                                        (L2)

``sigma0`` is the bristle stiffness [F / x], ``Fc`` the Coulomb and ``Fs`` the static
(stiction) force [F], ``vs`` the Stribeck velocity [x / s], ``sigma1`` the micro-damping and
``sigma2`` the viscous coefficient [F s / x], ``b`` an offset (a load cell's zero). The
hysteresis is that of the pre-sliding regime: after a reversal the force moves with stiffness
``sigma0`` and saturates at ``±g(v)`` over a displacement of about ``g / sigma0``; the Stribeck
term makes the loop depend on the speed (the model is rate dependent: it needs ``dt``).

**Dahl** (Dahl 1968; Dahl, AIAA J. 14(9), 1976, exponent 1) is (L1)-(L2) with ``Fs = Fc``,
``sigma1 = 0``: then ``dz/dx = 1 - sigma0 sgn(v) z / Fc`` is rate independent. A model file
of kind ``lugre`` with ``fs: fc`` and ``sigma1: 0`` is a Dahl model; ``fit(..., dahl=True)``
fits that form.

Discretization
--------------
Between samples the displacement moves linearly (first-order hold), so the velocity is
constant over the sample, ``v(k) = (x(k) - x(k-1)) / Ts``, and (L1) is a *linear* equation in
``z`` with constant coefficients: with ``c = sigma0 |v| / g(v)``::

    z(k) = z_ss + (z(k-1) - z_ss) exp(-c Ts),   z_ss = g(v) sgn(v) / sigma0             (L3)

is its exact solution (no step-size limit, however stiff the bristles), and (L2) is taken at
the end of the sample with ``dz/dt = v - c z(k)``. For ``v = 0`` the state holds. (L3) is what
:func:`scipy.integrate.solve_ivp` converges to on the same piecewise-constant velocity
(``tests/unit/models/test_lugre.py``). ``|z| <= max(Fs, Fc) / sigma0`` for any input when it starts
there.

State: ``[x(k-1), z(k-1)]``; ``"zero"``: ``[0, 0]`` (at rest at ``x = 0``), ``"input"``:
``[x0, 0]`` (at rest at the first sample, no velocity jump at the start).

Inverse
-------
None. The model maps a displacement to a force; a stage's friction is compensated by adding
the model's force to the command (feedforward of the forward model), not by inverting it.
``hystctl invert`` and the invertibility check refuse it with that reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, Signal

__all__ = ["LuGreModel", "lugre_output", "lugre_states", "lugre_step"]


@njit(inline="always", cache=True)
def lugre_step(x, st, dt, sigma0, fc, fs, vs, sigma1, sigma2, bias):
    """One sample of (L1)-(L3): ``st = [x_prev, z]`` advanced in place; returns the force."""
    v = (x - st[0]) / dt
    z = st[1]
    zdot = 0.0
    if v != 0.0:
        q = v / vs
        g = fc + (fs - fc) * math.exp(-q * q)
        c = sigma0 * abs(v) / g
        zss = g / sigma0 if v > 0.0 else -g / sigma0
        z = zss + (z - zss) * math.exp(-c * dt)
        zdot = v - c * z
    st[0] = x
    st[1] = z
    return sigma0 * z + sigma1 * zdot + sigma2 * v + bias


@njit(cache=True)
def lugre_output(x, dt, sigma0, fc, fs, vs, sigma1, sigma2, bias, st):
    """(L1)-(L3) over a whole input (compiled; ``st`` is copied).

    Returns
    -------
    F : ndarray, shape (n,)
    st : ndarray, shape (2,)
    """
    out = np.empty(x.shape[0])
    st = st.copy()
    for k in range(x.shape[0]):
        out[k] = lugre_step(x[k], st, dt, sigma0, fc, fs, vs, sigma1, sigma2, bias)
    return out, st


@njit(cache=True)
def lugre_states(x, dt, rho, ratio, vs, st):
    """The fit's regressors: the normalized state ``w = sigma0 z / Fc``, ``dw/dt`` and ``v``.

    With ``rho = sigma0 / Fc`` and ``ratio = Fs / Fc``, (L1) reads ``dw/dt = rho v - rho |v|
    w / gn(v)``, ``gn = 1 + (ratio - 1) exp(-(v/vs)^2)``, and (L2) ``F = Fc w + (sigma1 /
    rho) dw/dt + sigma2 v + b``: linear in ``Fc, sigma1 / rho, sigma2, b``. ``st[1]`` is
    ``z`` scaled the same way (``w``).

    Returns
    -------
    out : ndarray, shape (n, 3)
        Columns ``w``, ``dw/dt`` [1/s], ``v`` [x/s].
    """
    n = x.shape[0]
    out = np.empty((n, 3))
    xp = st[0]
    w = st[1]
    for k in range(n):
        v = (x[k] - xp) / dt
        wdot = 0.0
        if v != 0.0:
            q = v / vs
            g = 1.0 + (ratio - 1.0) * math.exp(-q * q)
            c = rho * abs(v) / g
            wss = g if v > 0.0 else -g
            w = wss + (w - wss) * math.exp(-c * dt)
            wdot = rho * v - c * w
        xp = x[k]
        out[k, 0] = w
        out[k, 1] = wdot
        out[k, 2] = v
    return out


_PARAMS = ("sigma0", "fc", "fs", "vs", "sigma1", "sigma2", "bias")


def _file(description: str, **rules) -> dict:
    """A field's model-file metadata: its description (docs/spec.md) and rules."""
    return {"file": dict(description=description, **rules)}


@dataclass
class LuGreModel(HysteresisModel):
    """LuGre friction model (module docstring, eqs. L1-L3).

    Attributes
    ----------
    sigma0 : float
        Bristle stiffness, output units per input unit (> 0), e.g. N/mm.
    fc : float
        Coulomb force, output units (> 0).
    fs : float
        Static (stiction) force, output units (> 0); ``fs = fc``: no Stribeck effect.
    vs : float
        Stribeck velocity, input units per s (> 0).
    sigma1 : float
        Micro-damping, output units s per input unit.
    sigma2 : float
        Viscous coefficient, output units s per input unit.
    bias : float
        Output offset, output units.
    """

    kind: ClassVar[str] = "lugre"
    needs_dt: ClassVar[bool] = True

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    direction: str = "forward"
    input: Signal = field(default_factory=lambda: Signal("x", ""))
    output: Signal = field(default_factory=lambda: Signal("F", ""))
    notes: str = ""
    sigma0: float = field(default=1.0, metadata=_file(
        "bristle stiffness (output units per input unit)", required=True))
    fc: float = field(default=1.0, metadata=_file("Coulomb force (output units)", required=True))
    fs: float | None = field(default=None, metadata=_file(
        "static force (output units; default fc: no Stribeck effect)"))
    vs: float = field(default=1.0, metadata=_file("Stribeck velocity (input units / s)"))
    sigma1: float = field(default=0.0, metadata=_file(
        "micro-damping (output units s / input unit)"))
    sigma2: float = field(default=0.0, metadata=_file(
        "viscous coefficient (output units s / input unit)"))
    bias: float = field(default=0.0, metadata=_file("output offset (output units)"))

    def __post_init__(self) -> None:
        if self.fs is None:
            self.fs = self.fc
        for name in _PARAMS:
            try:
                v = float(getattr(self, name))
            except (TypeError, ValueError):
                raise InputError(f"lugre.{name}: expected a number, got "
                                 f"{getattr(self, name)!r}") from None
            if not math.isfinite(v):
                raise InputError(f"lugre.{name}: must be a finite number")
            setattr(self, name, v)
        for name, what in (("sigma0", "the bristle stiffness"), ("fc", "the Coulomb force"),
                           ("fs", "the static force"), ("vs", "the Stribeck velocity")):
            if not getattr(self, name) > 0.0:
                raise InputError(f"lugre.{name}: {what} must be > 0, got {getattr(self, name)}")
        if self.direction not in ("forward", "inverse"):
            raise InputError(f"lugre.direction: {self.direction!r} is not valid; use "
                             "'forward' or 'inverse'")
        self.thresholds = np.zeros(0)
        self.weights = np.zeros(0)

    @property
    def n_parameters(self) -> int:
        """Identified parameters: 7 (sigma0, fc, fs, vs, sigma1, sigma2, bias); Dahl: 4."""
        return 4 if self.is_dahl else 7

    @property
    def n_operators(self) -> int:
        """No operators (0)."""
        return 0

    @property
    def is_dahl(self) -> bool:
        """``fs == fc`` and ``sigma1 == 0``: the Dahl model (rate independent but for sigma2)."""
        return self.fs == self.fc and self.sigma1 == 0.0

    def params(self) -> tuple:
        """``(sigma0, fc, fs, vs, sigma1, sigma2, bias)``: the compiled kernels' arguments."""
        return tuple(getattr(self, k) for k in _PARAMS)

    # -- HysteresisModel hooks -----------------------------------------------------------
    def _initial_state(self, u0: float, convention) -> np.ndarray:
        if isinstance(convention, str):
            if convention == "zero":
                return np.zeros(2)
            if convention == "input":
                return np.array([float(u0), 0.0])
            raise InputError(f"initial state: unknown convention {convention!r}; valid: 'zero', "
                             "'input' or an array")
        s = np.array(convention, dtype=float).ravel()
        if s.shape != (2,) or not np.all(np.isfinite(s)):
            raise InputError("initial state: expected [x_prev, z], two finite numbers")
        return s

    def _predict(self, u, dt, state):
        return lugre_output(u, float(dt), *self.params(), np.ascontiguousarray(state))
