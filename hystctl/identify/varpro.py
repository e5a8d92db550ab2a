"""Free thresholds by variable projection: thresholds outer, weights by the linear solve.

For fixed thresholds ``r`` every model here is linear in its other parameters, so the fit
error is a function of ``r`` alone once the linear part is solved exactly (Golub and Pereyra's
variable projection)::

    rho(r) = b - A(r) x*(r),    x*(r) = argmin_x ||A(r) x - b||

``rho`` is minimized with :func:`scipy.optimize.least_squares` (trust-region reflective,
finite-difference Jacobian). The thresholds are parametrized by positive increments
``r = r_0 + cumsum(delta)``, ``delta_i >= delta_min``, so that they stay non-negative and
strictly increasing for every trial point; a zero first threshold stays fixed at 0 (it is the
linear term). Each increment is also bounded above by the largest useful threshold (the
input's range for one-sided plays, half of it for symmetric plays).
"""

from __future__ import annotations

import numpy as np

from hystctl.identify.constraints import linear_fit
from hystctl.identify.regressors import design

__all__ = ["varpro"]


def _thresholds(delta: np.ndarray, fixed_zero: bool) -> np.ndarray:
    r = np.cumsum(delta)
    return np.concatenate([[0.0], r]) if fixed_zero else r


def varpro(kind: str, u: np.ndarray, y: np.ndarray, r0: np.ndarray, *, dt, rate_tau: float,
           constraint: str, eps: float, rng: np.random.Generator, n_starts: int,
           max_iter: int, r_max: float) -> tuple[np.ndarray, dict]:
    """Optimize thresholds from ``r0`` (and ``n_starts - 1`` random starts); best thresholds.

    Returns
    -------
    r : ndarray, shape (m,)
        Best thresholds found.
    info : dict
        ``cost`` (half the sum of squared residuals), ``nfev`` (all starts), ``starts``.
    """
    from scipy.optimize import least_squares

    lo, hi = float(u.min()), float(u.max())
    fixed_zero = bool(r0[0] == 0.0)
    m_free = r0.size - int(fixed_zero)
    d_min = 1e-6 * r_max
    bounds = (np.full(m_free, d_min), np.full(m_free, r_max))

    def residual(delta):
        d = design(kind, u, _thresholds(delta, fixed_zero), dt=dt, rate_tau=rate_tau,
                   check=False)
        x, _ = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi, check_rank=False)
        return d.A @ x - y

    starts = [np.diff(np.concatenate([[0.0], r0])) if not fixed_zero else np.diff(r0)]
    for _ in range(n_starts - 1):
        r = np.sort(rng.uniform(0.0, r_max, m_free))
        starts.append(np.diff(np.concatenate([[0.0], r])))
    best, nfev = None, 0
    for delta0 in starts:
        delta0 = np.clip(delta0, bounds[0], bounds[1])
        if m_free == 0:
            return r0.copy(), {"cost": 0.5 * float(residual(delta0) @ residual(delta0)),
                               "nfev": 1, "starts": 1}
        res = least_squares(residual, delta0, bounds=bounds, method="trf", x_scale="jac",
                            ftol=1e-14, xtol=1e-14, gtol=1e-14, max_nfev=max_iter)
        nfev += res.nfev
        if best is None or res.cost < best.cost:
            best = res
    return _thresholds(best.x, fixed_zero), {"cost": float(best.cost), "nfev": nfev,
                                              "starts": len(starts)}
