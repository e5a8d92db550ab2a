"""Sample times: one check, used by every part and loop."""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError

__all__ = ["check_dt", "same_dt", "format_dts", "DT_REL_TOL"]

#: relative tolerance of two sample times that are "the same": a recording's sample time is
#: the median step of its time column, and a column written with 12 significant digits
#: (a common CSV default) gives steps with relative errors up to about 1e-9 * t / Ts; 1e-6
#: accepts those for records of up to ~1000 samples per digit lost and still tells 1 kHz
#: from 1.001 kHz
DT_REL_TOL = 1e-6


def check_dt(dt: float) -> float:
    """Return ``dt`` as float or raise: a sample time must be finite and > 0 (s)."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"dt: expected a sample time in s, got {dt!r}") from None
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt: the sample time must be a finite number > 0 s, got {dt}")
    return dt


def same_dt(a: float, b: float, rel: float = DT_REL_TOL) -> bool:
    """Whether two sample times (s) agree to the relative tolerance :data:`DT_REL_TOL`."""
    a, b = float(a), float(b)
    return abs(a - b) <= rel * max(abs(a), abs(b))


def format_dts(*dts: float) -> list[str]:
    """The sample times (s) printed with the fewest significant digits (at least 6) that tell
    the different ones apart (``0.00133333`` and ``0.00133334`` rather than twice
    ``0.00133333``)."""
    vals = [float(x) for x in dts]
    distinct = len(set(vals))
    for digits in range(6, 18):
        text = [f"{x:.{digits}g}" for x in vals]
        if len(set(text)) == distinct:
            return text
    return [repr(x) for x in vals]
