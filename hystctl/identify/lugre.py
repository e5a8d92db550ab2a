"""Identification of the LuGre (and Dahl) friction model by variable projection.

With ``rho = sigma0 / Fc``, ``ratio = Fs / Fc`` and ``vs`` fixed, the normalized bristle state
``w = sigma0 z / Fc`` follows from the displacement alone, and the force (L2) of
:mod:`hystctl.models.lugre` is linear in ``Fc, sigma1 / rho, sigma2, b``
(:func:`~hystctl.models.lugre.lugre_states`). So the fit is a variable-projection problem
(Golub and Pereyra 1973) in three parameters, ``theta = (log(rho ptp(x)), log(ratio),
log(vs / max|v|))``: simulate the regressors (compiled), solve the linear least squares,
and minimize the remaining residual over ``theta`` with :func:`scipy.optimize.least_squares`
(trust-region reflective, bounds ``rho ptp(x)`` in [0.3, 1e6], ``ratio`` in [0.1, 20],
``vs / max|v|`` in [1e-4, 10]), from the best points of a screening grid. The Dahl form
(``dahl=True``: ``Fs = Fc``, ``sigma1 = 0``) has ``rho`` alone.

Never silently: a fit whose best start stopped on the evaluation limit, or whose Coulomb
force comes out ``<= 0`` (the force does not oppose the motion: a sign convention the model
does not have, or no friction in the data), raises :class:`~hystctl.errors.FitError` with
the residual and the parameters reached.
"""

from __future__ import annotations

import math
import time

import numpy as np

from hystctl.errors import FitError, InputError
from hystctl.identify.prediction import check_warmup
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import count, model_labels, refuse, state_name, training_signals
from hystctl.models.lugre import LuGreModel, lugre_states

__all__ = ["fit_lugre", "fit_lugre_recordings", "DEFAULT_STARTS", "DEFAULT_MAX_ITER"]

#: local searches started from the best points of the screening grid
DEFAULT_STARTS = 3
#: residual evaluations allowed per local search
DEFAULT_MAX_ITER = 300

_LOG_A = (math.log(0.3), math.log(1e6))
_LOG_RATIO = (math.log(0.1), math.log(20.0))
_LOG_VS = (math.log(1e-4), math.log(10.0))


class _Problem:
    """The projected residual ``r(theta) = y - A(theta) x(theta)``, scaled by ``1/ptp(y)``.

    ``parts`` are ``(u, y, dt, state, first)`` of each recording: the regressors are
    simulated over each from its own state with its own sample time, and the rows from
    ``first`` on are stacked (:mod:`~.multirec`).
    """

    def __init__(self, parts, dahl):
        self.parts, self.dahl = parts, dahl
        self.y = np.concatenate([y[first:] for _, y, _, _, first in parts])
        self.span_u = float(np.ptp(np.concatenate([u for u, _, _, _, _ in parts])))
        self.span_y = float(np.ptp(self.y))
        v = np.concatenate([np.abs(np.diff(u)) / dt for u, _, dt, _, _ in parts])
        self.vmax = float(v.max()) if v.size and v.max() > 0 else 1.0

    def unpack(self, theta):
        rho = math.exp(theta[0]) / self.span_u
        if self.dahl:
            return rho, 1.0, self.vmax
        return rho, math.exp(theta[1]), math.exp(theta[2]) * self.vmax

    def design(self, theta):
        rho, ratio, vs = self.unpack(theta)
        s = np.concatenate([
            lugre_states(u, dt, rho, ratio, vs,  # z -> w = rho z (Fc z / Fc)
                         np.array([st0[0], st0[1] * rho]))[first:]
            for u, _, dt, st0, first in self.parts])
        cols = [s[:, 0]] + ([] if self.dahl else [s[:, 1]]) + [s[:, 2], np.ones(s.shape[0])]
        return np.column_stack(cols)

    def linear(self, theta):
        A = self.design(theta)
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        x, *_ = np.linalg.lstsq(A / scale, self.y, rcond=None)
        return x / scale, A

    def residual(self, theta):
        x, A = self.linear(theta)
        return (A @ x - self.y) / self.span_y

    def model(self, theta, **labels) -> LuGreModel:
        rho, ratio, vs = self.unpack(theta)
        x, _ = self.linear(theta)
        fc = float(x[0])
        if self.dahl:
            sigma1, sigma2, bias = 0.0, float(x[1]), float(x[2])
        else:
            sigma1, sigma2, bias = float(x[1]) * rho, float(x[2]), float(x[3])
        return LuGreModel(sigma0=rho * fc, fc=fc, fs=ratio * fc, vs=vs, sigma1=sigma1,
                          sigma2=sigma2, bias=bias, **labels)


