"""The cross-coupling rate-dependent PI model, CRPI (piezo eq. 9): ``H1[u] + H2[F] + lambda``.

.. math:: z(t) = H_1[u](t) + H_2[F](t) + \\lambda[u, F](t)

* ``H1`` (eq. 6): the voltage hysteresis, a rate-dependent PI model (kind ``rdpi``) or, for
  comparison, a classical one (``pi``, eq. 5), input ``u`` [V];
* ``H2`` (eq. 7): the load hysteresis, the same structure on the load: a kind ``rdpi`` (or
  ``pi``) model whose input is ``F`` [N] (its weights ``m_i dF/dt + c_i`` are eq. 6's with
  ``F`` for ``u``; there is no separate kind for it);
* ``lambda`` (eq. 8): the coupling network (:class:`~hystctl.models.network.CouplingNetwork`),
  or none (``H1 + H2`` alone: the comparison models without coupling).

``predict`` takes shape (n, 2), columns ``u`` and ``F``. The state is ``H1``'s followed by
``H2``'s (the network has none).

Model file (kind ``crpi``)::

    kind: crpi
    h1: {kind: rdpi, input: {name: u, unit: V}, ...}         # a model file of its own
    h2: {kind: rdpi, input: {name: F, unit: N}, ...}
    coupling: {kind: coupling, ...}                          # optional

The schema is by hand: its keys are model files of their own (and no ``input``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, Signal
from hystctl.models.network import CouplingNetwork
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel

__all__ = ["CRPIModel", "CRPISchema"]


class CRPISchema(BaseModel):
    """Model file of kind ``crpi``: ``h1``, ``h2`` and ``coupling`` are model files of their own
    (validated by :mod:`hystctl.files.modelfile` with their own line numbers)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["crpi"]
    direction: Literal["forward"] = "forward"
    output: dict[str, str] | None = None
    h1: dict[str, Any]
    h2: dict[str, Any]
    coupling: dict[str, Any] | None = None
    notes: str = ""
    fit: dict[str, Any] | None = None


@dataclass
class CRPIModel(HysteresisModel):
    """``z = H1[u] + H2[F] + lambda(u, F)`` (eq. 9).

    Attributes
    ----------
    h1 : PIModel or RDPIModel
        Voltage hysteresis, input ``u`` [V].
    h2 : PIModel or RDPIModel
        Load hysteresis, input ``F`` [N].
    coupling : CouplingNetwork or None
        The coupling term; None for ``H1 + H2`` alone.
    """

    kind: ClassVar[str] = "crpi"
    n_inputs: ClassVar[int] = 2
    Schema: ClassVar = CRPISchema

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = field(init=False, repr=False, default=None)
    h1: HysteresisModel | None = None
    h2: HysteresisModel | None = None
    coupling: CouplingNetwork | None = None

    def __post_init__(self) -> None:
        for name in ("h1", "h2"):
            m = getattr(self, name)
            if not isinstance(m, PIModel | RDPIModel):
                raise InputError(f"crpi.{name}: expected a pi or rdpi model, got "
                                 f"{type(m).__name__ if m is not None else 'nothing'}")
            if m.direction != "forward":
                raise InputError(f"crpi.{name}: must be a forward model")
        if self.coupling is not None and not isinstance(self.coupling, CouplingNetwork):
            raise InputError(f"crpi.coupling: expected a coupling network, got "
                             f"{type(self.coupling).__name__}")
        self.thresholds = np.array(self.h1.thresholds)
        self.weights = np.array(self.h1.weights)
        if self.input.name == "u" and not self.input.unit:
            self.input = self.h1.input
        if self.output.name == "y" and not self.output.unit:
            self.output = self.h1.output

    @property
    def needs_dt(self) -> bool:  # type: ignore[override]
        """A rate-dependent part needs the sample time."""
        return bool(self.h1.needs_dt or self.h2.needs_dt)

    @property
    def inputs(self) -> tuple[Signal, Signal]:
        """``(u, F)``: the inputs of ``h1`` and ``h2``."""
        return (self.h1.input, self.h2.input)

    def split_state(self, state) -> tuple[np.ndarray, np.ndarray]:
        """``(h1 state, h2 state)`` of a CRPI state."""
        n1 = self.h1.initial_state(0.0).size
        return state[:n1], state[n1:]

    def initial_state(self, u0=0.0, convention="zero") -> np.ndarray:
        """``h1``'s state at ``u0[0]`` followed by ``h2``'s at ``u0[1]`` (a row ``(u, F)``)."""
        row = np.ravel(np.asarray(u0, dtype=float))
        u_0, f_0 = (row[0], row[1]) if row.size >= 2 else (float(row[0]) if row.size else 0.0,
                                                           0.0)
        if not isinstance(convention, str):
            raise InputError("crpi: an initial state array is passed as predict(state=...)")
        return np.concatenate([self.h1.initial_state(u_0, convention),
                               self.h2.initial_state(f_0, convention)])

    def _predict(self, x, dt, state):
        s1, s2 = self.split_state(state)
        z1, s1 = self.h1.predict(x[:, 0], dt=dt, state=s1)
        z2, s2 = self.h2.predict(x[:, 1], dt=dt, state=s2)
        z = z1 + z2
        if self.coupling is not None:
            z = z + self.coupling.predict(x)[0]
        return z, np.concatenate([s1, s2])

    def without_coupling(self) -> CRPIModel:
        """``H1 + H2`` alone (the comparison model)."""
        return CRPIModel(h1=self.h1, h2=self.h2, coupling=None, output=self.output,
                         notes="H1 + H2 without the coupling term")

    def _params(self) -> dict[str, Any]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        """``{kind: crpi, h1: {...}, h2: {...}, coupling: {...}}``."""
        d: dict[str, Any] = {"kind": "crpi", "direction": "forward",
                             "output": {"name": self.output.name, "unit": self.output.unit},
                             "h1": self.h1.to_dict(), "h2": self.h2.to_dict()}
        if self.coupling is not None:
            d["coupling"] = self.coupling.to_dict()
        if self.notes:
            d["notes"] = self.notes
        return d

    @classmethod
    def from_schema(cls, spec, build):
        """The CRPI model of a validated model file (its parts built as model files)."""
        out = spec.output or {}
        return cls(h1=build("h1"), h2=build("h2"),
                   coupling=build("coupling") if spec.coupling is not None else None,
                   output=Signal(out.get("name", "y"), out.get("unit", "")), notes=spec.notes)
