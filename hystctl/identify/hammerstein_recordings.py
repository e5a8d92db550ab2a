"""A Hammerstein model from several recordings: one hysteresis, one filter, each its own history.

The single-recording fit (:mod:`~.hammerstein`) alternates ``theta`` (the hysteresis weights,
least squares on the output error for given dynamics) and the dynamics (one
Steiglitz-McBride step). Over recordings ``j = 1..J`` the same two steps hold with every
quantity built per recording and the rows stacked (as :mod:`~.recordings` stacks the static
fit's), never the signals joined:

* ``Phi_j`` from recording ``j``'s own operator state before its first sample (``"zero"`` or
  ``"input"``) and its own sample time;
* its columns filtered by ``B/A`` from the filter's own initial state (at 0, or at rest at
  the first ``w``: ``rest``), scored from ``warmup_j``;
* the prefiltered ARX rows of each recording from its own equation-error start.

The fit itself is the one-recording fit's, on these stacked rows
(:func:`~.hammerstein.identify_parts`: one recording is the case ``J = 1``): two starts (the
over-parametrized least squares of Bai, and the static least squares with the dynamics a pure
delay, so the fit ends no worse than that), alternating rounds with the poles reflected into
the unit circle and FIR taps smoothed by the ridge chosen by GCV, the same rank check (an ARX
regressor of lower rank than its columns: the order is refused with a message). The
one-recording fit's separable output-error refinement over the dynamics is available
(``refine=True``) but off: over recordings at several rates it fitted the training rates
closer and predicted faster ones several times worse (:func:`fit_hammerstein_recordings`).

:func:`select_dynamics_recordings` chooses the order on the *last* training recording with
the orders fitted on the others (a model fitted at one rate and chosen at another, the
procedure of the measured-data acceptance: "fit at 20 Hz with the model chosen on 40 Hz").
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from hystctl.errors import DataError, HystctlError, InputError
from hystctl.identify.hammerstein import (
    AUTO_ORDERS,
    Selection,
    _static_common,
    identify_parts,
    order_text,
)
from hystctl.identify.recordings import (
    DEFAULT_OPERATORS,
    Recording,
    fit_recordings,
    score_recordings,
)
from hystctl.identify.regressors import design
from hystctl.identify.result import FitResult
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models.hammerstein import HammersteinModel
from hystctl.operators import check_thresholds
from hystctl.operators import initial_state as _ops_state

__all__ = ["fit_hammerstein_recordings", "select_dynamics_recordings"]


def _parts(kind, recs, r, na, nb, nk):
    """The first recording's design (for the model) and, per recording, ``(Phi, y,
    equation-error rows, output-error rows, rest)`` (:func:`~.hammerstein.identify_parts`)."""
    out, first = [], None
    for rec in recs:
        u = np.asarray(rec.u, dtype=float)
        init = rec.initial_state
        if not (isinstance(init, str) and init in ("zero", "input")):
            raise InputError(f"{rec.name}: initial_state: the Hammerstein fit starts from "
                             "'zero' or 'input'")
        d = design(kind, u, r, dt=rec.dt if kind == "rdpi" else None,
                   state=_ops_state(r, float(u[0]), init))
        w = int(rec.warmup)
        first = d if first is None else first
        out.append((d.A, np.asarray(rec.y, dtype=float), slice(max(na, nk + nb - 1, 0) + w,
                                                               None), slice(w, None),
                    init == "input"))
    return first, out


def fit_hammerstein_recordings(kind: str, recordings: Sequence[Recording], dynamics, *,
                               thresholds=None, n_operators: int | None = None, nk: int = 1,
                               input=None, output=None, refine: bool = False) -> FitResult:
    """One Hammerstein model ``H`` then ``B/A`` over several recordings (module docstring).

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi"}
    recordings : sequence of Recording
        Each with its own input, output, sample time (s; all the same), warm-up (samples)
        and initial state (``"zero"`` or ``"input"``).
    dynamics : tuple
        ``("arx", na, nb)`` or ``("fir", nb)``.
    thresholds, n_operators
        As :func:`~.recordings.fit_recordings` (uniform over every input's range).
    nk : int
        Input delay in samples.
    refine : bool
        Run the separable output-error refinement after the alternating rounds
        (:func:`~.hammerstein.identify_parts`), as the one-recording fit does. Off by default
        (``identify`` and ``compare`` over recordings): on the piezo twin it lowered the 1 Hz
        fit's error from 1.47 to 0.56 % and raised the prediction at 2 Hz from 1.45 to
        14.4 % (MPIM + arx:3,3, delay 8), and at 25 Hz from 2 + 5 Hz from 1.53 to 7.24 %.

    Returns
    -------
    FitResult
        The simulated output's errors over every scored sample (``recordings``: per
        recording), ``states_`` each recording's initial state.
    """
    t0 = time.perf_counter()
    recs = list(recordings)
    dts = {rec.dt for rec in recs}
    if len(dts) != 1 or None in dts:
        raise InputError("dynamics: the recordings of a Hammerstein fit share one sample time")
    dt = float(dts.pop())
    na, nb = (int(dynamics[1]), int(dynamics[2])) if dynamics[0] == "arx" else \
        (0, int(dynamics[1]))
    u_all = np.concatenate([np.asarray(rec.u, dtype=float) for rec in recs])
    r = (check_thresholds(thresholds, name="thresholds") if thresholds is not None else
         uniform_thresholds(kind, u_all, n_operators or DEFAULT_OPERATORS[kind]))
    d0, parts = _parts(kind, recs, r, na, nb, nk)
    rows = sum(y[eq].size for _, y, eq, _, _ in parts)
    text = order_text(tuple(dynamics))
    if na + nb > rows // 10:
        raise InputError(f"dynamics {text}: {na + nb} coefficients need at least "
                         f"{10 * (na + nb)} fitted samples (ten per coefficient); the data "
                         f"have {rows}")
    a, b, theta, notes = identify_parts(parts, na, nb, nk, refine=refine)
    common = {"direction": "forward"}
    common.update({k: v for k, v in (("input", input), ("output", output)) if v is not None})
    static = d0.model(theta, **_static_common(common))
    model = HammersteinModel(static=static, b=b, a=a, dt=dt, dynamics=dynamics[0], **common)
    note = (f"Hammerstein {kind} + {text} (delay {nk}) over {len(recs)} recordings, each from "
            f"its own initial state: " + "; ".join(notes))
    model.notes = note
    per, overall = score_recordings(model, recs)
    states = [model.initial_state(float(np.asarray(rec.u)[0]), rec.initial_state)
              for rec in recs]
    e = {k: overall[k] for k in ("rms_pct", "max_pct", "rms", "max_abs")}
    return FitResult(model_=model, method="hammerstein", cond=float("nan"),
                     n_samples=int(overall["n"]), notes=note,
                     seconds=time.perf_counter() - t0, warmup=int(recs[0].warmup),
                     initial_state=str(recs[0].initial_state), state_=states[0],
                     recordings=per, states_=states, **e)


def select_dynamics_recordings(kind: str, recordings: Sequence[Recording], *, thresholds,
                               nk: int = 1, orders=AUTO_ORDERS, refine: bool = False,
                               static_rows=None) -> Selection:
    """The order (or none) that predicts the last recording best, fitted on the others.

    Every order of ``orders`` and no dynamics (the static least squares over the same
    recordings, :func:`~.recordings.fit_recordings`) is fitted on ``recordings[:-1]`` and
    scored on ``recordings[-1]`` from its own initial state after its own warm-up; the
    smallest rms error wins (ties by the maximum). An order the data refuse is listed with
    the reason. ``refine`` as :func:`fit_hammerstein_recordings`; ``static_rows``: a dict
    that keeps the no-dynamics row per ``kind`` (it does not depend on ``nk``), so that a
    search over delays fits the static model once.
    """
    recs = list(recordings)
    if len(recs) < 2:
        raise InputError("recordings: choosing the dynamics on a recording needs at least two")
    train, last = recs[:-1], recs[-1]
    rows, best = [], None
    for dyn in (None, *orders):
        name = order_text(dyn)
        if dyn is None and static_rows is not None and kind in static_rows:
            row, held = static_rows[kind]
            rows.append(dict(row))
            if held is not None:
                best = ((held["rms_pct"], held["max_pct"]), None)
            continue
        try:
            res = (fit_recordings(kind, train, thresholds=thresholds) if dyn is None else
                   fit_hammerstein_recordings(kind, train, dyn, thresholds=thresholds, nk=nk,
                                              refine=refine))
            (held,), _ = score_recordings(res.model_, [last])
        except HystctlError as exc:
            rows.append({"order": name, "status": exc.message})
            if dyn is None and static_rows is not None:
                static_rows[kind] = (dict(rows[-1]), None)
            continue
        if not np.isfinite(held["rms_pct"]):
            rows.append({"order": name, "status": "the prediction is not finite"})
            continue
        rows.append({"order": name, "status": "ok", "fit_rms_pct": float(res.rms_pct),
                     "heldout_rms_pct": float(held["rms_pct"]),
                     "heldout_max_pct": float(held["max_pct"]),
                     "heldout_rms": float(held["rms"]), "heldout_max_abs": float(held["max_abs"]),
                     "n": int(held["n"])})
        if dyn is None and static_rows is not None:
            static_rows[kind] = (dict(rows[-1]), held)
        key = (held["rms_pct"], held["max_pct"])
        if best is None or key < best[0]:
            best = (key, dyn)
    if best is None:
        raise DataError("dynamics auto: no order could be fitted: " + "; ".join(
            f"{r['order']}: {r['status']}" for r in rows))
    return Selection(best[1], rows, f"output error on the last training recording "
                                    f"({last.name}), the orders fitted on the other "
                                    f"{len(train)}")
