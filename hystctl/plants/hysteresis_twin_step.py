"""Template of the hysteresis twin's compiled update: clip, then one sample of the model.

Copied per model family by :func:`hystctl.models.specialise.specialise` (from
:meth:`hystctl.plants.hysteresis_twin.HysteresisTwin.compiled`), its ``# PARTS`` line replaced
by the import of the family's compiled ``step`` (:mod:`hystctl.models.compiled`), so that numba
inlines it into the loop. As written here the physics is the null model.
"""

from __future__ import annotations

from numba import njit

from hystctl.models.nulls import null_step as model_step  # PARTS

__all__ = ["twin_update"]


@njit(inline="always", cache=True)
def twin_update(u, state, params):
    """Clip, one sample of the model; ``params = (u_min, u_max, sigma_abs, model params)``,
    ``state = [h, the model's compiled state...]``."""
    uc = min(max(u[0], params[0]), params[1])
    state[0] = model_step(uc, state[1:], params[3])
