"""Least squares over a regressor built block by block: memory O(p^2) for any record length.

A design from :func:`hystctl.identify.regressors.layout` computes its rows on demand, in
blocks of about 16 MB, from the compiled operator kernels with their state carried from
block to block. Every pass over the blocks recomputes them (the play kernels cost about 1 ns
per operator-sample, far less than the products below), so nothing of size ``n x p`` is
ever held.

:func:`solve_blocks`, unconstrained, in the column-scaled variables of
:func:`hystctl.identify.linear.solve` (same condition number, same answers):

1. One pass accumulates the Gram matrix ``G = A^T A``, ``c = A^T b`` and ``b^T b`` over the
   scored rows (``first`` .. ``n - 1``; earlier rows only advance the operators: warm-up).
2. ``cond <= 1e4`` (``FAST_COND``): Cholesky factor of the scaled Gram matrix and two passes
   of iterative refinement on the true residual ``b - A x``: exactly today's in-memory fast
   path, block-summed.
3. ``cond <= 1e6`` (``CSNE_COND``): the same refinement (corrected semi-normal equations,
   Bjorck 1967) with the eigendecomposition of the scaled Gram matrix, until the correction
   reaches rounding level (each pass shrinks the error by about ``cond^2 * 1e-16``; at most
   ``MAX_PASSES``). Its fixed point has the accuracy of a QR solution (``~cond * 1e-16``),
   since the residual is recomputed from ``A`` each pass.
4. Otherwise (or when the refinement stalls): a tall-skinny QR (TSQR) pass, each block
   stacked under the triangular factor so far and re-triangularized (Householder, LAPACK
   ``geqrf``), with ``b`` as an extra column: the factor ``R`` and ``Q^T b`` of the whole
   scaled regressor, in O(p^2) memory. Condition number and rank test from the singular
   values of ``R`` (those of ``A``), as the SVD path of the in-memory solver. About 2-3x
   the cost of a Gram pass.

:func:`compress` gives ``(R, z)`` with ``||A x - b||^2 = ||R x - z||^2 + const``: every
constrained solver of :mod:`hystctl.identify.constraints` then works on the ``p x p``
problem and finds the same minimizer as on ``A`` itself.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from hystctl.errors import DataError
from hystctl.identify.linear import COND_LIMIT, FAST_COND, _rank_error
from hystctl.identify.regressors import Design, dead_column_error

__all__ = ["solve_blocks", "compress", "block_rows", "SampleError", "overflow_error",
           "magnitude_limit", "CSNE_COND",
           "BLOCK_BYTES", "MAX_PASSES"]

#: largest scaled condition number solved by refined semi-normal equations (else TSQR)
CSNE_COND = 1e6
#: refinement passes at most on the CSNE path (at cond 1e6 each shrinks the error ~1e-4x)
MAX_PASSES = 6
#: bytes of one block of regressor rows
BLOCK_BYTES = 16 << 20


class SampleError(DataError):
    """A sample whose magnitude makes the regressor overflow (``role``: input or output)."""

    def __init__(self, message: str, *, role: str, index: int, value: float):
        super().__init__(message)
        self.role, self.index, self.value = role, index, value


def block_rows(p: int) -> int:
    """Rows per block for ``p`` columns (about :data:`BLOCK_BYTES`, at least 1024)."""
    return max(1024, BLOCK_BYTES // (8 * max(p, 1)))


def _rows(d: Design, first: int, rows: int | None = None
          ) -> Iterator[tuple[int, int, np.ndarray]]:
    """``(k0, k1, A[k0:k1])`` for the rows ``first`` .. ``n - 1`` (earlier rows are run, not
    returned: they only advance the operators' state)."""
    for k0, A in d.blocks(rows or block_rows(d.n_columns)):
        k1 = k0 + A.shape[0]
        if k1 <= first:
            continue
        if k0 < first:
            A = A[first - k0:]
            k0 = first
        yield k0, k1, A


@dataclass
class _Normal:
    G: np.ndarray
    c: np.ndarray
    bb: float
    n: int


def _accumulate(d: Design, b: np.ndarray, first: int) -> _Normal:
    p = d.n_columns
    G = np.zeros((p, p))
    c = np.zeros(p)
    bb = 0.0
    n = 0
    with np.errstate(over="ignore", invalid="ignore"):
        for k0, k1, A in _rows(d, first):
            bk = b[k0:k1]
            G += A.T @ A  # numpy uses the symmetric rank-k update (syrk) for A.T @ A
            c += A.T @ bk
            bb += float(bk @ bk)
            n += k1 - k0
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(c)) and np.isfinite(bb)):
        raise _overflow(d, b, bb)
    return _Normal(G, c, bb, n)


def _overflow(d: Design, b: np.ndarray, bb: float) -> SampleError:
    role, sig = ("output", b) if not np.isfinite(bb) else ("input", d.u)
    return overflow_error(d.kind, role, sig)


def magnitude_limit(kind: str, role: str, n: int) -> float:
    """Largest ``|value|`` of a signal whose regressor sums of squares cannot overflow.

    The sums run over ``n`` samples of squared columns; the input enters MPIM's ``y^3``
    column and RDPI's ``p * du/dt`` column with a higher power.
    """
    deg = {"mpim": 3, "rdpi": 2}.get(kind, 1) if role == "input" else 1
    return float((np.finfo(float).max / 4.0 / max(n, 1)) ** (1.0 / (2 * deg)))


