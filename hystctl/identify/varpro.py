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
linear term; a start with ``r_0 > 0``, or ``free_first``, frees it). A tiny positive ``r_0`` is
not a small change from ``r_0 = 0``: the span of ``{u, p_{r_0}}`` then contains ``dp/dr``, one
direction more than the merged column at exactly 0, so the two model classes are kept apart;
``free_first`` is the class of the DEA paper's procedure (every threshold a parameter). Each
increment is also bounded above by the largest useful threshold (the input's range for
one-sided plays, half of it for symmetric plays).

Start and check (:class:`_Dictionary`): every candidate operator of a threshold grid is
built once, and the fixed-threshold cost of any subset follows from one Gram matrix (a
``p x p`` solve, no pass over the samples). A swap descent on the grid improves the given
(or uniform) thresholds, one local search runs from the result, and the same descent from
the search's optimum checks whether moving one threshold to another basin would pay; only
then a second local search runs. ``n_starts > 1`` adds random grid subsets, each improved
by the same descent, as further starts.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.identify.constraints import linear_fit
from hystctl.identify.linear import FAST_COND, solve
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
    """Variable-projection residual and Jacobian at one set of thresholds (unconstrained).

    One eigendecomposition of the column-scaled Gram matrix ``As^T As = V diag(S^2) V^T``
    serves both: the linear solution (normal equations with two steps of iterative
    refinement on the true residual, as :func:`hystctl.identify.linear.solve`, when the
    scaled condition number is <= ``FAST_COND``; otherwise that function's SVD path) and the
    orthonormal basis ``W = As V / S`` of ``range(A)`` used by the Jacobian.
    """

    def __init__(self, d: Design, b: np.ndarray):
        A = d.A
        G = A.T @ A
        s = np.sqrt(np.diag(G)).copy()
        s[s == 0.0] = 1.0
        lam, V = np.linalg.eigh(G / np.outer(s, s))
        keep = lam > lam[-1] * 1e-24 if lam[-1] > 0 else np.zeros(lam.size, bool)
        self.S = np.sqrt(lam[keep])
        self.V = V[:, keep]
        Vs = self.V / s[:, None]  # A @ Vs = W diag(S)
        self.W = (A @ Vs) / self.S
        cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
        if cond <= FAST_COND:
            S2 = self.S**2

            def gram_solve(rhs):  # (A^T A)^{-1} rhs
                return Vs @ ((Vs.T @ rhs) / S2)

            x = gram_solve(A.T @ b)
            for _ in range(2):  # refinement: error shrinks by ~cond^2 * 1e-16 per step
                x = x + gram_solve(A.T @ (b - A @ x))
        else:  # accurate SVD path for an ill-conditioned regressor
            x, _ = solve(A, b, check_rank=False)
        self.x = x
        self.rho = A @ x - b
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


#: candidate thresholds per operator of the screening grid (uniform on (0, r_max))
GRID_PER_OPERATOR = 8
#: a free first threshold also gets candidates r_max * 10**(-k/2), k = 2 .. 2*GRID_DECADES:
#: near 0 the operator differs from its input only by ~r on rising samples, so its useful
#: values span decades, not a uniform grid's steps
GRID_DECADES = 5
#: swap sweeps of the screening (each: every free threshold against every candidate)
MAX_SWEEPS = 8
#: relative cost improvement the final check must find to start one more local search
#: (above the ~cond^2 * 1e-16 error of the screening's normal equations)
CHECK_MARGIN = 1e-8
#: local-search tolerances (least_squares): the fit error is piecewise smooth in the
#: thresholds (kinks where a sample changes branch), so tighter ones only add iterations;
#: ftol and xtol are scipy's defaults, which the multistart comparison uses as well
FTOL, XTOL, GTOL = 1e-8, 1e-8, 1e-10


