"""``fit``: validate, pick the thresholds, solve, package the result."""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.constraints import CONSTRAINTS, linear_fit, slope_margin
from hystctl.identify.families import fit_family, has_fitter
from hystctl.identify.initial import CONVENTIONS, estimate_state, forgotten, operator_state
from hystctl.identify.prediction import check_warmup
from hystctl.identify.regressors import design, layout, n_parameters
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import signal_array
from hystctl.identify.streaming import SampleError, magnitude_limit, overflow_error
from hystctl.identify.thresholds import operator_kind, uniform_thresholds
from hystctl.models import Signal
from hystctl.operators import check_thresholds
from hystctl.operators import initial_state as initial_state_ops
from hystctl.resources import LIMITS, limit

__all__ = ["fit", "METHODS", "DEFAULT_OPERATORS", "MAX_OPERATORS"]

METHODS = ("lsq", "varpro", "multistart")

#: operators when neither ``thresholds`` nor ``n_operators`` is given (as in the papers:
#: five for the DEA MPIM, Table I; seven for the piezo PI models, Table 2)
DEFAULT_OPERATORS = {"mpim": 5, "pi": 7, "rdpi": 7}

#: most operators a fit accepts by default (the ``fit_operators`` limit of
#: :mod:`hystctl.resources`, raised with HYSTCTL_MAX_FIT_OPERATORS): the normal equations take
#: O(n_samples * m^2) time (2M samples x 1000 operators is minutes), and beyond a few hundred
#: uniformly spaced thresholds the regressor is numerically rank deficient on any measured input
MAX_OPERATORS = int(LIMITS["fit_operators"].default)
#: rounds of the alternating weights / initial-state fit of ``initial_state="estimate"``
ESTIMATE_ROUNDS = 4

#: random starts when ``n_starts`` is not given
DEFAULT_STARTS = {"lsq": 1, "varpro": 1, "multistart": 10}


