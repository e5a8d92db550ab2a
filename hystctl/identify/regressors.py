"""Regressor matrices: with the thresholds fixed, PI, MPIM and RDPI are linear in the rest.

Columns per kind (``p_i`` symmetric plays, piezo eq. 4; ``F_i`` one-sided plays, DEA eq. 3;
all with the papers' zero initial state):

``pi`` (piezo eq. 5)
    ``p_0 .. p_{m-1}, 1`` -> ``weights``, ``bias`` (``input_bias`` = 0).
``mpim`` (DEA eq. 4)
    ``y^3, y, 1, F_i`` for every non-zero threshold -> ``g1, g2, g3, a_i``. A zero threshold's
    operator *is* its input, so its column would duplicate ``y``: it is merged into the linear
    term (the model gets ``weights[0] = 0`` and ``poly[1] = g2 + a_1``).
``rdpi`` (piezo eqs. 6 and 11)
    ``p_i`` and ``d p_i`` with ``d`` the causal rate estimate of
    :func:`hystctl.models.rdpi.rate_step`, plus ``1`` -> ``offsets a_i``, ``slopes k_i``, ``bias``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numba import njit

from hystctl.errors import DataError
from hystctl.models import MPIM, HysteresisModel, PIModel, RDPIModel
from hystctl.models.rdpi import rate_step
from hystctl.operators import one_sided_play, play

__all__ = ["Design", "design", "layout", "rate_sequence", "n_parameters", "dead_column_error"]


@njit(cache=True)
def _rate_sequence(u, dt, alpha):
    n = u.shape[0]
    d = np.empty(n)
    u_prev = np.nan
    d_prev = 0.0
    for k in range(n):
        d_prev = rate_step(u[k], u_prev, d_prev, dt, alpha)
        d[k] = d_prev
        u_prev = u[k]
    return d


def rate_sequence(u: np.ndarray, dt: float, rate_tau: float = 0.0) -> np.ndarray:
    """Causal ``du/dt`` estimate at every sample, exactly as :class:`RDPIModel` computes it.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Input samples (e.g. V).
    dt : float
        Sample time in s.
    rate_tau : float
        Low-pass time constant in s (0: backward difference).

    Returns
    -------
    d : ndarray, shape (n,)
        Rate in input units per s; 0 at the first sample.
    """
    u = np.ascontiguousarray(u, dtype=float)
    return _rate_sequence(u, float(dt), float(dt) / (float(rate_tau) + float(dt)))


def n_parameters(kind: str, thresholds: np.ndarray) -> int:
    """Number of linear parameters (columns) for a kind and its thresholds."""
    m = thresholds.size
    if kind == "pi":
        return m + 1
    if kind == "mpim":
        return 3 + m - int(thresholds[0] == 0.0)
    return 2 * m + 1


@dataclass
class Design:
    """A regressor (whole, or described and built block by block) and the map from its
    solution back to a model.

    Attributes
    ----------
    kind : str
    thresholds : ndarray, shape (m,)
    A : ndarray, shape (n, p), or None
        Regressor, one column per linear parameter; None for a design from :func:`layout`,
        whose rows :meth:`blocks` computes on demand (memory O(block x p), not O(n x p)).
    names : list of str
        Column names, for messages.
    ops : slice
        Columns of the operator weights (``a_i``/``w_i``) constrained by ``"nonneg"``.
    merged : bool
        MPIM: a zero threshold's column merged into the linear term.
    dt, rate_tau : float
        RDPI only.
    rate : ndarray or None
        RDPI only: the rate estimate used for the ``d p_i`` columns.
    u : ndarray or None
        The input the rows are computed from (designs from :func:`layout`).
    state : ndarray or None
        Operator states before the first sample (default: the papers' zero state).
    """

    kind: str
    thresholds: np.ndarray
    A: np.ndarray | None
    names: list[str]
    ops: slice
    merged: bool = False
    dt: float | None = None
    rate_tau: float = 0.0
    rate: np.ndarray | None = None
    u: np.ndarray | None = None
    state: np.ndarray | None = None

    @property
    def n_columns(self) -> int:
        """Number of linear parameters ``p``."""
        return len(self.names)

    def blocks(self, rows: int) -> Iterator[tuple[int, np.ndarray]]:
        """The regressor's rows in blocks: ``(first row, A[first:first + rows])``.

        The operators run with their state carried from block to block (the kernels of
        :mod:`hystctl.operators` take and return it), so the blocks stacked are exactly the
        whole regressor; each pass over the blocks recomputes them.
        """
        u = self.u
        r = self.thresholds
        s = np.zeros(r.size) if self.state is None else np.array(self.state, dtype=float)
        for k0 in range(0, u.size, rows):
            A, s = _block(self.kind, u[k0:k0 + rows], r, s, self.merged,
                          None if self.rate is None else self.rate[k0:k0 + rows])
            yield k0, A

    def model(self, x: np.ndarray, **common) -> HysteresisModel:
        """The model whose parameters are the solution ``x`` of ``A x ~ b``."""
        r = self.thresholds
        m = r.size
        x = np.asarray(x, dtype=float)
        if self.kind == "pi":
            return PIModel(thresholds=r, weights=x[:m], bias=float(x[m]), input_bias=0.0,
                           **common)
        if self.kind == "mpim":
            a = np.concatenate([[0.0], x[3:]]) if self.merged else x[3:].copy()
            return MPIM(thresholds=r, weights=a, poly=x[:3].copy(), **common)
        return RDPIModel(thresholds=r, weights=x[:m], slopes=x[m:2 * m], bias=float(x[2 * m]),
                         rate_tau=self.rate_tau, **common)

    def params(self, model: HysteresisModel) -> np.ndarray:
        """Inverse of :meth:`model`: the column coefficients of a model with these thresholds."""
        if self.kind == "pi":
            return np.concatenate([model.weights, [model.bias]])
        if self.kind == "mpim":
            g1, g2, g3 = model.poly
            a = model.weights
            if self.merged:
                return np.concatenate([[g1, g2 + a[0], g3], a[1:]])
            return np.concatenate([[g1, g2, g3], a])
        return np.concatenate([model.weights, model.slopes, [model.bias]])


def _block(kind: str, u: np.ndarray, r: np.ndarray, s: np.ndarray, merged: bool,
           rate: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the regressor for the input samples ``u`` from operator state ``s``."""
    n, m = u.size, r.size
    if kind == "mpim":
        F, s = one_sided_play(u, r, s)
        ops_cols = F[:, 1:] if merged else F
        A = np.empty((n, 3 + ops_cols.shape[1]))
        A[:, 0] = u**3
        A[:, 1] = u
        A[:, 2] = 1.0
        A[:, 3:] = ops_cols
    elif kind == "pi":
        P, s = play(u, r, s)
        A = np.empty((n, m + 1))
        A[:, :m] = P
        A[:, m] = 1.0
    else:
        P, s = play(u, r, s)
        A = np.empty((n, 2 * m + 1))
        A[:, :m] = P
        A[:, m:2 * m] = P * rate[:, None]
        A[:, 2 * m] = 1.0
    return A, s


def layout(kind: str, u: np.ndarray, thresholds: np.ndarray, *, dt: float | None = None,
           rate_tau: float = 0.0, state: np.ndarray | None = None) -> Design:
    """The design of ``kind`` for input ``u`` without its matrix (rows by :meth:`Design.blocks`).

    Parameters as :func:`design`; ``state`` (shape ``(m,)``) is the operator state before
    the first sample (default zero, the papers' convention).
    """
    r = thresholds
    u = np.ascontiguousarray(u, dtype=float)
    if kind == "mpim":
        merged = bool(r[0] == 0.0)
        first = 1 if merged else 0
        names = ["y^3", "y", "1"] + [f"F(r={x:g})" for x in r[first:]]
        return Design(kind, r, None, names, slice(3, len(names)), merged=merged, u=u,
                      state=state)
    if kind == "pi":
        names = [f"p(r={x:g})" for x in r] + ["1"]
        return Design(kind, r, None, names, slice(0, r.size), u=u, state=state)
    rate = rate_sequence(u, dt, rate_tau)
    names = [f"p(r={x:g})" for x in r] + [f"du/dt*p(r={x:g})" for x in r] + ["1"]
    return Design(kind, r, None, names, slice(0, r.size), dt=dt, rate_tau=rate_tau, rate=rate,
                  u=u, state=state)


def dead_column_error(d: Design, dead: int) -> DataError:
    """The message for a column that is identically zero (an operator the input never moves)."""
    u = d.u
    span = float(u.max() - u.min())
    limit = "the input's range" if d.kind == "mpim" else "half the input's range"
    return DataError(
        f"thresholds: column {d.names[dead]} is identically zero on this input (the "
        f"operator never moves); thresholds must stay below {limit} "
        f"({span if d.kind == 'mpim' else span / 2:g}) and the input must move"
    )


def design(kind: str, u: np.ndarray, thresholds: np.ndarray, *, dt: float | None = None,
           rate_tau: float = 0.0, check: bool = True, state: np.ndarray | None = None
           ) -> Design:
    """Build the regressor matrix of ``kind`` for input ``u`` and fixed ``thresholds``.

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi"}
    u : ndarray, shape (n,)
        Input samples (validated by the caller).
    thresholds : ndarray, shape (m,)
        Ascending, ``>= 0`` (validated by the caller).
    dt : float, optional
        Sample time in s (``rdpi`` only).
    rate_tau : float
        Rate filter time constant in s (``rdpi`` only).
    check : bool
        Raise :class:`DataError` naming an operator the input never moves (all-zero column).
    state : ndarray, shape (m,), optional
        Operator states before the first sample (default: the papers' zero state).

    Returns
    -------
    Design
        With the whole matrix ``A`` (memory ``n x p``); :func:`layout` builds it by blocks.
    """
    d = layout(kind, u, thresholds, dt=dt, rate_tau=rate_tau, state=state)
    s0 = np.zeros(d.thresholds.size) if state is None else np.asarray(state, dtype=float)
    d.A, _ = _block(kind, d.u, d.thresholds, s0, d.merged, d.rate)
    if check:
        dead = np.flatnonzero(np.einsum("ij,ij->j", d.A, d.A) == 0.0)
        if dead.size:
            raise dead_column_error(d, int(dead[0]))
    return d
