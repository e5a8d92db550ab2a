"""The voltage/load coupling network of the piezo paper (eq. 8): two inputs, one sigmoid layer.

.. math:: \\lambda(u, F) = g\\Big(\\sum_{j=1}^{n} w_j\\, f(w_{1j} u + w_{2j} F + b_j) + b\\Big)

with ``f`` the logistic sigmoid and ``g`` linear (MATLAB's ``logsig``/``purelin`` pair, the
usual reading of eq. 8 for a small output range). As MATLAB's ``mapminmax`` does, the inputs
and the output are scaled to [-1, 1] on the training data; the scaling is part of the model::

    x_s = (x - input_offset) / input_scale              x = (u [V], F [N])
    a_j = 1 / (1 + exp(-(W x_s + b)_j))                  hidden layer, n units
    N   = w . a + b_out                                  eq. 8's network, scaled output

    form "plain"   (eq. 8 as printed):
        lambda = N output_scale + output_offset
    form "product" (the default of hystctl.identify.network):
        lambda = (u / U) (F / P) N output_scale,  (U, P) = product_scale

The paper defines the coupling as what the two inputs do together beyond what each does alone,
``lambda = z(u, F) - z(u, 0) - z(0, F)``, so ``lambda(u, 0) = lambda(0, F) = 0``. The
``product`` form has that zero built in: eq. 8's network times the bilinear factor ``u F``
(scaled by ``U = max|u|`` and ``P = max|F|`` of the training data, so the factor lies in
[-1, 1]). A network of the ``plain`` form trained only on coupled runs extrapolates wherever
one input is 0 (the Fig. 8 run with ``F = 0`` evaluated it off its data); the ``product``
form cannot.

The network is static (no state): ``predict`` takes shape (n, 2), columns ``u`` and ``F``.
Its forward pass for compiled code is :func:`network_eval` (plain coefficients, inlined; no
library call per sample; the hidden units in SIMD lanes, :mod:`hystctl.models.lanes`);
:func:`network_eval_du` also gives ``d lambda / d u`` (the exact inverse's Newton step).
Both take the coefficients with the scaling folded in
(:meth:`CouplingNetwork.loop_coefficients`), the same function with two divisions and four
multiplications fewer per sample, for both forms::

    lambda = (d + sum_j w_j / (1 + exp(-(a_j u + b_j F + c_j)))) (k_p + k_b u F)

with ``(k_p, k_b) = (1, 0)`` for the plain form and ``(0, output_scale / (U P))`` for the
product form.

Model file (kind ``coupling``)::

    kind: coupling
    inputs: [{name: u, unit: V}, {name: F, unit: N}]
    output: {name: lambda, unit: paper_um}
    form: product                                                 # or plain (default)
    hidden: {weights: [[w11, w21], ...], biases: [b1, ...]}      # n rows of 2
    output_layer: {weights: [w1, ...], bias: b}                   # n values
    scaling: {input_offset: [u0, F0], input_scale: [su, sF], output_offset: y0,
              output_scale: sy, product_scale: [U, P]}            # product: y0 = 0

The schema is by hand: nested sections for flat fields and a check across them (shapes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, Signal, SignalSchema
from hystctl.models.lanes import LANES, divide, exp_lanes, exp_lanes_in_range, lanes

__all__ = ["CouplingNetwork", "network_eval", "network_eval_in_range", "arguments_in_range",
           "network_eval_du", "network_eval_py", "FORMS"]

#: the network's forms (module docstring)
FORMS = ("plain", "product")


@njit(inline="always", cache=True)
def network_eval(u, f, a, b, c, w, d, kp, kb):
    """Eq. 8 at one sample: ``lambda(u, F)`` in output units; coefficients as
    :meth:`CouplingNetwork.loop_coefficients` (module docstring).

    The hidden units are evaluated :data:`~hystctl.models.lanes.LANES` at a time in SIMD
    lanes (:func:`~hystctl.models.lanes.exp_lanes`), the load's part ``b_j F + c_j`` of each
    argument first (it is off the chain from the last voltage), then summed in a fixed order:
    per block of lanes the pairwise sum ``((s_0 + s_1) + (s_2 + s_3)) + ((s_4 + s_5) + (s_6 +
    s_7))``, the blocks in index order after ``d``. The zero units that pad the coefficients
    to whole blocks add exactly 0; a remainder (unpadded coefficients) is summed one by one.
    """
    s = lanes()
    n = a.shape[0]
    full = n - n % LANES
    acc = d
    for c0 in range(0, full, LANES):
        for j in range(LANES):  # constant length: unrolled and vectorized
            i = c0 + j
            s[j] = divide(w[i], 1.0 + exp_lanes(-(a[i] * u + (b[i] * f + c[i]))))
        acc += ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
    for i in range(full, n):
        acc += w[i] / (1.0 + exp_lanes(-(a[i] * u + (b[i] * f + c[i]))))
    return acc * (kp + kb * u * f)


@njit(inline="always", cache=True)
def network_eval_in_range(u, f, a, b, c, w, d, kp, kb):
    """:func:`network_eval` where every unit's argument is known to lie within ``[-746,
    710]`` (:func:`arguments_in_range`): the same operations without the exponential's clamp
    (:func:`~hystctl.models.lanes.exp_lanes_in_range`), so the same value, sooner."""
    s = lanes()
    n = a.shape[0]
    full = n - n % LANES
    acc = d
    for c0 in range(0, full, LANES):
        for j in range(LANES):  # constant length: unrolled and vectorized
            i = c0 + j
            s[j] = divide(w[i], 1.0 + exp_lanes_in_range(-(a[i] * u + (b[i] * f + c[i]))))
        acc += ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
    for i in range(full, n):
        acc += w[i] / (1.0 + exp_lanes_in_range(-(a[i] * u + (b[i] * f + c[i]))))
    return acc * (kp + kb * u * f)


def arguments_in_range(a, b, c, u_max: float, f_max: float) -> bool:
    """Whether ``|a_j u + b_j F + c_j| <= 700`` for every unit, ``|u| <= u_max``,
    ``|F| <= f_max``, rounding included (a relative 1e-9 over the bound): then
    :func:`network_eval_in_range` gives :func:`network_eval`'s value (``exp_lanes``'s clamp
    to ``[-746, 710]`` never acts). False for infinite or NaN limits."""
    if not (math.isfinite(u_max) and math.isfinite(f_max)):
        return False
    bound = (np.abs(a) * float(u_max) + np.abs(b) * float(f_max) + np.abs(c)) * (1.0 + 1e-9)
    return bool(np.all(np.isfinite(bound)) and np.all(bound <= 700.0))


@njit(inline="always", cache=True)
def network_eval_du(u, f, a, b, c, w, d, kp, kb):
    """``(lambda, d lambda / d u)`` at one sample."""
    acc = d
    der = 0.0
    for j in range(a.shape[0]):
        s = 1.0 / (1.0 + math.exp(-(a[j] * u + b[j] * f + c[j])))
        acc += w[j] * s
        der += w[j] * s * (1.0 - s) * a[j]
    m = kp + kb * u * f
    return acc * m, der * m + acc * kb * f


def network_eval_py(u, f, a, b, c, w, d, kp, kb) -> float:
    """:func:`network_eval` in plain Python (the controllers' Python steps)."""
    acc = d
    for j in range(len(a)):
        acc += w[j] / (1.0 + math.exp(-(a[j] * u + b[j] * f + c[j])))
    return acc * (kp + kb * u * f)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class HiddenSchema(_Strict):
    """``weights``: one row ``[w_1j, w_2j]`` per hidden unit; ``biases``: one per unit."""

    weights: list[list[float]] = Field(min_length=1)
    biases: list[float] = Field(min_length=1)


class OutputLayerSchema(_Strict):
    """One weight per hidden unit and the output bias."""

    weights: list[float] = Field(min_length=1)
    bias: float = 0.0


class ScalingSchema(_Strict):
    """The [-1, 1] scaling of the inputs (u, F) and of the output."""

    input_offset: list[float] = Field(default=[0.0, 0.0])
    input_scale: list[float] = Field(default=[1.0, 1.0])
    output_offset: float = 0.0
    output_scale: float = 1.0
    product_scale: list[float] | None = Field(
        default=None, description="(U, P) of the product form: u / U and F / P in [-1, 1]")


class CouplingSchema(_Strict):
    """Model file of kind ``coupling`` (module docstring); shapes checked against the inputs."""

    kind: Literal["coupling"]
    direction: Literal["forward"] = "forward"
    inputs: list[SignalSchema] = Field(
        default_factory=lambda: [SignalSchema(name="u", unit="V"), SignalSchema(name="F",
                                                                                unit="N")])
    output: SignalSchema = SignalSchema(name="lambda")
    activation: Literal["logistic"] = "logistic"
    form: Literal["plain", "product"] = "plain"
    hidden: HiddenSchema
    output_layer: OutputLayerSchema
    scaling: ScalingSchema = Field(default_factory=ScalingSchema)
    notes: str = ""
    fit: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _shapes(self):
        n_in = len(self.inputs)
        if n_in != 2:
            raise ValueError(f"inputs: the coupling network of eq. 8 takes 2 inputs (u, F), "
                             f"got {n_in}")
        n = len(self.hidden.biases)
        bad = [i for i, row in enumerate(self.hidden.weights) if len(row) != n_in]
        if len(self.hidden.weights) != n or bad:
            raise ValueError(
                f"hidden.weights: expected {n} rows (one per hidden unit, as hidden.biases) of "
                f"{n_in} values (one per input: {', '.join(s.name for s in self.inputs)}); got "
                f"{len(self.hidden.weights)} rows"
                + (f", row {bad[0] + 1} has {len(self.hidden.weights[bad[0]])} values" if bad
                   else "")
            )
        if len(self.output_layer.weights) != n:
            raise ValueError(f"output_layer.weights: expected {n} values (one per hidden unit), "
                             f"got {len(self.output_layer.weights)}")
        sc = self.scaling
        if len(sc.input_offset) != n_in or len(sc.input_scale) != n_in:
            raise ValueError(f"scaling: input_offset and input_scale need {n_in} values each")
        if self.form == "product":
            if sc.product_scale is None or len(sc.product_scale) != n_in:
                raise ValueError(f"scaling.product_scale: the product form needs {n_in} values "
                                 "(U, P), the scales of u and F in its factor (u / U)(F / P)")
            if sc.output_offset != 0.0:
                raise ValueError("scaling.output_offset: must be 0 in the product form (lambda "
                                 "is 0 when u = 0 or F = 0)")
        elif sc.product_scale is not None:
            raise ValueError("scaling.product_scale: only the product form has one (form: "
                             "product)")
        return self


@dataclass
class CouplingNetwork(HysteresisModel):
    """The coupling term ``lambda(u, F)`` of the CRPI model (eq. 8), a static map.

    Attributes
    ----------
    w_in : ndarray, shape (n, 2)
        Input-to-hidden weights ``w_1j, w_2j`` (scaled inputs).
    b_in : ndarray, shape (n,)
        Hidden biases ``b_j``.
    w_out : ndarray, shape (n,)
        Hidden-to-output weights ``w_j``.
    b_out : float
        Output bias ``b``.
    input_offset, input_scale : ndarray, shape (2,)
        ``x_s = (x - offset) / scale`` for ``x = (u [V], F [N])``.
    output_offset, output_scale : float
        ``lambda = y_s * scale + offset`` in output units (offset 0 in the product form).
    form : {"plain", "product"}
        Eq. 8 as printed, or eq. 8 times ``(u / U)(F / P)`` (module docstring).
    product_scale : ndarray, shape (2,)
        ``(U, P)`` in V and N, the product form's scales.
    inputs : tuple of Signal
        ``(u, F)`` names and units.
    """

    kind: ClassVar[str] = "coupling"
    n_inputs: ClassVar[int] = 2
    Schema: ClassVar = CouplingSchema

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    w_in: np.ndarray = field(default_factory=lambda: np.zeros((1, 2)))
    b_in: np.ndarray = field(default_factory=lambda: np.zeros(1))
    w_out: np.ndarray = field(default_factory=lambda: np.zeros(1))
    b_out: float = 0.0
    input_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))
    input_scale: np.ndarray = field(default_factory=lambda: np.ones(2))
    output_offset: float = 0.0
    output_scale: float = 1.0
    form: str = "plain"
    product_scale: np.ndarray = field(default_factory=lambda: np.ones(2))
    inputs: tuple[Signal, Signal] = (Signal("u", "V"), Signal("F", "N"))

    def __post_init__(self) -> None:
        self.w_in = np.ascontiguousarray(np.atleast_2d(np.asarray(self.w_in, dtype=float)))
        n = self.w_in.shape[0]
        if self.w_in.shape[1] != 2:
            raise InputError(f"coupling.hidden.weights: expected rows of 2 values (u, F), got "
                             f"shape {self.w_in.shape}")
        if self.form not in FORMS:
            raise InputError(f"coupling.form: {self.form!r} is not valid; use "
                             f"{', '.join(FORMS)}")
        if self.product_scale is None:
            self.product_scale = np.ones(2)
        for name, shape in (("b_in", (n,)), ("w_out", (n,)), ("input_offset", (2,)),
                            ("input_scale", (2,)), ("product_scale", (2,))):
            v = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=float).ravel())
            if v.shape != shape:
                raise InputError(f"coupling.{name}: expected {shape[0]} values, got {v.size}")
            setattr(self, name, v)
        self.b_out = float(self.b_out)
        self.output_offset = float(self.output_offset)
        self.output_scale = float(self.output_scale)
        arrays = (self.w_in, self.b_in, self.w_out, self.input_offset, self.input_scale,
                  self.product_scale)
        if not all(np.all(np.isfinite(a)) for a in arrays) or not np.isfinite(
                [self.b_out, self.output_offset, self.output_scale]).all():
            raise InputError("coupling: every network coefficient must be a finite number")
        if np.any(self.input_scale == 0) or self.output_scale == 0 or np.any(
                self.product_scale == 0):
            raise InputError("coupling.scaling: scales must be non-zero")
        if self.form == "product" and self.output_offset != 0.0:
            raise InputError("coupling.scaling.output_offset: must be 0 in the product form")
        self.thresholds = np.zeros(0)
        self.weights = np.zeros(0)
        if self.direction != "forward":
            raise InputError("coupling.direction: the coupling network is a forward map")

    @property
    def n_hidden(self) -> int:
        """Hidden units ``n``."""
        return int(self.b_in.size)

    def initial_state(self, u0=0.0, convention="zero") -> np.ndarray:
        """No state (a static map)."""
        return np.zeros(0)

    def _predict(self, x, dt, state):
        xs = (x - self.input_offset) / self.input_scale
        a = 1.0 / (1.0 + np.exp(-(xs @ self.w_in.T + self.b_in)))
        n = (a @ self.w_out + self.b_out) * self.output_scale + self.output_offset
        if self.form == "product":
            n = n * (x[:, 0] / self.product_scale[0]) * (x[:, 1] / self.product_scale[1])
        return n, state

    def params_tuple(self) -> tuple:
        """``(w_in, b_in, w_out, b_out, input_offset, input_scale, output_offset,
        output_scale)``: the coefficients as stored in the model file."""
        return (self.w_in, self.b_in, self.w_out, self.b_out, self.input_offset,
                self.input_scale, self.output_offset, self.output_scale)

    def loop_coefficients(self) -> tuple:
        """``(a, b, c, w, d, k_p, k_b)``, the arguments of :func:`network_eval` after ``u, F``:
        the scaling folded into the weights (``a_j = w_1j / s_u``, ``b_j = w_2j / s_F``,
        ``c_j = b_j - a_j u_0 - b_j F_0``; plain form: ``w_j = w_j s_y``, ``d = b s_y + y_0``,
        ``(k_p, k_b) = (1, 0)``; product form: ``w_j``, ``d = b``, ``(k_p, k_b) = (0, s_y /
        (U P))``), the arrays padded with zero units (``a_j = b_j = c_j = w_j = 0``, each adds
        exactly 0) to a whole number of :data:`~hystctl.models.lanes.LANES`."""
        (s_u, s_f), (u0, f0) = self.input_scale, self.input_offset
        a = np.ascontiguousarray(self.w_in[:, 0] / s_u)
        b = np.ascontiguousarray(self.w_in[:, 1] / s_f)
        c = np.ascontiguousarray(self.b_in - a * u0 - b * f0)
        if self.form == "product":
            w = np.ascontiguousarray(self.w_out.copy())
            d = float(self.b_out)
            kp, kb = 0.0, float(self.output_scale / (self.product_scale[0]
                                                     * self.product_scale[1]))
        else:
            w = np.ascontiguousarray(self.w_out * self.output_scale)
            d = float(self.b_out * self.output_scale + self.output_offset)
            kp, kb = 1.0, 0.0
        pad = -a.size % LANES
        a, b, c, w = (np.ascontiguousarray(np.r_[v, np.zeros(pad)]) for v in (a, b, c, w))
        return a, b, c, w, d, kp, kb

    def _params(self) -> dict[str, Any]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        """The model file (module docstring)."""
        d: dict[str, Any] = {
            "kind": self.kind,
            "direction": "forward",
            "inputs": [{"name": s.name, "unit": s.unit} for s in self.inputs],
            "output": {"name": self.output.name, "unit": self.output.unit},
            "activation": "logistic",
            "form": self.form,
            "hidden": {"weights": self.w_in.tolist(), "biases": self.b_in.tolist()},
            "output_layer": {"weights": self.w_out.tolist(), "bias": self.b_out},
            "scaling": {"input_offset": self.input_offset.tolist(),
                        "input_scale": self.input_scale.tolist(),
                        "output_offset": self.output_offset,
                        "output_scale": self.output_scale},
        }
        if self.form == "product":
            d["scaling"]["product_scale"] = self.product_scale.tolist()
        if self.notes:
            d["notes"] = self.notes
        return d

    @classmethod
    def from_schema(cls, spec, build):
        """The network of a validated model file."""
        return cls(
            w_in=spec.hidden.weights, b_in=spec.hidden.biases,
            w_out=spec.output_layer.weights, b_out=spec.output_layer.bias,
            input_offset=spec.scaling.input_offset, input_scale=spec.scaling.input_scale,
            output_offset=spec.scaling.output_offset, output_scale=spec.scaling.output_scale,
            form=spec.form, product_scale=spec.scaling.product_scale,
            inputs=tuple(Signal(s.name, s.unit) for s in spec.inputs),
            output=Signal(spec.output.name, spec.output.unit), notes=spec.notes,
        )
