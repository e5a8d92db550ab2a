"""The result of an identification, and the fit errors of a model on data."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hystctl.errors import InputError
from hystctl.models import HysteresisModel

__all__ = ["FitResult", "errors"]


def errors(y: np.ndarray, y_hat: np.ndarray) -> dict[str, float]:
    """RMS and maximum absolute error of ``y_hat`` against ``y``, also in % of ``ptp(y)``.

    The percentages follow DEA eqs. (6)-(7) with ``|y - y_hat|`` and the measured output's
    peak-to-peak range as the denominator.
    """
    e = np.abs(y - y_hat)
    rms = float(np.sqrt(np.mean(e * e)))
    max_abs = float(e.max())
    span = float(y.max() - y.min())
    if not span > 0.0:
        raise InputError("output: the measured output is constant; errors in % of its range "
                         "are undefined")
    return {"rms_pct": 100.0 * rms / span, "max_pct": 100.0 * max_abs / span, "rms": rms,
            "max_abs": max_abs}


@dataclass
class FitResult:
    """An identified model and how well it fits its data.

    Attributes
    ----------
    model_ : HysteresisModel
        The identified model.
    method : str
        ``"lsq"``, ``"varpro"`` or ``"multistart"``.
    rms_pct, max_pct : float
        RMS and maximum absolute fit error in % of the output's peak-to-peak range.
    rms, max_abs : float
        The same in output units.
    cond : float
        Condition number of the column-scaled regressor at the final thresholds.
    seconds : float
        Wall time of the fit in s.
    n_samples : int
        Samples fitted and scored (after the warm-up).
    notes : str
        How the model was obtained (merged terms, constraints, solver details).
    warmup : int
        Leading samples run through the model but neither fitted nor scored; the scored
        samples are ``warmup .. warmup + n_samples - 1``.
    initial_state : str
        ``"zero"``, ``"input"``, ``"estimate"`` or ``"given"``
        (:mod:`hystctl.identify.initial`).
    state_ : ndarray or None
        The model's state before the first sample (pass it to ``model.predict(u,
        state=...)`` to reproduce the fit on the same record).
    recordings : list of dict or None
        A fit over several recordings (:func:`hystctl.identify.recordings.fit_recordings`):
        per recording its ``name``, scored samples ``n``, ``first_scored`` and errors; the
        errors above are then over all of them together.
    states_ : list of ndarray or None
        Each recording's state before its first sample (several recordings).
    diagnostics : dict or None
        What the data can and cannot determine (a two-input fit's confounding report,
        :mod:`hystctl.identify.confounding`); recorded in the ``fit:`` block.
    warnings : list of str
        What the user must know about this fit (a confounded load, a held-out error worse
        than the simplest model's); printed and recorded in the ``fit:`` block.
    """

    model_: HysteresisModel
    method: str
    rms_pct: float
    max_pct: float
    rms: float
    max_abs: float
    cond: float
    seconds: float
    n_samples: int
    notes: str = ""
    warmup: int = 0
    initial_state: str = "zero"
    state_: np.ndarray | None = None
    recordings: list[dict] | None = None
    states_: list[np.ndarray] | None = None
    diagnostics: dict | None = None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (floats, int, str): the ``fit:`` block of a model file."""
        d = {
            "method": self.method,
            "rms_pct": float(self.rms_pct),
            "max_pct": float(self.max_pct),
            "rms": float(self.rms),
            "max_abs": float(self.max_abs),
            "cond": float(self.cond),
            "seconds": float(self.seconds),
            "n_samples": int(self.n_samples),
            "notes": self.notes,
        }
        # which samples were fitted and scored, and from which initial memory
        d.update({"first_scored": int(self.warmup), "warmup_samples": int(self.warmup),
                  "initial_state": self.initial_state})
        if self.initial_state in ("estimate", "given") and self.state_ is not None:
            d["state"] = [float(x) for x in self.state_]
        if self.recordings is not None:
            d["recordings"] = [dict(r) for r in self.recordings]
            if self.initial_state in ("estimate", "given") and self.states_ is not None:
                for r, s in zip(d["recordings"], self.states_, strict=True):
                    r["state"] = [float(x) for x in s]
        if self.diagnostics is not None:
            d["diagnostics"] = self.diagnostics
        if self.warnings:
            d["warnings"] = list(self.warnings)
        return d

    def to_pandas(self):
        """One-row :class:`pandas.DataFrame` of :meth:`to_dict` plus the model kind."""
        import pandas as pd

        return pd.DataFrame([{"kind": self.model_.kind, **self.to_dict()}])
