"""Identification of the generalized (asymmetric) PI model: linear least squares, fixed thresholds.

With the thresholds fixed, eq. G1 (:mod:`hystctl.models.gpi`) is linear in every parameter.
Columns: the plays ``p_i[u]`` (piezo eq. 4, zero initial state), the powers ``u^j``
(``j = 1..d``; ``u^1`` merged into the zero threshold's play, which equals ``u``), and 1.

Constraints (``constraint=``)
------------------------------
``"none"``
    Plain least squares, column-scaled (:func:`hystctl.identify.linear.solve`).
``"nonneg"``
    Play weights ``w_i >= 0``; the polynomial and the offset free
    (:func:`~hystctl.identify.linear.solve_bounded`).
``"invertible"``
    The worst-case slope of :meth:`hystctl.models.gpi.GPIModel.min_slope` at least ``eps`` on
    the input's range: with one auxiliary ``t <= W_i`` for every cumulative weight sum (and
    ``t <= 0`` when the first threshold is positive) and ``P'(u_q) + t >= eps`` at
    :data:`SLOPE_POINTS` points ``u_q`` spread over the range (Chebyshev points, which pin a
    polynomial's extremes), a convex QP (:func:`~hystctl.identify.linear.solve_constrained`);
    ``eps = 1e-3 ptp(y) / ptp(u)``. The exact test of :func:`hystctl.models.gpi.check_gpi`
    is made on the result and reported in the notes.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import DataError, InputError
from hystctl.identify.linear import solve, solve_bounded, solve_constrained
from hystctl.identify.prediction import check_warmup
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import (
    count,
    initial_ops,
    model_labels,
    refuse,
    state_name,
    training_signals,
)
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models.gpi import MAX_DEGREE, GPIModel
from hystctl.operators import check_thresholds, play
from hystctl.resources import check_operators

__all__ = ["fit_gpi", "fit_gpi_recordings", "DEFAULT_OPERATORS", "DEFAULT_DEGREE", "SLOPE_POINTS"]

#: plays when neither thresholds nor their number is given (as for PI)
DEFAULT_OPERATORS = 7
#: degree of the input polynomial when none is given
DEFAULT_DEGREE = 3
#: points of the range where the invertibility constraint is imposed
SLOPE_POINTS = 64


def _design(u: np.ndarray, r: np.ndarray, degree: int, state: np.ndarray
            ) -> tuple[np.ndarray, list[str], bool]:
    P, _ = play(u, r, state)
    merged = bool(r[0] == 0.0)
    powers = list(range(2 if merged else 1, degree + 1))
    A = np.empty((u.size, r.size + len(powers) + 1))
    A[:, : r.size] = P
    for k, j in enumerate(powers):
        A[:, r.size + k] = u**j
    A[:, -1] = 1.0
    names = [f"p(r={x:g})" for x in r] + [f"u^{j}" for j in powers] + ["1"]
    return A, names, merged


def fit_gpi(u, y, *, thresholds=None, n_operators: int | None = None, degree: int | None = None,
            constraint: str = "none", method: str = "lsq", input=None, output=None,
            direction: str | None = None, warmup: int = 0, initial_state="zero",
            **unused) -> FitResult:
    """Identify a generalized PI model (eq. G1) by linear least squares with fixed thresholds.

    Parameters
    ----------
    u : array_like, shape (n,)
        Input samples (e.g. V).
    y : array_like, shape (n,)
        Measured output (e.g. um).
    thresholds : array_like, shape (m,), optional
        Play thresholds, input units, ascending, ``>= 0``; default uniform over half the
        input's range (:func:`hystctl.identify.uniform_thresholds`) with ``n_operators``.
    n_operators : int, optional
        Default :data:`DEFAULT_OPERATORS`.
    degree : int, optional
        Degree ``d`` of the input polynomial, 1 to 9 (default :data:`DEFAULT_DEGREE`).
    constraint : {"none", "nonneg", "invertible"}
        Module docstring.
    method : {"lsq"}
        The only method (free thresholds: a later addition).
    input, output, direction
        Copied into the model.
    warmup : int
        Leading samples run through the plays but neither fitted nor scored.
    initial_state : {"zero", "input"} or ndarray, shape (m,)
        Play states before the first sample (:mod:`hystctl.operators` conventions).

    Returns
    -------
    FitResult
        ``model_.input_range`` is the input's range.

    Raises
    ------
    InputError
        Bad signals or options.
    DataError
        Collinear columns (names them), an operator the input never moves.
    """
    t0 = time.perf_counter()
    _refuse(constraint, method, unused)
    u, y = training_signals(u, y)
    labels, r, d = _options(u, thresholds, n_operators, degree, input, output, direction)
    s0 = initial_ops(r, float(u[0]), initial_state)
    A, names, merged = _design(u, r, d, s0)
    warmup = check_warmup(warmup, u.size, least=A.shape[1] + 1,
                          what=f"fitted ({A.shape[1]} parameters need more samples than that)")
    lo, hi = float(u.min()), float(u.max())
    eps = 1e-3 * float(np.ptp(y)) / float(np.ptp(u))
    model, cond, notes = _fit(A[warmup:], y[warmup:], names, r, d, merged, lo, hi, eps,
                              constraint, float(np.ptp(u)), labels)
    y_hat, _ = model.predict(u, state=s0)
    return FitResult(model_=model, method="lsq", cond=cond, n_samples=int(u.size - warmup),
                     notes=notes, seconds=time.perf_counter() - t0,
                     warmup=warmup, initial_state=state_name(initial_state), state_=s0,
                     **errors(y[warmup:], y_hat[warmup:]))


def fit_gpi_recordings(recordings, *, thresholds=None, n_operators: int | None = None,
                       degree: int | None = None, constraint: str = "none",
                       method: str = "lsq", input=None, output=None,
                       direction: str | None = None, **unused) -> FitResult:
    """One generalized PI model over several recordings (:mod:`~.multirec`): each
    recording's columns from its own play states and warm-up, the scored rows stacked into
    one least-squares problem.

    Parameters
    ----------
    recordings : sequence of :class:`~hystctl.identify.recordings.Recording`
        Each with its own input, output, warm-up (samples) and initial state (``"zero"``,
        ``"input"`` or the play states).
    thresholds, n_operators, degree, constraint, method, input, output, direction
        As :func:`fit_gpi`; the default thresholds are uniform over every input's range, the
        invertibility constraint holds on that range.

    Returns
    -------
    FitResult
        Errors over all scored samples; per recording in ``recordings``.
    """
    from hystctl.identify.multirec import checked_recordings, recordings_result, scored

    t0 = time.perf_counter()
    _refuse(constraint, method, unused)
    recs = checked_recordings("gpi", recordings, least=1)
    u_all = np.concatenate([rec.u for rec in recs])  # ranges only, never a signal
    labels, r, d = _options(u_all, thresholds, n_operators, degree, input, output, direction)
    states = [initial_ops(r, float(rec.u[0]), rec.initial_state) for rec in recs]
    parts = [_design(rec.u, r, d, s) for rec, s in zip(recs, states, strict=True)]
    A = np.vstack([p[0][rec.warmup:] for p, rec in zip(parts, recs, strict=True)])
    names, merged = parts[0][1], parts[0][2]
    if A.shape[0] <= A.shape[1]:
        raise InputError(f"recordings: {A.shape[0]} scored samples cannot determine "
                         f"{A.shape[1]} parameters; give more samples than parameters")
    y_all = np.concatenate([rec.y for rec in recs])
    lo, hi = float(u_all.min()), float(u_all.max())
    eps = 1e-3 * float(np.ptp(y_all)) / float(np.ptp(u_all))
    model, cond, notes = _fit(A, scored(recs), names, r, d, merged, lo, hi, eps, constraint,
                              float(np.ptp(u_all)), labels)
    return recordings_result(model, recs, states, method="lsq", cond=cond, notes=notes,
                             t0=t0)


def _refuse(constraint, method, unused) -> None:
    """Refuse the options the family does not offer, an unknown method or constraint."""
    refuse("gpi", unused, "thresholds, n_operators (--operators), degree, constraint")
    if method != "lsq":
        raise InputError(f"method: the gpi family is fitted by linear least squares with fixed "
                         f"thresholds (method 'lsq'), not {method!r}")
    if constraint not in ("none", "nonneg", "invertible"):
        raise InputError(f"constraint: unknown constraint {constraint!r}; valid: none, nonneg, "
                         "invertible")


def _options(u, thresholds, n_operators, degree, input, output, direction):
    """The model's labels, the thresholds (uniform over ``u``'s range when not given) and the
    polynomial's degree, checked."""
    labels = model_labels(input, output, direction)
    d = count(degree, "degree", DEFAULT_DEGREE)
    if d > MAX_DEGREE:
        raise InputError(f"degree: at most {MAX_DEGREE}, got {d}")
    if thresholds is not None:
        r = check_thresholds(thresholds, name="thresholds")
        if n_operators is not None and n_operators != r.size:
            raise InputError(f"n_operators: {n_operators} disagrees with the {r.size} "
                             "thresholds given; give one or the other")
    else:
        r = uniform_thresholds("pi", u, count(n_operators, "n_operators", DEFAULT_OPERATORS))
    check_operators(r.size, where="gpi thresholds", error=InputError)
    return labels, r, d