class _Dictionary:
    """Linear-fit cost of any subset of candidate thresholds from one Gram matrix.

    All candidate operators are built once (one regressor ``D`` with every candidate
    threshold); for a subset ``S`` of thresholds, the least-squares cost with the columns
    ``C(S)`` (the non-operator columns plus the operators of ``S``) is
    ``||b||^2 - c_S^T G_SS^{-1} c_S`` with ``G = Ds^T Ds``, ``c = Ds^T b`` of the
    column-scaled ``Ds``: a ``p x p`` solve per subset instead of a pass over the samples.
    Normal equations: the cost is accurate to about ``cond^2 * 1e-16 * ||b||^2`` (cancellation
    in the difference): enough to rank starts; the local search then uses the accurate
    projection.
    """

    def __init__(self, kind, u, b, candidates, *, fixed_zero, dt, rate_tau):
        d = design(kind, u, candidates, dt=dt, rate_tau=rate_tau, check=False)
        A = d.A
        s = np.sqrt(np.einsum("ij,ij->j", A, A))
        s[s == 0.0] = 1.0
        As = A / s
        self.G = As.T @ As
        self.G[np.diag_indices_from(self.G)] += 1e-13  # keeps coincident columns solvable
        self.c = As.T @ b
        self.bb = float(b @ b)
        cols = _op_columns(d)
        # a fixed zero first threshold (candidate 0) is in every subset: its operator columns
        # (none for MPIM, merged) count as non-operator columns; every other candidate has
        # the same number of columns (1, or 2 for rdpi)
        w = max(len(c) for c in cols)
        self.fixed = [0] if fixed_zero else []
        ops = np.array([[0] * w if k in self.fixed else c for k, c in enumerate(cols)],
                       dtype=np.intp)
        used = {c for k, cs in enumerate(cols) if k not in self.fixed for c in cs}
        self.base = np.array([c for c in range(A.shape[1]) if c not in used], dtype=np.intp)
        self.ops = ops
        self.r = candidates
        self.As = As
        self.setup = (kind, u, b, dt, rate_tau)

    def extend(self, r_new: np.ndarray) -> _Dictionary:
        """A copy with the candidates ``r_new`` (positive, not present) appended: only
        their own Gram rows are computed."""
        kind, u, b, dt, rate_tau = self.setup
        d = design(kind, u, r_new, dt=dt, rate_tau=rate_tau, check=False)
        cols = _op_columns(d)
        N = d.A[:, [c for cs in cols for c in cs]]
        s = np.sqrt(np.einsum("ij,ij->j", N, N))
        s[s == 0.0] = 1.0
        N = N / s
        p = self.G.shape[0]
        cross = self.As.T @ N
        out = object.__new__(_Dictionary)
        out.G = np.block([[self.G, cross], [cross.T, N.T @ N]])
        out.G[np.arange(p, out.G.shape[0]), np.arange(p, out.G.shape[0])] += 1e-13
        out.c = np.concatenate([self.c, N.T @ b])
        out.bb, out.fixed, out.base, out.setup = self.bb, self.fixed, self.base, self.setup
        out.ops = np.concatenate([self.ops, p + np.arange(N.shape[1]).reshape(r_new.size, -1)])
        out.r = np.concatenate([self.r, r_new])
        out.As = np.hstack([self.As, N])
        return out

    def costs(self, subsets: np.ndarray) -> np.ndarray:
        """Sum of squared residuals for each row of ``subsets`` (free candidate indices)."""
        B = subsets.shape[0]
        idx = np.concatenate([np.broadcast_to(self.base, (B, self.base.size)),
                              self.ops[subsets].reshape(B, -1)], axis=1)
        Gs = self.G[idx[:, :, None], idx[:, None, :]]
        cs = self.c[idx]
        z = np.linalg.solve(Gs, cs[:, :, None])[:, :, 0]
        return self.bb - np.einsum("ij,ij->i", cs, z)

    def descend(self, subset: list[int]) -> tuple[list[int], float]:
        """Swap descent over the free candidate indices ``subset``: move each to its best
        candidate (others fixed) until a whole sweep improves nothing."""
        subset = list(subset)
        cost = float(self.costs(np.array([subset]))[0])
        pool = np.ones(self.r.size, bool)
        pool[self.fixed] = False
        for _ in range(MAX_SWEEPS):
            improved = False
            for j in range(len(subset)):
                free = pool.copy()
                free[subset] = False
                cand = np.flatnonzero(free)
                if not cand.size:
                    continue
                trial = np.repeat(np.array([subset]), cand.size, axis=0)
                trial[:, j] = cand
                c = self.costs(trial)
                i = int(np.argmin(c))
                if c[i] < cost * (1.0 - 1e-12):
                    subset[j], cost, improved = int(cand[i]), float(c[i]), True
            if not improved:
                break
        return subset, cost


