"""Normalized units: the map between physical units and the [0, 1] ranges of a paper's model.

The DEA paper identifies its MPIM in normalized units (Table I). A plant that works in such
units declares its :class:`Normalization` (the DEA twin: ``V_n = (U - 0.5 kV) / 3 kV``,
``y_n = y / y_range``); a model identified from normalized data and the controllers that use
it must share it. There is no default: it belongs to the plant or the model that uses it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hystctl.errors import InputError

__all__ = ["Normalization", "IDENTITY"]


@dataclass(frozen=True)
class Normalization:
    """``u_n = (u - u_zero) / u_span`` and ``y_n = (y - y_zero) / y_range``.

    Attributes
    ----------
    u_zero : float
        Input at ``u_n = 0``, in input units (the DEA twin: 0.5 kV, the lowest actuated voltage).
    u_span : float
        Input per normalized unit (the DEA twin: 3.0 kV, so ``u_n = 1`` is 3.5 kV).
    y_zero : float
        Output at ``y_n = 0``, in output units (the DEA twin: 0 mm, the rest position).
    y_range : float
        Output per normalized unit (the DEA twin: the calibration response's range in mm).
    """

    u_zero: float
    u_span: float
    y_zero: float
    y_range: float

    def __post_init__(self) -> None:
        for name in ("u_zero", "u_span", "y_zero", "y_range"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"normalization.{name}: must be a finite number")
        if self.u_span <= 0 or self.y_range <= 0:
            raise InputError(
                "normalization: u_span and y_range must be > 0, got "
                f"u_span={self.u_span}, y_range={self.y_range}"
            )

    def u_to_n(self, u):
        """Normalized input from ``u`` in input units."""
        return (u - self.u_zero) / self.u_span

    def u_from_n(self, v):
        """Input in input units from normalized ``v``."""
        return self.u_zero + self.u_span * v

    def y_to_n(self, y):
        """Normalized output from ``y`` in output units."""
        return (y - self.y_zero) / self.y_range

    def y_from_n(self, y_n):
        """Output in output units from normalized ``y_n``."""
        return self.y_zero + self.y_range * y_n

    def to_dict(self) -> dict[str, float]:
        """Plain floats."""
        return {k: float(v) for k, v in asdict(self).items()}


#: no normalization: the normalized units are the physical ones
IDENTITY = Normalization(0.0, 1.0, 0.0, 1.0)
