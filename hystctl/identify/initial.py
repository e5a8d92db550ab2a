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
``scipy.optimize.least_squares`` (trust-region reflective) within the consistent box ``A_0 <=
s <= B_0`` with the exact Jacobian ``w_i(k) * [A_k < s_i < B_k]``, from the ``"input"`` and
the ``"zero"`` states (the better result is kept).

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

__all__ = ["CONVENTIONS", "MAX_SAMPLES", "initial_state", "estimate_state", "operator_state"]

CONVENTIONS = ("zero", "input", "estimate")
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

    best = None
    for start in (np.clip(v[0], lo, hi), np.clip(0.0, lo, hi)):
        x0 = np.clip(start[free], lo[free], hi[free])
        res = least_squares(residual, x0, jac=jac, bounds=(lo[free], hi[free]), method="trf",
                            x_scale="jac", max_nfev=200)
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
