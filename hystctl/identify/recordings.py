"""One model from several recordings: each runs from its own history, one least squares.

Rate-dependent terms cannot be told apart from the hysteresis on one rate profile (on one
frequency the rate is a function of the input on each branch, so eq. 6's offsets ``a_i`` and
slopes ``k_i`` trade off); recordings at several frequencies separate them. Each recording is
a separate experiment with its own history, so the signals are never concatenated (that would
carry the memory of one recording's last sample into the next one's first, and a rate
estimate across the seam). Instead, for recordings ``j = 1..J``:

1. the regressor ``A_j`` of recording ``j`` is built from *its own* operator state before its
   first sample (``"zero"``, ``"input"``, given, or estimated) and its own sample time
   (:func:`hystctl.identify.regressors.layout`), and its first ``warmup_j`` rows only advance
   the operators (run, neither fitted nor scored);
2. the scored rows are stacked, ``A = [A_1; ...; A_J]``, ``b = [y_1; ...; y_J]``, and one
   linear least-squares problem ``min ||A x - b||`` is solved, block by block in O(p^2)
   memory (:mod:`hystctl.identify.streaming`: the Gram sums of the recordings add; the
   constraints of :mod:`hystctl.identify.constraints` work on the compressed problem).

The thresholds are fixed (``method="lsq"``), uniform over the range of *all* inputs when not
given. With ``initial_state="estimate"`` every recording's operator states are estimated
(:func:`hystctl.identify.initial.estimate_state`, from its warm-up when it has one) and the
weights refitted, alternately, while the total error falls.

Errors are reported per recording (% of that recording's output range over its scored
samples) and overall: over every scored sample of every recording, in % of the range of all
of them together.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.constraints import CONSTRAINTS, linear_fit, slope_margin
from hystctl.identify.initial import CONVENTIONS, estimate_state, forgotten, operator_state
from hystctl.identify.prediction import check_warmup
from hystctl.identify.regressors import Design, layout, n_parameters
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import signal_array
from hystctl.identify.streaming import magnitude_limit, overflow_error
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import HysteresisModel, Signal
from hystctl.operators import check_thresholds
from hystctl.operators import initial_state as initial_state_ops
from hystctl.resources import limit

__all__ = ["Recording", "StackedDesign", "fit_recordings", "score_recordings", "KINDS",
           "check_operator_cap"]

#: the kinds fitted over several recordings (linear in their parameters, thresholds fixed)
KINDS = ("pi", "mpim", "rdpi")
#: operators when neither thresholds nor their number is given (as :func:`~.fitting.fit`)
DEFAULT_OPERATORS = {"mpim": 5, "pi": 7, "rdpi": 7}
#: rounds of the alternating state estimate and weight fit (``initial_state="estimate"``)
ESTIMATE_ROUNDS = 4


@dataclass
class Recording:
    """One recording of a multi-recording fit.

    Attributes
    ----------
    u : ndarray, shape (n,)
        Input samples (e.g. V).
    y : ndarray, shape (n,)
        Measured output (e.g. um).
    dt : float or None
        Sample time in s (required by ``rdpi``).
    warmup : int
        Leading samples run through the model but neither fitted nor scored.
    initial_state : {"zero", "input", "estimate"} or ndarray, shape (m,)
        The operator states before this recording's first sample.
    name : str
        For messages and the per-recording errors (e.g. the file name).
    t : ndarray, shape (n,), optional
        Sample times in s (a split of the record is by time when they are known).
    load : ndarray, shape (n,), optional
        The load in N, the second input of a model of voltage and load (``crpi``).
    """

    u: np.ndarray
    y: np.ndarray
    dt: float | None = None
    warmup: int = 0
    initial_state: object = "zero"
    name: str = ""
    t: np.ndarray | None = None
    load: np.ndarray | None = None


def check_operator_cap(n_operators=None, thresholds=None) -> None:
    """Refuse more operators than the ``fit_operators`` limit (:mod:`hystctl.resources`).

    A fit's time grows with the square of its operators, and hundreds are already numerically
    rank deficient on measured inputs; ``HYSTCTL_MAX_FIT_OPERATORS`` raises the limit.

    Raises
    ------
    InputError
        ``n_operators`` or the number of ``thresholds`` above the limit.
    """
    cap = int(limit("fit_operators", error=InputError))
    if n_operators is not None and not isinstance(n_operators, bool) and isinstance(
            n_operators, int | np.integer) and n_operators > cap:
        raise InputError(f"n_operators: {n_operators} operators is above the fit's limit of "
                         f"{cap} (raise it with HYSTCTL_MAX_FIT_OPERATORS)")
    if thresholds is not None and np.size(thresholds) > cap:
        raise InputError(f"thresholds: {np.size(thresholds)} operators is above the fit's "
                         f"limit of {cap} (raise it with HYSTCTL_MAX_FIT_OPERATORS)")


@dataclass
class StackedDesign(Design):
    """The scored rows of several recordings' designs, stacked (module docstring).

    ``parts`` holds each recording's design (its own operator state and rate estimate) and
    its first scored row; :meth:`blocks` yields the scored rows of one recording after the
    other, numbered as rows of the stacked ``b``. ``u`` and ``rate`` are the scored samples
    stacked, for messages and the invertibility constraint's rate range.
    """

    parts: list[tuple[Design, int]] = field(default_factory=list)

    def blocks(self, rows: int) -> Iterator[tuple[int, np.ndarray]]:
        """``(first stacked row, rows)`` of every recording's scored rows, in order."""
        offset = 0
        for d, first in self.parts:
            for k0, A in d.blocks(rows):
                k1 = k0 + A.shape[0]
                if k1 <= first:
                    continue  # warm-up: the operators advance, nothing is fitted
                if k0 < first:
                    A = A[first - k0:]
                    k0 = first
                yield offset + k0 - first, A
            offset += d.u.size - first


