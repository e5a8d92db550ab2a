"""The DEA paper's identification procedure, for comparison: all parameters free.

DEA paper, Sec. III-A: every parameter (thresholds included) is fitted at once by bounded
nonlinear least squares (MATLAB ``lsqnonlin``) on objective eq. (5), ``min sum (V - V_MPIM)^2``,
from random initial values (``rand``: uniform on [0, 1)), with bounds [-3, 3] and at most
1000 iterations. Here: :func:`scipy.optimize.least_squares` (trust-region reflective, the
algorithm behind ``lsqnonlin``'s default), ``max_nfev = max_iter`` (one function evaluation
per iteration plus the finite-difference Jacobian), the best of ``n_starts`` starts drawn from
``numpy.random.default_rng(seed)``.

The bounds act on parameters in *scaled* units ``u / max|u|`` and ``y / max|y|`` (the paper's
normalized units when the data are normalized already), so they mean the same for volts and
micrometres. Thresholds are bounded to [0, 3] (a play operator needs ``r >= 0``); in the
returned model they are sorted, equal thresholds merged (their operators coincide, so the sum
of their weights gives the same model) and, for MPIM, the weight of a zero threshold merged
into ``g2`` (the project's convention).

This is slow and often stops short of the optimum; :mod:`hystctl.identify.varpro` is the
recommended way to free the thresholds.
"""

from __future__ import annotations

import numpy as np

from hystctl.models import MPIM, HysteresisModel, PIModel, RDPIModel
from hystctl.models.rdpi import _rdpi_kernel
from hystctl.operators import _play_weighted

__all__ = ["multistart", "BOUND"]

#: the paper's parameter bound (scaled units)
BOUND = 3.0


def _n_linear(kind: str, m: int) -> int:
    return {"pi": m + 1, "mpim": m + 3, "rdpi": 2 * m + 1}[kind]


def _predict(kind: str, theta: np.ndarray, u: np.ndarray, m: int, dt, alpha) -> np.ndarray:
    """Model output for packed parameters (any threshold order; the sum does not care)."""
    r = np.ascontiguousarray(theta[-m:])
    if kind == "pi":
        z, _ = _play_weighted(u, r, np.ascontiguousarray(theta[:m]), np.zeros(m), False)
        return z + theta[m]
    if kind == "mpim":
        g1, g2, g3 = theta[:3]
        z, _ = _play_weighted(u, r, np.ascontiguousarray(theta[3:3 + m]), np.zeros(m), True)
        return g1 * u**3 + g2 * u + g3 + z
    s = np.concatenate([np.zeros(m), [np.nan, 0.0]])
    z, _ = _rdpi_kernel(u, r, np.ascontiguousarray(theta[m:2 * m]),
                        np.ascontiguousarray(theta[:m]), theta[2 * m], dt, alpha, s)
    return z


def _to_model(kind: str, theta: np.ndarray, m: int, su: float, sy: float, rate_tau: float,
              common: dict) -> HysteresisModel:
    """Unscale, sort and merge equal thresholds; the model in the data's units."""
    r = theta[-m:] * su
    order = np.argsort(r, kind="stable")
    r = r[order]
    keep = np.concatenate([[True], np.diff(r) > 0])
    group = np.cumsum(keep) - 1
    rr = r[keep]

    def merge(w):
        out = np.zeros(rr.size)
        np.add.at(out, group, w[order])
        return out

    if kind == "pi":
        return PIModel(thresholds=rr, weights=merge(theta[:m] * sy / su),
                       bias=float(theta[m] * sy), **common)
    if kind == "mpim":
        g1, g2, g3 = theta[0] * sy / su**3, theta[1] * sy / su, theta[2] * sy
        a = merge(theta[3:3 + m] * sy / su)
        if rr[0] == 0.0:
            g2, a[0] = g2 + a[0], 0.0
        return MPIM(thresholds=rr, weights=a, poly=np.array([g1, g2, g3]), **common)
    return RDPIModel(thresholds=rr, weights=merge(theta[:m] * sy / su),
                     slopes=merge(theta[m:2 * m] * sy / su**2), bias=float(theta[2 * m] * sy),
                     rate_tau=rate_tau, **common)


def multistart(kind: str, u: np.ndarray, y: np.ndarray, m: int, *, dt, rate_tau: float,
               rng: np.random.Generator, n_starts: int, max_iter: int, common: dict
               ) -> tuple[HysteresisModel, dict]:
    """Fit all parameters from ``n_starts`` random starts; the best model and solver info."""
    from scipy.optimize import least_squares

    su = float(np.max(np.abs(u)))
    sy = float(np.max(np.abs(y)))
    un = np.ascontiguousarray(u / su)
    yn = y / sy
    alpha = 1.0 if kind != "rdpi" else float(dt) / (rate_tau + float(dt))
    p = _n_linear(kind, m) + m
    lower = np.full(p, -BOUND)
    lower[-m:] = 0.0
    upper = np.full(p, BOUND)

    def residual(theta):
        return _predict(kind, theta, un, m, dt, alpha) - yn

    best, nfev = None, 0
    for _ in range(n_starts):
        theta0 = rng.random(p)  # MATLAB rand: uniform on [0, 1)
        res = least_squares(residual, theta0, bounds=(lower, upper), method="trf",
                            max_nfev=max_iter)
        nfev += res.nfev
        if best is None or res.cost < best.cost:
            best = res
    model = _to_model(kind, best.x, m, su, sy, rate_tau, common)
    return model, {"cost": float(best.cost) * sy * sy, "nfev": nfev, "starts": n_starts,
                   "status": best.message}
