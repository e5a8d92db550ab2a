"""Identification of the Bouc–Wen model: nonlinear least squares by variable projection.

In the normalized form (:mod:`hystctl.models.bouc_wen`, eq. B2) the output is linear in
``kx, kw, b`` once the state ``w`` is known, and ``w`` depends only on ``rho, sigma, n``. So
the fit is a variable-projection problem (Golub and Pereyra 1973) in three parameters: for
``theta = (log(rho ptp(u)), sigma, n)`` simulate ``w`` (compiled), solve the linear least
squares for ``kx, kw, b``, and minimize the remaining residual over ``theta`` with
``scipy.optimize.least_squares`` (trust-region reflective, bounds ``rho ptp(u)`` in
[0.01, 1000], ``sigma`` in [0, 10], ``n`` in [1, 6]; ``n`` may be fixed). The starts are the
best :data:`DEFAULT_STARTS` points of a screening grid (``rho ptp(u)`` 1 to 100, ``sigma`` 0.2 to
1.5); the best local solution is returned.

Never silently: a fit whose best start stopped on the evaluation limit (``max_iter``), or
produced no finite result, raises :class:`~hystctl.errors.FitError` with the residual it
reached (rms in % of the output's range) and the parameters there; the identification is not
returned as if it had converged.

Substeps (``substeps="auto"``): the smallest number of RK4 steps per sample with
``ptp(u) / 200`` or less per step for 99.9 % of the samples' input steps (at most 16); after
the fit, more (at most :data:`~hystctl.models.bouc_wen.MAX_SUBSTEPS`) when ``rho`` times such
a substep exceeds 0.25, and the local solve is repeated from the solution with them. A rare
larger step (the first sample, a jump in a recording) is integrated with the same substeps:
less accurately, still bounded (``|w| <= 1``); one jump must not make every sample expensive.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hystctl.errors import FitError, InputError
from hystctl.identify.prediction import check_warmup
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import count, model_labels, refuse, state_name, training_signals
from hystctl.models.bouc_wen import MAX_SUBSTEPS, BoucWenModel, bw_states

__all__ = ["fit_bouc_wen", "fit_bouc_wen_recordings", "DEFAULT_STARTS", "DEFAULT_MAX_ITER"]

#: local searches started from the best points of the screening grid
DEFAULT_STARTS = 3
#: residual evaluations allowed per local search
DEFAULT_MAX_ITER = 300
#: largest ``rho`` times an RK4 substep that is accepted without more substeps
RHO_STEP = 0.25

_LOG_RHO = (math.log(0.01), math.log(1000.0))
_SIGMA = (0.0, 10.0)
_N = (1.0, 6.0)


#: most RK4 substeps per sample the automatic choice starts with
AUTO_SUBSTEPS_MAX = 16


def _typical_step(us) -> float:
    """The 99.9th percentile of the input's steps (input units), over the steps within each
    input of ``us`` (an array, or a list of recordings' inputs)."""
    us = [us] if isinstance(us, np.ndarray) else list(us)
    steps = [np.abs(np.diff(u)) for u in us if u.size > 1]
    return float(np.quantile(np.concatenate(steps), 0.999)) if steps else 0.0


def _auto_substeps(us, span: float) -> int:
    n = math.ceil(_typical_step(us) / (span / 200.0))
    return int(min(AUTO_SUBSTEPS_MAX, max(1, n)))


class _Problem:
    """The projected residual ``r(theta) = y - A(theta) x(theta)``, scaled by ``1/ptp(y)``.

    ``parts`` are ``(u, y, state, first)`` of each recording: ``w`` is simulated over each
    from its own state and its rows from ``first`` on are stacked (:mod:`~.multirec`).
    """

    def __init__(self, parts, n_fixed, substeps):
        self.parts = parts
        self.y = np.concatenate([y[first:] for _, y, _, first in parts])
        self.u = np.concatenate([u[first:] for u, _, _, first in parts])
        self.span_u = float(np.ptp(np.concatenate([u for u, _, _, _ in parts])))
        self.span_y = float(np.ptp(self.y))
        self.n_fixed = n_fixed
        self.substeps = substeps

    def unpack(self, theta):
        rho = math.exp(theta[0]) / self.span_u
        sigma = float(theta[1])
        n = self.n_fixed if self.n_fixed is not None else float(theta[2])
        return rho, sigma, n

    def linear(self, theta):
        rho, sigma, n = self.unpack(theta)
        w = np.concatenate([bw_states(u, rho, sigma, n, self.substeps, st0)[first:]
                            for u, _, st0, first in self.parts])
        A = np.column_stack([self.u, w, np.ones_like(w)])
        x, *_ = np.linalg.lstsq(A, self.y, rcond=None)
        return x, A

    def residual(self, theta):
        x, A = self.linear(theta)
        return (A @ x - self.y) / self.span_y


def fit_bouc_wen(u, y, *, n: float | None = None, substeps="auto", n_starts: int | None = None,
                 max_iter: int | None = None, form: str = "normalized", method: str = "lsq",
                 input=None, output=None, direction: str | None = None, thresholds=None,
                 n_operators=None, constraint: str = "none", seed: int = 0, dt=None,
                 warmup: int = 0, initial_state="zero", **unused) -> FitResult:
    """Identify a Bouc–Wen model (eq. B2) by variable-projection nonlinear least squares.

    Parameters
    ----------
    u : array_like, shape (n,)
        Input samples (e.g. V).
    y : array_like, shape (n,)
        Measured output (e.g. um).
    n : float, optional
        Fix the exponent (``>= 1``); default: fitted in [1, 6].
    substeps : int or "auto"
        RK4 steps per sample (module docstring).
    n_starts : int, optional
        Local searches (default :data:`DEFAULT_STARTS`).
    max_iter : int, optional
        Residual evaluations per local search (default :data:`DEFAULT_MAX_ITER`).
    form : {"normalized", "classical"}
        How the model file writes the result.
    method : {"lsq"}
        The only method (nonlinear least squares).
    constraint : {"none"}
        No constraints are offered (invertibility is checked afterwards).
    seed, dt
        Accepted for the common interface of :func:`hystctl.identify.fit`; unused (the
        starts are a fixed grid, the model is rate independent).
    warmup : int
        Leading samples run through the model but neither fitted nor scored.
    initial_state : {"zero", "input"} or ndarray, shape (2,)
        ``[u_prev, w]`` before the first sample (:mod:`hystctl.models.bouc_wen`).

    Returns
    -------
    FitResult
        ``method="nls"``; ``cond`` is the condition number of the column-scaled Jacobian of
        the projected residual at the solution.

    Raises
    ------
    InputError
        Bad signals or options.
    FitError
        The optimizer did not converge (the residual reached is in the message).
    """
    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, method, constraint, form, unused)
    u, y = training_signals(u, y)
    labels, n, starts, max_iter = _options(n, n_starts, max_iter, input, output, direction)
    warmup = check_warmup(warmup, u.size, least=7,
                          what="fitted (the 6 Bouc-Wen parameters need more samples than that)")
    st0 = _state(u, initial_state)
    model, cond, notes = _fit([(u, y, st0, warmup)], n, substeps, starts, max_iter, form,
                              labels)
    y_hat, _ = model.predict(u, state=st0)
    return FitResult(model_=model, method="nls", cond=cond, n_samples=int(u.size - warmup),
                     notes=notes, seconds=time.perf_counter() - t0, warmup=warmup,
                     initial_state=state_name(initial_state), state_=st0,
                     **errors(y[warmup:], y_hat[warmup:]))


