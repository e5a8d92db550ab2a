"""Identification of the discrete Preisach model: non-negative least squares on a fixed grid.

With the grid fixed, the model (:mod:`hystctl.models.preisach`, eq. P1) is linear in its
weights: ``y = G mu + b``, one regressor column per hysteron (its state at every sample, from
the demagnetized ``"zero"`` state) and one for the offset. The weights are a Preisach density
and are kept non-negative (``scipy.optimize.lsq_linear``, bounded-variable least squares, an
exact active-set method). The regressor is never held whole: it is built block by block by the
compiled kernel and reduced by a QR factorization of ``[G, 1, y]`` as it goes (the blocks'
``R`` factors stacked and re-factored), so memory is ``O(block x m)`` for any record length;
the bounded solve then works on the small triangular system ``min ||R x - Q^T y||`` (the same
minimizer).

Options
-------
``smoothness`` (>= 0, default 0)
    Tikhonov regularization of the first differences between neighbouring hysterons (along
    ``alpha`` and along ``beta``): rows ``lambda (mu_a - mu_b) = 0`` appended to the system,
    ``lambda = smoothness x`` the regressor's root-mean-square column norm. It picks the
    smoothest density where the data leave the weights undetermined (one major loop excites
    only ``2 K`` of the ``K (K + 1) / 2`` directions) and trades residual for smoothness
    elsewhere; 0 is the plain NNLS fit (planted weights recovered exactly).
``constraint``
    ``"none"``/``"nonneg"``: the weights are a density, so both are the NNLS fit;
    ``"invertible"``: also every diagonal weight ``>= 1e-3 ptp(y) / K`` (each band's
    reversible slope at least 0.1 % of the average slope), so that the model has the exact
    inverse of :func:`hystctl.models.preisach.solve_step`.

Grid limits (refused with the numbers)
--------------------------------------
* at least :data:`MIN_LEVELS` levels (one hysteron off the diagonal: hysteresis);
* the grid ``input_range`` must cover the input (beyond it every hysteron saturates);
* every band must hold at least :data:`MIN_BAND_SAMPLES` input samples (a band crossed by
  fewer has a ramp the data do not resolve), and the parameters may be at most half the
  samples; the message gives the largest grid these data allow.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import InputError, RunError
from hystctl.identify.prediction import check_warmup
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import count, model_labels, refuse, state_name, training_signals
from hystctl.models.preisach import (
    PreisachModel,
    hysteron_index,
    n_hysterons,
    preisach_states,
)
from hystctl.resources import check_operators

__all__ = ["fit_preisach", "fit_preisach_recordings", "grid_limit", "DEFAULT_LEVELS",
           "MIN_LEVELS", "MIN_BAND_SAMPLES"]

#: grid levels when none are given (78 hysterons)
DEFAULT_LEVELS = 12
#: fewest levels: two give one hysteron off the diagonal
MIN_LEVELS = 2
#: fewest input samples in every band of the grid
MIN_BAND_SAMPLES = 3
#: rows of the regressor built and reduced at a time
BLOCK = 8192


def _band_counts(u: np.ndarray, lo: float, hi: float, K: int) -> np.ndarray:
    idx = np.floor((u - lo) / (hi - lo) * K).astype(np.int64)
    return np.bincount(np.clip(idx, 0, K - 1), minlength=K)


def grid_limit(u: np.ndarray, lo: float, hi: float) -> int:
    """The finest grid (levels) these input samples support on ``[lo, hi]`` (module docstring).

    Returns
    -------
    int
        The largest ``K`` with ``K (K + 1) / 2 + 1 <= n / 2`` and every band holding at least
        :data:`MIN_BAND_SAMPLES` samples; below :data:`MIN_LEVELS` when none qualifies.
    """
    n = u.size
    K = int((np.sqrt(4 * n - 7) - 1) / 2) if n >= 4 else 0  # K (K + 1) / 2 + 1 <= n / 2
    while K >= MIN_LEVELS and n_hysterons(K) + 1 > n / 2:
        K -= 1
    while K >= MIN_LEVELS and _band_counts(u, lo, hi, K).min() < MIN_BAND_SAMPLES:
        K -= 1
    return K


def _check_grid(u: np.ndarray, lo: float, hi: float, K: int) -> None:
    if K < MIN_LEVELS:
        raise InputError(f"n_levels: {K} level(s) is too coarse: a Preisach grid needs at least "
                         f"{MIN_LEVELS} levels (one hysteron off the diagonal alpha = beta)")
    tol = 1e-9 * (hi - lo)
    if u.min() < lo - tol or u.max() > hi + tol:
        raise InputError(
            f"input_range: the grid [{lo:.6g}, {hi:.6g}] does not cover the input's range "
            f"[{u.min():.6g}, {u.max():.6g}]; beyond the grid every hysteron saturates, so the "
            "model cannot follow the data there: widen input_range (default: the input's range)"
        )
    n = u.size
    counts = _band_counts(u, lo, hi, K)
    too_many = n_hysterons(K) + 1 > n / 2
    if too_many or counts.min() < MIN_BAND_SAMPLES:
        K_max = grid_limit(u, lo, hi)
        if too_many:
            why = (f"its {n_hysterons(K) + 1} parameters exceed half the {n} samples")
        else:
            b = int(np.argmin(counts))
            h = (hi - lo) / K
            why = (f"band {b + 1} ([{lo + b * h:.6g}, {lo + (b + 1) * h:.6g}]) holds "
                   f"{int(counts[b])} input sample(s), fewer than {MIN_BAND_SAMPLES}")
        allowed = (f"these data allow {MIN_LEVELS} <= n_levels <= {K_max} on [{lo:.6g}, "
                   f"{hi:.6g}]" if K_max >= MIN_LEVELS else
                   f"these data allow no grid on [{lo:.6g}, {hi:.6g}] (too few samples)")
        wide = u.min() > lo + (hi - lo) / K or u.max() < hi - (hi - lo) / K
        hint = (f" (or narrow input_range to the input's range [{u.min():.6g}, {u.max():.6g}])"
                if wide else "")
        raise InputError(f"n_levels: {K} levels are too fine for these data: {why}; "
                         f"{allowed}{hint}")
    check_operators(n_hysterons(K), where=f"n_levels {K} ({n_hysterons(K)} hysterons)",
                    error=InputError)


def _reduce(u, lo, h, t, K, y, g0, first: int = 0, R=None) -> np.ndarray:
    """``R`` of the QR factorization of ``[G, 1, y]`` over the samples from ``first`` on,
    built block by block from the hysteron states ``g0`` (module docstring); given ``R`` (of
    other recordings' rows), these rows are stacked below it and re-factored."""
    m = n_hysterons(K)
    g = g0
    R = np.zeros((0, m + 2)) if R is None else R
    for k0 in range(0, u.size, BLOCK):
        G, g = preisach_states(u[k0:k0 + BLOCK], lo, h, t, g, K)
        skip = max(0, first - k0)
        if skip >= G.shape[0]:
            continue  # the warm-up: run, not fitted
        G = G[skip:]
        blk = np.empty((G.shape[0], m + 2))
        blk[:, :m] = G
        blk[:, m] = 1.0
        blk[:, m + 1] = y[k0 + skip:k0 + BLOCK]
        R = np.linalg.qr(np.vstack([R, blk]), mode="r")
    return R


def _differences(K: int) -> np.ndarray:
    """Rows ``e_a - e_b`` for every pair of neighbouring hysterons of the triangle."""
    rows = []
    for i in range(K):
        for j in range(i + 1):
            a = hysteron_index(i, j)
            if j < i:  # (i, j) - (i - 1, j): along alpha
                rows.append((a, hysteron_index(i - 1, j)))
            if j > 0:  # (i, j) - (i, j - 1): along beta
                rows.append((a, hysteron_index(i, j - 1)))
    D = np.zeros((len(rows), n_hysterons(K) + 1))
    for r, (a, b) in enumerate(rows):
        D[r, a] = 1.0
        D[r, b] = -1.0
    return D


def fit_preisach(u, y, *, n_levels: int | None = None, input_range=None, smoothness: float = 0.0,
                 constraint: str = "nonneg", transition: float = 1.0, input=None, output=None,
                 direction: str | None = None, thresholds=None, method: str = "lsq",
                 warmup: int = 0, initial_state="zero", **unused) -> FitResult:
    """Identify a discrete Preisach model by non-negative least squares on a fixed grid.

    Parameters
    ----------
    u : array_like, shape (n,)
        Input samples (e.g. voltage in V).
    y : array_like, shape (n,)
        Measured output (e.g. displacement in um).
    n_levels : int, optional
        Grid levels ``K`` (default :data:`DEFAULT_LEVELS`); ``K (K + 1) / 2`` hysterons.
    input_range : (float, float), optional
        Input interval the grid covers (default: the input's range), input units.
    smoothness : float
        Weight of the first-difference regularization (module docstring), ``>= 0``.
    constraint : {"nonneg", "none", "invertible"}
        See the module docstring.
    transition : float
        Fraction of a band over which a hysteron switches (:mod:`hystctl.models.preisach`).
    input, output : Signal, optional
    direction : {"forward", "inverse"}, optional
    thresholds, method
        Not offered by this family (refused when given / not ``"lsq"``).
    warmup : int
        Leading samples run through the hysterons but neither fitted nor scored.
    initial_state : {"zero", "input"} or ndarray, shape (m,)
        Hysteron states before the first sample: demagnetized about 0 or about ``u[0]``
        (:mod:`hystctl.models.preisach`), or given values in [0, 1].

    Returns
    -------
    FitResult
        ``method="nnls"``; ``cond`` is the condition number of the column-scaled regressor
        (``inf`` when the data leave some weights undetermined; the notes give the rank).

    Raises
    ------
    InputError
        Bad signals or options; a grid too coarse or too fine for the data (with the limits).
    """
    t0 = time.perf_counter()
    smoothness, transition = _checks(thresholds, method, constraint, smoothness, transition,
                                     unused)
    u, y = training_signals(u, y)
    labels = model_labels(input, output, direction)
    K, lo, hi = _grid(u, n_levels, input_range)
    h = (hi - lo) / K
    m = n_hysterons(K)
    warmup = check_warmup(warmup, u.size, least=m + 2,
                          what=f"fitted ({m + 1} parameters need more samples than that)")
    probe = PreisachModel(weights=np.zeros(m), input_range=(lo, hi), transition=transition)
    g0 = _state(probe, u, initial_state)
    R = _reduce(u, lo, h, transition, K, y, g0, first=warmup)
    model, cond, notes = _solve(R, K, lo, hi, smoothness, constraint, transition,
                                float(np.ptp(y[warmup:])), labels)
    y_hat, _ = model.predict(u, state=g0)
    e = errors(y[warmup:], y_hat[warmup:])
    return FitResult(model_=model, method="nnls", cond=cond, n_samples=int(u.size - warmup),
                     notes=notes, seconds=time.perf_counter() - t0, warmup=warmup,
                     initial_state=state_name(initial_state), state_=g0, **e)


def fit_preisach_recordings(recordings, *, n_levels: int | None = None, input_range=None,
                            smoothness: float = 0.0, constraint: str = "nonneg",
                            transition: float = 1.0, input=None, output=None,
                            direction: str | None = None, thresholds=None,
                            method: str = "lsq", **unused) -> FitResult:
    """One Preisach model over several recordings (:mod:`~.multirec`): each recording's
    hysterons from its own states (its ``initial_state``) and warm-up, the scored rows of
    every recording reduced into one QR factor and one bounded least-squares problem.

    Parameters
    ----------
    recordings : sequence of :class:`~hystctl.identify.recordings.Recording`
    n_levels, input_range, smoothness, constraint, transition, input, output, direction
        As :func:`fit_preisach`; the grid covers every input's range by default, and its
        limits (samples per band, parameters at most half the samples) count the samples of
        all recordings.

    Returns
    -------
    FitResult
        Errors over all scored samples; per recording in ``recordings``.
    """
    from hystctl.identify.multirec import checked_recordings, recordings_result, scored

    t0 = time.perf_counter()
    smoothness, transition = _checks(thresholds, method, constraint, smoothness, transition,
                                     unused)
    recs = checked_recordings("preisach", recordings, least=1)
    labels = model_labels(input, output, direction)
    u_all = np.concatenate([rec.u for rec in recs])  # the grid's limits only, never a signal
    K, lo, hi = _grid(u_all, n_levels, input_range)
    h = (hi - lo) / K
    m = n_hysterons(K)
    n = sum(rec.u.size - rec.warmup for rec in recs)
    if n < m + 2:
        raise InputError(f"recordings: {n} scored samples; {m + 1} parameters need more "
                         "samples than that")
    probe = PreisachModel(weights=np.zeros(m), input_range=(lo, hi), transition=transition)
    states = [_state(probe, rec.u, rec.initial_state) for rec in recs]
    R = None
    for rec, g0 in zip(recs, states, strict=True):
        R = _reduce(rec.u, lo, h, transition, K, rec.y, g0, first=rec.warmup, R=R)
    model, cond, notes = _solve(R, K, lo, hi, smoothness, constraint, transition,
                                float(np.ptp(scored(recs))), labels)
    return recordings_result(model, recs, states, method="nnls", cond=cond, notes=notes,
                             t0=t0)


def _checks(thresholds, method, constraint, smoothness, transition, unused):
    """The options the family refuses, and ``smoothness``, ``transition`` checked."""
    refuse("preisach", {"thresholds": thresholds, **unused},
           "n_levels (--operators), input_range, smoothness, constraint")
    if method != "lsq":
        raise InputError(f"method: the preisach family is fitted by non-negative least squares "
                         f"on a fixed grid (method 'lsq'), not {method!r}")
    if constraint not in ("none", "nonneg", "invertible"):
        raise InputError(f"constraint: unknown constraint {constraint!r}; valid for preisach: "
                         "nonneg (= none: the weights are a density), invertible")
    smoothness = float(smoothness)
    if not (np.isfinite(smoothness) and smoothness >= 0.0):
        raise InputError(f"smoothness: must be a number >= 0, got {smoothness!r}")
    transition = float(transition)
    if not 0.0 <= transition <= 1.0:
        raise InputError(f"transition: must be in [0, 1] (fraction of a band), got {transition}")
    return smoothness, transition


def _grid(u, n_levels, input_range) -> tuple[int, float, float]:
    """``(K, lo, hi)``: the levels and the input interval of the grid, checked against ``u``."""
    K = count(n_levels, "n_levels", DEFAULT_LEVELS, lo=0)
    if input_range is None:
        lo, hi = float(u.min()), float(u.max())
    else:
        try:
            lo, hi = (float(x) for x in input_range)
        except (TypeError, ValueError):
            raise InputError(f"input_range: expected (lo, hi), got {input_range!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"input_range: need finite lo < hi, got [{lo}, {hi}]")
    _check_grid(u, lo, hi, K)
    return K, lo, hi


def _state(probe: PreisachModel, u, initial_state) -> np.ndarray:
    """The hysteron states before ``u[0]``: a convention or given values."""
    if isinstance(initial_state, str):
        return probe.initial_state(float(u[0]), initial_state)
    return probe.initial_state(float(u[0]), np.asarray(initial_state, dtype=float))


def _solve(R, K, lo, hi, smoothness, constraint, transition, span_y, labels):
    """The bounded least squares on the QR factor ``R`` of ``[G, 1, y]`` (module docstring):
    ``(model, cond, notes)``; ``span_y`` is the scored output's range (the invertibility
    margin)."""
    m = n_hysterons(K)
    if R.shape[0] < m + 2:  # fewer samples than columns (refused earlier; for safety)
        R = np.vstack([R, np.zeros((m + 2 - R.shape[0], m + 2))])
    A, c = R[: m + 1, : m + 1], R[: m + 1, m + 1]
    scale = np.sqrt(np.einsum("ij,ij->j", A, A))
    dead = np.flatnonzero(scale == 0.0)
    scale[dead] = 1.0
    As = A / scale
    sv = np.linalg.svd(As, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    if smoothness > 0.0:
        lam = smoothness * float(np.sqrt(np.mean(scale[:m] ** 2)))
        D = _differences(K) * lam / scale
        As = np.vstack([As, D])
        c = np.concatenate([c, np.zeros(D.shape[0])])
    lower = np.zeros(m + 1)
    lower[m] = -np.inf
    if constraint == "invertible":
        margin = 1e-3 * span_y / K
        lower[[hysteron_index(i, i) for i in range(K)]] = margin
    upper = np.full(m + 1, np.inf)
    from scipy.optimize import lsq_linear

    res = lsq_linear(As, c, bounds=(lower * scale, upper * scale), method="bvls", tol=1e-14,
                     lsmr_tol=None)
    if res.status < 0 or not np.all(np.isfinite(res.x)):
        raise RunError(f"preisach: the bounded least-squares solve failed: {res.message}")
    # bvls returns values on a bound exactly; clip against rounding in the rescaling
    x = np.maximum(res.x / scale, lower)
    # a hysteron whose state is 0 at every sample is not seen by the data: its bound
    x[dead] = np.where(np.isfinite(lower[dead]), lower[dead], 0.0)
    notes = [f"nnls on a {K}-level grid over [{lo:.6g}, {hi:.6g}] ({m} hysterons)"]
    if rank < m + 1:
        notes.append(f"rank {rank} of {m + 1}: the data do not determine every weight; "
                     + ("the smoothness term picks among them" if smoothness > 0 else
                        "NNLS returns one minimizer (smoothness > 0 picks the smoothest)"))
    if smoothness > 0:
        notes.append(f"smoothness {smoothness:g}")
    if constraint == "invertible":
        notes.append(f"constraint invertible: diagonal weights >= {margin:.3g}")
    model = PreisachModel(weights=x[:m], input_range=(lo, hi), bias=float(x[m]),
                          transition=transition, notes="; ".join(notes), **labels)
    return model, cond, "; ".join(notes)


def fit_keywords(u, y, *, n_operators=None, constraint="none", thresholds=None, method="lsq",
                 input=None, output=None, direction=None, warmup=0, initial_state="zero",
                 **kw) -> FitResult:
    """:func:`fit_preisach` with :func:`hystctl.identify.fit`'s keywords (the registered
    fitter): ``n_operators`` is ``n_levels`` (give one), ``constraint="none"`` (fit's default)
    is the family's ``"nonneg"``."""
    _levels(n_operators, kw)
    return fit_preisach(u, y, constraint="nonneg" if constraint == "none" else constraint,
                        thresholds=thresholds, method=method, input=input, output=output,
                        direction=direction, warmup=warmup, initial_state=initial_state, **kw)


def _levels(n_operators, kw) -> None:
    if n_operators is not None:
        if "n_levels" in kw and kw["n_levels"] != n_operators:
            raise InputError(f"n_levels: {kw['n_levels']} disagrees with n_operators "
                             f"{n_operators} (for preisach they are the same); give one")
        kw.setdefault("n_levels", n_operators)


def fit_keywords_recordings(recordings, *, n_operators=None, constraint="none",
                            thresholds=None, method="lsq", input=None, output=None,
                            direction=None, **kw) -> FitResult:
    """:func:`fit_preisach_recordings` with the keywords of :func:`fit_keywords`."""
    _levels(n_operators, kw)
    return fit_preisach_recordings(
        recordings, constraint="nonneg" if constraint == "none" else constraint,
        thresholds=thresholds, method=method, input=input, output=output,
        direction=direction, **kw)


fit_keywords.options_from = fit_preisach  # its options: family_options()
fit_keywords.recordings = fit_keywords_recordings  # the fit over several recordings