def stack(kind: str, recordings: Sequence[Recording], thresholds: np.ndarray, states,
          rate_tau: float = 0.0) -> tuple[StackedDesign, np.ndarray]:
    """The stacked design of ``recordings`` and the stacked scored output ``b``.

    ``states[j]`` is recording ``j``'s operator state before its first sample.
    """
    parts = [(layout(kind, rec.u, thresholds, dt=rec.dt, rate_tau=rate_tau, state=s),
              rec.warmup) for rec, s in zip(recordings, states, strict=True)]
    d0 = parts[0][0]
    u = np.concatenate([d.u[w:] for d, w in parts])
    rate = (None if d0.rate is None else np.concatenate([d.rate[w:] for d, w in parts]))
    b = np.concatenate([rec.y[rec.warmup:] for rec in recordings])
    sd = StackedDesign(kind, thresholds, None, list(d0.names), d0.ops, merged=d0.merged,
                       dt=d0.dt, rate_tau=rate_tau, rate=rate, u=u, state=None, parts=parts)
    return sd, b


def _check(kind: str, recordings, rate_tau: float) -> list[Recording]:
    if kind not in KINDS:
        raise InputError(f"kind: fit_recordings fits {', '.join(KINDS)}; the {kind} family "
                         "is fitted over several recordings by "
                         "hystctl.identify.fit_several")
    if not recordings:
        raise InputError("recordings: give at least one recording")
    out = []
    for j, rec in enumerate(recordings):
        label = rec.name or f"recording {j + 1}"
        try:
            u = signal_array(rec.u, "input")
            y = signal_array(rec.y, "output")
        except InputError as exc:
            raise InputError(f"{label}: {exc.message}") from None
        if u.size != y.size:
            raise InputError(f"{label}: input and output lengths differ ({u.size} and "
                             f"{y.size} samples); they must be sampled together")
        if kind == "rdpi" and (rec.dt is None or not np.isfinite(rec.dt) or rec.dt <= 0):
            raise InputError(f"{label}: the rate-dependent PI model needs the sample time "
                             "dt > 0 (s)")
        init = rec.initial_state
        if isinstance(init, str) and init not in CONVENTIONS:
            raise InputError(f"{label}: initial_state: unknown choice {init!r}; valid: "
                             f"{', '.join(CONVENTIONS)} or an array of operator states")
        try:
            w = check_warmup(rec.warmup, u.size, least=1, what="fitted")
        except InputError as exc:
            raise InputError(f"{label}: {exc.message}") from None
        for role, sig in (("input", u), ("output", y)):
            if float(np.max(np.abs(sig))) > magnitude_limit(kind, role, sig.size):
                raise overflow_error(kind, role, sig, label)
        out.append(Recording(u, y, None if rec.dt is None else float(rec.dt), w, init, label))
    if not np.isfinite(rate_tau) or rate_tau < 0:
        raise InputError(f"rate_tau: must be a time constant >= 0 s, got {rate_tau!r}")
    return out


