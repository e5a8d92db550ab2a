"""Template of the two-level controller step with a model family's feedforward.

Copied per family by :func:`hystctl.models.specialise.specialise` (from
:func:`hystctl.controllers.families.family_feedforward`), its ``# PARTS`` lines replaced by
the imports of the family's compiled ``step`` and ``solve`` (:mod:`hystctl.models.compiled`),
so that numba inlines them into the loop. As written here the feedforward is the null model.
"""

from __future__ import annotations

from numba import njit

from hystctl.controllers.two_level import reference_n, two_level_tail
from hystctl.models.nulls import null_solve as model_solve  # PARTS
from hystctl.models.nulls import null_step as model_step  # PARTS

__all__ = ["family_ff_step"]


@njit(inline="always", cache=True)
def family_ff_step(ref, k, y, state, p, out):
    """The two-level step with the family's feedforward (``controller_step`` interface).

    ``p[0]`` is the :class:`~hystctl.controllers.two_level.ControllerParams`, ``p[1]`` the
    ``mode`` (1: evaluate an inverse-direction model, 2: invert a forward one) and ``p[2]``
    the model's parameters (one tuple); ``state = [I, v_ff_prev, the model's compiled
    state...]``.
    """
    r_n = reference_n(ref, k, p[0])
    s = state[2:]
    if p[1] == 1:
        ff = model_step(r_n, s, p[2])
    else:
        ff = model_solve(r_n, s, p[2])
        state[1] = ff
    two_level_tail(r_n, ff, y, state, p[0], out)
