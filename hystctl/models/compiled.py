"""A model's compiled per-sample maps: what the twin, the feedforward and the inverse run.

A model family hands out its compiled maps through :meth:`HysteresisModel.compiled`, a
:class:`CompiledModel`; every part that runs a model per sample is written once against it
and specialised to the family by :func:`hystctl.models.specialise.specialise`: the hysteresis
twin (:mod:`hystctl.plants.hysteresis_twin`), the family feedforward of the two-level
controller (:mod:`hystctl.controllers.families`) and the exact numerical inverse
(:meth:`CompiledModel.sequences`, :func:`hystctl.inverse.numerical.numerical_inverse`).

The interface, both compiled with ``@njit(inline="always")``::

    step(u, state, params) -> y       one sample of the forward map: output at input u,
                                      state advanced in place
    solve(z, state, params) -> u      one sample of the exact inverse: the input whose output
                                      is z from this state (NaN: no input reaches it), state
                                      advanced as step(u) would

``state`` is a flat float array: the model's own state (:meth:`HysteresisModel.initial_state`)
followed by ``extra`` values of the compiled maps (scratch, the solver's last solution);
``params`` is a tuple of numbers and float arrays (nested tuples allowed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hystctl.models import sequence_template
from hystctl.models.nulls import null_solve
from hystctl.models.specialise import specialise

__all__ = ["CompiledModel"]

def _no_extra(state: np.ndarray) -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class CompiledModel:
    """A model family's compiled maps and one model's parameters (module docstring).

    Attributes
    ----------
    step : numba dispatcher
        ``step(u, state, params) -> y``.
    solve : numba dispatcher or None
        ``solve(z, state, params) -> u``; None for a model without an exact inverse.
    params : tuple
        The model's parameters, as the maps read them.
    extra : callable
        ``extra(model_state) -> ndarray``: the values the compiled state keeps after the
        model's own state, for a given model state (default none).
    """

    step: Callable
    solve: Callable | None
    params: tuple
    extra: Callable[[np.ndarray], np.ndarray] = field(default=_no_extra)

    def state(self, model_state) -> np.ndarray:
        """The compiled state for a model state: ``[model state, extra(model state)]``."""
        st = np.ascontiguousarray(model_state, dtype=float).ravel()
        return np.concatenate([st, np.asarray(self.extra(st), dtype=float)])

    def sequences(self):
        """The generated module of :mod:`hystctl.models.sequence_template` for this family:
        ``forward(u, state, params) -> (y, state)`` and ``inverse(z, state, params) ->
        (u, state, bad)`` (compiled on first use, cached on disk)."""
        return specialise(sequence_template, prefix="model",
                          model_step=self.step, model_solve=self.solve or null_solve)
