"""What every family's fitter checks first: the training signals and the shared keywords.

The fitters of :mod:`hystctl.identify.preisach`, :mod:`~.gpi` and :mod:`~.bouc_wen` take the
same training data and the same model-description keywords as :func:`hystctl.identify.fit`
(``input``, ``output``, ``direction``) and refuse the options they do not offer with one
message naming the option and the family.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hystctl.errors import InputError

__all__ = ["signal_array", "training_signals", "model_labels", "refuse", "count", "initial_ops",
           "state_name"]


def signal_array(a, name: str) -> np.ndarray:
    """``a`` as a contiguous float signal for a fit: 1-D, non-empty, finite and varying
    (``name`` in the messages: ``input``, ``output``)."""
    try:
        x = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a sequence of numbers") from None
    if x.ndim != 1 or x.size == 0:
        raise InputError(f"{name}: expected a non-empty 1-D signal, got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise InputError(f"{name}: {bad.size} NaN or infinite value(s), first at sample "
                         f"{bad[0]}; remove or interpolate them before fitting")
    if not np.ptp(x) > 0.0:
        raise InputError(f"{name}: the signal is constant; identification needs it to vary")
    return np.ascontiguousarray(x)


def training_signals(u, y, *, min_samples: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Validated input and output samples (1-D, finite, varying, equal length).

    Raises
    ------
    InputError
        Naming the signal and what is wrong.
    """
    u = signal_array(u, "input")
    y = signal_array(y, "output")
    if u.size != y.size:
        raise InputError(f"input/output: lengths differ ({u.size} input samples, {y.size} "
                         "output samples); they must be sampled together")
    if u.size < min_samples:
        raise InputError(f"input: {u.size} samples; a fit needs at least {min_samples}")
    return u, y


def model_labels(input=None, output=None, direction=None) -> dict[str, Any]:
    """The model's ``input``/``output`` signals and ``direction``, checked (only those given)."""
    out: dict[str, Any] = {}
    if direction is not None:
        if direction not in ("forward", "inverse"):
            raise InputError(f"direction: {direction!r} is not valid; use 'forward' or 'inverse'")
        out["direction"] = direction
    if input is not None:
        out["input"] = input
    if output is not None:
        out["output"] = output
    return out


def refuse(kind: str, given: dict[str, Any], offers: str = "") -> None:
    """Raise naming the first option in ``given`` (name -> value, None = not given) that the
    family ``kind`` does not offer."""
    for name, value in given.items():
        if value is not None and value is not False:
            raise InputError(f"{name}: the {kind} family does not take {name}"
                             + (f"; it offers {offers}" if offers else ""))


def count(value, name: str, default: int, *, lo: int = 1) -> int:
    """An integer option ``>= lo`` (``default`` when None)."""
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise InputError(f"{name}: expected an integer >= {lo}, got {value!r}")
    return int(value)


def state_name(initial_state) -> str:
    """``"zero"``, ``"input"`` or ``"given"`` (an array), as :class:`~.result.FitResult` says."""
    return initial_state if isinstance(initial_state, str) else "given"


def initial_ops(r: np.ndarray, u0: float, initial_state) -> np.ndarray:
    """Play-operator states before the first sample: a convention or given values."""
    from hystctl.operators import initial_state as ops

    if isinstance(initial_state, str):
        return ops(r, u0, initial_state)
    s = np.array(initial_state, dtype=float).ravel()
    if s.shape != r.shape or not np.all(np.isfinite(s)):
        raise InputError(f"initial_state: expected {r.size} finite operator states, got "
                         f"{s.size} value(s)")
    return s
