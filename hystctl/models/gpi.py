"""Generalized (asymmetric) Prandtl–Ishlinskii model: symmetric plays plus a polynomial input.

The classical PI model (piezo eq. 5) has centrally symmetric loops. A memoryless polynomial of
the input added to it bends the branches differently at the two ends of the range and gives
the asymmetric loops of real actuators (Gu, Zhu and Su, "Modeling and compensation of
asymmetric hysteresis nonlinearity for piezoceramic actuators with a modified
Prandtl–Ishlinskii model", IEEE Trans. Ind. Electron. 61(3), 2014)::

    y(k) = sum_{j=1..d} c_j u(k)^j + b + sum_i w_i p_{r_i}[u](k)                    (G1)

with ``p_r`` the play operator of piezo eq. (4). It is the forward-direction counterpart of
the DEA paper's MPIM (DEA eq. 4: a cubic plus one-sided plays, identified displacement ->
voltage) and, with the thresholds fixed, linear in every parameter (``c_j``, ``w_i``, ``b``):
:mod:`hystctl.identify.gpi`. ``d = 1`` is the classical PI model with an offset.

The ``r = 0`` play equals its input, so ``c_1`` and its weight act only as their sum; the fit
merges them into ``w_1`` (``poly[0] = 0``), as for MPIM.

Invertibility
-------------
After a reversal the plays move as a prefix of the sorted thresholds (the operators with
``2 r_i`` below the distance travelled), so for fixed states the slope of (G1) is
``P'(u) + W_i`` for some cumulative weight sum ``W_i = w_1 + ... + w_i`` (``W_0 = 0`` when the
first threshold is positive), ``P(u) = sum_j c_j u^j``. The model is strictly increasing on
an input interval for every history when ``min_u P'(u) + min_i W_i > 0``
(:meth:`GPIModel.min_slope`, :func:`check_gpi`); the exact numerical inverse
(:func:`solve_step`) needs it. The interval is the model's ``input_range`` (recorded by the
fit: the training input's range) unless one is given.

State: the ``m`` play states (as :class:`~hystctl.models.PIModel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numba import njit

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel
from hystctl.models.compiled import CompiledModel
from hystctl.operators import play_step

__all__ = ["GPIModel", "gpi_step", "gpi_eval", "gpi_output", "MAX_DEGREE",
           "check_gpi", "solve_step", "gpi_range"]

#: highest power of the input term
MAX_DEGREE = 9


@njit(inline="always", cache=True)
def poly_value(u, c):
    """``sum_j c_j u^j`` (``c[0]`` multiplies ``u``) and its derivative, by Horner's rule."""
    d = c.shape[0]
    p = 0.0
    dp = 0.0
    for j in range(d - 1, -1, -1):
        dp = dp * u + p
        p = p * u + c[j]
    return p * u, p + dp * u


@njit(inline="always", cache=True)
def gpi_eval(u, r, w, c, b, s):
    """Output (G1) at input ``u`` from the play states ``s`` (not modified), and ``dy/du``."""
    f, df = poly_value(u, c)
    f += b
    for i in range(r.shape[0]):
        p = play_step(u, r[i], s[i])
        f += w[i] * p
        if p != s[i] or r[i] == 0.0:
            df += w[i]
    return f, df


@njit(inline="always", cache=True)
def gpi_step(u, r, w, c, b, s):
    """One sample of (G1): advance the play states ``s`` in place, return the output."""
    f = poly_value(u, c)[0] + b
    for i in range(r.shape[0]):
        si = play_step(u, r[i], s[i])
        s[i] = si
        f += w[i] * si
    return f


@njit(cache=True)
def gpi_output(u, r, w, c, b, s):
    """(G1) over a whole input (compiled; ``s`` is copied).

    Returns
    -------
    y : ndarray, shape (n,)
    s : ndarray, shape (m,)
    """
    out = np.empty(u.shape[0])
    s = s.copy()
    for k in range(u.shape[0]):
        out[k] = gpi_step(u[k], r, w, c, b, s)
    return out, s


