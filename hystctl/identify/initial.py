"""Initial memory: the operator states of a model before the first sample of a recording.

A recording that starts mid-history (the actuator was driven before the logger started)
does not start from the papers' empty memory. Three choices, for :func:`hystctl.identify.fit`
and :func:`hystctl.identify.predict`:

``"zero"``
    The papers' convention: every operator starts at 0.
``"input"``
    Every operator relaxed at the first input sample (no memory of an earlier excursion).
``"estimate"``
    The states that make the model reproduce the measured output best, by bounded least
    squares (below). With a warm-up, the warm-up samples are used for it (and not scored);
    without one, the first samples of the record are (and are also scored: the errors are
    then slightly optimistic).

How ``"estimate"`` works
------------------------
Each operator forgets its initial state ``s`` once the input pushes it: a play step is a
clamp, ``p(k) = clip(p(k-1), lo_k, hi_k)`` (``[u - r, u + r]``, piezo eq. 4; ``[u - r, u]``,
DEA eq. 3), and clamps compose into one clamp, so ``p(k) = clip(s, A_k, B_k)`` with an
interval ``[A_k, B_k]`` computed from the input alone; it shrinks until it is a point (the
state is then forgotten). The model output is affine in every ``p_i``, so the measured
output on the samples before the operators forget determines the states. They are found by
least squares within the consistent box ``A_0 <= s <= B_0``: along one state the cost is
piecewise quadratic (each sample's term is constant, quadratic, constant as ``s_i`` crosses
``A_k`` and ``B_k``), so coordinate descent minimizes it exactly one state at a time (one
sorted sweep per state); ``scipy.optimize.least_squares`` (trust-region reflective, exact
Jacobian ``w_i(k) * [A_k < s_i < B_k]``) then polishes all states jointly. Four starts: the
``"input"`` and ``"zero"`` states and the two ends of the box (the memory left by an input
that last rose, or last fell, to ``u[0]``); the best result is kept.

Limits: a local optimum of a piecewise-quadratic problem; states are only determined as far
as the samples used constrain them (an operator that moves with the input at once has
nothing to estimate, one the data never push keeps its starting value, operators of equal
threshold and opposite weights trade off); at most :data:`MAX_SAMPLES` samples are used;
noise enters the estimate as it enters the fit. Inverse models are not supported (use a
warm-up).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.models import MPIM, HysteresisModel, PIModel, RDPIModel

__all__ = ["CONVENTIONS", "MAX_SAMPLES", "initial_state", "estimate_state", "operator_state",
           "forgotten"]

CONVENTIONS = ("zero", "input", "estimate")
#: sweeps of exact coordinate descent per start of the estimate
COORD_SWEEPS = 40
#: samples used by the estimate at most (its Jacobian is samples x operators)
MAX_SAMPLES = 50_000


@njit(cache=True)
def _intervals(v, r, one_sided):
    """``[A_k, B_k]`` per operator: ``p(k) = clip(s, A_k, B_k)`` for any initial state ``s``."""
    n = v.shape[0]
    m = r.shape[0]
    A = np.empty((n, m))
    B = np.empty((n, m))
    for j in range(m):
        a = -np.inf
        b = np.inf
        for k in range(n):
            lo = v[k] - r[j]
            hi = v[k] if one_sided else v[k] + r[j]
            a = min(max(a, lo), hi)
            b = min(max(b, lo), hi)
            A[k, j] = a
            B[k, j] = b
    return A, B


@njit(cache=True)
def _forget(v, r, one_sided):
    n = v.shape[0]
    m = r.shape[0]
    out = np.full(m, n)
    for j in range(m):
        a = -np.inf
        b = np.inf
        for k in range(n):
            lo = v[k] - r[j]
            hi = v[k] if one_sided else v[k] + r[j]
            a = min(max(a, lo), hi)
            b = min(max(b, lo), hi)
            if a == b:
                out[j] = k
                break
    return out


@njit(cache=True)
def _interval(v, r, one_sided, K):
    """``A_k, B_k`` of one operator for the first ``K`` samples (``p(k) = clip(s, A_k, B_k)``)."""
    A = np.empty(K)
    B = np.empty(K)
    a = -np.inf
    b = np.inf
    for k in range(K):
        lo = v[k] - r
        hi = v[k] if one_sided else v[k] + r
        a = min(max(a, lo), hi)
        b = min(max(b, lo), hi)
        A[k] = a
        B[k] = b
    return A, B


@njit(cache=True)
def _line_min(w, e, A, B, lo, hi):
    """``argmin_{lo <= s <= hi} sum_k (w_k clip(s, A_k, B_k) - e_k)^2``, exactly.

    Each term is constant below ``A_k``, quadratic on ``[A_k, B_k]`` and constant above
    ``B_k``: one sweep over the sorted interval ends keeps the sums of the quadratic terms and
    of the constant ones, and minimizes the quadratic on every piece.
    """
    K = w.shape[0]
    clo = (w * A - e) ** 2
    chi = (w * B - e) ** 2
    pts = np.concatenate((A, B))
    order = np.argsort(pts, kind="mergesort")  # stable: an interval's start before its end
    below = clo.sum()
    above = 0.0
    s2 = 0.0
    s1 = 0.0
    s0 = 0.0
    best_s = lo
    best_f = np.inf
    start = -np.inf
    for idx in range(2 * K + 1):
        end = pts[order[idx]] if idx < 2 * K else np.inf
        a = max(start, lo)
        b = min(end, hi)
        if a <= b:
            x = a
            if s2 > 0.0:
                x = min(max(s1 / s2, a), b)
            f = s2 * x * x - 2.0 * s1 * x + s0 + below + above
            if f < best_f:
                best_f = f
                best_s = x
        if idx == 2 * K:
            break
        j = order[idx]
        if j < K:  # the interval of sample j starts: its term becomes quadratic
            below -= clo[j]
            s2 += w[j] * w[j]
            s1 += w[j] * e[j]
            s0 += e[j] * e[j]
        else:  # it ends: the term is the constant above
            j -= K
            s2 -= w[j] * w[j]
            s1 -= w[j] * e[j]
            s0 -= e[j] * e[j]
            above += chi[j]
        start = end
    return best_s, best_f


@njit(cache=True)
def _contrib(v, r, one_sided, W, s):
    K = v.shape[0]
    out = np.zeros(K)
    for i in range(r.shape[0]):
        A, B = _interval(v, r[i], one_sided, K)
        for k in range(K):
            out[k] += W[k, i] * min(max(s[i], A[k]), B[k])
    return out


@njit(cache=True)
def _coordinate_descent(v, r, one_sided, W, rest, y, s, sweeps):
    """Exact minimization over one operator state at a time, ``sweeps`` times at most."""
    K = v.shape[0]
    m = r.shape[0]
    contrib = np.zeros(K)
    for i in range(m):
        A, B = _interval(v, r[i], one_sided, K)
        for k in range(K):
            contrib[k] += W[k, i] * min(max(s[i], A[k]), B[k])
    for _ in range(sweeps):
        moved = 0.0
        for i in range(m):
            A, B = _interval(v, r[i], one_sided, K)
            if A[0] == B[0]:
                continue
            w = W[:, i].copy()
            own = np.empty(K)
            for k in range(K):
                own[k] = w[k] * min(max(s[i], A[k]), B[k])
            e = y - rest - (contrib - own)
            x, _ = _line_min(w, e, A, B, A[0], B[0])
            moved = max(moved, abs(x - s[i]) / (1.0 + abs(s[i])))
            for k in range(K):
                contrib[k] += w[k] * min(max(x, A[k]), B[k]) - own[k]
            s[i] = x
        if moved < 1e-15:
            break
    return s


def forgotten(u, thresholds, *, one_sided: bool) -> np.ndarray:
    """Per operator, the first sample whose output no longer depends on the initial state.

    ``len(u)`` for an operator the input never wipes out (O(m) memory, any record length).
    """
    return _forget(np.ascontiguousarray(u, dtype=float),
                   np.ascontiguousarray(thresholds, dtype=float), bool(one_sided))


def _family(model: HysteresisModel, u: np.ndarray, dt: float | None):
    """Operator input, one-sidedness and the per-sample weights ``w_i(k)`` of a model."""
    m = model.n_operators
    if isinstance(model, PIModel):
        return u - model.input_bias, False, np.broadcast_to(model.weights, (u.size, m))
    if isinstance(model, MPIM):
        return u, True, np.broadcast_to(model.weights, (u.size, m))
    if isinstance(model, RDPIModel):
        from hystctl.identify.regressors import rate_sequence

        d = rate_sequence(u, dt, model.rate_tau)
        return u, False, d[:, None] * model.slopes[None, :] + model.weights[None, :]
    raise InputError(
        f"initial state: 'estimate' supports pi, mpim and rdpi models, not {model.kind!r}; "
        "use 'zero' or 'input' with a warm-up instead"
    )


def operator_state(model: HysteresisModel, ops: np.ndarray) -> np.ndarray:
    """The model's full state (as ``predict`` takes it) from the operator states ``ops``."""
    ops = np.asarray(ops, dtype=float)
    if isinstance(model, RDPIModel):  # the rate estimator has no previous sample yet
        return np.concatenate([ops, [np.nan, 0.0]])
    return ops.copy()


