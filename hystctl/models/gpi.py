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
(:meth:`GPIModel.min_slope`, :func:`hystctl.inverse.gpi.check_gpi`); the exact numerical
inverse (:mod:`hystctl.inverse.gpi`) needs it. The interval is the model's ``input_range``
(recorded by the fit: the training input's range) unless one is given.

State: the ``m`` play states (as :class:`~hystctl.models.PIModel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import Field

from hystctl.errors import InputError
from hystctl.models.base import FileSchema, HysteresisModel
from hystctl.operators import play_step

__all__ = ["GPIModel", "GPISchema", "gpi_step", "gpi_eval", "gpi_output", "MAX_DEGREE"]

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


class GPISchema(FileSchema):
    """Model file of kind ``gpi``: ``weights`` (w_i), ``poly: [c_1, ..., c_d]``, ``bias``, and
    optionally ``input_range: [lo, hi]`` (where invertibility is checked)."""

    kind: Literal["gpi"]
    weights: list[float] = Field(min_length=1)
    poly: list[float] = Field(min_length=1, max_length=MAX_DEGREE)
    bias: float = 0.0
    input_range: tuple[float, float] | None = None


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
    Schema: ClassVar = GPISchema

    poly: np.ndarray = field(default_factory=lambda: np.zeros(1))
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

    def _params(self) -> dict[str, Any]:
        d: dict[str, Any] = {"poly": [float(x) for x in self.poly], "bias": self.bias}
        if self.input_range is not None:
            d["input_range"] = [float(x) for x in self.input_range]
        return d

    @classmethod
    def _own(cls, spec) -> dict[str, Any]:
        return {"weights": spec.weights, "poly": spec.poly, "bias": spec.bias,
                "input_range": None if spec.input_range is None else tuple(spec.input_range)}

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
