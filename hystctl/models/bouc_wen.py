"""Bouc–Wen hysteresis model in its rate-independent normalized form, and the classical form.

Classical form, as used for piezo actuators (Bouc 1967, Wen 1976; Low and Guo 1995;
Rakotondrabe, IEEE Trans. Autom. Sci. Eng. 8(2), 2011)::

    y = d u - h + b,   dh/dt = alpha d du/dt - beta |du/dt| h |h|^(n-1) - gamma du/dt |h|^n   (B1)

``dh/dt`` is proportional to ``du/dt``, so the model is rate independent: ``h`` depends on
the path of ``u``, not on its speed. Ikhouane and Rodellar (*Systems with Hysteresis: Analysis,
Identification and Control using the Bouc-Wen Model*, Wiley 2007, sec. 2.3) remove the
redundancy of (B1) with ``w = h / h0``, ``h0 = (alpha d / (beta + gamma))^(1/n)``::

    y = kx u + kw w + b,
    dw/du = rho (1 - sigma sgn(du) |w|^(n-1) w + (sigma - 1) |w|^n)                         (B2)

with ``kx = d``, ``kw = -h0``, ``rho = alpha d / h0``, ``sigma = beta / (beta + gamma)``.
The normalized state stays in ``[-1, 1]`` (for ``rho > 0``, ``sigma >= 0``, ``n >= 1`` and
``|w(0)| <= 1``), and the bracket of (B2) is ``1 - |w|^n`` while the input moves in the
direction of ``w`` and ``1 + (2 sigma - 1) |w|^n`` against it. This module computes (B2);
a model file may give either form (``form: normalized | classical``) and is written back in
the form it was given.

Discretization
--------------
Per sample the input moves from ``u(k-1)`` to ``u(k)`` in one direction, so (B2) is an
ordinary differential equation in ``u`` over that step; it is integrated with ``substeps``
classical Runge–Kutta (RK4) steps of ``(u(k) - u(k-1)) / substeps`` (and ``w`` clipped to
``[-1, 1]`` against round-off). The number of substeps is part of the model (fixed, so the
sampled map is a smooth function of ``u(k)``: what the exact inverse solves); the fit chooses
it so that every substep moves ``rho du <= 0.25``.

State: ``[u(k-1), w(k-1)]``; ``"zero"``: ``[0, 0]`` (the first sample moves from 0, as the
plays' zero state), ``"input"``: ``[u0, 0]`` (relaxed at the first sample).

Invertibility
-------------
``dy/du = kx + kw rho B`` with the bracket ``B`` in ``[0, max(1, 2 sigma)]``, every value
reachable: the model increases for every history iff ``kx > 0`` and
``kx + kw rho max(1, 2 sigma) > 0`` (:func:`hystctl.models.bouc_wen.check_bouc_wen`).

The schema is by hand: a file writes one of two forms, the classical one's keys not fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel, Signal, SignalSchema
from hystctl.models.compiled import CompiledModel

__all__ = ["BoucWenModel", "BoucWenSchema", "bw_advance", "bw_step", "bw_output", "bw_states",
           "from_classical", "MAX_SUBSTEPS", "check_bouc_wen", "solve_step"]

#: most RK4 substeps per sample
MAX_SUBSTEPS = 256


@njit(inline="always", cache=True)
def bw_bracket(w, s, sigma, n):
    """The bracket of (B2) for direction ``s`` (+1 rising, -1 falling) at state ``w``."""
    a = abs(w)
    if n == 1.0:
        an = a
    elif n == 2.0:
        an = a * a
    elif a > 0.0:
        # exp/log: about a quarter faster than pow here, and |w|^n is the model's whole cost
        an = math.exp(n * math.log(a))
    else:
        an = 0.0
    if s * w > 0.0:
        return 1.0 - an
    return 1.0 + (2.0 * sigma - 1.0) * an


@njit(cache=True)
def bw_advance(w, du, rho, sigma, n, substeps):
    """``w`` after the input moves by ``du`` (RK4, ``substeps`` steps, eq. B2), in [-1, 1].

    Scalars only, so it is called, not inlined: a call costs little beside four RK4 stages,
    and inlining it into every caller multiplied their compile time.
    """
    if du == 0.0:
        return w
    s = 1.0 if du > 0.0 else -1.0
    hh = du / substeps
    for _ in range(substeps):
        k1 = rho * bw_bracket(w, s, sigma, n)
        k2 = rho * bw_bracket(w + 0.5 * hh * k1, s, sigma, n)
        k3 = rho * bw_bracket(w + 0.5 * hh * k2, s, sigma, n)
        k4 = rho * bw_bracket(w + hh * k3, s, sigma, n)
        w = w + hh * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        if w > 1.0:
            w = 1.0
        elif w < -1.0:
            w = -1.0
    return w


@njit(inline="always", cache=True)
def bw_step(u, st, kx, kw, rho, sigma, n, b, substeps):
    """One sample of (B2): ``st = [u_prev, w]`` advanced in place; returns the output."""
    w = bw_advance(st[1], u - st[0], rho, sigma, n, substeps)
    st[0] = u
    st[1] = w
    return kx * u + kw * w + b


@njit(cache=True)
def bw_output(u, kx, kw, rho, sigma, n, b, substeps, st):
    """(B2) over a whole input (compiled; ``st`` is copied).

    Returns
    -------
    y : ndarray, shape (n,)
    st : ndarray, shape (2,)
    """
    out = np.empty(u.shape[0])
    st = st.copy()
    for k in range(u.shape[0]):
        out[k] = bw_step(u[k], st, kx, kw, rho, sigma, n, b, substeps)
    return out, st


@njit(cache=True)
def bw_states(u, rho, sigma, n, substeps, st):
    """The normalized state ``w`` at every sample (the fit's regressor column)."""
    out = np.empty(u.shape[0])
    u_prev = st[0]
    w = st[1]
    for k in range(u.shape[0]):
        w = bw_advance(w, u[k] - u_prev, rho, sigma, n, substeps)
        u_prev = u[k]
        out[k] = w
    return out


def from_classical(d: float, alpha: float, beta: float, gamma: float, n: float
                   ) -> dict[str, float]:
    """Normalized parameters ``kx, kw, rho, sigma`` of the classical form (B1).

    Raises
    ------
    InputError
        ``alpha d <= 0`` or ``beta + gamma <= 0``: no bounded normalized form.
    """
    A = alpha * d
    if not (A > 0.0 and beta + gamma > 0.0):
        raise InputError(
            f"bouc_wen: the classical parameters (alpha d = {A:.6g}, beta + gamma = "
            f"{beta + gamma:.6g}) have no bounded normalized form; need alpha d > 0 and "
            "beta + gamma > 0"
        )
    h0 = (A / (beta + gamma)) ** (1.0 / n)
    return {"kx": d, "kw": -h0, "rho": A / h0, "sigma": beta / (beta + gamma)}


class BoucWenSchema(BaseModel):
    """Model file of kind ``bouc_wen``: ``form`` and its parameters, ``bias``, ``substeps``.

    ``form: normalized`` (eq. B2) takes ``kx``, ``kw``, ``rho``, ``sigma``, ``n``;
    ``form: classical`` (eq. B1) takes ``d``, ``alpha``, ``beta``, ``gamma``, ``n``.
    """

    model_config = ConfigDict(extra="forbid")
    kind: Literal["bouc_wen"]
    direction: Literal["forward", "inverse"] = "forward"
    input: SignalSchema = SignalSchema(name="u")
    output: SignalSchema = SignalSchema(name="y")
    form: Literal["normalized", "classical"] = "normalized"
    kx: float | None = None
    kw: float | None = None
    rho: float | None = None
    sigma: float | None = None
    d: float | None = None
    alpha: float | None = None
    beta: float | None = None
    gamma: float | None = None
    n: float = 1.0
    bias: float = 0.0
    substeps: int = Field(default=1, ge=1, le=MAX_SUBSTEPS)
    notes: str = ""
    fit: dict[str, Any] | None = None


_NORMALIZED = ("kx", "kw", "rho", "sigma")
_CLASSICAL = ("d", "alpha", "beta", "gamma")


@dataclass
class BoucWenModel(HysteresisModel):
    """Bouc–Wen model, normalized form (module docstring, eq. B2).

    Attributes
    ----------
    kx : float
        Linear gain, output units per input unit (``d`` of eq. B1).
    kw : float
        Hysteretic gain, output units (``-h0``).
    rho : float
        Rate of the normalized state per input unit (> 0), 1 / input units.
    sigma : float
        Shape (>= 0): the bracket after a reversal is ``1 + (2 sigma - 1) |w|^n``.
    n : float
        Exponent (>= 1).
    bias : float
        Output offset, output units.
    substeps : int
        RK4 steps per sample.
    form : {"normalized", "classical"}
        How the model file writes the parameters.
    """

    kind: ClassVar[str] = "bouc_wen"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical",)
    Schema: ClassVar = BoucWenSchema

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    direction: str = "forward"
    input: Signal = field(default_factory=lambda: Signal("u", ""))
    output: Signal = field(default_factory=lambda: Signal("y", ""))
    notes: str = ""
    kx: float = 1.0
    kw: float = 0.0
    rho: float = 1.0
    sigma: float = 0.5
    n: float = 1.0
    bias: float = 0.0
    substeps: int = 1
    form: str = "normalized"

    def __post_init__(self) -> None:
        for name in ("kx", "kw", "rho", "sigma", "n", "bias"):
            try:
                v = float(getattr(self, name))
            except (TypeError, ValueError):
                raise InputError(f"bouc_wen.{name}: expected a number, got "
                                 f"{getattr(self, name)!r}") from None
            if not math.isfinite(v):
                raise InputError(f"bouc_wen.{name}: must be a finite number")
            setattr(self, name, v)
        if not self.rho > 0.0:
            raise InputError(f"bouc_wen.rho: must be > 0 (1 / input units), got {self.rho}")
        if not self.sigma >= 0.0:
            raise InputError(f"bouc_wen.sigma: must be >= 0 (the state stays bounded), got "
                             f"{self.sigma}")
        if not self.n >= 1.0:
            raise InputError(f"bouc_wen.n: the exponent must be >= 1, got {self.n}")
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps or not (
                1 <= int(self.substeps) <= MAX_SUBSTEPS):
            raise InputError(f"bouc_wen.substeps: expected an integer in [1, {MAX_SUBSTEPS}], "
                             f"got {self.substeps!r}")
        self.substeps = int(self.substeps)
        if self.form not in ("normalized", "classical"):
            raise InputError(f"bouc_wen.form: {self.form!r}; use normalized or classical")
        if self.direction not in ("forward", "inverse"):
            raise InputError(f"bouc_wen.direction: {self.direction!r} is not valid; use "
                             "'forward' or 'inverse'")
        if self.form == "classical":
            self.classical()  # raises when the parameters have no classical form
        self.thresholds = np.zeros(0)
        self.weights = np.zeros(0)

    @property
    def n_parameters(self) -> int:
        """Identified parameters: kx, kw, rho, sigma, n, bias."""
        return 6

    @property
    def n_operators(self) -> int:
        """No operators (0)."""
        return 0

    def params(self) -> tuple:
        """``(kx, kw, rho, sigma, n, bias, substeps)``: the compiled kernels' arguments."""
        return (self.kx, self.kw, self.rho, self.sigma, self.n, self.bias, self.substeps)

    def compiled(self) -> CompiledModel:
        """:func:`bw_map` and :func:`bw_map_solve`; the compiled state is ``[u_prev, w]``."""
        rng = getattr(self, "input_range", None)
        scale = float(rng[1] - rng[0]) if rng is not None else 1.0
        return CompiledModel(bw_map, bw_map_solve, (*self.params(), scale))

    def check_inverse(self, input_range=None) -> None:
        """:func:`check_bouc_wen`."""
        check_bouc_wen(self)

    def classical(self) -> dict[str, float]:
        """The parameters of the classical form (B1): ``d, alpha, beta, gamma, n``.

        Raises
        ------
        InputError
            ``kw >= 0`` (B1 writes the hysteretic part as ``-h``, ``h0 > 0``) or ``kx = 0``.
        """
        if not (self.kw < 0.0 and self.kx != 0.0):
            raise InputError(
                f"bouc_wen: kw = {self.kw:.6g}, kx = {self.kx:.6g} have no classical form "
                "y = d u - h (it needs kw < 0 and kx != 0); write the model in the normalized "
                "form"
            )
        h0 = -self.kw
        A = self.rho * h0
        bg = A / h0**self.n
        return {"d": self.kx, "alpha": A / self.kx, "beta": self.sigma * bg,
                "gamma": (1.0 - self.sigma) * bg, "n": self.n}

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
        if s.shape != (2,) or not np.all(np.isfinite(s)) or abs(s[1]) > 1.0:
            raise InputError("initial state: expected [u_prev, w] with |w| <= 1")
        return s

    def _predict(self, u, dt, state):
        return bw_output(u, self.kx, self.kw, self.rho, self.sigma, self.n, self.bias,
                         self.substeps, np.ascontiguousarray(state))

    def _params(self) -> dict[str, Any]:
        return {}

    @classmethod
    def from_schema(cls, spec, build):
        """Build the model from its model-file schema (either form)."""
        own, other = (_NORMALIZED, _CLASSICAL) if spec.form == "normalized" else (
            _CLASSICAL, _NORMALIZED)
        extra = [k for k in other if getattr(spec, k) is not None]
        if extra:
            raise InputError(f"bouc_wen.{extra[0]}: not a parameter of form {spec.form} "
                             f"(which takes {', '.join(own)}, n)")
        missing = [k for k in own if getattr(spec, k) is None]
        if missing:
            raise InputError(f"bouc_wen.{missing[0]}: required with form {spec.form} "
                             f"({', '.join(own)}, n)")
        if spec.form == "normalized":
            p = {k: getattr(spec, k) for k in _NORMALIZED}
        else:
            if not spec.n >= 1.0:
                raise InputError(f"bouc_wen.n: the exponent must be >= 1, got {spec.n}")
            p = from_classical(spec.d, spec.alpha, spec.beta, spec.gamma, spec.n)
        return cls(**p, n=spec.n, bias=spec.bias, substeps=spec.substeps, form=spec.form,
                   direction=spec.direction, input=Signal(spec.input.name, spec.input.unit),
                   output=Signal(spec.output.name, spec.output.unit), notes=spec.notes)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a model file, in :attr:`form`."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "direction": self.direction,
            "input": {"name": self.input.name, "unit": self.input.unit},
            "output": {"name": self.output.name, "unit": self.output.unit},
            "form": self.form,
        }
        if self.form == "classical":
            d.update({k: float(v) for k, v in self.classical().items()})
        else:
            d.update(kx=self.kx, kw=self.kw, rho=self.rho, sigma=self.sigma, n=self.n)
        d.update(bias=self.bias, substeps=self.substeps)
        if self.notes:
            d["notes"] = self.notes
        return d


# -- the exact inverse (moved with the model: its compiled solve is the model's own) -------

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


@njit(inline="always", cache=True)
def bw_map(u, state, params):
    """One sample of eq. B2 (:mod:`hystctl.models.compiled`);
    ``params = (kx, kw, rho, sigma, n, b, substeps, scale)``."""
    return bw_step(u, state, params[0], params[1], params[2], params[3], params[4], params[5],
                   params[6])


@njit(inline="always", cache=True)
def bw_map_solve(z, state, params):
    """The input whose output is ``z`` (:func:`solve_step`)."""
    return solve_step(z, state, params[0], params[1], params[2], params[3], params[4],
                      params[5], params[6], params[7])
