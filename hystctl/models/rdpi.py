"""Rate-dependent Prandtl–Ishlinskii model (piezo paper eq. 6).

The model file's keys are derived from the fields but for ``weights``, written ``offsets``
(the paper's name), after ``slopes``: :func:`_schema` names that one key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import njit
from pydantic import BaseModel, Field

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, derived_keys, derived_schema
from hystctl.operators import play_step

__all__ = ["RDPIModel", "rate_step"]


@njit(inline="always", cache=True)
def rate_step(u: float, u_prev: float, d_prev: float, dt: float, alpha: float) -> float:
    """Causal rate estimate ``du/dt`` at one sample, in input units per second.

    Backward difference ``(u(k) - u(k-1)) / dt`` passed through a first-order low-pass
    ``d(k) = d(k-1) + alpha (raw - d(k-1))`` with ``alpha = dt / (tau + dt)``; ``alpha = 1``
    (``tau = 0``) is the plain difference. Before the first sample (``u_prev`` is NaN) the
    rate is 0.
    """
    if u_prev != u_prev:  # NaN: no previous sample
        return 0.0
    raw = (u - u_prev) / dt
    return d_prev + alpha * (raw - d_prev)


@njit(cache=True)
def _rdpi_kernel(u, r, k, a, bias, dt, alpha, s):
    n = u.shape[0]
    m = r.shape[0]
    out = np.empty(n)
    s = s.copy()
    u_prev = s[m]
    d_prev = s[m + 1]
    for t in range(n):
        ut = u[t]
        d = rate_step(ut, u_prev, d_prev, dt, alpha)
        acc = bias
        for j in range(m):
            s[j] = play_step(ut, r[j], s[j])
            acc += (k[j] * d + a[j]) * s[j]
        out[t] = acc
        u_prev = ut
        d_prev = d
    s[m] = u_prev
    s[m + 1] = d_prev
    return out, s


@dataclass
class RDPIModel(HysteresisModel):
    """Rate-dependent PI model with dynamic weights ``w_i = k_i du/dt + a_i`` (eq. 6).

    .. math:: z(k) = \\sum_i (k_i \\dot u(k) + a_i)\\, p_{r_i}[u](k) + z_b

    ``du/dt`` is estimated causally from the samples (:func:`rate_step`: backward difference,
    optionally low-pass filtered with time constant ``rate_tau``). At zero rate the model is
    the classical PI model with weights ``a_i``.

    Attributes
    ----------
    thresholds : ndarray, shape (m,)
        ``r_i`` in input units (V).
    weights : ndarray, shape (m,)
        ``a_i``, the rate-independent part of each weight ("offsets" in the paper and in the
        model file), output units per input unit.
    slopes : ndarray, shape (m,)
        ``k_i``, output units per input unit per (input unit / s).
    bias : float
        Output offset.
    rate_tau : float
        Time constant of the rate filter in s (0: plain backward difference).

    Notes
    -----
    The state is ``m`` operator values followed by the previous input sample and the previous
    rate estimate (``NaN, 0`` before the first sample).
    """

    kind: ClassVar[str] = "rdpi"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical", "analytic")
    play_operators: ClassVar[bool] = True
    needs_dt: ClassVar[bool] = True

    slopes: np.ndarray = field(default_factory=lambda: np.zeros(0), metadata={"file": dict(
        required=True, min_length=1)})
    bias: float = 0.0
    rate_tau: float = field(default=0.0, metadata={"file": dict(ge=0.0)})

    @property
    def n_parameters(self) -> int:
        """Identified parameters: slopes, offsets and the output offset."""
        return 2 * self.n_operators + 1

    def _check(self) -> None:
        self.slopes = np.atleast_1d(np.asarray(self.slopes, dtype=float))
        if self.slopes.shape != self.thresholds.shape or not np.all(np.isfinite(self.slopes)):
            raise InputError(
                f"rdpi.slopes: expected {self.thresholds.size} finite values (one per threshold)"
            )
        self.bias = float(self.bias)
        self.rate_tau = float(self.rate_tau)
        if not np.isfinite(self.rate_tau) or self.rate_tau < 0:
            raise InputError("rdpi.rate_tau: must be a time constant >= 0 s")

    def alpha(self, dt: float) -> float:
        """Filter coefficient of :func:`rate_step` for sample time ``dt``."""
        return dt / (self.rate_tau + dt)

    def _initial_state(self, u0, convention):
        from hystctl.operators import initial_state

        ops = initial_state(self.thresholds, u0, convention)
        return np.concatenate([ops, [np.nan, 0.0]])

    def _predict(self, u, dt, state):
        return _rdpi_kernel(
            u, self.thresholds, self.slopes, self.weights, self.bias, float(dt),
            self.alpha(float(dt)), state,
        )

    def weights_at(self, rate: float) -> np.ndarray:
        """Dynamic weights ``k_i * rate + a_i`` at a given ``du/dt`` (input units / s)."""
        return self.slopes * rate + self.weights

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        # The paper's names: the rate-independent part of each weight is its "offset".
        d["offsets"] = d.pop("weights")
        return d


def _schema() -> type[BaseModel]:
    """Model file of kind ``rdpi``: ``slopes`` (k_i), ``offsets`` (a_i, the ``weights``),
    ``bias``, ``rate_tau``."""
    own = derived_keys(RDPIModel)
    return derived_schema(RDPIModel, {
        "slopes": own.pop("slopes"),
        "weights": (list[float], Field(min_length=1, alias="offsets")), **own})


RDPIModel.Schema = _schema()