def _fit(A, yf, names, r, d, merged, lo, hi, eps, constraint, span_u, labels):
    """The model of the least squares ``A x = yf`` (the scored rows) under ``constraint``:
    ``(model, cond, notes)``."""
    dead = np.flatnonzero(np.einsum("ij,ij->j", A, A) == 0.0)
    if dead.size:
        raise DataError(f"thresholds: column {names[dead[0]]} is identically zero on this input "
                        f"(the operator never moves); thresholds must stay below half the "
                        f"input's range ({span_u / 2:g})")
    m = r.size
    notes = []
    if constraint == "none":
        x, cond = solve(A, yf, names=names)
    else:
        _, cond = solve(A, yf, names=names)
        if constraint == "nonneg":
            lower = np.full(A.shape[1], -np.inf)
            lower[:m] = 0.0
            x = solve_bounded(A, yf, lower, np.full(A.shape[1], np.inf))
            notes.append("constraint nonneg: play weights >= 0")
        else:
            x = _invertible(A, yf, r, d, merged, lo, hi, eps)
            notes.append(f"constraint invertible (slope >= {eps:.3g} on [{lo:g}, {hi:g}])")
    w = x[:m].copy()
    powers = x[m:-1]
    poly = np.concatenate([[0.0], powers]) if merged else powers.copy()
    if poly.size == 0:
        poly = np.zeros(1)
    if merged:
        notes.append("c_1 merged into w_1 (r=0): poly[0] = 0.0")
    model = GPIModel(thresholds=r, weights=w, poly=poly, bias=float(x[-1]), input_range=(lo, hi),
                     **labels)
    if constraint == "invertible":
        from hystctl.errors import NotInvertibleError
        from hystctl.models.gpi import check_gpi

        try:
            check_gpi(model)
            notes.append("checked invertible on the range")
        except NotInvertibleError as exc:  # the constraint holds at the points, not between
            notes.append(f"not invertible between the constraint points: {exc.message}")
    model.notes = "; ".join(notes)
    return model, cond, "; ".join(notes)


def _invertible(A, y, r, d, merged, lo, hi, eps) -> np.ndarray:
    """The convex QP of the module docstring: ``[x, t]`` with ``G [x, t] >= h``."""
    m = r.size
    p = A.shape[1]
    powers = list(range(2 if merged else 1, d + 1))
    rows, h = [], []
    for i in range(m):  # W_i - t >= 0
        g = np.zeros(p + 1)
        g[: i + 1] = 1.0
        g[p] = -1.0
        rows.append(g)
        h.append(0.0)
    if r[0] > 0.0:  # t <= 0: right after a reversal no play moves
        g = np.zeros(p + 1)
        g[p] = -1.0
        rows.append(g)
        h.append(0.0)
    k = np.arange(SLOPE_POINTS)
    uq = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.cos(np.pi * k / (SLOPE_POINTS - 1))
    for x in uq:  # P'(u_q) + t >= eps
        g = np.zeros(p + 1)
        for col, j in enumerate(powers):
            g[m + col] = j * x ** (j - 1)
        g[p] = 1.0
        rows.append(g)
        h.append(eps)
    return solve_constrained(A, y, np.array(rows), np.array(h), n_aux=1)


fit_gpi.recordings = fit_gpi_recordings  # the fit over several recordings
