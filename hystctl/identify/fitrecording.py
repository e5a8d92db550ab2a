"""Identify a model from recordings and score it on held-out data, in one call.

:func:`fit_recording` is what ``hystctl identify --data`` does between reading the files and
printing, and what :func:`hystctl.fit` calls: data in (:class:`~.recordings.Recording`
objects: the samples, the time axis, the warm-up and the initial state), a
:class:`RecordingFit` out (the :class:`~.result.FitResult`, every scored part and the model
file's ``fit:`` block). Nothing is printed or read from a file here.

Held-out data, two schemes that may be combined:

``split=f``
    The first fraction ``f`` of the record trains (by time when the time axis is known, else
    by samples), the rest is held out. The held-out part is run from the state the model has
    at the split (the training samples are its history) and scored from there.
``validate=[...]``
    Other recordings, each run from its own initial state after its own warm-up; their errors
    per recording and, for several, over all of them together.

The families that fit one input (:func:`~.fitting.fit`), several recordings of any of them
(:func:`~.families.fit_several`; with dynamics, of ``pi``, ``mpim`` or
``rdpi``: :mod:`~.hammerstein_recordings`), voltage and load (``crpi``,
``coupling``: :mod:`~.crpi`, the held-out errors beside the voltage-only PI's: never worse than
the simplest model, silently) and a Hammerstein model after the hysteresis (``dynamics=``,
:mod:`~.hammerstein`) all go through this one function.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.crpi import fit_coupling, fit_crpi, fit_crpi_separate, score_against_pi
from hystctl.identify.families import fit_several
from hystctl.identify.fitting import fit
from hystctl.identify.hammerstein import (
    check_not_worse,
    fit_hammerstein,
    order_text,
    parse_dynamics,
    select_dynamics,
)
from hystctl.identify.prediction import predict
from hystctl.identify.recordings import KINDS as RECORDING_KINDS
from hystctl.identify.recordings import (
    Recording,
    check_operator_cap,
    fit_recordings,
    score_recordings,
)
from hystctl.identify.result import FitResult
from hystctl.models.catalog import MODELS

__all__ = ["fit_recording", "RecordingFit", "Scored", "split_index"]

#: the keys of an errors dict, as :func:`hystctl.identify.result.errors` returns them
ERRORS = ("rms_pct", "max_pct", "rms", "max_abs")


@dataclass
class Scored:
    """One scored part of a fit: the identification data or a held-out part.

    Attributes
    ----------
    label : str
        ``"identification"``, ``"held out (split)"``, ``"held out (NAME)"``, ...
    n : int
        Samples scored.
    errors : mapping
        ``rms_pct``, ``max_pct`` (% of the output's peak-to-peak range over the scored
        samples), ``rms``, ``max_abs`` (output units); a :class:`FitResult` for a fit's own
        samples.
    recording : int or None
        The recording these samples are of, numbered over ``[*data, *validate]`` as given to
        :func:`fit_recording` (None: several recordings together, or see ``where``).
    first, last : int
        The first and last scored sample of that recording.
    where : str
        Where the samples are when they are not one span of one recording (``"validation"``,
        ``"tail"`` for the samples ``dynamics="auto"`` chose the order on).
    """

    label: str
    n: int
    errors: Any
    recording: int | None = None
    first: int = 0
    last: int = -1
    where: str = ""


@dataclass
class RecordingFit:
    """What :func:`fit_recording` returns.

    Attributes
    ----------
    result : FitResult
        The model to write (``result.model_``), fitted on the training samples.
    scored : list of Scored
        The identification part(s) first, then the held-out ones (a Hammerstein fit: then the
        static model's, labelled ``static: ...``, and the orders ``auto`` compared).
    block : dict
        The model file's ``fit:`` block: the result, ``data`` (the ``source`` given),
        ``split``, ``validation``, ``warnings`` (and for dynamics ``static``,
        ``dynamics_selection``).
    warnings : list of str
        What the user must be told (printed and in ``block``).
    cut : int or None
        The first held-out sample of a split.
    """

    result: FitResult
    scored: list[Scored]
    block: dict
    warnings: list[str] = field(default_factory=list)
    cut: int | None = None


def split_index(n: int, fraction: float | None, *, t=None, warmup: int = 0, name: str = "",
                label: str = "split") -> int | None:
    """The first held-out sample of a split at ``fraction`` of the record.

    By time when ``t`` (s, increasing) is given: the first sample at or after
    ``t[0] + fraction * (t[-1] - t[0])``; else ``round(fraction * n)``.

    Raises
    ------
    InputError
        A fraction outside (0, 1), or one that leaves no training sample after the warm-up or
        no held-out sample (``label`` names the option in the message, ``name`` the record).
    """
    if fraction is None:
        return None
    if not 0.0 < fraction < 1.0:
        raise InputError(f"{label}: must be a fraction between 0 and 1 (training part), got "
                         f"{fraction!r}")
    if t is not None:
        t = np.asarray(t, dtype=float)
        k = int(np.searchsorted(t, t[0] + fraction * (t[-1] - t[0]), side="left"))
    else:
        k = int(round(fraction * n))
    if k <= warmup or k >= n:
        part = "training samples after the warm-up" if k <= warmup else "held-out samples"
        raise InputError(f"{label}: {fraction:g} of {name} leaves no {part} (split at sample "
                         f"{k} of {n}, warm-up {warmup})")
    return k


def _relabel(exc: InputError, labels: Mapping[str, str]) -> InputError:
    """``exc`` with a leading ``"keyword:"`` replaced by the caller's ``labels[keyword]``."""
    key, sep, rest = exc.message.partition(":")
    if sep and key in labels:
        return type(exc)(labels[key] + rest)
    return exc


def _errors(e) -> dict:
    return {k: float(e[k] if isinstance(e, Mapping) else getattr(e, k)) for k in ERRORS}


def _held_out(model, validate: Sequence[Recording], first: int, block: dict
              ) -> list[Scored]:
    """Score ``validate`` (numbered from ``first``) and put ``fit.validation`` in ``block``.

    One recording keeps the block of one (``file``, ``initial_state``, ``first_scored``,
    errors); several give the errors per recording under ``recordings`` and over all of
    them together beside.
    """
    per, overall = score_recordings(model, validate)
    init = validate[0].initial_state
    scored = [Scored(f"held out ({e['name']})", e["n"], e, first + j, e["first_scored"],
                     len(rec.u) - 1) for j, (e, rec) in enumerate(zip(per, validate,
                                                                      strict=True))]
    one = {k: v for k, v in per[0].items() if k != "name"}
    if len(per) == 1:
        block["validation"] = {"file": per[0]["name"], "initial_state": init, **one}
        return scored
    scored.append(Scored("held out (all files)", overall["n"], overall))
    block["validation"] = {"initial_state": init, "recordings": [
        {"file": e["name"], **{k: v for k, v in e.items() if k != "name"}} for e in per],
        **overall}
    return scored


def fit_recording(kind: str, data: Recording | Sequence[Recording], *,
                  validate: Sequence[Recording] = (), split: float | None = None,
                  dynamics: str | None = None,
                  separate: tuple[Recording, Recording] | None = None,
                  source: dict | None = None, labels: Mapping[str, str] | None = None,
                  **options) -> RecordingFit:
    """Identify a ``kind`` model from ``data`` and score it on held-out data (module docstring).

    Parameters
    ----------
    kind : str
        A model kind of :data:`hystctl.models.catalog.MODELS` that is fitted from data.
    data : Recording or sequence of Recording
        The identification recording: ``u``, ``y`` (and ``load``, N, for ``crpi`` and
        ``coupling``), ``dt`` (s), ``t`` (s, for a split by time), ``warmup`` (samples run but
        neither fitted nor scored) and ``initial_state``. Several: one model over all of them
        (:func:`~.families.fit_several`), each recording from its own state.
    validate : sequence of Recording
        Held-out recordings (the same signals).
    split : float, optional
        The training fraction of ``data`` (one recording), the rest held out.
    dynamics : str, optional
        Fit linear dynamics after the hysteresis too (``"arx:NA,NB"``, ``"fir:NB"`` or
        ``"auto"``: :func:`~.hammerstein.parse_dynamics`); the Hammerstein model is then the
        result unless ``"auto"`` finds that no order predicts better (over several
        recordings: chosen on the last one, fitted on the others). One that fits its own
        data worse than the static model is refused (``DataError``).
    separate : (Recording or list of Recording, Recording), optional
        ``crpi`` by the paper's procedure: the voltage-only recording(s) (H1: ``u``, ``y``;
        several: one H1 over all of them, each from its own state) and
        the load-only one (H2: ``load``, ``y``; its ``u`` is at rest and not used, may be
        None); ``data`` is then the recording of both (the coupling network).
    source : dict, optional
        Where the data came from (files, columns); recorded as ``block["data"]``.
    labels : mapping, optional
        How the caller's messages name a keyword: the text that replaces ``"keyword:"`` at
        the start of a message (``{"split": "--split", "n_operators": "--operators:"}``; a
        value for ``split`` or ``dynamics`` is the name alone). Default: the keywords.
    **options
        The fit's keywords: those of :func:`~.fitting.fit` (``thresholds``, ``n_operators``,
        ``method``, ``constraint``, ``seed``, ``input``, ``output``, ``direction``, ...), of
        :func:`~.recordings.fit_recordings`, or of :func:`~.crpi.fit_crpi` /
        :func:`~.crpi.fit_coupling` (``load_thresholds``, ``n_hidden``, ``training``,
        ``regularize``, ``load``).

    Returns
    -------
    RecordingFit

    Raises
    ------
    InputError
        Bad options or data (as the fit functions), a split that leaves nothing to train or
        hold out, more operators than the ``fit_operators`` limit.
    DataError
        What the fit refuses (a rank-deficient regressor, a sample that overflows:
        :class:`~.streaming.SampleError`, a Hammerstein model worse than its static part).
    """
    labels = dict(labels or {})
    several = not isinstance(data, Recording)
    recs = list(data) if several else [data]
    validate = list(validate)
    try:
        check_operator_cap(options.get("n_operators"), options.get("thresholds"))
        if kind in MODELS.kinds("load"):
            return _two_inputs(kind, recs[0], validate, split, separate, source, labels,
                               options)
        if several:
            return _several(kind, recs, validate, source, options, dynamics,
                            labels.get("dynamics", "dynamics"))
        return _one(kind, recs[0], validate, split, dynamics, source, labels, options)
    except InputError as exc:
        raise _relabel(exc, labels) from None


def _one(kind, rec: Recording, validate, split, dynamics, source, labels, options
         ) -> RecordingFit:
    """One input, one recording: :func:`~.fitting.fit`, then the held-out parts."""
    u_all, y_all = np.asarray(rec.u, dtype=float), np.asarray(rec.y, dtype=float)
    n_warm = int(rec.warmup)
    cut = split_index(len(u_all), split, t=rec.t, warmup=n_warm, name=rec.name,
                      label=labels.get("split", "split"))
    u, y = (u_all, y_all) if cut is None else (u_all[:cut], y_all[:cut])
    result = fit(kind, u, y, dt=rec.dt, warmup=n_warm, initial_state=rec.initial_state,
                 **options)
    block = result.to_dict()
    if source is not None:
        block["data"] = source
    scored = [Scored("identification", result.n_samples, result, 0, n_warm, len(u) - 1)]
    if cut is not None:
        held = predict(result.model_, u_all, y_all, dt=rec.dt, warmup=cut,
                       initial_state=result.state_)
        h = {**{k: float(v) for k, v in held.errors.items()}, "n": int(len(u_all) - cut)}
        block["split"] = {"fraction": float(split), "first": int(cut),
                          **({"t_first": float(rec.t[cut])} if rec.t is not None else {}), **h}
        scored.append(Scored("held out (split)", h["n"], h, 0, cut, len(u_all) - 1))
    if validate:
        scored.extend(_held_out(result.model_, validate, 1, block))
    out = RecordingFit(result, scored, block, list(result.warnings), cut)
    if dynamics is not None:
        out = _with_dynamics(kind, rec, out, validate, dynamics, labels, options)
    if cut is not None or validate:
        baseline = _pi_baseline(kind, [rec], options, cut, out.result.model_)
        if baseline is not None:
            _beside_pi(out, baseline, rec, validate, cut)
    return out


def _several(kind, recs, validate, source, options, dynamics=None, name="dynamics"
             ) -> RecordingFit:
    """One input, several recordings (:func:`~.families.fit_several`: every family that
    fits over several recordings; with ``dynamics`` a Hammerstein model over them:
    :func:`_several_dynamics`)."""
    if dynamics is not None and kind not in RECORDING_KINDS:
        raise InputError(f"{name}: the Hammerstein fit takes a hysteresis model that is "
                         f"linear in its parameters ({', '.join(RECORDING_KINDS)}), got "
                         f"{kind!r}")
    result = fit_several(kind, recs, **options)
    block = result.to_dict()
    if dynamics is not None:
        result, block = _several_dynamics(kind, recs, result, dynamics, name, options)
    if source is not None:
        block["data"] = source
    scored = [Scored(f"identification ({e['name']})", e["n"], e, j, e["first_scored"],
                     len(rec.u) - 1)
              for j, (e, rec) in enumerate(zip(result.recordings, recs, strict=True))]
    scored.append(Scored("identification (all files)", result.n_samples, result))
    if validate:
        scored.extend(_held_out(result.model_, validate, len(recs), block))
    out = RecordingFit(result, scored, block, list(result.warnings))
    baseline = (_pi_baseline(kind, recs, options, None, result.model_) if validate
                else None)
    if baseline is not None:
        _beside_pi(out, baseline, recs[0], validate, None)
    return out


def _several_dynamics(kind, recs, static: FitResult, text: str, name: str, options):
    """A Hammerstein model over several recordings beside the static fit ``static``
    (:mod:`~.hammerstein_recordings`): ``"auto"`` chooses the order (or none) on the last
    recording with the orders fitted on the others; a model that fits worse than its static
    part is refused. Returns the result and its ``fit:`` block (the static model's when auto
    chose none)."""
    from hystctl.identify.hammerstein_recordings import (
        fit_hammerstein_recordings,
        select_dynamics_recordings,
    )

    if any(not (isinstance(r.initial_state, str) and r.initial_state in ("zero", "input"))
           for r in recs):
        raise InputError(f"{name}: the Hammerstein fit starts from the zero state or relaxed "
                         "at the first input (initial state zero or input)")
    if options.get("direction", "forward") != "forward" or options.get(
            "constraint", "none") != "none":
        raise InputError(f"{name}: the Hammerstein fit over recordings is forward, without a "
                         "weight constraint")
    if any(r.dt is None for r in recs):
        raise InputError(f"{name}: the dynamics need the sample time (dt, s)")
    signals = {k: options[k] for k in ("input", "output") if options.get(k) is not None}
    thr = options.get("thresholds")
    thr = thr if thr is not None else static.model_.thresholds
    try:
        order = parse_dynamics(text)
        selection = None
        if order == ("auto",):
            selection = select_dynamics_recordings(kind, recs, thresholds=thr)
            order = selection.chosen
            if order is None:
                return static, {**static.to_dict(),
                                "dynamics_selection": selection.to_dict()}
        res = fit_hammerstein_recordings(kind, recs, order, thresholds=thr, **signals)
    except InputError as exc:
        msg = exc.message
        raise InputError(msg if msg.startswith(name) else f"{name}: {msg}") from None
    check_not_worse(res, float(static.rms_pct), float(static.max_pct))
    block = {**res.to_dict(), "dynamics": order_text(order),
             "static": {"kind": kind, "rms_pct": float(static.rms_pct),
                        "max_pct": float(static.max_pct)}}
    if selection is not None:
        block["dynamics_selection"] = selection.to_dict()
    return res, block


#: options of a fit that the static PI beside it shares (the same signals; the same operators
#: where the model's static part is a PI: rdpi, a Hammerstein PI)
_SHARED = ("input", "output")
_SHARED_OPERATORS = ("thresholds", "n_operators")


def _pi_baseline(kind: str, recs: Sequence[Recording], options, cut, model):
    """The simplest model beside a one-input fit: the static PI fitted on the same samples
    (the same warm-up and initial state; for ``rdpi`` the same operators), or None where the
    comparison means nothing (the fit is a PI, or of the inverse direction, e.g. DIHC)."""
    if getattr(model, "kind", kind) == "pi" or getattr(model, "direction",
                                                       "forward") != "forward":
        return None
    keep = {k: options[k] for k in _SHARED if options.get(k) is not None}
    if kind in ("pi", "rdpi"):  # a Hammerstein PI's static part, an RDPI's
        keep.update({k: options[k] for k in _SHARED_OPERATORS if options.get(k) is not None})
    if len(recs) > 1:
        return fit_recordings("pi", recs, **keep)
    rec = recs[0]
    u, y = np.asarray(rec.u, dtype=float), np.asarray(rec.y, dtype=float)
    if cut is not None:
        u, y = u[:cut], y[:cut]
    return fit("pi", u, y, dt=rec.dt, warmup=int(rec.warmup),
               initial_state=rec.initial_state, **keep)


def _beside_pi(out: RecordingFit, baseline: FitResult, rec: Recording, validate, cut) -> None:
    """Put the static PI's held-out errors beside the model's (``pi_rms_pct`` in each
    held-out block) and warn where the PI generalizes better: never worse than the simplest
    model, silently."""
    block, worse = out.block, []
    if cut is not None:
        held = predict(baseline.model_, rec.u, rec.y, dt=rec.dt, warmup=cut,
                       initial_state=baseline.state_)
        pi = float(held.errors["rms_pct"])
        block["split"]["pi_rms_pct"] = pi
        if block["split"]["rms_pct"] > pi:
            worse.append(("the split", block["split"]["rms_pct"], pi))
    if validate:
        per, overall = score_recordings(baseline.model_, validate)
        v = block["validation"]
        entries = v.get("recordings", [v])
        for e, p in zip(entries, per, strict=True):
            e["pi_rms_pct"] = float(p["rms_pct"])
            if e["rms_pct"] > e["pi_rms_pct"]:
                worse.append((e["file"], e["rms_pct"], e["pi_rms_pct"]))
        if "recordings" in v:
            v["pi_rms_pct"] = float(overall["rms_pct"])
    kind = out.result.model_.kind
    for where, mine, pi in worse:
        out.warnings.append(
            f"held out ({where}): the {kind} model's rms error {mine:.4g} % is above the "
            f"static PI's {pi:.4g} %, fitted on the same samples: it generalizes worse than "
            "the simplest model (a rate-dependent or dynamic part fitted at too few rates "
            "extrapolates; identify from recordings at more rates, or use pi)")
    if worse:
        block["warnings"] = list(out.warnings)


def _with_dynamics(kind, rec, static_fit: RecordingFit, validate, text, labels, options
                   ) -> RecordingFit:
    """A Hammerstein model beside the static one (:mod:`~.hammerstein`).

    The static model is fitted as without dynamics; then the same hysteresis kind,
    thresholds, warm-up and initial state with linear dynamics after it. The scored parts are
    the Hammerstein ones, then the static ones labelled ``static: ...``; with ``"auto"`` the
    order is chosen first (:func:`~.hammerstein.select_dynamics`: on the validation recording
    when there is exactly one, else on the last part of the identification data) and its
    rows come last, labelled ``auto: ORDER``; when no dynamics predict better, the static
    model is the result, with the selection in its block.
    """
    name = labels.get("dynamics", "dynamics")
    static, rows, block, cut = (static_fit.result, static_fit.scored, static_fit.block,
                                static_fit.cut)
    method = options.get("method", "lsq")
    initial_state = rec.initial_state
    if rec.dt is None:
        raise InputError(f"{name}: the dynamics need the sample time (dt, s)")
    if method != "lsq":
        raise InputError(f"{name}: the Hammerstein fit fixes the thresholds (method lsq), "
                         f"got method {method}")
    if not (isinstance(initial_state, str) and initial_state in ("zero", "input")):
        raise InputError(f"{name}: the Hammerstein fit starts from the zero state or relaxed "
                         "at the first input (initial state zero or input)")
    u_all, y_all = np.asarray(rec.u, dtype=float), np.asarray(rec.y, dtype=float)
    u, y = (u_all, y_all) if cut is None else (u_all[:cut], y_all[:cut])
    dt, warmup = rec.dt, int(rec.warmup)
    vrec = validate[0] if len(validate) == 1 else None
    thr = options.get("thresholds")
    thr = thr if thr is not None else static.model_.thresholds
    signals = {k: options[k] for k in ("input", "output", "direction") if k in options}
    selection = None
    try:
        order = parse_dynamics(text)
        if order == ("auto",):
            val = None if vrec is None else (np.asarray(vrec.u, dtype=float),
                                             np.asarray(vrec.y, dtype=float), vrec.warmup)
            selection = select_dynamics(kind, u, y, dt=dt, thresholds=thr, warmup=warmup,
                                        initial_state=initial_state, validate=val)
            order = selection.chosen
        res = None if order is None else fit_hammerstein(
            kind, u, y, order, dt=dt, thresholds=thr, warmup=warmup,
            initial_state=initial_state, **signals)
    except InputError as exc:
        msg = exc.message
        raise InputError(msg if msg.startswith(name) else f"{name}: {msg}") from None
    sel_rows = []
    if selection is not None:
        where_sel = "validation" if vrec is not None else "tail"
        sel_rows = [Scored(f"auto: {r['order']}" + (" (chosen)" if r["order"] ==
                                                    order_text(selection.chosen) else ""),
                           r["n"], {"rms_pct": r["heldout_rms_pct"],
                                    "max_pct": r["heldout_max_pct"],
                                    "rms": r["heldout_rms"], "max_abs": r["heldout_max_abs"]},
                           where=where_sel) for r in selection.rows if r["status"] == "ok"]
    if res is None:  # auto chose no dynamics: the static model is the answer
        block = {**block, "dynamics_selection": selection.to_dict()}
        return RecordingFit(static, rows + sel_rows, block, static_fit.warnings, cut)
    check_not_worse(res, float(static.rms_pct), float(static.max_pct))
    label = order_text(order)
    first = rows[0]
    out_rows = [Scored("identification", res.n_samples, res, first.recording, first.first,
                       first.last)]
    new = {**res.to_dict(), "dynamics": label, "data": block.get("data"),
           "static": {"kind": kind, "rms_pct": float(static.rms_pct),
                      "max_pct": float(static.max_pct)}}
    if selection is not None:
        new["dynamics_selection"] = selection.to_dict()
    if cut is not None:
        held = predict(res.model_, u_all, y_all, dt=dt, warmup=cut, initial_state=res.state_)
        h = {**{k: float(v) for k, v in held.errors.items()}, "n": int(len(u_all) - cut)}
        new["split"] = {**block["split"], **h}
        new["static"]["split"] = block["split"]
        out_rows.append(Scored("held out (split)", h["n"], h, 0, cut, len(u_all) - 1))
    if vrec is not None:
        vp = predict(res.model_, vrec.u, vrec.y, dt=vrec.dt, warmup=vrec.warmup,
                     initial_state=initial_state)
        h = {**{k: float(v) for k, v in vp.errors.items()}, "n": int(vp.n_scored)}
        new["validation"] = {**block["validation"], **h}
        if selection is not None:
            new["validation"]["chose_the_order"] = True
        new["static"]["validation"] = block["validation"]
        chose = " (chose the order)" if selection is not None else ""
        last = rows[-1]
        out_rows.append(Scored(last.label + chose, h["n"], h, last.recording, last.first,
                               last.last, last.where))
    out_rows += [Scored(f"static: {r.label}", r.n, r.errors, r.recording, r.first, r.last,
                        r.where) for r in rows]
    return RecordingFit(res, out_rows + sel_rows, new, list(res.warnings), cut)


def _two_inputs(kind, rec: Recording, validate, split, separate, source, labels, options
                ) -> RecordingFit:
    """Voltage and load (``crpi``, ``coupling``: :mod:`~.crpi`), from the zero state.

    The held-out errors of a ``crpi`` model are compared with those of the voltage-only PI
    fitted on the same samples; a held-out part where the PI is better is a warning.
    """
    if rec.load is None:
        raise InputError(f"load: the {kind} model is a model of voltage and load; give the "
                         "load (N)")
    u_all, f_all, y_all = (np.asarray(a, dtype=float) for a in (rec.u, rec.load, rec.y))
    dt = rec.dt
    cut = None if separate is not None else split_index(
        len(u_all), split, t=rec.t, warmup=0, name=rec.name, label=labels.get("split", "split"))
    sl = slice(None, cut)
    if separate is not None:
        if kind != "crpi":
            raise InputError(f"separate: the paper's procedure identifies a crpi model, not "
                             f"{kind}")
        vo, lo = separate
        volt = (vo.u, vo.y) if isinstance(vo, Recording) else list(vo)
        result = fit_crpi_separate(volt, (lo.load, lo.y), (u_all, f_all, y_all),
                                   dt=dt, **options)
    elif kind == "crpi":
        result = fit_crpi(u_all[sl], f_all[sl], y_all[sl], dt=dt, **options)
    else:
        result = fit_coupling(u_all[sl], f_all[sl], y_all[sl], **options)
    # the simplest model beside it: the voltage-only PI on the same (coupled) samples
    baseline = None
    if kind == "crpi" and (cut is not None or validate):
        pi_signals = {k: options[k] for k in ("input", "output") if k in options}
        baseline = fit("pi", u_all[sl], y_all[sl], **pi_signals).model_

    def score(r: Recording, first=0):  # the model's errors on a recording of u, F, y
        return score_against_pi(result.model_, baseline, r.u, r.load, r.y, dt=dt, first=first)

    block = result.to_dict()
    if source is not None:
        block["data"] = source
    if separate is not None:
        scored = [Scored(e["name"], e["n"], e) for e in result.recordings]
    else:
        scored = [Scored("identification", result.n_samples, result, 0, 0,
                         (cut or len(u_all)) - 1)]
    held = []
    if cut is not None:
        h = score(rec, cut)
        block["split"] = {"fraction": float(split), "first": int(cut), **h}
        scored.append(Scored("held out (split)", h["n"], h, 0, cut, len(u_all) - 1))
        held.append(("the split", h))
    vblocks = []
    for j, v in enumerate(validate):
        h = score(v)
        vblocks.append({"file": v.name, **h})
        scored.append(Scored(f"held out ({v.name})", h["n"], h, 1 + j, 0, len(v.u) - 1))
        held.append((v.name, h))
    if vblocks:
        block["validation"] = vblocks[0] if len(vblocks) == 1 else {"recordings": vblocks}
    warnings = list(result.warnings)
    for where, h in held:  # never worse than the simplest model, silently
        if "warning" in h:
            warnings.append(f"held out ({where}): {h.pop('warning')}")
    if warnings:
        block["warnings"] = warnings
    return RecordingFit(result, scored, block, warnings, cut)
