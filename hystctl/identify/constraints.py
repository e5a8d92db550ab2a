"""Constrained linear fits with fixed thresholds: non-negative weights, invertible models.

``"nonneg"``
    Operator weights ``>= 0`` (PI ``w_i``, MPIM ``a_i`` of the non-zero thresholds, RDPI
    offsets ``a_i``); polynomial terms, slopes ``k_i`` and biases stay free. Box bounds,
    :func:`hystctl.identify.linear.solve_bounded`.
``"invertible"``
    A model whose exact inverse exists on the data:

    * PI: every cumulative weight ``c_j = sum_{i<=j} w_i >= eps`` (the slopes of the
      loading curve, piezo eq. 18's denominators). Solved exactly in the reparametrization
      ``w = D c`` (``w_0 = c_0``, ``w_j = c_j - c_{j-1}``) with bounds ``c_j >= eps``.
    * MPIM: the worst-case slope of :meth:`hystctl.models.MPIM.min_slope` on the data's input
      range ``[lo, hi]`` is ``>= eps``::

          g2 + a_0 + sum_{r_i > 0} min(a_i, 0) + min_{y in [lo, hi]} 3 g1 y^2  >=  eps

      The left side is concave in the parameters (a sum of minima of linear functions), so the
      feasible set is convex. It is written with auxiliary ``t_i <= 0, t_i <= a_i`` and one
      linear inequality per candidate extreme of ``y^2`` (``lo^2``, ``hi^2``, and 0 when the
      range straddles 0): an exact convex QP.
    * RDPI: the cumulative dynamic weights ``sum_{i<=j} (k_i d + a_i) >= eps`` at the smallest
      and largest rate ``d`` of the data (linear in ``d``, so the ends suffice): a convex QP.

    ``eps = 1e-6 * ptp(output) / ptp(input)`` (a slope, in output units per input unit). When
    the unconstrained optimum already satisfies the constraint it *is* the constrained
    optimum and is returned unchanged.
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import RunError
from hystctl.identify.linear import solve, solve_bounded, solve_constrained
from hystctl.identify.regressors import Design

__all__ = ["CONSTRAINTS", "linear_fit", "slope_margin", "is_invertible"]

CONSTRAINTS = ("none", "nonneg", "invertible")

#: relative margin of the invertibility constraints
EPS_REL = 1e-6


def slope_margin(u: np.ndarray, y: np.ndarray) -> float:
    """The ``eps`` of the invertibility constraints (output units per input unit)."""
    return EPS_REL * float(np.ptp(y)) / float(np.ptp(u))


def _invertibility(d: Design, x: np.ndarray, lo: float, hi: float) -> float:
    """Smallest constrained quantity (must be > 0): cumulative weights or worst slope."""
    m = d.thresholds.size
    if d.kind == "pi":
        return float(np.min(np.cumsum(x[:m])))
    if d.kind == "mpim":
        return d.model(x).min_slope(lo, hi)
    rate = d.rate
    vals = [np.cumsum(x[m:2 * m] * rr + x[:m]) for rr in (rate.min(), rate.max())]
    return float(np.min(vals))


def is_invertible(d: Design, x: np.ndarray, lo: float, hi: float, eps: float = 0.0) -> bool:
    """Whether the parameters ``x`` satisfy the invertibility constraint with margin ``eps``."""
    return _invertibility(d, x, lo, hi) > eps


def _pi_invertible(d: Design, b: np.ndarray, eps: float) -> np.ndarray:
    m = d.thresholds.size
    T = np.zeros((m + 1, m + 1))  # x = T c, c = [cumulative weights, bias]
    for j in range(m):
        T[j, j] = 1.0
        if j:
            T[j, j - 1] = -1.0
    T[m, m] = 1.0
    lower = np.full(m + 1, eps)
    lower[m] = -np.inf
    c = solve_bounded(d.A @ T, b, lower, np.full(m + 1, np.inf))
    return T @ c


def _mpim_invertible(d: Design, b: np.ndarray, eps: float, lo: float, hi: float) -> np.ndarray:
    p = d.A.shape[1]
    k = p - 3  # a_i of the non-zero thresholds, columns 3.. ; aux t_i one per a_i
    rows, h = [], []
    for i in range(k):
        row = np.zeros(p + k)
        row[p + i] = -1.0  # t_i <= 0
        rows.append(row)
        h.append(0.0)
        row = np.zeros(p + k)
        row[3 + i] = 1.0  # t_i <= a_i
        row[p + i] = -1.0
        rows.append(row)
        h.append(0.0)
    if not d.merged and d.thresholds[0] == 0.0:  # pragma: no cover - design always merges
        raise RunError("internal: MPIM design with an unmerged zero threshold")
    candidates = {lo * lo, hi * hi}
    if lo < 0.0 < hi:
        candidates.add(0.0)
    for c2 in sorted(candidates):
        row = np.zeros(p + k)
        row[0] = 3.0 * c2  # 3 g1 y^2
        row[1] = 1.0  # linear term (g2 + a_0 when merged)
        row[p:] = 1.0  # sum t_i
        rows.append(row)
        h.append(eps)
    return solve_constrained(d.A, b, np.array(rows), np.array(h), n_aux=k)


def _rdpi_invertible(d: Design, b: np.ndarray, eps: float) -> np.ndarray:
    m = d.thresholds.size
    p = d.A.shape[1]
    rows = []
    for rr in sorted({float(d.rate.min()), float(d.rate.max())}):
        for j in range(m):
            row = np.zeros(p)
            row[: j + 1] = 1.0
            row[m: m + j + 1] = rr
            rows.append(row)
    G = np.array(rows)
    return solve_constrained(d.A, b, G, np.full(G.shape[0], eps))


def _satisfied(d: Design, x: np.ndarray, constraint: str, eps: float, lo: float,
               hi: float) -> bool:
    if constraint == "none":
        return True
    if constraint == "nonneg":
        return bool(np.all(x[d.ops] >= 0.0))
    return is_invertible(d, x, lo, hi, eps)


def _constrained(d: Design, b: np.ndarray, constraint: str, eps: float, lo: float,
                 hi: float) -> np.ndarray:
    """The constrained optimum (``d.A`` may be the ``p x p`` factor of a compressed problem)."""
    if constraint == "nonneg":
        p = d.A.shape[1]
        lower = np.full(p, -np.inf)
        lower[d.ops] = 0.0
        return solve_bounded(d.A, b, lower, np.full(p, np.inf))
    if d.kind == "pi":
        x = _pi_invertible(d, b, eps)
    elif d.kind == "mpim":
        x = _mpim_invertible(d, b, eps, lo, hi)
    else:
        x = _rdpi_invertible(d, b, eps)
    if not is_invertible(d, x, lo, hi):
        raise RunError(
            f"invertible fit: the constrained solver returned a model that is not invertible "
            f"(margin {_invertibility(d, x, lo, hi):.3g}); try fewer operators"
        )
    return x


def linear_fit(d: Design, b: np.ndarray, constraint: str, *, eps: float, lo: float, hi: float,
               check_rank: bool = True, first: int = 0) -> tuple[np.ndarray, float]:
    """Solve the linear problem of design ``d`` for output ``b`` under ``constraint``.

    Parameters
    ----------
    d : Design
        With its matrix ``d.A`` (solved in memory), or from
        :func:`~hystctl.identify.regressors.layout` (``d.A`` None: solved block by block in
        O(p^2) memory, :mod:`hystctl.identify.streaming`; the constrained solvers then work
        on the ``p x p`` compressed problem, which has the same minimizer).
    b : ndarray, shape (n,)
        Measured output.
    constraint : {"none", "nonneg", "invertible"}
    eps : float
        Margin of the invertibility constraint (:func:`slope_margin`).
    lo, hi : float
        Input range on which an MPIM must be invertible.
    check_rank : bool
        Raise on a rank-deficient regressor (off inside threshold searches).
    first : int
        First row fitted (block designs only; earlier rows are the warm-up).

    Returns
    -------
    x : ndarray, shape (p,)
        Column coefficients (``d.model(x)`` is the model).
    cond : float
        Condition number of the column-scaled regressor.
    """
    if d.A is None:
        from dataclasses import replace

        from hystctl.identify.streaming import compress, solve_blocks

        x, cond = solve_blocks(d, b, first=first, check_rank=check_rank)
        if _satisfied(d, x, constraint, eps, lo, hi):
            return x, cond
        R, z = compress(d, b, first=first, cond=cond)
        return _constrained(replace(d, A=R), z, constraint, eps, lo, hi), cond
    if first:
        raise ValueError("linear_fit: first > 0 needs a block design (layout)")
    x, cond = solve(d.A, b, names=d.names, check_rank=check_rank)
    if _satisfied(d, x, constraint, eps, lo, hi):
        return x, cond
    return _constrained(d, b, constraint, eps, lo, hi), cond