def overflow_error(kind: str, role: str, sig: np.ndarray, name: str = "") -> SampleError:
    """The message for the sample of largest magnitude of ``sig`` (``role``: input/output)."""
    i = int(np.argmax(np.abs(sig)))
    label = f"{role} {name!r}" if name else role
    return SampleError(
        f"{label}: sample {i} is {float(sig[i]):.6g}: too large to identify with (the "
        f"regressor's sums of squares overflow; a {kind} fit on {sig.size} samples needs "
        f"|values| below about {magnitude_limit(kind, role, sig.size):.0e}); check the "
        "file, or give the data in other units",
        role=role, index=i, value=float(sig[i]),
    )


def _scales(d: Design, N: _Normal) -> np.ndarray:
    diag = np.diag(N.G)
    dead = np.flatnonzero(diag == 0.0)
    if dead.size:
        raise dead_column_error(d, int(dead[0]))
    return np.sqrt(diag)


def _residual_pass(d: Design, b: np.ndarray, x: np.ndarray, first: int) -> np.ndarray:
    """``A^T (b - A x)`` over the scored rows, one pass."""
    g = np.zeros(d.n_columns)
    for k0, k1, A in _rows(d, first):
        g += A.T @ (b[k0:k1] - A @ x)
    return g


def _tsqr(d: Design, b: np.ndarray, first: int, s: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """``R`` and ``Q^T b`` of the column-scaled regressor ``A / s`` (rows ``first``..)."""
    from scipy.linalg import qr

    p = d.n_columns
    Rb = np.zeros((0, p + 1))
    for k0, k1, A in _rows(d, first):
        M = np.empty((Rb.shape[0] + A.shape[0], p + 1))
        M[: Rb.shape[0]] = Rb
        M[Rb.shape[0]:, :p] = A / s
        M[Rb.shape[0]:, p] = b[k0:k1]
        (Rb,) = qr(M, mode="r", overwrite_a=True, check_finite=False)
        Rb = Rb[: p + 1]
    if Rb.shape[0] < p + 1:  # fewer rows than columns: pad (rank deficiency shows in R)
        Rb = np.vstack([Rb, np.zeros((p + 1 - Rb.shape[0], p + 1))])
    return np.triu(Rb[:p, :p]), Rb[:p, p].copy()


def solve_blocks(d: Design, b: np.ndarray, *, first: int = 0, check_rank: bool = True
                 ) -> tuple[np.ndarray, float]:
    """Unconstrained least squares ``min ||A x - b||`` over rows ``first..``, by blocks.

    Parameters
    ----------
    d : Design
        From :func:`~hystctl.identify.regressors.layout` (``d.A`` is not used).
    b : ndarray, shape (n,)
        Measured output, all samples (rows before ``first`` are ignored).
    first : int
        First scored row (the warm-up before it runs the operators only).
    check_rank : bool
        Raise on a rank-deficient regressor (``cond > 1e12``), naming the columns.

    Returns
    -------
    x : ndarray, shape (p,)
    cond : float
        Condition number of the column-scaled regressor.

    Raises
    ------
    DataError
        An all-zero column, a rank-deficient regressor, or a sample so large that the sums
        of squares overflow (:class:`SampleError`, naming the sample).
    """
    from scipy.linalg import cho_factor, cho_solve

    N = _accumulate(d, b, first)
    s = _scales(d, N)
    Gs = N.G / np.outer(s, s)
    cs = N.c / s
    lam, V = np.linalg.eigh(Gs)
    cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    if cond <= FAST_COND:  # today's fast path: Cholesky + two refinement passes
        factor = cho_factor(Gs, lower=True, check_finite=False)
        z = cho_solve(factor, cs, check_finite=False)
        for _ in range(2):
            z = z + cho_solve(factor, _residual_pass(d, b, z / s, first) / s,
                              check_finite=False)
        return z / s, cond
    if cond <= CSNE_COND:
        def gram_solve(rhs):
            return V @ ((V.T @ rhs) / lam)

        z = gram_solve(cs)
        floor = 8.0 * cond * np.finfo(float).eps  # rounding level of a correction
        prev = np.inf
        for _ in range(MAX_PASSES):
            dz = gram_solve(_residual_pass(d, b, z / s, first) / s)
            z = z + dz
            size = float(np.linalg.norm(dz)) / max(float(np.linalg.norm(z)), 1e-300)
            if size <= floor:
                return z / s, cond
            if size > 0.25 * prev:  # no longer contracting: at the rounding level?
                if size <= 1e3 * floor:
                    return z / s, cond
                break
            prev = size
    R, qb = _tsqr(d, b, first, s)
    sv = np.linalg.svd(R, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if check_rank and not cond < COND_LIMIT:
        raise _rank_error(R, d.names, cond)
    z = np.linalg.lstsq(R, qb, rcond=None)[0]
    return z / s, cond


def compress(d: Design, b: np.ndarray, *, first: int = 0, cond: float | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """A ``p x p`` problem with the same minimizers: ``||A x - b||^2 = ||R x - z||^2 + const``.

    ``R`` is the Cholesky factor of ``A^T A`` when the scaled condition number is at most
    ``FAST_COND`` (a Gram pass), otherwise the TSQR factor (accurate for any conditioning).

    Returns
    -------
    R : ndarray, shape (p, p)
        Upper triangular, ``R^T R = A^T A`` (over rows ``first..``).
    z : ndarray, shape (p,)
    """
    from scipy.linalg import cholesky, solve_triangular

    N = _accumulate(d, b, first)
    s = _scales(d, N)
    Gs = N.G / np.outer(s, s)
    if cond is None:
        lam = np.linalg.eigvalsh(Gs)
        cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    if cond <= FAST_COND:
        Rs = cholesky(Gs, lower=False, check_finite=False)
        z = solve_triangular(Rs, N.c / s, trans="T", check_finite=False)
    else:
        Rs, z = _tsqr(d, b, first, s)
    return Rs * s, z
