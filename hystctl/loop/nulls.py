"""The parts that do nothing: the controller of an open-loop run, and the template's plant.

``null_step`` is the controller step of a run without a controller (a ``drive:`` applied as
is, or a plant's :meth:`~hystctl.plants.Plant.respond`): it commands no input, so every plant
input comes from the exogenous signals. ``null_output``/``null_update`` are a plant with no
state whose outputs are zero; they exist so that :mod:`hystctl.loop.template` is a complete,
importable loop.
"""

from __future__ import annotations

from numba import njit

__all__ = ["null_step", "null_output", "null_update", "NULL_PARAMS"]

#: parameters of the null parts (numba needs a typed, non-empty tuple)
NULL_PARAMS = (0.0,)


@njit(inline="always", cache=True)
def null_step(ref, k, y, state, params, out):
    """A controller that commands nothing (``out`` has no entry to set)."""


@njit(inline="always", cache=True)
def null_output(state, params, noise, k, y):
    """A plant whose outputs are all zero."""
    for i in range(y.shape[0]):
        y[i] = 0.0


@njit(inline="always", cache=True)
def null_update(u, state, params):
    """A plant without state."""
