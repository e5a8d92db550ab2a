"""Stand-in plant steps for ``bench_loop.py``'s breakdown of the DEA loop (not parts of hystctl).

Each is the DEA twin's compiled update (:func:`hystctl.plants.dea_twin.twin_update`) with its
hysteresis changed, run in the same generated loop with the same controller, output step,
parameters and noise, so that the difference of two loops' times is the cost of what was
changed:

* :func:`update_identity`: ``h = V_n`` (no hysteresis, no solve): the loop without the twin's
  per-sample inverse.
* :func:`update_beside`: ``h = V_n`` on the loop's path, and the twin's exact solve
  (:func:`hystctl.inverse.kernels.solve_step_near`) of the same target computed beside it
  on a copy of the operator states kept at the end of the state (``state[4 + m]`` its last
  solution, ``state[5 + m:5 + 2m]`` its operator states; see :func:`beside_state`): the
  solve's work without its latency on the loop's path.

:func:`near_sequence` is the twin's solve alone over a sequence of targets.

They live in a module of their own because the generated loop imports its parts by name
(:func:`hystctl.loop.compiled.loop_for`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.inverse.kernels import solve_step_near

__all__ = ["update_identity", "update_beside", "beside_state", "near_sequence"]


@njit(inline="always", cache=True)
def _linear(state, ad, bd, h):
    x0 = state[0]
    x1 = state[1]
    x2 = state[2]
    state[0] = ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + bd[0] * h
    state[1] = ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + bd[1] * h
    state[2] = ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + bd[2] * h
    state[3] = h


@njit(inline="always", cache=True)
def update_identity(u, state, params):
    """The twin's update with ``h = V_n`` (same parameters as ``twin_update``)."""
    uc = min(max(u[0], params[8]), params[9])
    _linear(state, params[5], params[6], (uc - params[10]) * params[14])


@njit(inline="always", cache=True)
def update_beside(u, state, params):
    """``h = V_n`` on the path; the exact solve of the same target beside it (module doc)."""
    uc = min(max(u[0], params[8]), params[9])
    vn = (uc - params[10]) * params[14]
    m = params[0].shape[0]
    state[4 + m] = solve_step_near(vn, state[4 + m], params[0], params[1], params[2],
                                   params[3], params[4], state[5 + m:5 + 2 * m], True, 1.0)
    _linear(state, params[5], params[6], vn)


def beside_state(twin) -> np.ndarray:
    """The initial state for :func:`update_beside`: the twin's, plus the solve's copy."""
    return np.concatenate([twin.initial_state(), np.zeros(1 + twin.model.n_operators)])


@njit(cache=True)
def near_sequence(target, r, a, g1, g2, g3, s, one_sided, scale, v0):
    """:func:`hystctl.inverse.kernels.solve_step_near` over a sequence of targets (the twin's
    solve alone); returns the solutions (``s`` is not modified)."""
    n = target.shape[0]
    out = np.empty(n)
    s = s.copy()
    v = v0
    for k in range(n):
        v = solve_step_near(target[k], v, r, a, g1, g2, g3, s, one_sided, scale)
        out[k] = v
    return out