def fit_bouc_wen_recordings(recordings, *, n: float | None = None, substeps="auto",
                            n_starts: int | None = None, max_iter: int | None = None,
                            form: str = "normalized", method: str = "lsq", input=None,
                            output=None, direction: str | None = None, thresholds=None,
                            n_operators=None, constraint: str = "none", **unused
                            ) -> FitResult:
    """One Bouc–Wen model over several recordings (:mod:`~.multirec`): the same variable
    projection, its residual the concatenation of every recording's scored residual, ``w``
    simulated over each recording from its own state (``[u_prev, w]``: ``"zero"``,
    ``"input"`` or given); the starts, bounds and tolerances of :func:`fit_bouc_wen`.

    Parameters
    ----------
    recordings : sequence of :class:`~hystctl.identify.recordings.Recording`
    n, substeps, n_starts, max_iter, form, method, input, output, direction
        As :func:`fit_bouc_wen` (``substeps="auto"`` from the steps within every recording).

    Returns
    -------
    FitResult
        Errors over all scored samples; per recording in ``recordings``.
    """
    from hystctl.identify.multirec import checked_recordings, recordings_result

    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, method, constraint, form, unused)
    recs = checked_recordings("bouc_wen", recordings, least=7)
    labels, n, starts, max_iter = _options(n, n_starts, max_iter, input, output, direction)
    states = [_state(rec.u, rec.initial_state) for rec in recs]
    model, cond, notes = _fit([(rec.u, rec.y, st, rec.warmup)
                               for rec, st in zip(recs, states, strict=True)],
                              n, substeps, starts, max_iter, form, labels)
    return recordings_result(model, recs, states, method="nls", cond=cond, notes=notes,
                             t0=t0)


def _refuse(thresholds, n_operators, method, constraint, form, unused) -> None:
    refuse("bouc_wen", {"thresholds": thresholds, "n_operators": n_operators, **unused},
           "n (exponent), substeps, n_starts, max_iter, form")
    if method != "lsq":
        raise InputError(f"method: the bouc_wen family is fitted by nonlinear least squares "
                         f"(method 'lsq'), not {method!r}")
    if constraint != "none":
        raise InputError(f"constraint: the bouc_wen fit takes no constraint ({constraint!r} "
                         "given); invertibility is checked on the result (hystctl invert)")
    if form not in ("normalized", "classical"):
        raise InputError(f"form: {form!r}; use normalized or classical")


