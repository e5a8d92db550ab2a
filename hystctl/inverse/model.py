"""A model's inverse as a model of its own (model-file kind ``inverse``).

``InverseModel(of=forward, method=...)`` maps the forward model's output back to its input:
``predict(z, dt=..., state=...) -> (u, state)``. Two methods:

``numerical``
    exact per-sample solve on the forward operator state (:mod:`hystctl.inverse.numerical`):
    ``forward(inverse(z)) == z`` to rounding, any history; PI, MPIM and RDPI.
``analytic``
    the papers' closed forms: eqs. 16–18 for PI (:func:`hystctl.inverse.pi_inverse`),
    eqs. 19–21 at a causal rate for RDPI (:mod:`hystctl.inverse.analytic`).

Model file::

    kind: inverse
    method: numerical          # or analytic
    model: {kind: mpim, ...}   # the forward model, as its own model file
    notes: free text

The thresholds and weights shown by the base class are the wrapped model's (read-only
copies); ``direction`` is the wrapped model's flipped and ``input``/``output`` are swapped.

State
-----
The state is the *forward* model's state (so a forward run's state can be handed to the
inverse and vice versa), followed for PI/MPIM ``numerical`` by the last solution (the solver's
starting guess). The ``"input"`` convention relaxes the operators at the input that gives the
first target on the forward model's relaxed curve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from hystctl.errors import InputError
from hystctl.inverse.analytic import (
    pi_inverse,
    pi_inverse_state,
    rdpi_analytic,
    rdpi_analytic_state,
)
from hystctl.inverse.numerical import forward_state, numerical_inverse
from hystctl.models.base import HysteresisModel, Signal

__all__ = ["InverseModel", "InverseSchema", "inverse_methods"]


def inverse_methods(model) -> tuple[str, ...]:
    """The methods that invert ``model`` (its class's ``inverse_methods``; none: not
    invertible)."""
    return tuple(getattr(type(model), "inverse_methods", ()))


class InverseSchema(BaseModel):
    """Model file of kind ``inverse``: ``method`` and the wrapped forward ``model`` (a mapping,
    validated as a model file of its own by :mod:`hystctl.files.modelfile`)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["inverse"]
    method: Literal["numerical", "analytic"] = "numerical"
    model: dict[str, Any]
    notes: str = ""
    fit: dict[str, Any] | None = None


@dataclass
class InverseModel(HysteresisModel):
    """The inverse of a forward hysteresis model.

    Attributes
    ----------
    of : HysteresisModel
        The model inverted (a kind whose class lists ``inverse_methods``).
    method : {"numerical", "analytic"}
        How the inverse is computed (module docstring).
    notes : str
        Free text kept in the model file.
    """

    kind: ClassVar[str] = "inverse"
    Schema: ClassVar = InverseSchema

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    direction: str = field(init=False, default="inverse")
    input: Signal = field(init=False, default=None)
    output: Signal = field(init=False, default=None)
    of: HysteresisModel | None = None
    method: str = "numerical"

    def __post_init__(self) -> None:
        if not isinstance(self.of, HysteresisModel) or isinstance(self.of, InverseModel):
            raise InputError(
                "inverse.model: expected a forward model of an invertible kind (pi, mpim, "
                f"rdpi, gpi, preisach, bouc_wen, ...), got {type(self.of).__name__}"
            )
        kind = self.of.kind
        methods = inverse_methods(self.of)
        if not methods:
            raise InputError(f"inverse.model: kind {kind!r} cannot be inverted (its model "
                             "declares no inverse method)")
        if self.method not in methods:
            raise InputError(
                f"inverse.method: {self.method!r} is not available for a {kind} model; valid: "
                f"{', '.join(methods)}"
            )
        self.thresholds = np.array(self.of.thresholds)
        self.weights = np.array(self.of.weights)
        self.direction = "inverse" if self.of.direction == "forward" else "forward"
        self.input = self.of.output
        self.output = self.of.input
        if self.of.play_operators:
            super().__post_init__()

    @property
    def needs_dt(self) -> bool:  # type: ignore[override]
        """An inverse of a rate-dependent model needs the sample time."""
        return self.of.needs_dt

    @classmethod
    def from_schema(cls, spec, build):
        """The inverse of the model file under ``model:``."""
        return cls(of=build("model"), method=spec.method, notes=spec.notes)

    def _initial_state(self, u0: float, convention) -> np.ndarray:
        # u0 is the first *target* (the inverse's first input sample)
        return self._initial_state_from_forward(forward_state(self.of, u0, convention))

    @property
    def _has_guess(self) -> bool:
        return self.method == "numerical" and self.of.kind in ("pi", "mpim")

    def predict(self, u, *, dt: float | None = None, state=None) -> tuple[np.ndarray, np.ndarray]:
        """The wrapped model's input (e.g. V) that produces the target ``u`` (e.g. um).

        As :meth:`HysteresisModel.predict`; ``state`` may also be a plain forward-model state
        (e.g. from ``of.predict``): it is extended to this inverse's state (module docstring).
        """
        if state is not None and not isinstance(state, str):
            st = np.array(state, dtype=float).ravel()
            if st.size == self.of.initial_state(0.0, "zero").size:
                state = self._initial_state_from_forward(st)
        return super().predict(u, dt=dt, state=state)

    def _initial_state_from_forward(self, st: np.ndarray) -> np.ndarray:
        if self._has_guess:
            return np.concatenate([st, [np.nan]])
        if self.method == "analytic" and self.of.kind == "rdpi":
            return rdpi_analytic_state(self.of, st)
        return st

    def _predict(self, z, dt, state):
        if self.method == "numerical":
            return numerical_inverse(self.of, z, dt=dt, state=state)
        if self.of.kind == "pi":
            inv = pi_inverse(self.of)
            x, q = inv.predict(z, state=pi_inverse_state(self.of, state))
            # back to the forward model's state: the same map, applied to the inverse
            return x, pi_inverse_state(inv, q)
        return rdpi_analytic(self.of, z, dt=float(dt), state=state)

    def _params(self) -> dict[str, Any]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        """``{kind: inverse, method: ..., model: {...}}`` (see the module docstring)."""
        d: dict[str, Any] = {"kind": "inverse", "method": self.method, "model": self.of.to_dict()}
        if self.notes:
            d["notes"] = self.notes
        return d
