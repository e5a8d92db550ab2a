"""``fit``: validate, pick the thresholds, solve, package the result."""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.constraints import CONSTRAINTS, linear_fit, slope_margin
from hystctl.identify.families import FITTERS, fit_family
from hystctl.identify.regressors import design, n_parameters
from hystctl.identify.result import FitResult, errors
from hystctl.identify.thresholds import operator_kind, uniform_thresholds
from hystctl.models import Signal
from hystctl.operators import check_thresholds

__all__ = ["fit", "METHODS", "DEFAULT_OPERATORS"]

METHODS = ("lsq", "varpro", "multistart")

#: operators when neither ``thresholds`` nor ``n_operators`` is given (as in the papers:
#: five for the DEA MPIM, Table I; seven for the piezo PI models, Table 2)
DEFAULT_OPERATORS = {"mpim": 5, "pi": 7, "rdpi": 7}

#: random starts when ``n_starts`` is not given
DEFAULT_STARTS = {"lsq": 1, "varpro": 1, "multistart": 10}


def _signal(u, name: str) -> np.ndarray:
    try:
        a = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a sequence of numbers") from None
    if a.ndim != 1 or a.size == 0:
        raise InputError(f"{name}: expected a non-empty 1-D signal, got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise InputError(f"{name}: {bad.size} NaN or infinite value(s), first at sample "
                         f"{bad[0]}; remove or interpolate them before fitting")
    if not np.ptp(a) > 0.0:
        raise InputError(f"{name}: the signal is constant; identification needs it to vary")
    return np.ascontiguousarray(a)


def _count(value, name: str, default: int) -> int:
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def _choice(value, name: str, valid) -> str:
    if value not in valid:
        raise InputError(f"{name}: unknown {name} {value!r}; valid: {', '.join(valid)}")
    return value