def estimate_state(model: HysteresisModel, u, y, *, dt: float | None = None,
                   samples: int | None = None) -> np.ndarray:
    """Initial operator states that best explain ``y`` (module docstring).

    Parameters
    ----------
    model : PIModel, MPIM or RDPIModel
    u : array_like, shape (n,)
        Input samples in the model's input units.
    y : array_like, shape (n,)
        Measured output in the model's output units.
    dt : float, optional
        Sample time in s (rate-dependent models).
    samples : int, optional
        Use only the first ``samples`` samples (e.g. the warm-up); default: up to the sample
        at which every operator has forgotten its state, at most :data:`MAX_SAMPLES`.

    Returns
    -------
    state : ndarray
        The model's state before the first sample, for ``model.predict(u, state=...)``.
    """
    from scipy.optimize import least_squares

    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    n = min(u.size, MAX_SAMPLES if samples is None else min(int(samples), MAX_SAMPLES))
    if n < 1:
        raise InputError("initial state: 'estimate' needs at least one sample")
    v, one_sided, W = _family(model, u[:n], dt)
    r = model.thresholds
    A, B = _intervals(np.ascontiguousarray(v), r, one_sided)
    if samples is None:  # beyond the sample where all have forgotten, s changes nothing
        done = np.all(A == B, axis=1)
        if done.any():
            n = int(np.argmax(done)) + 1
            A, B, W, v = A[:n], B[:n], W[:n], v[:n]
    lo, hi = A[0], B[0]
    free = np.flatnonzero(hi > lo)
    fixed = lo.copy()  # r = 0: the operator equals its input; its state is irrelevant
    if free.size == 0:
        return operator_state(model, fixed)
    uu, yy = u[:n], y[:n]

    def full(x):
        s = fixed.copy()
        s[free] = x
        return s

    def residual(x):
        return model.predict(uu, dt=dt, state=operator_state(model, full(x)))[0] - yy

    def jac(x):
        s = full(x)[free]
        inside = (A[:, free] < s) & (s < B[:, free])
        return W[:, free] * inside

    vv = np.ascontiguousarray(v)
    s_in = np.clip(v[0], lo, hi)
    rest = residual(s_in[free]) + yy - _contrib(vv, r, one_sided, W, s_in)

    def polish(x0):
        # trust-region reflective from a good point: tight tolerances, since on noise-free
        # data the exact state is a zero-residual point that scipy's defaults stop short of
        return least_squares(residual, x0, jac=jac, bounds=(lo[free], hi[free]), method="trf",
                             x_scale="jac", ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=200)

    best = None
    # starts: relaxed at the input, the zero state, and the two memories a monotone approach
    # to u[0] leaves (every operator last pushed up: the lower end of the box; pushed down:
    # the upper end); exact coordinate descent from each (the cost is piecewise quadratic
    # in each state, so its minimum along one state is found exactly), then a joint polish
    for start in (s_in, np.clip(0.0, lo, hi), lo, hi):
        x = _coordinate_descent(vv, r, one_sided, W, rest, yy, start.copy(), COORD_SWEEPS)
        res = polish(np.clip(x[free], lo[free], hi[free]))
        if best is None or res.cost < best.cost:
            best = res
    return operator_state(model, full(best.x))