def fit_lugre(u, y, *, dt=None, dahl: bool = False, n_starts: int | None = None,
              max_iter: int | None = None, method: str = "lsq", input=None, output=None,
              direction: str | None = None, thresholds=None, n_operators=None,
              constraint: str = "none", seed: int = 0, warmup: int = 0,
              initial_state="zero", **unused) -> FitResult:
    """Identify a LuGre model (eqs. L1-L3) from displacement ``u`` and force ``y``.

    Parameters
    ----------
    u : array_like, shape (n,)
        Displacement samples (input units, e.g. mm).
    y : array_like, shape (n,)
        Measured friction force (output units, e.g. N).
    dt : float
        Sample time ``Ts`` in s (the model is rate dependent).
    dahl : bool
        Fit the Dahl form (``Fs = Fc``, ``sigma1 = 0``): one nonlinear parameter.
    n_starts : int, optional
        Local searches (default :data:`DEFAULT_STARTS`).
    max_iter : int, optional
        Residual evaluations per local search (default :data:`DEFAULT_MAX_ITER`).
    method : {"lsq"}
    constraint : {"none"}
    seed
        Accepted for the common interface; unused (the starts are a fixed grid).
    warmup : int
        Leading samples run through the model but neither fitted nor scored.
    initial_state : {"zero", "input"} or ndarray, shape (2,)
        ``[x_prev, z]`` before the first sample (:mod:`hystctl.models.lugre`).

    Returns
    -------
    FitResult
        ``method="nls"``; ``cond`` is the condition number of the column-scaled Jacobian of
        the projected residual at the solution.

    Raises
    ------
    InputError
        Bad signals or options, no sample time.
    FitError
        The optimizer did not converge, or the Coulomb force came out ``<= 0``.
    """
    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, method, constraint, dahl, unused)
    if dt is None or not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise InputError("dt: the LuGre model is rate dependent: it needs the sample time "
                         f"dt > 0 s (--sample-rate HZ or --time COLUMN), got {dt!r}")
    u, y = training_signals(u, y)
    if not np.ptp(u) > 0:
        raise InputError("input: the displacement is constant; friction needs motion")
    labels = model_labels(input, output, direction)
    starts = count(n_starts, "n_starts", DEFAULT_STARTS)
    max_iter = count(max_iter, "max_iter", DEFAULT_MAX_ITER)
    n_par = 4 if dahl else 7
    warmup = check_warmup(warmup, u.size, least=n_par + 1,
                          what=f"fitted (the {n_par} parameters need more samples than that)")
    st0 = _state(u, initial_state)
    model, cond, notes = _fit([(u, y, float(dt), st0, warmup)], dahl, starts, max_iter, labels)
    y_hat, _ = model.predict(u, dt=float(dt), state=st0)
    return FitResult(model_=model, method="nls", cond=cond, n_samples=int(u.size - warmup),
                     notes=notes, seconds=time.perf_counter() - t0, warmup=warmup,
                     initial_state=state_name(initial_state), state_=st0,
                     **errors(y[warmup:], y_hat[warmup:]))


def fit_lugre_recordings(recordings, *, dahl: bool = False, n_starts: int | None = None,
                         max_iter: int | None = None, method: str = "lsq", input=None,
                         output=None, direction: str | None = None, thresholds=None,
                         n_operators=None, constraint: str = "none", **unused) -> FitResult:
    """One LuGre (or Dahl) model over several recordings (:mod:`~.multirec`): the same
    variable projection, its residual the concatenation of every recording's scored
    residual, each simulated from its own state (``[x_prev, z]``) with its own sample time;
    the starts, bounds and tolerances of :func:`fit_lugre`.

    Parameters
    ----------
    recordings : sequence of :class:`~hystctl.identify.recordings.Recording`
        Each with its own displacement, force, sample time ``dt`` (s), warm-up and initial
        state.
    dahl, n_starts, max_iter, method, input, output, direction
        As :func:`fit_lugre`.

    Returns
    -------
    FitResult
        Errors over all scored samples; per recording in ``recordings``.
    """
    from hystctl.identify.multirec import checked_recordings, recordings_result

    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, method, constraint, dahl, unused)
    n_par = 4 if dahl else 7
    recs = checked_recordings("lugre", recordings, least=n_par + 1, need_dt=True)
    labels = model_labels(input, output, direction)
    starts = count(n_starts, "n_starts", DEFAULT_STARTS)
    max_iter = count(max_iter, "max_iter", DEFAULT_MAX_ITER)
    states = [_state(rec.u, rec.initial_state) for rec in recs]
    model, cond, notes = _fit([(rec.u, rec.y, rec.dt, st, rec.warmup)
                               for rec, st in zip(recs, states, strict=True)],
                              dahl, starts, max_iter, labels)
    return recordings_result(model, recs, states, method="nls", cond=cond, notes=notes,
                             t0=t0)


