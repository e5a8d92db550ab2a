"""Modified Prandtl–Ishlinskii model, MPIM (DEA paper eqs. 2–4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from hystctl.errors import InputError
from hystctl.models.base import HysteresisModel, Signal
from hystctl.operators import one_sided_play_sum

__all__ = ["MPIM", "TABLE_I"]


@dataclass
class MPIM(HysteresisModel):
    """Cubic polynomial plus one-sided play operators (DEA eq. 4).

    .. math:: V(k) = g_1 y^3(k) + g_2 y(k) + g_3 + \\sum_i a_i F_{r_i}[y](k)

    In the DEA paper the model is identified *inverse*: input ``y`` = displacement
    (normalized), output ``V`` = voltage (normalized), and used directly as the feedforward
    compensator (DIHC). ``weights`` are the ``a_i``.

    The ``r = 0`` one-sided play equals its input, so ``g2`` and the ``a`` of a zero threshold
    act only as their sum; identification merges them (see :mod:`hystctl.identify`).

    Attributes
    ----------
    thresholds : ndarray, shape (m,)
        ``r_i`` in input units.
    weights : ndarray, shape (m,)
        ``a_i`` in output units per input unit.
    poly : ndarray, shape (3,)
        ``[g1, g2, g3]``.
    """

    kind: ClassVar[str] = "mpim"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical",)
    play_operators: ClassVar[bool] = True

    poly: np.ndarray = field(default_factory=lambda: np.zeros(3), metadata={"file": dict(
        required=True, min_length=3, max_length=3)})

    @property
    def n_parameters(self) -> int:
        """Identified parameters: the cubic's three and the weights (a zero threshold's
        weight merged into ``g2``)."""
        return 3 + self.n_operators - int(self.thresholds[0] == 0.0)

    def _check(self) -> None:
        self.poly = np.asarray(self.poly, dtype=float).ravel()
        if self.poly.shape != (3,) or not np.all(np.isfinite(self.poly)):
            raise InputError("mpim.poly: expected three finite numbers [g1, g2, g3]")

    def _predict(self, u, dt, state):
        g1, g2, g3 = self.poly
        z, s = one_sided_play_sum(u, self.thresholds, self.weights, state)
        return g1 * u**3 + g2 * u + g3 + z, s

    def linear_gain(self) -> float:
        """``g2`` plus the weight of a zero-threshold operator: the identifiable linear term."""
        zero = self.thresholds == 0.0
        return float(self.poly[1] + self.weights[zero].sum())

    def min_slope(self, lo: float, hi: float) -> float:
        """Smallest slope ``dV/dy`` on ``[lo, hi]`` over every possible operator history.

        An operator's output moves with slope 1 when it is pushed and 0 otherwise; the worst
        case counts every negative weight as pushed and every positive one as not, except a
        zero threshold (always pushed). The model is strictly increasing on the range for any
        history when this is positive.
        """
        g1, g2, _ = self.poly
        a = self.weights
        zero = self.thresholds == 0.0
        worst = g2 + a[zero].sum() + a[~zero & (a < 0)].sum()
        # 3 g1 y^2 on [lo, hi]: extreme at an end or at 0
        ys = np.array([lo, hi] + ([0.0] if lo < 0.0 < hi else []))
        return float(worst + np.min(3.0 * g1 * ys**2))


#: Table I of the DEA paper (normalized displacement -> normalized voltage).
TABLE_I = MPIM(
    thresholds=np.array([0.0, 0.1, 0.2, 0.4, 0.9]),
    weights=np.array([-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]),
    poly=np.array([-0.2657, 2.1901, 0.0012]),
    direction="inverse",
    input=Signal("y", "normalized displacement"),
    output=Signal("V", "normalized voltage"),
    notes="DEA paper, Table I (published values)",
)
