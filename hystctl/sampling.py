"""Sample times: one check, used by every part and loop."""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError

__all__ = ["check_dt"]


def check_dt(dt: float) -> float:
    """Return ``dt`` as float or raise: a sample time must be finite and > 0 (s)."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt: expected a sample time in s, got {dt!r}") from None
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt: the sample time must be a finite number > 0 s, got {dt}")
    return dt
