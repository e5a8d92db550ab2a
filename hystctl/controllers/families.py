"""Feedforward from a model family (generalized PI, Preisach, Bouc–Wen, ...), compiled and in
Python.

The DEA paper's two-level structure (:mod:`hystctl.controllers.two_level`) with a family's
model as the feedforward ``FF``: an inverse-direction model (identified output -> input, as
DIHC) is *evaluated* on the normalized reference; a forward model is *inverted* sample by sample
with its exact solve. Both come from the model itself (:meth:`~hystctl.models.base.
HysteresisModel.compiled`, :mod:`hystctl.models.compiled`): the compiled step is one template,
:func:`hystctl.controllers.family_step.family_ff_step`, specialised to the family's maps; the
Python step :meth:`FamilyFF.python_step` runs the same maps one sample at a time (the
reference the compiled loop is tested against).

Parameters of a step: ``p[0]`` the :class:`~hystctl.controllers.two_level.ControllerParams`
(with ``ff.mode = FF_NONE``), then ``mode`` (``FF_EVAL``/``FF_INVERT``) and the model's
parameters (``p[1:]``).
Controller state: ``[I, v_ff_prev, the model's compiled state...]`` (the model's state and the
maps' scratch, e.g. the Preisach band ramps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hystctl.controllers import family_step
from hystctl.controllers.two_level import FF_EVAL, FF_INVERT
from hystctl.errors import InputError, NotInvertibleError
from hystctl.inverse.families import family_solver
from hystctl.inverse.numerical import OPERATOR_KINDS
from hystctl.models.base import HysteresisModel
from hystctl.models.compiled import CompiledModel
from hystctl.models.nulls import null_solve
from hystctl.models.specialise import specialise

__all__ = ["FamilyFF", "family_feedforward"]


@dataclass
class FamilyFF:
    """A family model prepared as the feedforward of a two-level controller.

    Attributes
    ----------
    mode : int
        ``FF_EVAL`` (evaluate an inverse-direction model) or ``FF_INVERT``.
    model : HysteresisModel
        The model applied (the wrapped one of a ``kind: inverse``).
    maps : CompiledModel
        The model's compiled maps and parameters.
    step : numba dispatcher
        The compiled controller step (the template specialised to the family).
    params : tuple
        The family's part of the step's parameters (``p[1:]``: mode, model parameters).
    n_states : int
        Feedforward states kept after ``[I, v_ff_prev]``.
    """

    mode: int
    model: Any
    maps: CompiledModel
    step: Any
    params: tuple
    n_states: int

    def initial_state(self) -> np.ndarray:
        """The feedforward's state at rest: the model's ``"zero"`` state (plus scratch)."""
        return self.maps.state(self.model.initial_state(0.0, "zero"))

    def python_step(self, r_n: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        """One sample in Python: the feedforward value and the new state (a new array)."""
        st = np.array(state, dtype=float)
        if self.mode == FF_EVAL:
            v = self.maps.step(float(r_n), st, self.maps.params)
        else:
            v = self.maps.solve(float(r_n), st, self.maps.params)
        return float(v), st


def _is_family(model) -> bool:
    # the two-level step has its own feedforward for the operator kinds (PI, MPIM, RDPI);
    # every other kind that hands out compiled maps is a family
    return (isinstance(model, HysteresisModel) and model.kind not in OPERATOR_KINDS
            and type(model).compiled is not HysteresisModel.compiled)


def family_feedforward(model) -> FamilyFF | None:
    """The feedforward of a family model, or None for another kind (module docstring).

    Raises
    ------
    NotInvertibleError
        A forward model without an inverse (the reason, from the family's check).
    """
    direction = getattr(model, "direction", None)
    if getattr(model, "kind", None) == "inverse" and hasattr(model, "of"):
        model = model.of
        direction = "inverse" if getattr(model, "direction", None) == "inverse" else "forward"
    if not _is_family(model):
        return None
    mode = FF_EVAL if direction == "inverse" else FF_INVERT
    try:
        if mode == FF_INVERT:
            model.check_inverse()
            maps = family_solver(model)
        else:
            maps = model.compiled()
    except NotInvertibleError as exc:
        raise NotInvertibleError(f"feedforward.model: {exc.message}") from None
    except InputError as exc:
        raise InputError(f"feedforward.model: {exc.message}") from None
    made = specialise(family_step, prefix="family_ff", model_step=maps.step,
                      model_solve=maps.solve or null_solve)
    n_states = maps.state(model.initial_state(0.0, "zero")).size
    return FamilyFF(mode, model, maps, made.family_ff_step, (mode, maps.params), n_states)
