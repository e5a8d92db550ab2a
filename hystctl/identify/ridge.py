"""Ridge regression towards a prior, its strength chosen by generalized cross-validation.

.. math:: \\min_x \\|A x - b\\|^2 + \\lambda \\|S (x - x_0)\\|^2

on the centered problem (the constant column is never penalized: the bias follows from the
means), ``S`` the column norms (so ``lambda`` acts alike on every column), ``x_0`` a prior
(e.g. the voltage-only fit; default 0). With the thin SVD of the centered, scaled regressor
``A_s = U diag(s) V^T`` and ``c = U^T r_0`` (``r_0 = b - A x_0``), the generalized
cross-validation score (Golub, Heath and Wahba 1979, eq. 1.4) is

.. math:: GCV(\\lambda) = n \\frac{\\sum_i (\\lambda / (s_i^2 + \\lambda))^2 c_i^2
          + \\|r_0\\|^2 - \\|c\\|^2}{(n - 1 - \\sum_i s_i^2 / (s_i^2 + \\lambda))^2}

(the ``- 1``: the bias's degree of freedom). It is minimized over ``lambda`` on a log grid
from ``1e-12 s_1^2`` to ``1e2 s_1^2``, refined by a bounded scalar search in
``log lambda``; ``lambda = 0`` (plain least squares) is taken when it scores no worse
(data the model fits exactly keep their exact solution).
``lambda`` damps every direction with ``s_i^2`` below about ``lambda`` towards the prior.
Everything is computed once from the SVD (milliseconds for tens of columns).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ridge_gcv"]

#: grid points of the GCV search (before the scalar refinement)
GRID = 57


def ridge_gcv(A: np.ndarray, b: np.ndarray, x0: np.ndarray | None = None
              ) -> tuple[np.ndarray, float, dict]:
    """Ridge towards ``x0`` with a free constant term, ``lambda`` by GCV (module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, p)
        Regressor without its constant column.
    b : ndarray, shape (n,)
        Measured output.
    x0 : ndarray, shape (p,), optional
        Prior coefficients (default zeros).

    Returns
    -------
    x : ndarray, shape (p,)
        Coefficients of ``A``'s columns.
    bias : float
        The constant term.
    info : dict
        ``lambda`` (relative to ``s_1^2``), ``dof`` (effective parameters, bias included),
        ``gcv`` and ``damped`` (directions with ``s_i^2 < lambda``).
    """
    from scipy.optimize import minimize_scalar

    n, p = A.shape
    x0 = np.zeros(p) if x0 is None else np.asarray(x0, dtype=float)
    ma, mb = A.mean(axis=0), float(b.mean())
    Ac = A - ma
    sc = np.linalg.norm(Ac, axis=0)
    sc[sc == 0.0] = 1.0
    r0 = (b - mb) - Ac @ x0
    U, s, Vt = np.linalg.svd(Ac / sc, full_matrices=False)
    c = U.T @ r0
    rest = max(float(r0 @ r0) - float(c @ c), 0.0)
    s2 = s * s
    top = float(s2[0]) if s2.size and s2[0] > 0 else 1.0

    def gcv(loglam: float) -> float:
        lam = np.exp(loglam) * top
        f = s2 / (s2 + lam)
        res = float(np.sum(((1.0 - f) * c) ** 2)) + rest
        den = n - 1.0 - float(f.sum())
        return n * res / (den * den) if den > 0 else np.inf

    grid = np.linspace(np.log(1e-12), np.log(1e2), GRID)
    vals = [gcv(g) for g in grid]
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, GRID - 1)]
    best = minimize_scalar(gcv, bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-3}) if hi > lo else None
    loglam = float(best.x) if best is not None and best.fun <= vals[k] else float(grid[k])
    lam = np.exp(loglam) * top
    # lambda = 0 (plain least squares) is a candidate too: data the model fits exactly
    # (GCV 0) keep their exact solution
    score = gcv(loglam)
    if np.all(s2 > 0) and n - 1.0 - p > 0:
        gcv0 = n * rest / (n - 1.0 - p) ** 2
        if gcv0 <= score:
            lam, score = 0.0, gcv0
    z = Vt.T @ (s / (s2 + lam) * c)
    x = x0 + z / sc
    bias = mb - float(ma @ x)
    f = s2 / (s2 + lam)
    info = {"lambda": float(lam / top), "dof": float(f.sum()) + 1.0,
            "gcv": float(score),
            "damped": int(np.sum(s2 < lam))}
    return x, bias, info
