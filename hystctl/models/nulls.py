"""The null model's compiled maps (``y = u``), the default parts of the model templates."""

from __future__ import annotations

from numba import njit

__all__ = ["null_step", "null_solve"]


@njit(inline="always", cache=True)
def null_step(u, state, params):
    """``y = u``; no state."""
    return u


@njit(inline="always", cache=True)
def null_solve(z, state, params):
    """``u = z``; no state."""
    return z