def _options(n, n_starts, max_iter, input, output, direction):
    labels = model_labels(input, output, direction)
    if n is not None:
        n = float(n)
        if not (math.isfinite(n) and n >= 1.0):
            raise InputError(f"n: the Bouc-Wen exponent must be a number >= 1, got {n!r}")
    starts = count(n_starts, "n_starts", DEFAULT_STARTS)
    max_iter = count(max_iter, "max_iter", DEFAULT_MAX_ITER)
    return labels, n, starts, max_iter


def _state(u, initial_state) -> np.ndarray:
    probe = BoucWenModel()
    return (probe.initial_state(float(u[0]), initial_state) if isinstance(initial_state, str)
            else probe.initial_state(float(u[0]), np.asarray(initial_state, dtype=float)))


def _fit(parts, n, substeps, starts, max_iter, form, labels):
    """The variable projection over ``parts`` (:class:`_Problem`): ``(model, cond, notes)``.

    Raises
    ------
    FitError
        The optimizer did not converge (the residual reached is in the message).
    """
    us = [u for u, _, _, _ in parts]
    span = float(np.ptp(np.concatenate(us)))
    if substeps == "auto":
        N = _auto_substeps(us, span)
    else:
        N = count(substeps, "substeps", 1)
        if N > MAX_SUBSTEPS:
            raise InputError(f"substeps: at most {MAX_SUBSTEPS}, got {N}")

    from scipy.optimize import least_squares

    prob = _Problem(parts, n, N)
    n_scored = prob.y.size
    lower = [_LOG_RHO[0], _SIGMA[0]] + ([] if n is not None else [_N[0]])
    upper = [_LOG_RHO[1], _SIGMA[1]] + ([] if n is not None else [_N[1]])
    grid = [[math.log(a), s] + ([] if n is not None else [2.0])
            for a in (1.0, 3.0, 10.0, 30.0, 100.0) for s in (0.2, 0.6, 1.5)]
    costs = [float(np.sum(prob.residual(np.array(g)) ** 2)) for g in grid]
    order = np.argsort(costs)[:starts]
    nfev = len(grid)

    def local(theta0):
        return least_squares(prob.residual, theta0, bounds=(lower, upper), method="trf",
                             x_scale=1.0, ftol=1e-14, xtol=1e-14, gtol=1e-14,
                             max_nfev=max_iter)

    results = []
    for i in order:
        res = local(np.array(grid[i]))
        nfev += int(res.nfev)
        results.append(res)
    ok = [r for r in results if np.all(np.isfinite(r.x)) and np.isfinite(r.cost)]
    best = min(ok, key=lambda r: r.cost) if ok else None
    if best is not None:
        rho, _, _ = prob.unpack(best.x)
        step = _typical_step(us) / N
        if substeps == "auto" and rho * step > RHO_STEP and N < MAX_SUBSTEPS:
            N = int(min(MAX_SUBSTEPS, math.ceil(rho * step * N / RHO_STEP)))
            prob.substeps = N
            best = local(best.x)
            nfev += int(best.nfev)
    if best is None or best.status <= 0 or not np.isfinite(best.cost):
        r = best if best is not None else min(results, key=lambda q: np.nan_to_num(q.cost,
                                                                                   nan=np.inf))
        rms = (100.0 * math.sqrt(2.0 * r.cost / n_scored) if np.isfinite(r.cost)
               else float("nan"))
        rho, sigma, n_ = prob.unpack(r.x)
        why = ("stopped at the limit of max_iter = "
               f"{max_iter} residual evaluations" if r.status == 0 else r.message)
        raise FitError(
            f"bouc_wen: the nonlinear least squares did not converge ({why}; best of "
            f"{len(results)} start(s)): rms residual {rms:.4g} % of the output's range at "
            f"rho = {rho:.6g}, sigma = {sigma:.6g}, n = {n_:.6g}; nothing is returned as a "
            "result: raise max_iter, fix n, or check that the data show hysteresis"
        )
    x, A = prob.linear(best.x)
    rho, sigma, n_ = prob.unpack(best.x)
    J = best.jac
    Js = J / np.where(np.linalg.norm(J, axis=0) > 0, np.linalg.norm(J, axis=0), 1.0)
    sv = np.linalg.svd(Js, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    notes = (f"variable projection, best of {len(results)} start(s), {nfev} residual "
             f"evaluations, {N} RK4 substep(s) per sample"
             + ("" if n is None else f", n fixed at {n:g}"))
    model = BoucWenModel(kx=float(x[0]), kw=float(x[1]), rho=rho, sigma=sigma, n=n_,
                         bias=float(x[2]), substeps=N, notes=notes, **labels)
    if form == "classical":
        model.classical()  # raises when the result has no classical form
        model.form = "classical"
    return model, cond, notes


fit_bouc_wen.recordings = fit_bouc_wen_recordings  # the fit over several recordings
