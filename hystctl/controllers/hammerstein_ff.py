"""Kind ``hammerstein_ff``: the inverse of a Hammerstein model as feedforward.

``u = H^{-1}[(A/B) r]`` (:func:`hystctl.inverse.dynamics.hammerstein_feedforward`): the
dynamics inverted over one period of the periodic reference (a preview, stable whatever the
zeros), then the hysteresis inverted exactly; optional PI feedback ``kp + ki/s`` on top (DEA
eq. 8 units, as ``combined``). The feedforward needs the whole period in advance, so it is
computed once before the run, in normalized units (the model's, as identified by ``hystctl
identify --dynamics`` on the twin's normalized data), and played as a table in the compiled
loop: the machinery of :class:`~hystctl.controllers.ilc.IterativeLearning` with the table
computed instead of learned (``iterations: N > 0`` refines it by learning, from there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from hystctl.controllers.ilc import IterativeLearning
from hystctl.controllers.params import param, spec_model
from hystctl.errors import HystctlError, InputError, SpecError
from hystctl.learning.table import one_period

__all__ = ["HammersteinFeedforward", "HammersteinFFSpec"]


@dataclass
class HammersteinFeedforward(IterativeLearning):
    """Hammerstein-inverse feedforward (module docstring), optionally with PI feedback.

    Parameters
    ----------
    model : HammersteinModel
        Forward, in the normalized units of ``normalization`` (V_n -> y_n).
    kp, ki : float
        PI gains (normalized); 0 and 0 for feedforward alone.
    inverse_hz : float
        Cut-off of the dynamics inverse in Hz.
    """

    kind: ClassVar[str] = "hammerstein_ff"

    #: not parameters of this kind: the base is the PI of kp, ki, and the table is computed
    #: from the model (refined by learning when iterations > 0)
    base: Any = None
    table: Any = None
    #: the learning law's other settings stay the ILC defaults (a spec cannot set them here)
    q_order: int = 2
    learn: str = "inverse"
    lead_s: float = 0.0
    periods: int = 3
    force: bool = False
    kp: float = param(0.0, ge=0, description="PI feedback on top (0: feedforward only)")
    ki: float = param(0.0, ge=0)
    inverse_hz: float = param(20.0, gt=0, description="harmonics of the reference above it are "
                              "dropped in the dynamics inverse [Hz]")
    iterations: int = param(0, ge=0, le=500, description="ILC refinement (0: none)")

    def __post_init__(self) -> None:
        if getattr(self.model, "kind", None) != "hammerstein":
            raise InputError("hammerstein_ff.model: needs a model of kind hammerstein "
                             "(hystctl identify --dynamics ...)")
        # the PI alone is the base: with kp = ki = 0 it commands u_zero (V_n = 0)
        self.base = {"kind": "pi", "kp": float(self.kp), "ki": float(self.ki)}
        super().__post_init__()

    @classmethod
    def check_run(cls, ctrl_spec, *, dt: float, frequency, reference, where, **kw) -> None:
        """Spec-time check: a whole number of samples per period (the table's length)."""
        try:
            one_period(np.asarray(reference, dtype=float), frequency, dt)
        except HystctlError as exc:
            raise SpecError(f"{where(('reference',))}: reference: {exc.message}") from None

    def feedforward_table(self, r_period: np.ndarray, dt: float) -> np.ndarray:
        """The table of one period ``r_period`` [mm]: ``u_ff - u_zero`` in kV."""
        from hystctl.inverse.dynamics import hammerstein_feedforward

        nz = self.normalization
        v = hammerstein_feedforward(self.model, nz.y_to_n(np.asarray(r_period, dtype=float)),
                                    dt=dt, q_hz=self.inverse_hz)
        return nz.u_span * v

    def to_dict(self) -> dict[str, Any]:
        """Plain-data parameters (``meta.json``)."""
        return {**super().to_dict(), "kind": self.kind, "kp": self.kp, "ki": self.ki,
                "inverse_hz": self.inverse_hz, "model": self.model.to_dict()}


HammersteinFeedforward.Spec = HammersteinFFSpec = spec_model(HammersteinFeedforward,
                                                              "HammersteinFFSpec")