def _screen(kind, u, y, r0, *, fixed_zero, free_first, r_max, d_min, dt, rate_tau, rng,
            n_starts, dic=None):
    """Starting thresholds: ``r0`` and ``n_starts - 1`` random sets, each improved by swaps.

    The candidates are a uniform grid of ``GRID_PER_OPERATOR * m`` thresholds on
    ``(0, r_max)`` plus the thresholds of ``r0`` (so the descent can only improve on them),
    plus decades towards 0 for a free first threshold; a given ``dic`` is extended by the
    thresholds of ``r0`` instead. Returns the starts (best first), their screening costs
    and the dictionary.
    """
    m = r0.size
    head = [0] if fixed_zero else []
    if dic is None:
        K = GRID_PER_OPERATOR * m
        grid = np.arange(1, K) * (r_max / K)
        if free_first:
            grid = np.concatenate([grid,
                                   r_max * 10.0 ** (-np.arange(2, 2 * GRID_DECADES + 1) / 2)])
        cand = np.unique(np.concatenate([[0.0] if fixed_zero else [], grid, r0]))
        cand = cand[cand >= (0.0 if fixed_zero else d_min)]
        dic = _Dictionary(kind, u, y, cand, fixed_zero=fixed_zero, dt=dt, rate_tau=rate_tau)
    else:
        new = np.unique(r0[len(head):][~np.isin(r0[len(head):], dic.r)])
        if new.size:
            dic = dic.extend(new)
    where = {float(x): k for k, x in enumerate(dic.r)}
    inits = [[where[float(x)] for x in r0[len(head):]]]
    pool = np.arange(len(head), dic.r.size)
    for _ in range(n_starts - 1):
        inits.append([int(k) for k in rng.choice(pool, size=m - len(head), replace=False)])
    found = {}
    for init in inits:
        subset, cost = dic.descend(init)
        found.setdefault(tuple(sorted(subset)), cost)
    order = sorted(found, key=found.get)
    starts = [np.sort(dic.r[head + list(k)]) for k in order]
    return starts, [found[k] for k in order], dic


def varpro(kind: str, u: np.ndarray, y: np.ndarray, r0: np.ndarray, *, dt, rate_tau: float,
           constraint: str, eps: float, rng: np.random.Generator, n_starts: int,
           max_iter: int, r_max: float, free_first: bool = False) -> tuple[np.ndarray, dict]:
    """Optimize thresholds: swap-descent screening on a grid, then local searches.

    Parameters
    ----------
    kind, u, y, dt, rate_tau, constraint, eps
        As :func:`hystctl.identify.fit` (``eps``: invertibility margin).
    r0 : ndarray, shape (m,)
        Starting thresholds (input units, ascending). ``r0[0] == 0`` keeps the first
        threshold fixed at 0 unless ``free_first``.
    rng : numpy.random.Generator
        Draws the ``n_starts - 1`` extra random starts.
    n_starts : int
        Local searches: from ``r0`` improved by the screening (:class:`_Dictionary`), and
        from ``n_starts - 1`` random candidate sets improved the same way (distinct ones).
    max_iter : int
        Function evaluations per local search.
    r_max : float
        Largest useful threshold (input units).
    free_first : bool
        Free the first threshold as well (bounded below by ``1e-6 r_max``): the model class
        of the DEA paper's procedure, in which every threshold is a parameter.

    Returns
    -------
    r : ndarray, shape (m,)
        Best thresholds found.
    info : dict
        ``cost`` (half the sum of squared residuals), ``nfev`` (all starts), ``starts``.
    """
    from scipy.optimize import least_squares

    lo, hi = float(u.min()), float(u.max())
    d_min = 1e-6 * r_max
    fixed_zero = bool(r0[0] == 0.0) and not free_first
    r0 = r0 if fixed_zero else np.maximum(r0, d_min)
    m_free = r0.size - int(fixed_zero)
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
        return np.clip(np.diff(np.concatenate([[0.0], r_free])), bounds[0], bounds[1])

    if m_free == 0:
        e = residual(np.zeros(0))
        return r0.copy(), {"cost": 0.5 * float(e @ e), "nfev": 1, "starts": 1}
    starts, _, dic = _screen(kind, u, y, r0, fixed_zero=fixed_zero, free_first=free_first,
                             r_max=r_max, d_min=d_min, dt=dt, rate_tau=rate_tau, rng=rng,
                             n_starts=n_starts)
    def local(r_start):
        return least_squares(residual, to_delta(r_start[int(fixed_zero):]), jac=jac,
                             bounds=bounds, method="trf", x_scale="jac",
                             ftol=FTOL, xtol=XTOL, gtol=GTOL, max_nfev=max_iter)

    best, nfev = None, 0
    for r_start in starts:
        res = local(r_start)
        nfev += res.nfev
        if best is None or res.cost < best.cost:
            best = res
    # cheap check (one screening from the result): would moving one threshold to another
    # basin (a grid candidate) lower the cost? If so, one more local search from there.
    r_best = _thresholds(best.x, fixed_zero)
    (r_jump,), (jump_cost,), _ = _screen(kind, u, y, r_best, fixed_zero=fixed_zero,
                                         free_first=free_first, r_max=r_max, d_min=d_min,
                                         dt=dt, rate_tau=rate_tau, rng=rng, n_starts=1,
                                         dic=dic)
    check = "passed"
    if not np.array_equal(r_jump, r_best) and jump_cost < 2.0 * best.cost * (1.0 - CHECK_MARGIN):
        res = local(r_jump)
        nfev += res.nfev
        check = "moved a threshold"
        if res.cost < best.cost:
            best = res
    return _thresholds(best.x, fixed_zero), {"cost": float(best.cost), "nfev": nfev,
                                              "starts": len(starts), "check": check}
