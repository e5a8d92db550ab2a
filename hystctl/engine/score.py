"""How a run is scored: tracking runs against their reference, open-loop runs by a model.

A run with a controller is scored by its tracking error over the spec's ``score.cycles``
(:func:`tracking`: :func:`hystctl.metrics.tracking.score`, DEA eqs. 6-7, % of the reference's range
over the scored cycles, with the steady-state verdict). An open-loop run (``drive:``) that
names a ``model:`` is scored by the model's *prediction* error on the run's own input and
output (:func:`prediction`): exactly :func:`hystctl.identify.predict`, the computation of
``hystctl predict``, after ``score.warmup`` seconds from ``score.initial_state`` — % of the
measured output's peak-to-peak range over the scored samples. A replayed recording is
therefore scored with the same numbers as ``hystctl predict`` on the recording's file.

The model works in the plant's normalized units when the plant has them (as the controllers
use it), else in the plant's units; an inverse-direction model (DIHC: displacement ->
voltage) predicts the input from the output.

Both return the summary row's score (``e_rms_pct``, ``e_m_pct``, ``max_abs``, ``mean_abs``,
``n_samples``, ``t0``/``t1`` [s] of the scored window, ...) and the block ``meta.json`` records.
The importer of measured responses (:mod:`hystctl.playback.response`) scores with the same
functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["tracking", "prediction", "TRACKING_KEYS"]

#: what ``meta.json``'s ``score`` keeps of a tracking score
TRACKING_KEYS = ("e_rms_pct", "e_m_pct", "max_abs", "min_abs", "mean_abs", "window",
                 "n_samples", "steady", "settled_cycle", "band_pp", "drift_pp")


def tracking(t, r, y, spec) -> tuple[dict[str, Any], dict[str, Any]]:
    """The tracking score of a run over ``spec.score.cycles``
    (:func:`hystctl.metrics.tracking.score`).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times in s.
    r, y : ndarray, shape (n,)
        Reference and tracked output, in the plant's output units.
    spec : hystctl.spec.schema.ExperimentSpec

    Returns
    -------
    score : dict
        :func:`hystctl.metrics.tracking.score`'s result plus ``t0``, ``t1``: the scored window in s.
    meta : dict
        The :data:`TRACKING_KEYS` of it, for ``meta.json``.
    """
    from hystctl.metrics.tracking import Settling
    from hystctl.metrics.tracking import score as score_fn

    score = score_fn(t, r, y, frequency=spec.frequency, cycles=spec.score.cycles,
                     settle=Settling(**spec.score.settle.model_dump()))
    f = spec.frequency
    score["t0"] = float(t[0] + score["cycles"][0] / f)
    score["t1"] = float(t[0] + (score["cycles"][-1] + 1) / f)
    return score, {k: score[k] for k in TRACKING_KEYS}


def prediction(model, plant, t, u, y, spec) -> tuple[dict[str, Any], dict[str, Any], dict]:
    """The prediction score of an open-loop run that names a model (module docstring).

    Parameters
    ----------
    model : HysteresisModel
    plant : Plant
        Gives the units (its normalization) and, for a replay, the recording's own time axis
        and sample time (so the numbers are those of ``hystctl predict`` on the file).
    t : ndarray, shape (n,)
        The run's sample times in s.
    u, y : ndarray, shape (n,)
        The applied first input and the measured first output, in the plant's units.
    spec : hystctl.spec.schema.ExperimentSpec
        ``score.warmup`` [s] and ``score.initial_state``.

    Returns
    -------
    score : dict
        For the summary row: ``e_rms_pct``, ``e_m_pct`` (the prediction's rms and max error in
        % of the measured range over the scored samples), ``max_abs``, ``mean_abs`` (model
        output units), ``n_samples``, ``t0``, ``t1`` [s].
    meta : dict
        ``kind: prediction``, the errors, the scored samples, the initial state.
    columns : dict
        ``{name: ndarray}`` for ``prediction.csv``: ``t``, ``u``, ``y`` and the prediction
        (``y_pred``, or ``u_pred`` for an inverse-direction model) in the plant's units.
    """
    from hystctl.identify import predict
    from hystctl.metrics import tracking as metrics

    nz = plant.normalization
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    un, yn = (nz.u_to_n(u), nz.y_to_n(y)) if nz is not None else (u, y)
    inverse = getattr(model, "direction", "forward") == "inverse"
    m_in, m_out = (yn, un) if inverse else (un, yn)
    rec = getattr(plant, "recording", None)
    axis = rec.t if rec is not None and rec.t is not None else np.asarray(t, dtype=float)
    dt = rec.dt if rec is not None and rec.dt is not None else spec.dt
    sc = spec.score
    # the first sample at or after t[0] + warmup, as `hystctl predict --warmup`
    warm = int(np.searchsorted(axis, axis[0] + sc.warmup, side="left")) if sc.warmup else 0
    pred = predict(model, m_in, m_out, dt=dt, warmup=warm, initial_state=sc.initial_state)
    ab = metrics.abs_errors(m_out[warm:], pred.y_hat[warm:])
    n = u.size
    t = np.asarray(t, dtype=float)
    score = {"e_rms_pct": pred.errors["rms_pct"], "e_m_pct": pred.errors["max_pct"],
             "max_abs": pred.errors["max_abs"], "mean_abs": ab["mean"],
             "n_samples": pred.n_scored, "t0": float(t[warm]),
             "t1": float(t[-1] + spec.dt)}
    units = "normalized" if nz is not None else "plant"
    meta = {"kind": "prediction", **{k: float(v) for k, v in pred.errors.items()},
            "mean_abs": float(ab["mean"]), **pred.to_dict(),
            "window": f"samples {warm}..{n - 1} (t {t[warm]:g}-{t[-1] + spec.dt:g} s, "
                      f"{pred.n_scored} samples), warm-up {sc.warmup:g} s",
            "warmup_s": float(sc.warmup),
            "model": {"input": "y" if inverse else "u", "output": "u" if inverse else "y",
                      "units": units}}
    if inverse:
        pred_name, back = "u_pred", (nz.u_from_n if nz is not None else (lambda v: v))
    else:
        pred_name, back = "y_pred", (nz.y_from_n if nz is not None else (lambda v: v))
    columns = {"t": t, "u": u, "y": y, pred_name: back(pred.y_hat)}
    return score, meta, columns
