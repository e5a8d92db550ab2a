"""Template of a model's compiled sequences: its per-sample step or solve over a whole signal.

Copied per model family by :func:`hystctl.models.specialise.specialise` (from
:meth:`hystctl.models.compiled.CompiledModel.sequences`), its ``# PARTS`` lines replaced by
the imports of the family's ``step`` and ``solve`` (:mod:`hystctl.models.compiled`), so that
numba inlines them and caches the result. As written here it runs the null model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.models.nulls import null_solve as model_solve  # PARTS
from hystctl.models.nulls import null_step as model_step  # PARTS

__all__ = ["forward", "inverse"]


@njit(cache=True)
def forward(u, state, params):
    """``model_step`` over ``u`` (``state`` is copied); returns ``(y, state)``."""
    out = np.empty(u.shape[0])
    s = state.copy()
    for k in range(u.shape[0]):
        out[k] = model_step(u[k], s, params)
    return out, s


@njit(cache=True)
def inverse(z, state, params):
    """``model_solve`` over the targets ``z`` (``state`` is copied).

    Returns ``(u, state, bad)``: ``bad`` is the first sample without a solution (the solve
    returned NaN; -1: none), where ``u`` and ``state`` stop.
    """
    out = np.empty(z.shape[0])
    s = state.copy()
    for k in range(z.shape[0]):
        x = model_solve(z[k], s, params)
        if x != x:
            return out, s, k
        out[k] = x
    return out, s, -1