def _ops_state(kind, r, rec: Recording) -> np.ndarray:
    init = rec.initial_state
    if isinstance(init, str):
        conv = "input" if init in ("input", "estimate") else "zero"
        return initial_state_ops(r, float(rec.u[0]), conv)
    s = np.array(init, dtype=float).ravel()
    if s.shape != r.shape or not np.all(np.isfinite(s)):
        raise InputError(f"{rec.name}: initial_state: expected {r.size} finite operator "
                         f"states, got {s.size} value(s)")
    return s


def _shrunk(d, recs, r, ops, rate_tau, constraint, eps, lo, hi, x_plain, lam_given=None):
    """RDPI over several recordings: the slopes' ridge chosen by leave-one-recording-out
    prediction (:mod:`hystctl.identify.rate_ridge`), or ``lam_given``, and the fit with it
    (the constraint applied to the penalized problem). Returns ``(x, RateRidge)``."""
    from dataclasses import replace as dc_replace

    from hystctl.identify import rate_ridge

    parts = [rate_ridge.compressed(*stack("rdpi", [rec], r, [s], rate_tau))
             for rec, s in zip(recs, ops, strict=True)]
    m = r.size
    rate = slice(m, 2 * m)
    how, scales, top = (rate_ridge.choose(parts, rate) if lam_given is None
                        else rate_ridge.given(parts, rate, lam_given))
    if how.lam == 0.0:
        return x_plain, how
    lam = how.lam if np.isfinite(how.lam) else 1e12  # inf: slopes pinned at zero
    P = rate_ridge.penalty_rows(lam, rate, scales, top)
    A = np.vstack([*(c.R for c in parts), P])
    z = np.concatenate([*(c.z for c in parts), np.zeros(P.shape[0])])
    x, _ = linear_fit(dc_replace(d, A=A), z, constraint, eps=eps, lo=lo, hi=hi)
    if not np.isfinite(how.lam):
        x[rate] = 0.0
    return x, how


def score_recordings(model: HysteresisModel, recordings: Sequence[Recording], states=None
                     ) -> tuple[list[dict], dict]:
    """Errors of ``model`` on each recording (its scored samples) and over all of them.

    Parameters
    ----------
    model : HysteresisModel
    recordings : sequence of Recording
        Each run from ``states[j]`` (the model's full state; default: the recording's own
        ``initial_state`` convention, ``"estimate"`` estimated from its warm-up).
    states : sequence of ndarray, optional

    Returns
    -------
    per : list of dict
        Per recording: ``name``, ``n``, ``first_scored`` and the errors of
        :func:`~hystctl.identify.result.errors` (% of that recording's output range).
    overall : dict
        ``n`` and the errors over every scored sample together (% of their joint range).
    """
    from hystctl.identify.prediction import predict

    per, ys, yh = [], [], []
    for j, rec in enumerate(recordings):
        init = rec.initial_state if states is None else states[j]
        p = predict(model, rec.u, rec.y, dt=rec.dt, warmup=rec.warmup, initial_state=init)
        per.append({"name": rec.name, "n": int(p.n_scored), "first_scored": int(rec.warmup),
                    **{k: float(v) for k, v in p.errors.items()}})
        ys.append(rec.y[rec.warmup:])
        yh.append(p.y_hat[rec.warmup:])
    y, y_hat = np.concatenate(ys), np.concatenate(yh)
    return per, {"n": int(y.size), **errors(y, y_hat)}


