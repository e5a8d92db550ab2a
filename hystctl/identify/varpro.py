"""Free thresholds by variable projection: thresholds outer, weights by the linear solve.

For fixed thresholds ``r`` every model here is linear in its other parameters, so the fit
error is a function of ``r`` alone once the linear part is solved exactly (Golub and Pereyra's
variable projection)::

    rho(r) = b - A(r) x*(r),    x*(r) = argmin_x ||A(r) x - b||

``rho`` is minimized with :func:`scipy.optimize.least_squares` (trust-region reflective).
Without constraints the Jacobian is analytic (Golub and Pereyra's formula,
``J_i = P_perp dA/dr_i x* - (A^+)^T (dA/dr_i)^T rho``): a play's output moves with its
threshold with slope -1 while the operator is pushed up by the input, +1 (symmetric play) while
pushed down, 0 while it follows the input down (one-sided play) and keeps its last slope
while held (:func:`_threshold_slopes`, read off the operator outputs themselves). With
``"nonneg"``/``"invertible"`` the inner solve is the constrained one and the Jacobian is by
finite differences. The thresholds are parametrized by positive increments
``r = r_0 + cumsum(delta)``, ``delta_i >= delta_min``, so that they stay non-negative and
strictly increasing for every trial point; a zero first threshold stays fixed at 0 (it is the
linear term; a start with ``r_0 > 0`` frees it). A tiny positive ``r_0`` is not a small
change from ``r_0 = 0``: the span of ``{u, p_{r_0}}`` then contains ``dp/dr``, one direction
more than the merged column at exactly 0, so the two model classes are kept apart. The local
searches start from the given thresholds and from the best of a cheap screening of random
threshold sets. Each increment
is also bounded above by the largest useful threshold (the
input's range for one-sided plays, half of it for symmetric plays).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.identify.constraints import linear_fit
from hystctl.identify.linear import solve
from hystctl.identify.regressors import Design, design

__all__ = ["varpro"]


@njit(cache=True)
def _threshold_slopes(u, P, r, one_sided):
    """``dP[k, j] / dr_j`` for operator outputs ``P`` (zero initial state).

    Each output sample is exactly one of the candidates of piezo eq. (4) / DEA eq. (3):
    ``u - r`` (pushed up: slope -1), ``u + r`` (symmetric, pushed down: +1), ``u`` (one-sided,
    following the input down: 0), or the held previous value (its slope). The comparisons are
    exact because the kernel stored exactly those floating-point values.
    """
    n, m = P.shape
    D = np.empty((n, m))
    for j in range(m):
        prev = 0.0
        rj = r[j]
        for k in range(n):
            p = P[k, j]
            uk = u[k]
            if p == uk - rj:
                prev = -1.0
            elif one_sided and p == uk:
                prev = 0.0
            elif not one_sided and p == uk + rj:
                prev = 1.0
            D[k, j] = prev
    return D


def _op_columns(d: Design) -> list[list[int]]:
    """For every threshold, the regressor columns that contain its operator."""
    m = d.thresholds.size
    if d.kind == "mpim":
        first = 1 if d.merged else 0
        return [[] if i < first else [3 + i - first] for i in range(m)]
    if d.kind == "pi":
        return [[i] for i in range(m)]
    return [[i, m + i] for i in range(m)]


class _Projection:
    """Variable-projection residual and Jacobian at one set of thresholds (unconstrained)."""

    def __init__(self, d: Design, b: np.ndarray):
        A = d.A
        # accurate linear solution (refined semi-normal equations or SVD) for the residual
        self.x, _ = solve(A, b, check_rank=False)
        self.rho = A @ self.x - b
        # orthonormal basis of range(A) from the scaled Gram matrix's eigenvectors, for the
        # Jacobian only (a search direction: its ~cond^2 * 1e-16 error does not matter)
        G = A.T @ A
        s = np.sqrt(np.diag(G)).copy()
        s[s == 0.0] = 1.0
        lam, V = np.linalg.eigh(G / np.outer(s, s))
        keep = lam > lam[-1] * 1e-24 if lam[-1] > 0 else np.zeros(lam.size, bool)
        self.S = np.sqrt(lam[keep])
        self.V = V[:, keep]
        self.W = (A @ (self.V / s[:, None])) / self.S
        self.s = s
        self.d = d

    def jacobian(self, u: np.ndarray, free: np.ndarray) -> np.ndarray:
        d = self.d
        one_sided = d.kind == "mpim"
        m = d.thresholds.size
        if d.kind == "mpim":
            P = np.zeros((u.size, m))
            first = 1 if d.merged else 0
            P[:, first:] = d.A[:, 3:]
        else:
            P = np.ascontiguousarray(d.A[:, :m])
        D = _threshold_slopes(u, P, d.thresholds, one_sided)[:, free]
        cols = np.array([_op_columns(d)[i] for i in free])  # (f, 1) or (f, 2) for rdpi
        x = self.x
        dA = [D] if d.kind != "rdpi" else [D, D * d.rate[:, None]]
        # dA/dr_i x*  (n, f), and (dA/dr_i)^T rho scattered into parameter space (p, f)
        Vm = np.zeros_like(D)
        G = np.zeros((self.s.size, free.size))
        for c, col in enumerate(dA):
            Vm += col * x[cols[:, c]]
            G[cols[:, c], np.arange(free.size)] = col.T @ self.rho
        t1 = Vm - self.W @ (self.W.T @ Vm)
        t2 = self.W @ ((self.V.T @ (G / self.s[:, None])) / self.S[:, None])
        return t1 - t2


def _thresholds(delta: np.ndarray, fixed_zero: bool) -> np.ndarray:
    r = np.cumsum(delta)
    return np.concatenate([[0.0], r]) if fixed_zero else r


#: random threshold sets screened per operator before the local searches
SCREEN_PER_OPERATOR = 8
#: local-search tolerances (least_squares): the fit error is piecewise smooth in the
#: thresholds (kinks where a sample changes branch), so tighter ones only add iterations
FTOL, XTOL, GTOL = 1e-12, 1e-10, 1e-12


def varpro(kind: str, u: np.ndarray, y: np.ndarray, r0: np.ndarray, *, dt, rate_tau: float,
           constraint: str, eps: float, rng: np.random.Generator, n_starts: int,
           max_iter: int, r_max: float) -> tuple[np.ndarray, dict]:
    """Optimize thresholds; the best of ``n_starts`` local searches from screened starts.

    The starts are ``r0`` and the ``n_starts - 1`` best (by fixed-threshold residual) of
    ``SCREEN_PER_OPERATOR * m`` random sorted threshold sets drawn from ``rng``.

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

    free = np.arange(int(fixed_zero), r0.size)
    C = np.tril(np.ones((m_free, m_free)))  # d r_free / d delta
    cache: dict[bytes, _Projection] = {}

    def projection(delta) -> _Projection:
        key = delta.tobytes()
        if key not in cache:
            cache.clear()
            d = design(kind, u, _thresholds(delta, fixed_zero), dt=dt, rate_tau=rate_tau,
                       check=False)
            cache[key] = _Projection(d, y)
        return cache[key]

    def residual(delta):
        if constraint == "none":
            return projection(delta).rho
        d = design(kind, u, _thresholds(delta, fixed_zero), dt=dt, rate_tau=rate_tau,
                   check=False)
        x, _ = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi, check_rank=False)
        return d.A @ x - y

    def jacobian(delta):
        return projection(delta).jacobian(u, free) @ C

    jac = jacobian if constraint == "none" else "2-point"

    def to_delta(r_free):
        return np.diff(np.concatenate([[0.0], r_free]))

    # the given thresholds are always one start; further starts are the best of
    # SCREEN_PER_OPERATOR * m random sorted sets, ranked by their fixed-threshold residual
    # (one linear solve each: cheap next to a local search, and it avoids most poor basins)
    first = to_delta(r0[int(fixed_zero):])
    starts = [first]
    if m_free and n_starts > 1:
        candidates = [to_delta(np.sort(rng.uniform(0.0, r_max, m_free)))
                      for _ in range(SCREEN_PER_OPERATOR * r0.size)]
        costs = []
        for c in candidates:
            d = design(kind, u, _thresholds(np.clip(c, bounds[0], bounds[1]), fixed_zero),
                       dt=dt, rate_tau=rate_tau, check=False)
            x, _ = linear_fit(d, y, constraint, eps=eps, lo=lo, hi=hi, check_rank=False)
            e = d.A @ x - y  # the cost only: no projection basis needed for ranking
            costs.append(float(e @ e))
        order = np.argsort(costs, kind="stable")
        starts += [candidates[i] for i in order[: n_starts - 1]]
    best, nfev = None, 0
    for delta0 in starts:
        delta0 = np.clip(delta0, bounds[0], bounds[1])
        if m_free == 0:
            return r0.copy(), {"cost": 0.5 * float(residual(delta0) @ residual(delta0)),
                               "nfev": 1, "starts": 1}
        res = least_squares(residual, delta0, jac=jac, bounds=bounds, method="trf",
                            x_scale="jac",
                            ftol=FTOL, xtol=XTOL, gtol=GTOL, max_nfev=max_iter)
        nfev += res.nfev
        if best is None or res.cost < best.cost:
            best = res
    return _thresholds(best.x, fixed_zero), {"cost": float(best.cost), "nfev": nfev,
                                              "starts": len(starts)}