@dataclass
class GPIModel(HysteresisModel):
    """Plays plus a polynomial input term (module docstring, eq. G1).

    Attributes
    ----------
    thresholds : ndarray, shape (m,)
        ``r_i`` in input units, ascending, ``>= 0``.
    weights : ndarray, shape (m,)
        ``w_i`` in output units per input unit.
    poly : ndarray, shape (d,)
        ``c_1 .. c_d``: ``c_j`` multiplies ``u^j`` (output units per input unit^j).
    bias : float
        Output offset ``b``.
    input_range : (float, float) or None
        The input interval the model is meant for (the fit's training range), input units.
    """

    kind: ClassVar[str] = "gpi"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical",)
    play_operators: ClassVar[bool] = True

    poly: np.ndarray = field(default_factory=lambda: np.zeros(1), metadata={"file": dict(
        required=True, min_length=1, max_length=MAX_DEGREE)})
    bias: float = 0.0
    input_range: tuple[float, float] | None = None

    def _check(self) -> None:
        self.poly = np.atleast_1d(np.asarray(self.poly, dtype=float)).ravel()
        if not 1 <= self.poly.size <= MAX_DEGREE or not np.all(np.isfinite(self.poly)):
            raise InputError(f"gpi.poly: expected 1 to {MAX_DEGREE} finite numbers [c1, c2, ...] "
                             "(c_j multiplies u^j)")
        self.bias = float(self.bias)
        if not np.isfinite(self.bias):
            raise InputError("gpi.bias: must be a finite number")
        if self.input_range is not None:
            lo, hi = (float(x) for x in self.input_range)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise InputError(f"gpi.input_range: need finite lo < hi, got [{lo}, {hi}]")
            self.input_range = (lo, hi)

    @property
    def degree(self) -> int:
        """Degree ``d`` of the input polynomial."""
        return int(self.poly.size)

    @property
    def n_parameters(self) -> int:
        """Identified parameters: weights, polynomial terms, bias (``c_1`` merged when r_1 = 0)."""
        return self.n_operators + self.degree + 1 - int(self.thresholds[0] == 0.0)

    def _predict(self, u, dt, state):
        return gpi_output(u, self.thresholds, self.weights, self.poly, self.bias,
                          np.ascontiguousarray(state))

    def compiled(self) -> CompiledModel:
        """:func:`gpi_map` and :func:`gpi_map_solve`; the compiled state keeps the solver's
        last solution after the play states (the first play state to start with)."""
        params = (np.ascontiguousarray(self.thresholds), np.ascontiguousarray(self.weights),
                  np.ascontiguousarray(self.poly), float(self.bias), gpi_scale(self))
        return CompiledModel(gpi_map, gpi_map_solve, params, extra=_last_solution)

    def check_inverse(self, input_range=None) -> None:
        """:func:`check_gpi`."""
        check_gpi(self, input_range)

    def poly_slope_min(self, lo: float, hi: float) -> tuple[float, float]:
        """Smallest ``P'(u) = sum_j j c_j u^(j-1)`` on ``[lo, hi]`` and where it is, input units."""
        c = self.poly
        dp = np.polynomial.Polynomial(c * np.arange(1, c.size + 1))  # P'(u), ascending powers
        cands = [lo, hi]
        if c.size >= 3:
            roots = dp.deriv().roots()
            cands += [float(x.real) for x in roots if abs(x.imag) < 1e-12 and lo < x.real < hi]
        vals = dp(np.array(cands))
        k = int(np.argmin(vals))
        return float(vals[k]), float(cands[k])

    def min_slope(self, lo: float, hi: float) -> float:
        """Smallest ``dy/du`` on ``[lo, hi]`` over every play history (module docstring)."""
        cw = np.cumsum(self.weights)
        w_min = float(min(cw.min(), 0.0) if self.thresholds[0] > 0.0 else cw.min())
        return self.poly_slope_min(lo, hi)[0] + w_min


# -- the exact inverse (moved with the model: its compiled solve is the model's own) -------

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


def gpi_scale(model: GPIModel) -> float:
    """The solver's typical input range: the model's ``input_range``, else twice its largest
    threshold, else 1."""
    if model.input_range is not None:
        return float(model.input_range[1] - model.input_range[0])
    r_max = float(model.thresholds[-1])
    return 2.0 * r_max if r_max > 0 else 1.0


def _last_solution(state: np.ndarray) -> np.ndarray:
    # the solver starts from the previous solution; before any, from the first play's state
    # (the previous input when r_1 = 0)
    return state[:1]


@njit(inline="always", cache=True)
def gpi_map(u, state, params):
    """One sample of (G1) (:mod:`hystctl.models.compiled`); ``params = (r, w, c, b, scale)``."""
    return gpi_step(u, params[0], params[1], params[2], params[3], state)


@njit(inline="always", cache=True)
def gpi_map_solve(z, state, params):
    """The input whose output (G1) is ``z`` (:func:`solve_step` from the last solution, kept
    at ``state[m]``); advances the play states."""
    m = params[0].shape[0]
    v = solve_step(z, state[m], params[0], params[1], params[2], params[3], state, params[4])
    state[m] = v
    return v
