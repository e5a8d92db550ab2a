"""Linear least squares on a column-scaled regressor: plain, bounded, linearly constrained.

Every solver scales each column to unit 2-norm first (the operator columns of PI/MPIM differ
by orders of magnitude from the constant and cubic columns), solves in the scaled variables
and scales back. The reported condition number is that of the *scaled* regressor: the number
that bounds the relative error of the solution (about ``cond * 1e-16``).

* :func:`solve` -- unconstrained: refined semi-normal equations when well conditioned,
  otherwise SVD (``numpy.linalg.lstsq``, LAPACK ``gelsd``).
* :func:`solve_bounded` -- box bounds, ``scipy.optimize.lsq_linear`` (bounded-variable least
  squares, an exact active-set method).
* :func:`solve_constrained` -- general linear inequalities ``G x >= h``: a small convex QP on
  the triangular factor ``R`` of the scaled regressor (``||A x - b||^2 = ||R z - Q^T b||^2 +
  const``), solved by SLSQP. Used where invertibility is not a box (MPIM, RDPI).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import DataError, RunError

__all__ = ["solve", "solve_bounded", "solve_constrained", "scaled_cond"]

#: a scaled regressor with a condition number above this is treated as rank deficient
COND_LIMIT = 1e12
#: largest condition number for the refined normal-equation fast path of :func:`solve`
FAST_COND = 1e4


def _scale(A: np.ndarray) -> np.ndarray:
    s = np.sqrt(np.einsum("ij,ij->j", A, A))
    s[s == 0.0] = 1.0
    return s


def _rank_error(A_scaled: np.ndarray, names: list[str] | None, cond: float) -> DataError:
    _, _, vt = np.linalg.svd(A_scaled, full_matrices=False)
    v = np.abs(vt[-1])
    involved = np.flatnonzero(v > 0.1 * v.max())
    cols = ", ".join(names[i] if names else str(i) for i in involved)
    return DataError(
        f"regressor: columns {cols} are (nearly) collinear on this input (condition number "
        f"{cond:.3g}); use fewer or more widely spaced thresholds, or an input with larger and "
        f"more varied excursions"
    )


def scaled_cond(A: np.ndarray) -> float:
    """Condition number of ``A`` after scaling its columns to unit norm."""
    sv = np.linalg.svd(A / _scale(A), compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def solve(A: np.ndarray, b: np.ndarray, *, names: list[str] | None = None,
          check_rank: bool = True) -> tuple[np.ndarray, float]:
    """Unconstrained least squares ``min ||A x - b||``.

    Fast path: Cholesky factor of the column-scaled Gram matrix ``As^T As`` with two steps
    of iterative refinement on the true residual ``b - A x`` (Bjorck 1967; Higham,
    *Accuracy and Stability of Numerical Algorithms*, Sec. 20.5). Each refinement step
    shrinks the error by about ``cond^2 * 1e-16``, so the fast path is taken only when
    ``cond <= 1e4`` (contraction <= 1e-8, full accuracy after two steps); otherwise the
    SVD solver (``numpy.linalg.lstsq``) is used. One pass over ``A`` instead of a QR/SVD of
    the tall matrix: about 5x faster at 50,000 x 10.

    Returns
    -------
    x : ndarray, shape (p,)
    cond : float
        Condition number of the column-scaled ``A``.

    Raises
    ------
    DataError
        The scaled regressor is rank deficient (``cond > 1e12``), naming the columns involved.
    """
    G = A.T @ A
    d = np.sqrt(np.diag(G)).copy()
    d[d == 0.0] = 1.0
    Gs = G / np.outer(d, d)
    lam = np.linalg.eigvalsh(Gs)
    cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    if cond <= FAST_COND:
        from scipy.linalg import cho_solve

        factor = (np.linalg.cholesky(Gs), True)

        def gram_solve(rhs):
            return cho_solve(factor, rhs, check_finite=False)

        z = gram_solve((A.T @ b) / d)
        for _ in range(2):
            res = b - A @ (z / d)
            z = z + gram_solve((A.T @ res) / d)
        return z / d, cond
    As = A / d
    z, _, _, sv = np.linalg.lstsq(As, b, rcond=None)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if check_rank and not cond < COND_LIMIT:
        raise _rank_error(As, names, cond)
    return z / d, cond


def solve_bounded(A: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray
                  ) -> np.ndarray:
    """Least squares with bounds ``lower <= x <= upper`` (``±inf`` for a free parameter)."""
    from scipy.optimize import lsq_linear

    s = _scale(A)
    res = lsq_linear(A / s, b, bounds=(lower * s, upper * s), method="bvls", tol=1e-14,
                     lsmr_tol=None)
    if res.status < 0:
        raise RunError(f"bounded least squares failed: {res.message}")
    # bvls returns values on the bound exactly; clip against rounding in the rescaling
    return np.clip(res.x / s, lower, upper)


def solve_constrained(A: np.ndarray, b: np.ndarray, G: np.ndarray, h: np.ndarray, *,
                      n_aux: int = 0) -> np.ndarray:
    """Least squares subject to ``G [x, t] >= h`` (``t``: ``n_aux`` auxiliary variables).

    The objective depends on ``x`` only; auxiliary variables express piecewise-linear
    constraints (e.g. ``t_i <= min(a_i, 0)``) as linear ones. Returns ``x``.
    """
    from scipy.optimize import minimize

    p = A.shape[1]
    s = _scale(A)
    q, R = np.linalg.qr(A / s)
    c = q.T @ b
    # variables z = [s x, t]: constraints in scaled variables
    Gs = G.copy()
    Gs[:, :p] = G[:, :p] / s
    Rz = np.hstack([R, np.zeros((p, n_aux))])

    def f(z):
        e = Rz @ z - c
        return 0.5 * float(e @ e)

    def g(z):
        return Rz.T @ (Rz @ z - c)

    z0 = np.concatenate([np.linalg.lstsq(R, c, rcond=None)[0], np.zeros(n_aux)])
    res = minimize(
        f, z0, jac=g, method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda z: Gs @ z - h, "jac": lambda z: Gs}],
        options={"maxiter": 1000, "ftol": 1e-16},
    )
    if not np.all(np.isfinite(res.x)):
        raise RunError(f"constrained least squares failed: {res.message}")
    return res.x[:p] / s