def fit(kind: str, u, y, *, thresholds=None, n_operators: int | None = None,
        method: str = "lsq", constraint: str = "none", dt: float | None = None,
        seed: int = 0, n_starts: int | None = None, max_iter: int = 1000,
        input: Signal | None = None, output: Signal | None = None,
        direction: str | None = None, rate_tau: float = 0.0,
        free_first: bool = False, options: dict | None = None) -> FitResult:
    """Identify a hysteresis model from input/output data.

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi", "gpi", "preisach", "bouc_wen"}
        Model: classical PI (piezo eq. 5), modified PI (DEA eq. 4) or rate-dependent PI
        (piezo eq. 6); the families ``gpi``, ``preisach`` and ``bouc_wen`` are fitted by
        their own modules (:mod:`hystctl.identify.families`, which says what the common
        keywords mean for each).
    u : array_like, shape (n,)
        Model input samples (e.g. voltage in V; for the DEA's inverse MPIM the displacement).
    y : array_like, shape (n,)
        Measured model output, same length (e.g. displacement in um; the DEA's voltage).
    thresholds : array_like, shape (m,), optional
        Operator thresholds in input units, ascending, ``>= 0``. Fixed for ``method="lsq"``;
        the starting point for ``"varpro"``; unused by ``"multistart"`` beyond their number.
        Default :func:`uniform_thresholds` with ``n_operators``.
    n_operators : int, optional
        Number of operators when ``thresholds`` is not given (default 5 for MPIM, 7 for PI
        and RDPI, as in the papers).
    method : {"lsq", "varpro", "multistart"}
        ``"lsq"``: fixed thresholds, linear least squares (exact, milliseconds).
        ``"varpro"``: free thresholds, variable projection (:mod:`hystctl.identify.varpro`).
        ``"multistart"``: the DEA paper's all-parameter bounded least squares from random
        starts (:mod:`hystctl.identify.multistart`), for comparison.
    constraint : {"none", "nonneg", "invertible"}
        On the linear parameters (:mod:`hystctl.identify.constraints`); ``"lsq"`` and
        ``"varpro"`` only.
    dt : float, optional
        Sample time in s; required for ``"rdpi"``.
    seed : int
        Seed of the random starts (``numpy.random.default_rng``).
    n_starts : int, optional
        Random starts: default 10 for ``"multistart"``; for ``"varpro"`` local searches from
        the given (or uniform) thresholds improved by a grid screening, and from
        ``n_starts - 1`` random grid threshold sets improved the same way (default 1 search,
        plus one more only if the final screening check finds a better basin).
    max_iter : int
        Iteration limit of each nonlinear start (function evaluations of ``least_squares``).
    input, output : Signal, optional
        Names and units copied into the model.
    direction : {"forward", "inverse"}, optional
        Copied into the model (default ``"forward"``).
    rate_tau : float
        RDPI: time constant (s) of the rate estimate's low-pass filter, 0 = backward
        difference (:func:`hystctl.models.rdpi.rate_step`). An addition to the contract.
    options : dict, optional
        A family's own options (``n_levels``, ``smoothness``, ``degree``, ``n``, ...;
        :mod:`hystctl.identify.families`); the PI kinds take none.
    free_first : bool
        ``"varpro"`` only: free the first threshold too (default: a zero first threshold
        stays 0, its operator merged into the linear term). With it every threshold is a
        parameter, the model class of the DEA paper's procedure (``"multistart"``). An
        addition to the contract.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Unknown kind/method/constraint, bad or mismatched signals, NaN, bad thresholds, fewer
        samples than parameters, missing ``dt``.
    DataError
        An operator the input never moves, or a rank-deficient regressor.
    """
    if kind in FITTERS:
        return fit_family(kind, u, y, thresholds=thresholds, n_operators=n_operators,
                          method=method, constraint=constraint, dt=dt, seed=seed,
                          n_starts=n_starts, max_iter=max_iter, input=input, output=output,
                          direction=direction, rate_tau=rate_tau, free_first=free_first,
                          options=options)
    if options:
        raise InputError(f"options: the {kind} model takes no family options (got "
                         f"{', '.join(sorted(options))})")
    t0 = time.perf_counter()
    family = operator_kind(kind)
    method = _choice(method, "method", METHODS)
    constraint = _choice(constraint, "constraint", CONSTRAINTS)
    if method == "multistart" and constraint != "none":
        raise InputError("constraint: the multistart comparison method supports only "
                         "constraint='none'; use method='lsq' or 'varpro' for constraints")
    if free_first and method != "varpro":
        raise InputError(f"free_first: only method='varpro' frees the first threshold; "
                         f"method={method!r} "
                         + ("frees every threshold already" if method == "multistart"
                            else "keeps the given thresholds fixed"))
    u = _signal(u, "input")
    y = _signal(y, "output")
    if u.size != y.size:
        raise InputError(f"input/output: lengths differ ({u.size} input samples, {y.size} "
                         f"output samples); they must be sampled together")
    if kind == "rdpi":
        if dt is None or not np.isfinite(dt) or dt <= 0:
            raise InputError("dt: the rate-dependent PI model needs the sample time dt > 0 (s)")
        dt = float(dt)
        if not np.isfinite(rate_tau) or rate_tau < 0:
            raise InputError(f"rate_tau: must be a time constant >= 0 s, got {rate_tau!r}")
    if direction is not None and direction not in ("forward", "inverse"):
        raise InputError(f"direction: {direction!r} is not valid; use 'forward' or 'inverse'")
    n_starts = _count(n_starts, "n_starts", DEFAULT_STARTS[method])
    max_iter = _count(max_iter, "max_iter", 1000)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InputError(f"seed: expected an integer, got {seed!r}")

    if thresholds is not None:
        r = check_thresholds(thresholds, name="thresholds")
        if n_operators is not None and n_operators != r.size:
            raise InputError(f"n_operators: {n_operators} disagrees with the {r.size} "
                             f"thresholds given; give one or the other")
    else:
        r = uniform_thresholds(kind, u, _count(n_operators, "n_operators",
                                               DEFAULT_OPERATORS[kind]))
    n_par = n_parameters(kind, r) + (r.size if method != "lsq" else 0)
    if u.size <= n_par:
        raise InputError(f"input: {u.size} samples cannot determine {n_par} parameters; give "
                         f"more samples than parameters (many more, for a useful fit)")

    common = {}
    if input is not None:
        common["input"] = input
    if output is not None:
        common["output"] = output
    if direction is not None:
        common["direction"] = direction
    rng = np.random.default_rng(seed)
    lo, hi = float(u.min()), float(u.max())
    eps = slope_margin(u, y)
    r_max = np.ptp(u) if family == "one_sided" else np.ptp(u) / 2.0
    notes = []

    if method == "multistart":
        from hystctl.identify.linear import scaled_cond
        from hystctl.identify.multistart import multistart

        model, info = multistart(kind, u, y, r.size, dt=dt, rate_tau=rate_tau, rng=rng,
                                 n_starts=n_starts, max_iter=max_iter, common=common)
        cond = scaled_cond(design(kind, u, model.thresholds, dt=dt, rate_tau=rate_tau,
                                  check=False).A)
        notes.append(f"multistart: best of {info['starts']} starts (seed {seed}), "
                     f"{info['nfev']} function evaluations, bounds [-3, 3] in scaled units; "
                     f"last: {info['status']}")
    else:
        if method == "varpro":
            from hystctl.identify.varpro import varpro

            r, info = varpro(kind, u, y, r, dt=dt, rate_tau=rate_tau, constraint=constraint,
                             eps=eps, rng=rng, n_starts=n_starts, max_iter=max_iter,
                             r_max=float(r_max), free_first=bool(free_first))
            notes.append(f"varpro: best of {info['starts']} start(s), {info['nfev']} "
                         f"function evaluations, final check {info['check']}"
                         + (", first threshold free" if free_first else ""))
        d = design(kind, u, r, dt=dt, rate_tau=rate_tau)
        x, cond = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi)
        model = d.model(x, **common)
        if constraint == "invertible":
            where = "" if kind == "pi" else f" on the data's range [{lo:g}, {hi:g}]"
            notes.append(f"constraint invertible (margin {eps:.3g}){where}")
        elif constraint == "nonneg":
            notes.append("constraint nonneg: operator weights >= 0")
    if kind == "mpim" and model.thresholds[0] == 0.0:
        notes.append("a_1 (r=0) merged into g2: poly[1] = g2 + a_1, weights[0] = 0.0")
    y_hat, _ = model.predict(u, dt=dt)
    e = errors(y, y_hat)
    if notes:
        model.notes = "; ".join(notes)
    return FitResult(model_=model, method=method, cond=cond, n_samples=int(u.size),
                     notes="; ".join(notes), seconds=time.perf_counter() - t0, **e)

