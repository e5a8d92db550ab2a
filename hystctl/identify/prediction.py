"""A model's prediction on a recording, with a warm-up and an initial state, and its errors.

The model runs over every sample from the initial state; the first ``warmup`` samples are
not scored (they let the operators' memory settle, or estimate it: see
:mod:`hystctl.identify.initial`). The errors are those of :func:`hystctl.identify.result.errors`
(% of the measured output's peak-to-peak range over the scored samples).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.initial import initial_state as resolve_state
from hystctl.identify.result import errors
from hystctl.models import HysteresisModel

__all__ = ["Prediction", "predict", "evaluate", "check_warmup"]


def check_warmup(warmup, n: int, *, least: int = 1, what: str = "scored") -> int:
    """``warmup`` as a sample count ``0 <= warmup <= n - least``, or raise naming it."""
    if isinstance(warmup, bool) or not isinstance(warmup, int | np.integer) or warmup < 0:
        raise InputError(f"warmup: expected a number of samples >= 0, got {warmup!r}")
    warmup = int(warmup)
    if n - warmup < least:
        raise InputError(f"warmup: {warmup} warm-up samples leave {max(n - warmup, 0)} of the "
                         f"{n} samples to be {what}; at least {least} are needed")
    return warmup


@dataclass
class Prediction:
    """A prediction on a recording.

    Attributes
    ----------
    y_hat : ndarray, shape (n,)
        Model output at every sample (warm-up included), model output units.
    state_ : ndarray
        The model's state before the first sample (as chosen or estimated).
    initial_state : str
        ``"zero"``, ``"input"``, ``"estimate"`` or ``"given"``.
    warmup : int
        Samples run but not scored; the scored samples are ``warmup .. n - 1``.
    errors : dict or None
        ``rms_pct``, ``max_pct``, ``rms``, ``max_abs`` over the scored samples (with ``y``).
    """

    y_hat: np.ndarray
    state_: np.ndarray
    initial_state: str
    warmup: int
    errors: dict[str, float] | None = None

    @property
    def n_scored(self) -> int:
        """Number of scored samples."""
        return int(self.y_hat.size - self.warmup)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the scored samples, the initial state and the errors."""
        d: dict[str, Any] = {"initial_state": self.initial_state, "warmup_samples": self.warmup,
                             "first_scored": self.warmup, "n_scored": self.n_scored}
        if self.initial_state in ("estimate", "given"):
            d["state"] = [float(x) for x in self.state_]
        if self.errors is not None:
            d.update({k: float(v) for k, v in self.errors.items()})
        return d


def predict(model: HysteresisModel, u, y=None, *, dt: float | None = None, warmup: int = 0,
            initial_state="zero") -> Prediction:
    """Run ``model`` over a recording from an initial state; score it after a warm-up.

    Parameters
    ----------
    model : HysteresisModel
    u : array_like, shape (n,)
        Input samples in the model's input units.
    y : array_like, shape (n,), optional
        Measured output (model output units): errors over the scored samples.
    dt : float, optional
        Sample time in s (rate-dependent models).
    warmup : int
        Leading samples run but not scored (with ``"estimate"``: used to estimate the state).
    initial_state : {"zero", "input", "estimate"} or ndarray
        :mod:`hystctl.identify.initial`; ``"estimate"`` needs ``y``.

    Returns
    -------
    Prediction
    """
    u = np.ascontiguousarray(u, dtype=float)
    if u.ndim != 1 or u.size == 0:
        raise InputError(f"predict: expected a non-empty 1-D input, got shape {u.shape}")
    if y is not None:
        y = np.ascontiguousarray(y, dtype=float)
        if y.shape != u.shape:
            raise InputError(f"predict: input and output lengths differ ({u.size} and "
                             f"{y.size} samples)")
    warmup = check_warmup(warmup, u.size)
    name = initial_state if isinstance(initial_state, str) else "given"
    state = resolve_state(model, u, initial_state, y=y, dt=dt,
                          samples=warmup if warmup else None)
    y_hat, _ = model.predict(u, dt=dt, state=state)
    errs = errors(y[warmup:], y_hat[warmup:]) if y is not None else None
    return Prediction(y_hat=y_hat, state_=state, initial_state=name, warmup=warmup,
                      errors=errs)


def evaluate(model: HysteresisModel, u, y, *, dt: float | None = None, warmup: int = 0,
             initial_state="zero") -> dict[str, float]:
    """Errors of ``model`` predicting ``y`` from ``u`` (default: the papers' zero state).

    Parameters
    ----------
    model : HysteresisModel
    u : array_like, shape (n,)
        Input samples in the model's input units.
    y : array_like, shape (n,)
        Measured output in the model's output units.
    dt : float, optional
        Sample time in s (rate-dependent models).
    warmup : int
        Leading samples run but not scored (:func:`hystctl.identify.predict`).
    initial_state : {"zero", "input", "estimate"} or ndarray
        The model's state before ``u[0]`` (:mod:`hystctl.identify.initial`).

    Returns
    -------
    dict
        ``rms_pct``, ``max_pct`` (% of ``max(y) - min(y)`` over the scored samples), ``rms``,
        ``max_abs`` (output units).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or u.ndim != 1 or u.shape != y.shape:
        raise InputError(f"evaluate: input and output must be 1-D of equal length, got "
                         f"{u.shape} and {y.shape}")
    if not np.all(np.isfinite(y)):
        raise InputError("evaluate: the output contains NaN or infinite values")
    return predict(model, u, y, dt=dt, warmup=warmup, initial_state=initial_state).errors