#: a fit's input or output, checked (:func:`hystctl.identify.signals.signal_array`)
_signal = signal_array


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
        free_first: bool = False, warmup: int = 0, initial_state="zero",
        options: dict | None = None) -> FitResult:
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
    warmup : int
        Leading samples the model runs over but that are neither fitted nor scored (the
        operators' memory settles there). ``"lsq"`` only.
    initial_state : {"zero", "input", "estimate"} or ndarray, shape (m,)
        Operator states before the first sample (:mod:`hystctl.identify.initial`):
        ``"zero"`` (the papers'), ``"input"`` (relaxed at ``u[0]``), ``"estimate"``
        (alternately fit the weights and estimate the states by bounded least squares, from
        the warm-up when there is one; at most 4 rounds, stopping when the error no longer
        falls) or given values. ``"lsq"`` only. The families take ``"zero"`` and
        ``"input"`` (their own conventions: :mod:`hystctl.identify.families`).

    Notes
    -----
    With ``method="lsq"`` the regressor is never held whole: the normal equations are
    accumulated block by block (:mod:`hystctl.identify.streaming`), so memory is O(p^2)
    plus the signals, for any record length.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Unknown kind/method/constraint, bad or mismatched signals, NaN, bad thresholds, fewer
        samples than parameters, missing ``dt``.
    DataError
        An operator the input never moves, a rank-deficient regressor, or a sample so large
        that the regressor overflows (:class:`~hystctl.identify.streaming.SampleError`,
        naming the signal and the sample).
    """
    if has_fitter(kind):
        return fit_family(kind, u, y, thresholds=thresholds, n_operators=n_operators,
                          method=method, constraint=constraint, dt=dt, seed=seed,
                          n_starts=n_starts, max_iter=max_iter, input=input, output=output,
                          direction=direction, rate_tau=rate_tau, free_first=free_first,
                          warmup=warmup, initial_state=initial_state, options=options)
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
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed: expected an integer >= 0 (numpy's seeds are not negative), "
                         f"got {seed!r}")

    if method != "lsq" and (warmup or not (isinstance(initial_state, str)
                                          and initial_state == "zero")):
        raise InputError(f"warmup/initial_state: method={method!r} fits from the papers' zero "
                         "state over every sample; use method='lsq' for a warm-up or another "
                         "initial state")
    cap = int(limit("fit_operators", error=InputError))
    if n_operators is not None and not isinstance(n_operators, bool) and isinstance(
            n_operators, int | np.integer) and n_operators > cap:
        raise InputError(f"n_operators: {n_operators} operators is above the fit's limit of "
                         f"{cap} (raise it with HYSTCTL_MAX_FIT_OPERATORS)")
    if thresholds is not None:
        r = check_thresholds(thresholds, name="thresholds")
        if r.size > cap:
            raise InputError(f"thresholds: {r.size} operators is above the fit's limit of "
                             f"{cap} (raise it with HYSTCTL_MAX_FIT_OPERATORS)")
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
    warmup = check_warmup(warmup, u.size, least=n_par + 1,
                          what=f"fitted ({n_par} parameters need more samples than that)")
    for role, sig, label in (("input", u, input), ("output", y, output)):
        if float(np.max(np.abs(sig))) > magnitude_limit(kind, role, sig.size):
            raise overflow_error(kind, role, sig, label.name if label is not None else "")
    if isinstance(initial_state, str) and initial_state not in CONVENTIONS:
        raise InputError(f"initial_state: unknown choice {initial_state!r}; valid: "
                         f"{', '.join(CONVENTIONS)} or an array of operator states")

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
    elif method == "lsq":
        model, cond, state = _lsq(kind, u, y, r, dt=dt, rate_tau=rate_tau,
                                  constraint=constraint, eps=eps, lo=lo, hi=hi, warmup=warmup,
                                  initial_state=initial_state, common=common, names=(input,
                                                                                       output))
        if constraint == "invertible":
            where = "" if kind == "pi" else f" on the data's range [{lo:g}, {hi:g}]"
            notes.append(f"constraint invertible (margin {eps:.3g}){where}")
        elif constraint == "nonneg":
            notes.append("constraint nonneg: operator weights >= 0")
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
    if method != "lsq":
        state = model.initial_state(u[0], "zero")
    if kind == "mpim" and model.thresholds[0] == 0.0:
        notes.append("a_1 (r=0) merged into g2: poly[1] = g2 + a_1, weights[0] = 0.0")
    y_hat, _ = model.predict(u, dt=dt, state=state)
    e = errors(y[warmup:], y_hat[warmup:])
    if notes:
        model.notes = "; ".join(notes)
    return FitResult(model_=model, method=method, cond=cond, n_samples=int(u.size - warmup),
                     notes="; ".join(notes), seconds=time.perf_counter() - t0,
                     warmup=warmup, state_=state,
                     initial_state=initial_state if isinstance(initial_state, str)
                     else "given", **e)


def _ops_state(kind: str, r: np.ndarray, u0: float, initial_state) -> np.ndarray:
    """Operator states before the first sample for the regressor (the design's input_bias
    is 0, so the conventions apply to ``u`` itself)."""
    if isinstance(initial_state, str):
        conv = "input" if initial_state in ("input", "estimate") else "zero"
        return initial_state_ops(r, u0, conv)
    s = np.array(initial_state, dtype=float).ravel()
    if s.shape != r.shape or not np.all(np.isfinite(s)):
        raise InputError(f"initial_state: expected {r.size} finite operator states, got "
                         f"{s.size} value(s)")
    return s


def _lsq(kind, u, y, r, *, dt, rate_tau, constraint, eps, lo, hi, warmup, initial_state,
         common, names):
    """Fixed thresholds, block-by-block least squares; alternating for an estimated state."""
    ops = _ops_state(kind, r, float(u[0]), initial_state)

    def solve(ops):
        d = layout(kind, u, r, dt=dt, rate_tau=rate_tau, state=ops)
        try:
            x, cond = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi, first=warmup)
        except SampleError as exc:  # a safety net behind the magnitude check: name it too
            sig = names[0] if exc.role == "input" else names[1]
            raise overflow_error(kind, exc.role, u if exc.role == "input" else y,
                                 sig.name if sig is not None else "") from None
        model = d.model(x, **common)
        return model, cond, operator_state(model, ops)

    model, cond, state = solve(ops)
    if not (isinstance(initial_state, str) and initial_state == "estimate"):
        return model, cond, state
    window = warmup if warmup else None

    def cost(model, state):
        y_hat, _ = model.predict(u, dt=dt, state=state)
        e = y[warmup:] - y_hat[warmup:]
        return float(e @ e)

    # Starts: the fits from the zero and "input" states and from the two ends of the box of
    # consistent states (an input that last rose, or fell, to u[0]); and, when the record
    # wipes every operator out, from the state estimated with weights fitted on the samples
    # after that (those rows are the same for any initial state). The best one is then
    # improved by alternating state estimate and weight fit while the error falls.
    u0 = float(u[0])
    box = (u0 - r, np.full(r.size, u0) if kind == "mpim" else u0 + r)
    best = min(((cost(*f[::2]), *f) for f in [(model, cond, state)]
                + [solve(s0) for s0 in (initial_state_ops(r, u0, "zero"), *box)]),
               key=lambda f: f[0])
    wiped = int(forgotten(u, r, one_sided=kind == "mpim").max()) + 1
    first = max(warmup, wiped)
    if u.size - first > n_parameters(kind, r):
        d = layout(kind, u, r, dt=dt, rate_tau=rate_tau, state=ops)
        x, _ = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi, first=first)
        f = solve(estimate_state(d.model(x, **common), u, y, dt=dt, samples=window)[: r.size])
        c = cost(f[0], f[2])
        if c < best[0]:
            best = (c, *f)
    for _ in range(ESTIMATE_ROUNDS):
        f = solve(estimate_state(best[1], u, y, dt=dt, samples=window)[: r.size])
        c = cost(f[0], f[2])
        if not c < best[0] * (1.0 - 1e-9):
            break
        best = (c, *f)
    return best[1], best[2], best[3]
