"""What the families' fits over several recordings share: the checked recordings, the result.

A family fitted over recordings ``j = 1..J`` (:mod:`~.gpi`, :mod:`~.preisach`,
:mod:`~.bouc_wen`, :mod:`~.lugre`, :mod:`~.bouc_wen_oscillator`) runs its model over each
recording from *that* recording's own initial state (``"zero"``, ``"input"`` or given) and
sample time, lets its first ``warmup_j`` samples only advance the model's state, and fits
one set of parameters on the scored samples of all of them: the linear families stack their
regressors' scored rows, the nonlinear ones minimize one output-error residual that is the
concatenation of the recordings' residuals, each simulated from its own state. The signals
are never joined (that would carry one recording's memory into the next one's first sample).
The errors are reported per recording and over every scored sample together, as
:func:`~.recordings.score_recordings` gives them.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.prediction import check_warmup
from hystctl.identify.recordings import Recording, score_recordings
from hystctl.identify.result import FitResult
from hystctl.identify.signals import state_name, training_signals

__all__ = ["checked_recordings", "recordings_result", "scored"]


def checked_recordings(kind: str, recordings: Sequence[Recording], *, least: int,
                       need_dt: bool = False, min_samples: int = 10) -> list[Recording]:
    """The recordings of a ``kind`` fit with their signals, warm-ups and sample times checked.

    Parameters
    ----------
    kind : str
        For the messages.
    recordings : sequence of Recording
    least : int
        Scored samples the fit needs over all recordings together (its parameters and one).
    need_dt : bool
        The model is rate dependent: every recording needs its sample time ``dt > 0`` s.
    min_samples : int
        Fewest samples of one recording.

    Returns
    -------
    list of Recording
        Float arrays, the warm-up as a sample count, the name set (``recording J`` when none).

    Raises
    ------
    InputError
        Naming the recording and what is wrong.
    """
    recs = list(recordings)
    if not recs:
        raise InputError("recordings: give at least one recording")
    out = []
    for j, rec in enumerate(recs):
        label = rec.name or f"recording {j + 1}"
        try:
            u, y = training_signals(rec.u, rec.y, min_samples=min_samples)
            w = check_warmup(rec.warmup, u.size, least=1, what="fitted")
        except InputError as exc:
            raise InputError(f"{label}: {exc.message}") from None
        dt = rec.dt
        if need_dt and (dt is None or not isinstance(dt, int | float | np.floating)
                        or not np.isfinite(dt) or dt <= 0):
            raise InputError(f"{label}: dt: the {kind} model is rate dependent: it needs the "
                             f"sample time dt > 0 s (--sample-rate HZ or --time COLUMN), got "
                             f"{dt!r}")
        init = rec.initial_state
        if isinstance(init, str) and init not in ("zero", "input"):
            raise InputError(f"{label}: initial_state: the {kind} family starts from 'zero' "
                             f"or 'input' (or a given state), it does not estimate it "
                             f"({init!r}); use a warm-up instead")
        out.append(Recording(u, y, None if dt is None else float(dt), w, init, label))
    n = sum(r.u.size - r.warmup for r in out)
    if n < least:
        raise InputError(f"recordings: {n} scored samples over {len(out)} recording(s); the "
                         f"{kind} fit needs at least {least}")
    return out


def scored(recs: Sequence[Recording]) -> np.ndarray:
    """The scored output samples of every recording, one after the other."""
    return np.concatenate([r.y[r.warmup:] for r in recs])


def recordings_result(model, recs: Sequence[Recording], states, *, method: str, cond: float,
                      notes: str, t0: float) -> FitResult:
    """The :class:`~.result.FitResult` of a fit over ``recs``: errors over all scored
    samples, per recording (``recordings``), each recording's state before its first sample
    (``states_``)."""
    per, overall = score_recordings(model, recs, states)
    names = {state_name(r.initial_state) for r in recs}
    note = f"one fit over {len(recs)} recordings, each from its own initial state; {notes}"
    model.notes = note
    return FitResult(model_=model, method=method, cond=float(cond), n_samples=int(overall["n"]),
                     notes=note, seconds=time.perf_counter() - t0,
                     warmup=int(recs[0].warmup),
                     initial_state=names.pop() if len(names) == 1 else "mixed",
                     state_=states[0], recordings=per, states_=list(states),
                     **{k: overall[k] for k in ("rms_pct", "max_pct", "rms", "max_abs")})