def initial_state(model: HysteresisModel, u, convention="zero", *, y=None,
                  dt: float | None = None, samples: int | None = None) -> np.ndarray:
    """The model's state before ``u[0]`` for a convention or an explicit state.

    Parameters
    ----------
    model : HysteresisModel
    u : array_like, shape (n,)
        Input samples (model input units).
    convention : {"zero", "input", "estimate"} or ndarray
        Module docstring; an array is the model's state itself (checked).
    y : array_like, shape (n,), optional
        Measured output, required by ``"estimate"``.
    dt : float, optional
        Sample time in s (rate-dependent models).
    samples : int, optional
        ``"estimate"``: the samples to use (e.g. the warm-up).

    Returns
    -------
    state : ndarray
    """
    u = np.asarray(u, dtype=float)
    if isinstance(convention, str):
        if convention not in CONVENTIONS:
            raise InputError(f"initial state: unknown choice {convention!r}; valid: "
                             f"{', '.join(CONVENTIONS)}")
        if convention == "estimate":
            if y is None:
                raise InputError("initial state: 'estimate' needs the measured output "
                                 "(--output)")
            return estimate_state(model, u, y, dt=dt, samples=samples)
        return model.initial_state(float(u[0]), convention)
    s = np.array(convention, dtype=float).ravel()
    expected = model.initial_state(float(u[0]), "zero").shape
    if s.shape != expected:
        raise InputError(f"initial state: expected {expected[0]} values, got {s.size}")
    return s