def _refuse(thresholds, n_operators, method, constraint, dahl, unused) -> None:
    refuse("lugre", {"thresholds": thresholds, "n_operators": n_operators, **unused},
           "dahl, n_starts, max_iter")
    if method != "lsq":
        raise InputError(f"method: the lugre family is fitted by nonlinear least squares "
                         f"(method 'lsq'), not {method!r}")
    if constraint != "none":
        raise InputError(f"constraint: the lugre fit takes no constraint ({constraint!r})")
    if not isinstance(dahl, bool):
        raise InputError(f"dahl: expected true or false, got {dahl!r}")


def _state(u, initial_state) -> np.ndarray:
    return LuGreModel().initial_state(float(u[0]), initial_state if isinstance(
        initial_state, str) else np.asarray(initial_state, dtype=float))


def _fit(parts, dahl, starts, max_iter, labels):
    """The variable projection over ``parts`` (:class:`_Problem`): ``(model, cond, notes)``.

    Raises
    ------
    FitError
        The optimizer did not converge, or the Coulomb force came out ``<= 0``.
    """
    from scipy.optimize import least_squares

    prob = _Problem(parts, dahl)
    n_scored = prob.y.size
    if dahl:
        lower, upper = [_LOG_A[0]], [_LOG_A[1]]
        grid = [[math.log(a)] for a in (1, 3, 10, 30, 100, 300, 1e3, 3e3, 1e4, 3e4)]
    else:
        lower = [_LOG_A[0], _LOG_RATIO[0], _LOG_VS[0]]
        upper = [_LOG_A[1], _LOG_RATIO[1], _LOG_VS[1]]
        grid = [[math.log(a), math.log(r), math.log(s)]
                for a in (3, 10, 30, 100, 300, 1e3, 3e3, 1e4) for r in (1.0, 1.5, 2.5)
                for s in (0.03, 0.1, 0.3)]
    costs = [float(np.sum(prob.residual(np.array(g)) ** 2)) for g in grid]
    order = np.argsort(costs)[:starts]
    nfev = len(grid)
    results = []
    for i in order:
        res = least_squares(prob.residual, np.array(grid[i]), bounds=(lower, upper),
                            method="trf", x_scale=1.0, ftol=1e-12, xtol=1e-12, gtol=1e-12,
                            max_nfev=max_iter)
        nfev += int(res.nfev)
        results.append(res)
    ok = [r for r in results if np.all(np.isfinite(r.x)) and np.isfinite(r.cost)]
    best = min(ok, key=lambda r: r.cost) if ok else None
    r = best if best is not None else results[0]
    rms = (100.0 * math.sqrt(2.0 * r.cost / n_scored) if np.isfinite(r.cost)
           else float("nan"))
    rho, ratio, vs = prob.unpack(r.x)
    at = f"rho = {rho:.6g}, Fs/Fc = {ratio:.6g}, vs = {vs:.6g}"
    if best is None or best.status <= 0:
        why = (f"stopped at the limit of max_iter = {max_iter} residual evaluations"
               if r.status == 0 else r.message)
        raise FitError(f"lugre: the nonlinear least squares did not converge ({why}; best of "
                       f"{len(results)} start(s)): rms residual {rms:.4g} % of the output's "
                       f"range at {at}; nothing is returned: raise max_iter or check that "
                       "the data show friction")
    x, _ = prob.linear(best.x)
    if not x[0] > 0.0:
        raise FitError(f"lugre: the fitted Coulomb force is {x[0]:.6g} <= 0 (rms residual "
                       f"{rms:.4g} % at {at}): the force does not oppose the motion; check the "
                       "sign of the force or of the displacement")
    J = best.jac
    norms = np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(J / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    notes = (f"{'Dahl' if dahl else 'LuGre'}: variable projection, best of {len(results)} "
             f"start(s), {nfev} residual evaluations")
    model = prob.model(best.x, **labels)
    model.notes = notes
    return model, cond, notes


fit_lugre.recordings = fit_lugre_recordings  # the fit over several recordings
