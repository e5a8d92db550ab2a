"""Several hysteresis families fitted on the same data and ranked by their held-out error.

Users of this field choose among model families (PI, asymmetric PI, Preisach, Bouc–Wen, ...)
by how well each predicts data it was *not* fitted to. :func:`compare` fits every requested
kind on the training samples with :func:`hystctl.identify.fit`, predicts the held-out samples,
and ranks the families by the held-out rms error (ties by the maximum error). The in-sample
errors are reported beside them and never decide the ranking: a family with more parameters
always fits its own data at least as well.

Held-out data
-------------
``validate=(u, y)``
    A separate recording. The model runs over it from its ``"zero"`` state; the first
    ``warmup`` seconds are run but not scored (the model's memory settles: a recording that
    starts mid-history).
``split=f``
    One recording split by time: the first fraction ``f`` trains, the rest is held out. The
    model runs over the *whole* record from the ``"zero"`` state, so the training part is the
    held-out part's warm-up (the history it had), and only samples after the split (plus
    ``warmup`` seconds) are scored.

Training starts from the ``"zero"`` state at the first training sample, and its first
``warmup`` seconds are run but not fitted (``train_warmup`` says otherwise), as every
held-out recording's: a record that starts at rest, or mid-history, gives the fit the same
settled rows it gives the score. With several recordings each training recording gets the
same warm-up unless it carries its own (:class:`~hystctl.identify.recordings.Recording`).

Hysteresis with dynamics
------------------------
``hammerstein`` is ranked beside the static families: a static kind (``pi`` unless
``options["hammerstein"]["static"]`` says otherwise; over two or more training recordings
the static kind and the input delay are chosen with the order unless given) followed by
linear dynamics whose order (``dynamics: auto``) is chosen on the last part of the
*training* samples (the last training recording), so the held-out data still only rank.
When no order beats the static model there, the candidate is reported as failed with
that reason (the static kind itself is ranked). With the sample time known, the default
families include it and the rate-dependent PI (:data:`RATE_KINDS`).

The simplest model beside them
------------------------------
The static PI (:data:`REFERENCE`) is always scored on the same held-out data. Named among the
families, it is ranked with them; otherwise it is fitted on the same training samples as the
*reference* (:attr:`Comparison.reference`, not ranked), and when it predicts better than
every family compared, :attr:`Comparison.recommended` is the PI and
:attr:`Comparison.warnings` says so: a family that generalizes worse than the simplest model
is never recommended silently.

Errors are in % of the measured held-out output's peak-to-peak range (DEA eqs. 6-7 with
``|y - y_hat|``), over the scored samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hystctl.errors import HystctlError, InputError, NotInvertibleError
from hystctl.identify.families import SEVERAL_OPTIONS, has_fitter
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import training_signals
from hystctl.models.base import HysteresisModel

__all__ = ["compare", "compare_recordings", "Comparison", "Candidate", "DEFAULT_KINDS",
           "RATE_KINDS", "REFERENCE", "default_kinds", "parameter_count"]

#: the families compared when none are named
DEFAULT_KINDS = ("pi", "gpi", "preisach", "bouc_wen")
#: added to them when the sample time is known: rate-dependent PI, and a hysteresis model with
#: linear dynamics after it
RATE_KINDS = ("rdpi", "hammerstein")
#: kinds :func:`compare` fits itself, beside those :func:`hystctl.identify.fit` fits
COMPOSITE_KINDS = ("hammerstein",)
#: options of the ``hammerstein`` candidate: the static kind, the dynamics, the input delay
HAMMERSTEIN_OPTIONS = ("static", "dynamics", "nk")
#: the simplest model, scored beside every comparison
REFERENCE = "pi"
#: fewest training samples
MIN_SAMPLES = 10
#: fewest held-out samples scored: a ranking on a handful of samples ranks noise (a split of
#: 0.999 of 5 000 samples left 5, and ranked a family at 8088 %)
MIN_HELD_OUT = 100
#: fewest reversals of the input in the scored held-out part: one loop (up and back down)
MIN_REVERSALS = 2
#: keywords of :func:`hystctl.identify.fit` an ``options`` entry may set (the rest are the
#: family's own options)
FIT_KEYS = ("thresholds", "n_operators", "method", "constraint", "n_starts", "max_iter")


@dataclass
class Candidate:
    """One family's fit and held-out score.

    Attributes
    ----------
    kind : str
    status : {"ok", "failed"}
        ``"failed"``: the fit was refused or did not converge (``note`` says why).
    fit : FitResult or None
        The identification (in-sample errors, time, notes).
    held : dict or None
        Held-out ``rms_pct``, ``max_pct``, ``rms``, ``max_abs`` (:func:`~.result.errors`).
    y_hat : ndarray or None
        The prediction of the scored held-out samples, output units.
    n_parameters : int or None
    invertible : bool or None
    why_not : str
        Why the model has no inverse (the check's message), when it has none.
    note : str
        Failure message, or the fit's notes.
    rank : int or None
        1 = smallest held-out rms error.
    """

    kind: str
    status: str
    fit: FitResult | None = None
    held: dict[str, float] | None = None
    y_hat: np.ndarray | None = field(default=None, repr=False)
    n_parameters: int | None = None
    invertible: bool | None = None
    why_not: str = ""
    note: str = ""
    rank: int | None = None

    @property
    def model_(self) -> HysteresisModel | None:
        """The identified model (None when the fit failed)."""
        return None if self.fit is None else self.fit.model_

    @property
    def label(self) -> str:
        """The kind, with the static part and the order for ``hammerstein``:
        ``"hammerstein (pi + arx:1,1)"``."""
        m = self.model_
        if self.kind != "hammerstein" or m is None:
            return self.kind
        nb = np.trim_zeros(m.b, "f").size
        order = f"arx:{m.a.size - 1},{nb}" if m.dynamics == "arx" else f"fir:{nb}"
        return f"hammerstein ({m.static.kind} + {order})"


@dataclass
class Comparison:
    """The result of :func:`compare`.

    Attributes
    ----------
    candidates : list of Candidate
        In ranking order (failed fits last, in the order requested).
    held_out : str
        How the held-out samples were chosen (for captions).
    n_train, n_scored : int
        Training samples; held-out samples scored.
    u_scored, y_scored, t_scored : ndarray
        The scored held-out input, measured output and sample times (s; sample index when
        the sample time is unknown).
    t_unit : {"s", "sample"}
        The unit of ``t_scored``.
    """

    candidates: list[Candidate]
    held_out: str
    n_train: int
    n_scored: int
    u_scored: np.ndarray = field(repr=False)
    y_scored: np.ndarray = field(repr=False)
    t_scored: np.ndarray = field(repr=False)
    t_unit: str = "s"
    reference: Candidate | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def best(self) -> Candidate:
        """The family with the smallest held-out rms error."""
        return self.candidates[0]

    @property
    def recommended(self) -> Candidate:
        """The model to use: :attr:`best`, unless the static PI (:attr:`reference`, fitted on
        the same samples beside families that did not include it) predicts the held-out
        data better; then the PI (and :attr:`warnings` says so)."""
        ref = self.reference
        if ref is not None and ref.status == "ok" and (
                ref.held["rms_pct"] < self.best.held["rms_pct"]):
            return ref
        return self.best

    def to_pandas(self):
        """One row per family: rank, errors (in-sample and held out, %), parameters, time;
        the reference last (no rank)."""
        import pandas as pd

        rows = []
        for c in [*self.candidates, *([self.reference] if self.reference else [])]:
            f, h = c.fit, c.held
            rows.append({
                "rank": c.rank,
                "family": f"{c.kind} (reference)" if c is self.reference else c.kind,
                "status": c.status,
                "parameters": c.n_parameters,
                "heldout_rms_pct": None if h is None else h["rms_pct"],
                "heldout_max_pct": None if h is None else h["max_pct"],
                "fit_rms_pct": None if f is None else f.rms_pct,
                "fit_max_pct": None if f is None else f.max_pct,
                "fit_seconds": None if f is None else f.seconds,
                "invertible": c.invertible,
                "note": c.why_not if c.status == "ok" and c.why_not else c.note,
            })
        return pd.DataFrame(rows)


def default_kinds(dt: float | None) -> list[str]:
    """The families compared when none are named: :data:`DEFAULT_KINDS`, and
    :data:`RATE_KINDS` when the sample time ``dt`` is known."""
    return list(DEFAULT_KINDS) + (list(RATE_KINDS) if dt is not None else [])


def parameter_count(model: HysteresisModel) -> int:
    """Identified parameters of a model (the linear and nonlinear ones its fit determines)."""
    if model.kind == "hammerstein":  # the static part, the poles, the numerator at unit gain
        return (parameter_count(model.static) + model.a.size - 1
                + np.trim_zeros(model.b, "f").size - 1)
    own = getattr(model, "n_parameters", None)
    if isinstance(own, int):
        return own
    return model.n_operators


def _reversals(u: np.ndarray) -> int:
    """How often ``u`` changes direction (flat stretches skipped)."""
    d = np.diff(np.asarray(u, dtype=float))
    s = np.sign(d[d != 0])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def _check_held_out(u_run, start: int, option: str, what: str) -> None:
    """Refuse a held-out part too small to rank on: fewer than :data:`MIN_HELD_OUT` scored
    samples, or an input that does not go up and back (:data:`MIN_REVERSALS`)."""
    n = int(np.asarray(u_run).shape[0]) - int(start)
    if n < MIN_HELD_OUT:
        raise InputError(f"{option}: {what} leaves {max(n, 0)} held-out sample(s) to score; at "
                         f"least {MIN_HELD_OUT} are needed to rank the families (give a "
                         "smaller training fraction or a longer recording)")
    u_s = np.asarray(u_run, dtype=float)[start:]
    u_s = u_s[:, 0] if u_s.ndim > 1 else u_s
    r = _reversals(u_s)
    if r < MIN_REVERSALS:
        raise InputError(f"{option}: {what}: the held-out input changes direction {r} time(s); "
                         f"at least {MIN_REVERSALS} (one loop) are needed to rank hysteresis "
                         "models on it (give a smaller training fraction or a longer "
                         "recording)")


def _held_out(u, y, validate, split, warmup, dt):
    """Training data, held-out input run from zero, and the first scored index."""
    if (validate is None) == (split is None):
        raise InputError("compare: give held-out data: a separate recording (--validate FILE) "
                         "or a split of this one (--split FRACTION), exactly one of them; the "
                         "families are never ranked by their in-sample error")
    warmup = float(warmup or 0.0)
    if not (np.isfinite(warmup) and warmup >= 0.0):
        raise InputError(f"--warmup: must be a number of seconds >= 0, got {warmup!r}")
    if warmup > 0.0 and dt is None:
        raise InputError("--warmup: a warm-up in seconds needs the sample time; give "
                         "--sample-rate HZ or --time COLUMN")
    w = int(round(warmup / dt)) if warmup > 0.0 else 0
    if split is not None:
        split = float(split)
        if not 0.0 < split < 1.0:
            raise InputError(f"--split: the training fraction must be in (0, 1), got {split!r}")
        u_all, y_all = training_signals(u, y)
        n_train = int(round(split * u_all.size))
        if n_train < MIN_SAMPLES:
            raise InputError(f"--split: {split:g} of {u_all.size} samples leaves {n_train} for "
                             f"training; at least {MIN_SAMPLES} are needed")
        start = n_train + w
        _check_held_out(u_all, start, "--split", f"{split:g} of {u_all.size} samples")
        desc = (f"time split: first {split:g} trains ({n_train} samples), the rest is held out"
                + (f" after a warm-up of {warmup:g} s" if w else "")
                + "; the model runs over the whole record")
        return u_all[:n_train], y_all[:n_train], u_all, y_all, start, desc, warmup
    u_tr, y_tr = training_signals(u, y)
    try:
        u_v, y_v = training_signals(*validate, min_samples=2)
    except InputError as exc:
        raise InputError(f"--validate: {exc.message}") from None
    _check_held_out(u_v, w, "--validate", f"the recording of {np.shape(u_v)[0]} samples")
    desc = ("held-out recording" + (f" after a warm-up of {warmup:g} s (run, not scored)" if w
                                    else "") + "; the model runs over it from rest")
    return u_tr, y_tr, u_v, y_v, w, desc, warmup


def _invertibility(model: HysteresisModel, lo: float, hi: float) -> tuple[bool, str]:
    from hystctl.inverse import check_invertible

    try:
        check_invertible(model, input_range=(lo, hi))
    except (NotInvertibleError, InputError) as exc:
        return False, exc.message
    return True, ""


def _several(u, y, more, validate, split, warmup, dt):
    """Several training and/or held-out recordings: each its own history (module docstring).

    An item of ``more`` or ``validate`` is ``(u, y)`` (run from rest; a held-out one after
    ``warmup`` s) or a :class:`~hystctl.identify.recordings.Recording` with its own warm-up
    (samples) and initial state.
    """
    from hystctl.identify.recordings import Recording

    if split is not None:
        raise InputError("--split: with several recordings hold data out with --validate "
                         "FILE (repeatable)")
    if validate is None:
        raise InputError("compare: give held-out data (--validate FILE); the families are "
                         "never ranked by their in-sample error")
    held = [validate] if isinstance(validate, tuple | Recording) else list(validate)
    w = int(round(float(warmup or 0.0) / dt)) if warmup and dt else 0
    train = []
    for j, item in enumerate([(u, y), *more]):
        own = item if isinstance(item, Recording) else Recording(*item, dt, w, "zero")
        uj, yj = training_signals(own.u, own.y)
        train.append(Recording(uj, yj, dt, own.warmup, own.initial_state,
                               own.name or f"training recording {j + 1}"))
    vs = []
    for j, item in enumerate(held):
        own = item if isinstance(item, Recording) else Recording(*item, dt, w, "zero")
        try:
            uj, yj = training_signals(own.u, own.y, min_samples=2)
        except InputError as exc:
            raise InputError(f"--validate: {exc.message}") from None
        name = own.name or f"held-out recording {j + 1}"
        if uj.size - own.warmup < 2:
            raise InputError(f"--warmup: {own.warmup} samples leave fewer than 2 held-out "
                             f"samples of {name}")
        vs.append(Recording(uj, yj, dt, own.warmup, own.initial_state, name))
    return train, vs


def _compare_several(kinds, train, held, *, dt, options, n_operators, keep_going, common,
                     reference=()):
    """:func:`compare` over several recordings: every kind of
    :func:`~hystctl.identify.families.several_kinds` fitted over all of them
    (:func:`~hystctl.identify.families.fit_several`), each recording from its own state."""
    from hystctl.identify.families import fit_several, several_kinds
    from hystctl.identify.prediction import predict
    from hystctl.identify.recordings import KINDS, score_recordings

    u_tr = np.concatenate([r.u for r in train])  # ranges only, never a signal
    lo, hi = float(u_tr.min()), float(u_tr.max())
    fitted = several_kinds()
    out: list[Candidate] = []
    for kind in kinds:
        kw = dict(options.get(kind, {}))
        if n_operators is not None and kind in ("pi", "mpim", "rdpi", "gpi"):
            kw.setdefault("n_operators", n_operators)
        own = {k: kw.pop(k) for k in list(kw) if k not in FIT_KEYS}
        if own and not has_fitter(kind) and kind not in COMPOSITE_KINDS \
                and not set(own) <= set(SEVERAL_OPTIONS.get(kind, ())):
            raise InputError(f"options: {kind} takes no option {sorted(own)[0]!r}")
        unknown = (sorted(set(kw) - {"thresholds", "n_operators", "constraint"})
                   if kind in (*KINDS, *COMPOSITE_KINDS) else [])
        if kind not in (*fitted, *COMPOSITE_KINDS):
            out.append(Candidate(kind, "failed", note=(
                f"fitted from one recording at a time; with several recordings compare "
                f"ranks {', '.join(fitted)} and {', '.join(COMPOSITE_KINDS)}")))
            continue
        try:
            if unknown:
                raise InputError(f"option {unknown[0]!r} is not taken by a fit over several "
                                 "recordings")
            if kind == "hammerstein":
                res, refused = _hammerstein_several(train, dt, own, kw, common)
                if refused:
                    out.append(Candidate(kind, "failed", note=refused))
                    continue
            else:
                res = fit_several(kind, train, options=own or None, **kw, **common)
            per, overall = score_recordings(res.model_, held)
        except HystctlError as exc:
            if not (keep_going or kind in reference):
                raise type(exc)(f"compare: family {kind}: {exc.message}") from None
            out.append(Candidate(kind, "failed", note=exc.message))
            continue
        ok, why = _invertibility(res.model_, lo, hi)
        y_hat = np.concatenate([predict(res.model_, r.u, r.y, dt=r.dt, warmup=r.warmup,
                                        initial_state=r.initial_state).y_hat[r.warmup:]
                                for r in held])
        held_err = {k: overall[k] for k in ("rms_pct", "max_pct", "rms", "max_abs")}
        out.append(Candidate(kind, "ok", fit=res, held=held_err, y_hat=y_hat,
                             n_parameters=parameter_count(res.model_), invertible=ok,
                             why_not=why, note=res.notes))
    return out


def _checked_kinds(kinds, dt, options) -> tuple[list[str], dict]:
    """The families to compare (:func:`default_kinds` when none), checked, and their
    options."""
    from hystctl.models.catalog import MODELS

    kinds = list(kinds or []) or default_kinds(dt)
    valid = MODELS.kinds("fit") + list(COMPOSITE_KINDS)
    for k in kinds:
        if k not in valid:
            raise InputError(f"--models: unknown or unfittable kind {k!r}; valid: "
                             f"{', '.join(valid)}")
    dup = sorted({k for k in kinds if kinds.count(k) > 1})
    if dup:
        raise InputError(f"--models: {dup[0]!r} is named twice")
    options = {k: dict(v) for k, v in (options or {}).items()}
    for k in options:
        if k not in kinds:
            raise InputError(f"options: {k!r} is not among the compared families "
                             f"({', '.join(kinds)})")
    return kinds, options


def _ranked(out: list[Candidate], extra: list[str], n_kinds: int) -> tuple[list, Candidate | None,
                                                                        list[str]]:
    """The candidates in ranking order (failed last), the reference taken out of them when it
    was not asked for (``extra``), and the warnings: never worse than the simplest model,
    silently."""
    ref = next((c for c in out if c.kind in extra), None)
    out = [c for c in out if c.kind not in extra]
    good = sorted((c for c in out if c.status == "ok"),
                  key=lambda c: (c.held["rms_pct"], c.held["max_pct"]))
    if not good:
        reasons = "; ".join(f"{c.kind}: {c.note}" for c in out)
        raise InputError(f"compare: no family could be fitted ({reasons})")
    for i, c in enumerate(good):
        c.rank = i + 1
    warnings = []
    if ref is None:
        ref = next((c for c in good if c.kind == REFERENCE), None)
        if ref is not None and good[0] is ref and n_kinds > 1:
            warnings.append(f"none of the other families predicts the held-out data better "
                            f"than the static {REFERENCE} ({ref.held['rms_pct']:.4g} %); the "
                            f"{REFERENCE} is recommended")
        ref = None  # ranked with the others
    elif ref.status != "ok":
        warnings.append(f"the static {REFERENCE}, the reference every family is held against, "
                        f"could not be fitted ({ref.note}); the ranking has no reference")
    elif ref.held["rms_pct"] < good[0].held["rms_pct"]:
        warnings.append(f"the best family compared, {good[0].label} "
                        f"({good[0].held['rms_pct']:.4g} %), predicts the held-out data worse "
                        f"than the static {REFERENCE} ({ref.held['rms_pct']:.4g} %) fitted on "
                        f"the same samples: the {REFERENCE} is recommended (add it to the "
                        "families to rank it)")
    return good + [c for c in out if c.status != "ok"], ref, warnings


def compare_recordings(kinds, train, held, *, dt: float | None, options=None,
                       n_operators: int | None = None, keep_going: bool = False,
                       input=None, output=None, warmup: float = 0.0) -> Comparison:
    """:func:`compare` over :class:`~hystctl.identify.recordings.Recording` objects: several
    training recordings and/or several held-out ones, each with its own warm-up (samples)
    and initial state; ``warmup`` (s) is only for the caption."""
    kinds, options = _checked_kinds(kinds, dt, options)
    extra = [] if REFERENCE in kinds else [REFERENCE]
    common = {k: v for k, v in (("input", input), ("output", output)) if v is not None}
    out = _compare_several(kinds + extra, list(train), list(held), dt=dt, options=options,
                           n_operators=n_operators, keep_going=keep_going, common=common,
                           reference=extra)
    ranked, ref, warnings = _ranked(out, extra, len(kinds))
    warnings += _rate_warnings(ranked, ref, [r.u[r.warmup:] for r in train],
                               [r.u[r.warmup:] for r in held], dt)
    u_sc = np.concatenate([r.u[r.warmup:] for r in held])
    y_sc = np.concatenate([r.y[r.warmup:] for r in held])
    t_sc = np.arange(u_sc.size) * (dt if dt is not None else 1.0)
    own = len({r.warmup for r in [*train, *held]}) > 1
    desc = (f"{len(train)} training recording(s), {len(held)} held-out recording(s), "
            + ("each after its own warm-up" if own else "each run from rest"
               + (f" after a warm-up of {warmup:g} s (run, not fitted or scored)" if warmup else
                  f" after a warm-up of {held[0].warmup} samples (run, not fitted or scored)"
                  if held[0].warmup else ""))
            + "; held-out errors over all of them together")
    return Comparison(ranked, desc, int(sum(r.u.size for r in train)), int(u_sc.size), u_sc,
                      y_sc, t_sc, "s" if dt is not None else "sample", ref, warnings)


def compare(kinds, u, y, *, dt: float | None = None, validate=None, split: float | None = None,
            warmup: float = 0.0, options: dict[str, dict[str, Any]] | None = None,
            n_operators: int | None = None, keep_going: bool = False, seed: int = 0,
            input=None, output=None, more=None, train_warmup: float | None = None
            ) -> Comparison:
    """Fit several families on the same training data and rank them by held-out error.

    Parameters
    ----------
    kinds : sequence of str
        Model kinds that :func:`hystctl.identify.fit` fits (``pi``, ``gpi``, ``preisach``,
        ``bouc_wen``, ``mpim``, ``rdpi``, ...) and ``hammerstein`` (a static kind with linear
        dynamics after it; options ``static``, default ``pi``, ``dynamics``, default
        ``auto``, and ``nk``); default :func:`default_kinds` when empty. The static PI is
        scored beside them when it is not among them (:attr:`Comparison.reference`).
    u, y : array_like, shape (n,)
        Input and measured output (training data, or the whole record with ``split``).
    dt : float, optional
        Sample time in s (``rdpi``; ``warmup``; the times of the scored samples).
    validate : (array_like, array_like) or list of them, optional
        Held-out input and output (module docstring); several recordings are each run from
        rest and scored over all of them together (an item may be a
        :class:`~hystctl.identify.recordings.Recording` with its own warm-up).
    more : list of (array_like, array_like), optional
        Further training recordings: every kind is then fitted over all of them, each from
        its own zero state (:func:`hystctl.identify.families.fit_several`).
    split : float, optional
        Training fraction of the record, in (0, 1).
    warmup : float
        Seconds at the start of the held-out samples that are run but not scored, and at
        the start of the training samples that are run but not fitted (module docstring).
    train_warmup : float, optional
        Seconds of the training samples run but not fitted, when not ``warmup``.
    options : dict, optional
        Per kind, keywords for :func:`~hystctl.identify.fit`: the common ones
        (``thresholds``, ``n_operators``, ``constraint``, ``max_iter``, ...) and the family's
        own (``{"preisach": {"n_levels": 16}, "gpi": {"degree": 2}}``).
    n_operators : int, optional
        Operators of every kind that has play operators (``pi``, ``mpim``, ``rdpi``, ``gpi``)
        unless its ``options`` say otherwise.
    keep_going : bool
        A family whose fit fails is reported as failed (with the reason) and the others are
        ranked; by default the first failure raises.
    seed : int
        Passed to the fits (random starts).
    input, output : Signal, optional
        Names and units for the models.

    Returns
    -------
    Comparison

    Raises
    ------
    InputError
        No held-out data (or both kinds), a bad split or warm-up, an unknown or repeated kind.
    HystctlError
        A family's fit failed (without ``keep_going``): its message, prefixed with the kind.
    """
    from hystctl.identify.fitting import fit
    from hystctl.identify.recordings import Recording

    kinds, options = _checked_kinds(kinds, dt, options)
    if more or isinstance(validate, list | Recording):
        if train_warmup is not None:
            raise InputError("train_warmup: with several recordings give each its own "
                             "warm-up (a Recording)")
        train, held = _several(u, y, list(more or []), validate, split, warmup, dt)
        return compare_recordings(kinds, train, held, dt=dt, options=options,
                                  n_operators=n_operators, keep_going=keep_going, input=input,
                                  output=output, warmup=warmup)
    extra = [] if REFERENCE in kinds else [REFERENCE]
    u_tr, y_tr, u_run, y_run, start, desc, warm_s = _held_out(u, y, validate, split, warmup, dt)
    n_scored = u_run.size - start
    if n_scored < 2:
        raise InputError(f"--warmup: {warm_s:g} s leaves {max(n_scored, 0)} held-out sample(s) "
                         "to score; shorten the warm-up or hold out more data")
    w_tr = _training_warmup(warm_s if train_warmup is None else train_warmup, dt, u_tr.size)
    if w_tr:
        desc += f"; the first {w_tr} training samples run, not fitted"
    y_sc = y_run[start:]
    if not np.ptp(y_sc) > 0.0:
        raise InputError("held-out data: the scored output is constant; errors in % of its "
                         "range are undefined")
    lo, hi = float(u_tr.min()), float(u_tr.max())
    common = {"input": input, "output": output}
    common = {k: v for k, v in common.items() if v is not None}
    out: list[Candidate] = []
    for kind in kinds + extra:
        kw = dict(options.get(kind, {}))
        family_opts = {key: kw.pop(key) for key in list(kw) if key not in FIT_KEYS}
        if n_operators is not None and kind in ("pi", "mpim", "rdpi", "gpi"):
            kw.setdefault("n_operators", n_operators)
        only_several = sorted(set(family_opts) & set(SEVERAL_OPTIONS.get(kind, ())))
        if only_several:
            raise InputError(f"options: {kind}.{only_several[0]} applies to a fit over several "
                             "training recordings (give two or more; one recording has one "
                             "rate profile)")
        if family_opts and not has_fitter(kind) and kind not in COMPOSITE_KINDS:
            raise InputError(f"options: {kind} takes no option {sorted(family_opts)[0]!r}")
        try:
            if kind == "hammerstein":
                res, refused = _fit_hammerstein(u_tr, y_tr, dt, family_opts, kw, common,
                                                warmup=w_tr)
                if refused:
                    out.append(Candidate(kind, "failed", note=refused))
                    continue
            else:
                # the papers' other methods fit from the zero state over every sample
                ws = {"warmup": w_tr} if w_tr and kw.get("method", "lsq") == "lsq" else {}
                res = fit(kind, u_tr, y_tr, dt=dt, seed=seed, options=family_opts or None,
                          **kw, **ws, **common)
            y_hat, _ = res.model_.predict(u_run, dt=dt)
            held = errors(y_sc, y_hat[start:])
        except HystctlError as exc:
            if not (keep_going or kind in extra):
                raise type(exc)(f"compare: family {kind}: {exc.message}") from None
            out.append(Candidate(kind, "failed", note=exc.message))
            continue
        ok, why = _invertibility(res.model_, lo, hi)
        out.append(Candidate(kind, "ok", fit=res, held=held, y_hat=y_hat[start:],
                             n_parameters=parameter_count(res.model_), invertible=ok,
                             why_not=why, note=res.notes))
    ranked, ref, warnings = _ranked(out, extra, len(kinds))
    warnings += _rate_warnings(ranked, ref, [u_tr[w_tr:]], [u_run[start:]], dt)
    t = (np.arange(u_run.size) * dt if dt is not None else np.arange(u_run.size, dtype=float))
    return Comparison(ranked, desc, int(u_tr.size), int(n_scored), u_run[start:],
                      y_sc, t[start:], "s" if dt is not None else "sample", ref, warnings)


def _rate_warnings(ranked, ref, train_u, held_u, dt) -> list[str]:
    """A rate-dependent PI recommended on held-out data faster than its training data
    (:func:`hystctl.identify.rate_ridge.extrapolation`): it predicted them, and its slopes
    are extrapolated all the same."""
    best = ranked[0]
    if ref is not None and ref.status == "ok" and ref.held["rms_pct"] < best.held["rms_pct"]:
        best = ref
    if dt is None or best.kind != "rdpi":
        return []
    from hystctl.identify.rate_ridge import extrapolation

    why = extrapolation(train_u, held_u, dt)
    return [f"rdpi: {why}"] if why else []


def _training_warmup(seconds, dt, n: int) -> int:
    """Samples of the training data run but not fitted (``seconds`` of them)."""
    seconds = float(seconds or 0.0)
    if not (np.isfinite(seconds) and seconds >= 0.0):
        raise InputError(f"train_warmup: must be a number of seconds >= 0, got {seconds!r}")
    if seconds == 0.0:
        return 0
    if dt is None:
        raise InputError("--warmup: a warm-up in seconds needs the sample time; give "
                         "--sample-rate HZ or --time COLUMN")
    w = int(round(seconds / dt))
    if n - w < MIN_SAMPLES:
        raise InputError(f"--warmup: {seconds:g} s ({w} samples) leaves {max(n - w, 0)} of the "
                         f"{n} training samples to fit; at least {MIN_SAMPLES} are needed "
                         "(shorten the warm-up or give a longer recording)")
    return w


def _fit_hammerstein(u, y, dt, opts: dict, kw: dict, common: dict, warmup: int = 0):
    """The ``hammerstein`` candidate: a static kind (default ``pi``) and its dynamics.

    ``dynamics: auto`` (the default) chooses the order on the last part of the *training*
    data (:func:`hystctl.identify.hammerstein.select_dynamics`), never on the held-out data
    that rank the families. Returns ``(FitResult, "")``, or ``(None, reason)`` when no
    dynamics predicted better than the static model (the static kind is in the ranking
    already) or the dynamic model fits worse than its static part.
    """
    from hystctl.identify.fitting import fit
    from hystctl.identify.hammerstein import (
        check_not_worse,
        fit_hammerstein,
        order_text,
        select_dynamics,
    )
    from hystctl.identify.thresholds import uniform_thresholds

    static, order, nk = _hammerstein_options(opts, dt)

    def thresholds_for(kind):
        thr = kw.get("thresholds")
        return thr if thr is not None else uniform_thresholds(
            kind, u, kw.get("n_operators") or {"mpim": 5, "pi": 7, "rdpi": 7}[kind])

    if "auto" in (static, nk):
        # the last part of one recording runs at the rates of the rest: on the piezo twin's
        # 5 Hz recording the pair chosen there predicted 25 Hz at 32 % (the static PI: 4.2 %)
        raise InputError("hammerstein: static auto and nk auto choose on the last training "
                         "recording, fitted on the others; the last part of one recording "
                         "runs at the same rates and cannot tell; give two or more --data "
                         "recordings at different rates")
    how = ""
    thr = thresholds_for(static)
    base = fit(static, u, y, thresholds=thr, dt=dt, warmup=warmup, **common)
    if order == ("auto",):
        sel = select_dynamics(static, u, y, dt=dt, thresholds=thr, nk=nk, warmup=warmup)
        if sel.chosen is None:
            return None, (f"no dynamics order predicted the last part of the training data "
                          f"better than the static {static} ({sel.criterion}); the static "
                          f"{static} is the one to rank")
        order, how = sel.chosen, f" (auto: {sel.criterion})"
    res = fit_hammerstein(static, u, y, order, dt=dt, thresholds=thr, nk=nk, warmup=warmup,
                          **common)
    try:
        check_not_worse(res, base.rms_pct, base.max_pct)
    except HystctlError as exc:
        return None, exc.message
    res.notes = f"{static} + {order_text(order)}{how}; {res.notes}"
    return res, ""


def _auto_pick(select, static, nk, order, thresholds_for):
    """``static: auto`` / ``nk: auto``: :func:`hystctl.identify.hammerstein_choice.choose`."""
    from hystctl.identify.hammerstein_choice import choose

    return choose(select, static, nk, order, thresholds_for=thresholds_for)


def _hammerstein_options(opts: dict, dt):
    """``(static kind, order, nk)`` of the ``hammerstein`` candidate's options."""
    from hystctl.identify.hammerstein import parse_dynamics

    bad = sorted(set(opts) - set(HAMMERSTEIN_OPTIONS))
    if bad:
        raise InputError(f"options: hammerstein takes no option {bad[0]!r}; valid: "
                         f"{', '.join(HAMMERSTEIN_OPTIONS)}")
    if dt is None:
        raise InputError("hammerstein: the dynamics need the sample time; give --sample-rate HZ "
                         "or --time COLUMN")
    from hystctl.identify.hammerstein_choice import check_choice

    static = str(opts.get("static", "pi"))
    nk = opts.get("nk", 1)
    check_choice(static, nk)
    return static, parse_dynamics(str(opts.get("dynamics", "auto"))), nk


def _hammerstein_several(train, dt, opts: dict, kw: dict, common: dict):
    """The ``hammerstein`` candidate over several training recordings
    (:mod:`~hystctl.identify.hammerstein_recordings`): ``dynamics: auto`` chooses the order
    on the last training recording with the orders fitted on the others, never on the
    held-out recordings that rank the families; the chosen order is then fitted over all of
    them. With two or more, ``static`` and ``nk`` default to ``"auto"`` (chosen with the
    order, :mod:`~hystctl.identify.hammerstein_choice`). No separable output-error
    refinement: on the piezo twin it fitted the training rates closer and predicted five
    times faster ones several times worse (``fit_hammerstein_recordings``, ``refine``).
    Returns ``(FitResult, "")`` or ``(None, reason)`` as :func:`_fit_hammerstein`."""
    from hystctl.identify.hammerstein import check_not_worse, order_text
    from hystctl.identify.hammerstein_recordings import (
        fit_hammerstein_recordings,
        select_dynamics_recordings,
    )
    from hystctl.identify.recordings import DEFAULT_OPERATORS, fit_recordings
    from hystctl.identify.thresholds import uniform_thresholds

    if len(train) >= 2:  # the static kind and the delay chosen unless given
        opts = {"static": "auto", "nk": "auto", **opts}
    static, order, nk = _hammerstein_options(opts, dt)

    def thresholds_for(kind):
        thr = kw.get("thresholds")
        u_all = np.concatenate([r.u for r in train])  # the range only
        return thr if thr is not None else uniform_thresholds(
            kind, u_all, kw.get("n_operators") or DEFAULT_OPERATORS[kind])

    how = ""
    if "auto" in (static, nk):  # static kind and/or delay chosen with the order
        if len(train) < 2:
            raise InputError("hammerstein: static or nk auto over recordings chooses on the "
                             "last training recording; give two or more")
        static_rows: dict = {}  # the static fit does not depend on the delay
        pick = _auto_pick(lambda kind, thr, d, orders: select_dynamics_recordings(
            kind, train, thresholds=thr, nk=d, orders=orders,
            static_rows=static_rows), static, nk, order, thresholds_for)
        if pick.order is None:
            return None, (f"no dynamics predicted the last training recording better than "
                          f"the static {pick.static} ({pick.criterion}); the static "
                          f"{pick.static} is the one to rank")
        static, nk, order, how = pick.static, pick.nk, pick.order, f" (auto: {pick.sentence()})"
    thr = thresholds_for(static)
    base = fit_recordings(static, train, thresholds=thr, **common)
    if order == ("auto",):
        if len(train) < 2:
            raise InputError("hammerstein: dynamics auto over recordings chooses the order on "
                             "the last training recording; give two or more")
        sel = select_dynamics_recordings(static, train, thresholds=thr, nk=nk)
        if sel.chosen is None:
            return None, (f"no dynamics order predicted the last training recording better "
                          f"than the static {static} ({sel.criterion}); the static {static} "
                          "is the one to rank")
        order, how = sel.chosen, f" (auto: {sel.criterion})"
    res = fit_hammerstein_recordings(static, train, order, thresholds=thr, nk=nk, **common)
    try:
        check_not_worse(res, base.rms_pct, base.max_pct)
    except HystctlError as exc:
        return None, exc.message
    res.notes = f"{static} + {order_text(order)}{how}; {res.notes}"
    return res, ""