def fit_recordings(kind: str, recordings: Sequence[Recording], *, thresholds=None,
                   n_operators: int | None = None, constraint: str = "none",
                   rate_tau: float = 0.0, rate_ridge: str | float = "auto",
                   input: Signal | None = None, output: Signal | None = None,
                   direction: str | None = None) -> FitResult:
    """Fit one ``pi``, ``mpim`` or ``rdpi`` model over several recordings (module docstring).

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi"}
    recordings : sequence of Recording
        Each with its own input, output, sample time, warm-up and initial state.
    thresholds : array_like, shape (m,), optional
        Fixed operator thresholds (input units); default uniform over every input's range.
    n_operators : int, optional
        Their number when not given (5 for MPIM, 7 for PI and RDPI).
    constraint : {"none", "nonneg", "invertible"}
        On the linear parameters (:mod:`hystctl.identify.constraints`), over all recordings.
    rate_tau : float
        RDPI: the rate filter's time constant in s.
    rate_ridge : {"auto", "none"} or float
        RDPI over two or more recordings: ``"auto"`` shrinks the rate slopes towards zero
        by a ridge penalty chosen by leave-one-recording-out prediction
        (:mod:`hystctl.identify.rate_ridge`; the notes say what it chose); ``"none"``: plain
        least squares (slopes that fit the static part's misfit are extrapolated as they are);
        a number ``>= 0``: that ridge strength (relative to the scaled Gram matrix's largest
        eigenvalue; ``inf``: slopes zero), over one recording or more
        (:func:`~hystctl.identify.rate_ridge.check_choice`).
    input, output : Signal, optional
    direction : {"forward", "inverse"}, optional

    Returns
    -------
    FitResult
        Errors over all scored samples (``n_samples`` of them); ``recordings`` the errors
        per recording; ``states_`` each recording's state before its first sample.
    """
    t0 = time.perf_counter()
    check_operator_cap(n_operators, thresholds)
    recs = _check(kind, recordings, rate_tau)
    if constraint not in CONSTRAINTS:
        raise InputError(f"constraint: unknown constraint {constraint!r}; valid: "
                         f"{', '.join(CONSTRAINTS)}")
    if direction is not None and direction not in ("forward", "inverse"):
        raise InputError(f"direction: {direction!r} is not valid; use 'forward' or 'inverse'")
    from hystctl.identify.rate_ridge import check_choice

    rate_ridge = check_choice(rate_ridge)
    lam_given = None if isinstance(rate_ridge, str) else rate_ridge
    shrink = kind == "rdpi" and (lam_given is not None or (rate_ridge == "auto"
                                                            and len(recs) > 1))
    u_all = np.concatenate([rec.u for rec in recs])  # for the range only, never as a signal
    if thresholds is not None:
        r = check_thresholds(thresholds, name="thresholds")
    else:
        n = DEFAULT_OPERATORS[kind] if n_operators is None else int(n_operators)
        r = uniform_thresholds(kind, u_all, n)
    n_scored = sum(rec.u.size - rec.warmup for rec in recs)
    p = n_parameters(kind, r)
    if n_scored <= p:
        raise InputError(f"recordings: {n_scored} scored samples cannot determine {p} "
                         "parameters; give more samples than parameters")
    common = {k: v for k, v in (("input", input), ("output", output),
                                ("direction", direction)) if v is not None}
    y_all = np.concatenate([rec.y[rec.warmup:] for rec in recs])
    eps = slope_margin(u_all, y_all)
    lo, hi = float(u_all.min()), float(u_all.max())
    chosen: list = []

    def solve(ops):
        d, b = stack(kind, recs, r, ops, rate_tau)
        x, cond = linear_fit(d, b, constraint, eps=eps, lo=lo, hi=hi)
        if shrink:
            x, how = _shrunk(d, recs, r, ops, rate_tau, constraint, eps, lo, hi, x, lam_given)
            chosen[:] = [how]
        model = d.model(x, **common)
        return model, cond, [operator_state(model, s) for s in ops]

    ops = [_ops_state(kind, r, rec) for rec in recs]
    model, cond, states = solve(ops)
    estimated = [isinstance(rec.initial_state, str) and rec.initial_state == "estimate"
                 for rec in recs]
    if any(estimated):
        def cost(model, states):
            return sum(float(e["rms"]) ** 2 * e["n"]
                       for e in score_recordings(model, recs, states)[0])

        best = (cost(model, states), model, cond, states)
        # a second start, as the one-recording fit's: weights fitted on the rows after each
        # recording's drive has wiped out every operator's memory (those rows are the same
        # for any initial state), the states estimated with them
        wiped = [max(rec.warmup, int(forgotten(rec.u, r, one_sided=kind == "mpim").max()) + 1)
                 for rec in recs]
        if sum(max(rec.u.size - w, 0) for rec, w in zip(recs, wiped, strict=True)) > p \
                and all(w < rec.u.size for rec, w in zip(recs, wiped, strict=True)):
            late = [replace(rec, warmup=w) for rec, w in zip(recs, wiped, strict=True)]
            d, b = stack(kind, late, r, ops, rate_tau)
            x, _ = linear_fit(d, b, constraint, eps=eps, lo=lo, hi=hi)
            m0 = d.model(x, **common)
            new = [estimate_state(m0, rec.u, rec.y, dt=rec.dt,
                                  samples=rec.warmup or None)[: r.size] if est else o
                   for rec, est, o in zip(recs, estimated, ops, strict=True)]
            f = solve(new)
            c = cost(f[0], f[2])
            if c < best[0]:
                best = (c, *f)
        for _ in range(ESTIMATE_ROUNDS):
            new = [estimate_state(best[1], rec.u, rec.y, dt=rec.dt,
                                  samples=rec.warmup or None)[: r.size] if est else o
                   for rec, est, o in zip(recs, estimated, ops, strict=True)]
            f = solve(new)
            c = cost(f[0], f[2])
            if not c < best[0] * (1.0 - 1e-9):
                break
            best = (c, *f)
        _, model, cond, states = best
    per, overall = score_recordings(model, recs, states)
    notes = [f"one fit over {len(recs)} recordings, each from its own initial state"]
    if chosen:
        notes.append(chosen[0].sentence())
    if kind == "mpim" and model.thresholds[0] == 0.0:
        notes.append("a_1 (r=0) merged into g2: poly[1] = g2 + a_1, weights[0] = 0.0")
    if constraint != "none":
        notes.append(f"constraint {constraint}")
    model.notes = "; ".join(notes)
    e = {k: overall[k] for k in ("rms_pct", "max_pct", "rms", "max_abs")}
    conv = {str(rec.initial_state) if isinstance(rec.initial_state, str) else "given"
            for rec in recs}
    return FitResult(model_=model, method="lsq", cond=float(cond), n_samples=int(n_scored),
                     notes="; ".join(notes), seconds=time.perf_counter() - t0,
                     warmup=int(recs[0].warmup),
                     initial_state=conv.pop() if len(conv) == 1 else "mixed",
                     state_=states[0], recordings=per, states_=states, **e)
