"""Classical Prandtl–Ishlinskii model (piezo paper eq. 5) with input and output offsets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from hystctl.models.base import HysteresisModel
from hystctl.models.compiled import CompiledModel
from hystctl.models.gpi import gpi_step
from hystctl.operators import play_sum

__all__ = ["PIModel"]


@dataclass
class PIModel(HysteresisModel):
    """Classical PI model: weighted symmetric plays plus offsets.

    .. math:: z(k) = \\sum_i w_i\\, p_{r_i}[u - u_b](k) + z_b

    with ``p_r`` the play operator of eq. (4), ``u_b = input_bias`` and ``z_b = bias``.
    The input offset exists so that the analytical inverse of a PI model
    (:func:`hystctl.inverse.pi_inverse`) is again a PI model.

    Attributes
    ----------
    thresholds : ndarray, shape (m,)
        ``r_i`` in input units (e.g. V).
    weights : ndarray, shape (m,)
        ``w_i`` in output units per input unit (e.g. um/V).
    bias : float
        Output offset ``z_b`` in output units.
    input_bias : float
        Input offset ``u_b`` in input units.
    """

    kind: ClassVar[str] = "pi"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical", "analytic")
    play_operators: ClassVar[bool] = True

    bias: float = 0.0
    input_bias: float = 0.0

    @property
    def n_parameters(self) -> int:
        """Identified parameters: weights and the output offset."""
        return self.n_operators + 1

    def _check(self) -> None:
        self.bias = float(self.bias)
        self.input_bias = float(self.input_bias)

    def _predict(self, u, dt, state):
        z, s = play_sum(u - self.input_bias, self.thresholds, self.weights, state)
        return z + self.bias, s

    def _initial_state(self, u0, convention):
        from hystctl.operators import initial_state

        return initial_state(self.thresholds, u0 - self.input_bias, convention)

    def compiled(self) -> CompiledModel:
        """:func:`pi_map`: eq. (G1) without the input polynomial, on ``u - input_bias``.

        No compiled solve: the exact inverse of PI is :mod:`hystctl.inverse.numerical`'s (and
        the analytic one, eqs. 16-18)."""
        params = (np.ascontiguousarray(self.thresholds), np.ascontiguousarray(self.weights),
                  np.zeros(1), float(self.bias), float(self.input_bias))
        return CompiledModel(pi_map, None, params)

    def cumulative_weights(self) -> np.ndarray:
        """``sum_{j<=i} w_j``: the slope of each branch segment (eq. 18's denominators)."""
        return np.cumsum(self.weights)


@njit(inline="always", cache=True)
def pi_map(u, state, params):
    """One sample of eq. (5) with offsets (:mod:`hystctl.models.compiled`);
    ``params = (r, w, 0, z_b, u_b)``."""
    return gpi_step(u - params[4], params[0], params[1], params[2], params[3], state)
