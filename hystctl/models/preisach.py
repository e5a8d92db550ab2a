"""Discrete Preisach model: relay hysterons on a triangular grid (alpha >= beta), weighted.

The classical Preisach model (Preisach 1935; Mayergoyz, *Mathematical Models of Hysteresis*,
1991, ch. 1) is a weighted superposition of relays ``gamma_{alpha beta}`` that switch up to 1
when the input reaches ``alpha`` and down to 0 when it falls to ``beta <= alpha``::

    y(k) = b + sum_{alpha >= beta} mu(alpha, beta) gamma_{alpha beta}[u](k)          (P1)

Discretization
--------------
The input range ``[lo, hi]`` is split into ``K`` bands of width ``h = (hi - lo) / K`` with
centres ``L_i = lo + (i + 1/2) h`` (``i = 0 .. K-1``). A hysteron ``(i, j)``, ``j <= i``,
switches up in band ``i`` (``alpha = L_i``) and down in band ``j`` (``beta = L_j``): the
``K (K + 1) / 2`` hysterons of the triangle ``alpha >= beta``, diagonal included (``i = j``: a
reversible, memoryless element). Each switches linearly across a fraction ``t`` (the
``transition``, default 1) of its band: with the band ramp

.. math:: \\rho_i(u) = \\mathrm{clip}\\big((u - L_i) / (t h) + 1/2,\\ 0,\\ 1\\big)           (P2)

one sample of hysteron ``(i, j)`` is

.. math:: \\gamma_{ij}(k) = \\max\\big(\\rho_i(u(k)),\\
          \\min(\\rho_j(u(k)),\\ \\gamma_{ij}(k-1))\\big)                            (P3)

(``rho_i <= rho_j`` since ``L_i >= L_j``, so (P3) clamps the state into ``[rho_i, rho_j]``).
For ``t = 0`` the ramps are steps and (P3) is the ideal relay: on at ``u >= alpha``, off at
``u < beta``, held between; the output (P1) is then piecewise constant and has no inverse.
For ``t = 1`` each hysteron is the average of ideal relays spread uniformly along the diagonal
of its grid cell, the ramps of neighbouring bands tile the input range, and the output is
continuous and piecewise linear in ``u`` -- strictly increasing when every diagonal weight is
positive (:func:`hystctl.models.preisach.check_preisach`), which is what the exact inverse
needs. Inputs outside ``[lo, hi]`` saturate every hysteron (the output is constant there).

Weights are stored row by row of the triangle: hysteron ``(i, j)`` is entry
``i (i + 1) / 2 + j`` of the flat arrays (:func:`hysteron_index`); a model file writes them as
``K`` rows, row ``i`` holding ``mu(L_i, L_0) .. mu(L_i, L_i)``.

Initial state
-------------
``"zero"`` is the *demagnetized* state about ``u = 0`` and ``"input"`` the one about the first
input sample ``u0``: the state a decaying oscillation around ``u_c`` leaves,
``gamma_ij = clip((u_c - (L_i + L_j) / 2) / (t h) + 1/2, 0, 1)`` -- the Preisach counterpart
of the play operators' conventions (:mod:`hystctl.operators`: ``p = 0`` and ``p = u0`` are the
plays' demagnetized states). For a grid above 0 (an actuator driven in ``[lo, hi]``, ``lo >=
0``) ``"zero"`` is every hysteron off: the actuator at rest below its range.

Everett function
----------------
``E(alpha_i, beta_j) = sum_{j <= j' <= i' <= i} mu_{i' j'}`` (Everett 1955; Mayergoyz
eq. 1.42): the output drop along the first-order reversal curve that rises until every
hysteron with ``alpha <= L_i`` is on and then falls until those with ``beta >= L_j`` are off
(:meth:`PreisachModel.everett`; the plot is :func:`hystctl.report.families.everett_figure`).

Model file: keys derived from the fields but ``weights`` (the triangle's rows, not operator
weights) and the order written (``transition`` before ``bias``), which are by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numba import njit
from pydantic import Field

from hystctl.errors import InputError, NotInvertibleError
from hystctl.models.base import HysteresisModel, Signal, derived_keys, derived_schema
from hystctl.models.compiled import CompiledModel

__all__ = [
    "PreisachModel",
    "hysteron_index",
    "n_hysterons",
    "levels_of",
    "band_ramp",
    "preisach_step",
    "preisach_output",
    "preisach_states",
    "check_preisach",
    "solve_step",
    "edge_output",
]


def n_hysterons(n_levels: int) -> int:
    """Hysterons of a ``K``-level triangular grid (diagonal included): ``K (K + 1) / 2``."""
    return n_levels * (n_levels + 1) // 2


def hysteron_index(i: int, j: int) -> int:
    """Flat index of hysteron ``(i, j)`` (``alpha = L_i``, ``beta = L_j``, ``j <= i``)."""
    return i * (i + 1) // 2 + j


def levels_of(lo: float, hi: float, n_levels: int) -> np.ndarray:
    """Band centres ``L_i = lo + (i + 1/2) (hi - lo) / K`` in input units, shape (K,)."""
    h = (hi - lo) / n_levels
    return lo + (np.arange(n_levels) + 0.5) * h


@njit(inline="always", cache=True)
def band_ramp(u: float, lo: float, h: float, t: float, i: int) -> float:
    """Ramp ``rho_i(u)`` of band ``i`` (eq. P2); a step at the band centre when ``t = 0``."""
    c = lo + (i + 0.5) * h
    if t == 0.0:
        return 1.0 if u >= c else 0.0
    x = (u - c) / (t * h) + 0.5
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x


@njit(inline="always", cache=True)
def preisach_step(u, lo, h, t, w, b, g, rho):
    """One sample of the model (eqs. P2, P3, P1): advance the states ``g`` in place.

    Parameters
    ----------
    u : float
        Input sample, input units.
    lo, h, t : float
        Grid start and band width (input units), transition fraction.
    w : ndarray, shape (m,)
        Hysteron weights (flat, :func:`hysteron_index` order).
    b : float
        Output offset.
    g : ndarray, shape (m,)
        Hysteron states in [0, 1], updated in place.
    rho : ndarray, shape (K,)
        Scratch for the band ramps (overwritten).

    Returns
    -------
    y : float
        Output, output units.
    """
    n = rho.shape[0]
    for i in range(n):
        rho[i] = band_ramp(u, lo, h, t, i)
    acc = b
    q = 0
    for i in range(n):
        ri = rho[i]
        for j in range(i + 1):
            s = g[q]
            rj = rho[j]
            if s > rj:
                s = rj
            if s < ri:
                s = ri
            g[q] = s
            acc += w[q] * s
            q += 1
    return acc


@njit(cache=True)
def preisach_output(u, lo, h, t, w, b, g, n_levels):
    """The model's output for a whole input (compiled; ``g`` is copied, not modified).

    Returns
    -------
    y : ndarray, shape (n,)
    g : ndarray, shape (m,)
        Final hysteron states.
    """
    out = np.empty(u.shape[0])
    g = g.copy()
    rho = np.empty(n_levels)
    for k in range(u.shape[0]):
        out[k] = preisach_step(u[k], lo, h, t, w, b, g, rho)
    return out, g


@njit(cache=True)
def preisach_states(u, lo, h, t, g, n_levels):
    """Hysteron states at every sample (the identification regressor), shape (n, m).

    Returns
    -------
    G : ndarray, shape (n, m)
    g : ndarray, shape (m,)
        Final states (a copy).
    """
    m = g.shape[0]
    out = np.empty((u.shape[0], m))
    g = g.copy()
    rho = np.empty(n_levels)
    for k in range(u.shape[0]):
        uk = u[k]
        for i in range(n_levels):
            rho[i] = band_ramp(uk, lo, h, t, i)
        q = 0
        for i in range(n_levels):
            ri = rho[i]
            for j in range(i + 1):
                s = g[q]
                rj = rho[j]
                if s > rj:
                    s = rj
                if s < ri:
                    s = ri
                g[q] = s
                out[k, q] = s
                q += 1
    return out, g


def demagnetized(lo: float, hi: float, n_levels: int, t: float, u_c: float) -> np.ndarray:
    """Hysteron states after demagnetization about ``u_c`` (module docstring), shape (m,)."""
    L = levels_of(lo, hi, n_levels)
    h = (hi - lo) / n_levels
    ii, jj = np.tril_indices(n_levels)
    mid = 0.5 * (L[ii] + L[jj])
    if t == 0.0:
        return (mid < u_c).astype(float)
    return np.clip((u_c - mid) / (t * h) + 0.5, 0.0, 1.0)


def _flatten(weights, what: str) -> tuple[np.ndarray, int]:
    """Flat weights and ``K`` from a flat array, rows of the triangle or a square matrix."""
    if isinstance(weights, list | tuple) and weights and all(
        isinstance(r, list | tuple | np.ndarray) for r in weights
    ):
        rows = [np.atleast_1d(np.asarray(r, dtype=float)) for r in weights]
        K = len(rows)
        for i, r in enumerate(rows):
            if r.ndim != 1 or r.size != i + 1:
                raise InputError(
                    f"{what}: row {i + 1} of the triangle has {r.size} weight(s), expected "
                    f"{i + 1} (row i holds mu(L_i, L_0) .. mu(L_i, L_i))"
                )
        return np.concatenate(rows), K
    w = np.asarray(weights, dtype=float)
    if w.ndim == 2:
        if w.shape[0] != w.shape[1]:
            raise InputError(f"{what}: a weight matrix must be square (K, K), got {w.shape}")
        K = w.shape[0]
        return w[np.tril_indices(K)].copy(), K
    w = np.atleast_1d(w).ravel()
    K = int(round((np.sqrt(8 * w.size + 1) - 1) / 2))
    if n_hysterons(K) != w.size or K < 1:
        raise InputError(
            f"{what}: {w.size} weights do not fill a triangular grid (K levels have "
            "K (K + 1) / 2 hysterons: 1, 3, 6, 10, ...)"
        )
    return w.copy(), K


@dataclass
class PreisachModel(HysteresisModel):
    """Discrete Preisach model (module docstring, eqs. P1-P3).

    Attributes
    ----------
    weights : ndarray, shape (m,)
        ``mu_ij`` in output units, flat in :func:`hysteron_index` order (the constructor also
        takes the rows of the triangle or a square matrix whose lower triangle is used).
    input_range : (float, float)
        ``(lo, hi)``: the grid covers this input interval, input units.
    bias : float
        Output offset ``b``, output units.
    transition : float
        Fraction ``t`` of a band over which a hysteron switches: 1 (default) tiles the bands
        (continuous output, invertible), 0 is the ideal relay (piecewise-constant output).

    Notes
    -----
    The state is the ``m`` hysteron values in [0, 1]. ``thresholds`` holds the band centres
    ``L_i`` (read-only, for listings).
    """

    kind: ClassVar[str] = "preisach"
    inverse_methods: ClassVar[tuple[str, ...]] = ("numerical",)

    thresholds: np.ndarray = field(init=False, repr=False, default=None)
    weights: np.ndarray = None
    direction: str = "forward"
    input: Signal = field(default_factory=lambda: Signal("u", ""))
    output: Signal = field(default_factory=lambda: Signal("y", ""))
    notes: str = ""
    input_range: tuple[float, float] = field(default=(0.0, 1.0), metadata={"file": dict(
        required=True)})
    bias: float = 0.0
    transition: float = field(default=1.0, metadata={"file": dict(ge=0.0, le=1.0)})

    def __post_init__(self) -> None:
        if self.weights is None:
            raise InputError("preisach.weights: required (K rows of the triangle alpha >= beta)")
        self.weights, K = _flatten(self.weights, "preisach.weights")
        if not np.all(np.isfinite(self.weights)):
            raise InputError("preisach.weights: every weight must be a finite number")
        try:
            lo, hi = (float(x) for x in self.input_range)
        except (TypeError, ValueError):
            raise InputError(f"preisach.input_range: expected [lo, hi], got {self.input_range!r}"
                             ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"preisach.input_range: need finite lo < hi, got [{lo}, {hi}]")
        self.input_range = (lo, hi)
        self.bias = float(self.bias)
        self.transition = float(self.transition)
        if not (np.isfinite(self.bias)):
            raise InputError("preisach.bias: must be a finite number")
        if not 0.0 <= self.transition <= 1.0:
            raise InputError(f"preisach.transition: must be in [0, 1] (fraction of a band), got "
                             f"{self.transition}")
        if self.direction not in ("forward", "inverse"):
            raise InputError(f"preisach.direction: {self.direction!r} is not valid; use "
                             "'forward' or 'inverse'")
        self._K = K
        self.thresholds = levels_of(lo, hi, K)

    # -- geometry ------------------------------------------------------------------------
    @property
    def n_levels(self) -> int:
        """Number of grid levels ``K``."""
        return self._K

    @property
    def n_operators(self) -> int:
        """Number of hysterons ``m = K (K + 1) / 2``."""
        return int(self.weights.size)

    @property
    def n_parameters(self) -> int:
        """Identified parameters: every weight and the bias."""
        return self.n_operators + 1

    @property
    def step(self) -> float:
        """Band width ``h`` in input units."""
        lo, hi = self.input_range
        return (hi - lo) / self._K

    @property
    def levels(self) -> np.ndarray:
        """Band centres ``L_i`` in input units, shape (K,)."""
        return self.thresholds.copy()

    def compiled(self) -> CompiledModel:
        """:func:`preisach_map` and :func:`preisach_map_solve` (none for a transition below 1,
        :func:`check_preisach`); the compiled state keeps the ``K`` band ramps (scratch) after
        the hysteron states."""
        lo, _ = self.input_range
        params = (float(lo), float(self.step), float(self.transition),
                  np.ascontiguousarray(self.weights), float(self.bias), int(self.n_operators))
        k = self.n_levels
        return CompiledModel(preisach_map, preisach_map_solve if self.transition == 1.0 else
                             None, params, extra=lambda state: np.zeros(k))

    def check_inverse(self, input_range=None) -> None:
        """:func:`check_preisach`."""
        check_preisach(self)

    def ramps(self, u: float) -> np.ndarray:
        """Band ramps ``rho_i(u)`` (eq. P2) at one input, shape (K,)."""
        h = self.step * self.transition
        if h == 0.0:
            return (u >= self.levels).astype(float)
        return np.clip((u - self.levels) / h + 0.5, 0.0, 1.0)

    def matrix(self) -> np.ndarray:
        """Weights as a (K, K) matrix ``W[i, j] = mu(L_i, L_j)``, NaN above the diagonal."""
        K = self._K
        W = np.full((K, K), np.nan)
        W[np.tril_indices(K)] = self.weights
        return W

    def rows(self) -> list[list[float]]:
        """The triangle's rows, as a model file writes them."""
        K = self._K
        return [[float(x) for x in self.weights[hysteron_index(i, 0):hysteron_index(i, i) + 1]]
                for i in range(K)]

    def everett(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Everett function on the grid (module docstring).

        Returns
        -------
        alpha, beta : ndarray, shape (K,)
            Band centres (input units): ``E[i, j]`` belongs to ``(alpha[i], beta[j])``.
        E : ndarray, shape (K, K)
            ``E[i, j] = sum_{j <= j' <= i' <= i} mu_{i' j'}`` (output units) for ``j <= i``,
            NaN above the diagonal.
        """
        W = np.nan_to_num(self.matrix(), nan=0.0)
        # sum over i' <= i and j' >= j (W is zero where j' > i')
        E = np.cumsum(W, axis=0)[:, ::-1].cumsum(axis=1)[:, ::-1]
        E[np.triu_indices(self._K, 1)] = np.nan
        return self.levels, self.levels, E

    # -- HysteresisModel hooks -----------------------------------------------------------
    def _initial_state(self, u0: float, convention) -> np.ndarray:
        lo, hi = self.input_range
        if isinstance(convention, str):
            if convention not in ("zero", "input"):
                raise InputError(f"initial state: unknown convention {convention!r}; valid: "
                                 "'zero', 'input' or an array")
            u_c = 0.0 if convention == "zero" else float(u0)
            return demagnetized(lo, hi, self._K, self.transition, u_c)
        s = np.array(convention, dtype=float).ravel()
        if s.shape != self.weights.shape:
            raise InputError(f"initial state: expected {self.weights.size} hysteron values, got "
                             f"{s.size}")
        if not np.all(np.isfinite(s)) or np.any(s < 0.0) or np.any(s > 1.0):
            raise InputError("initial state: hysteron values must be finite and in [0, 1]")
        return s

    def _predict(self, u, dt, state):
        lo, _ = self.input_range
        return preisach_output(u, lo, self.step, self.transition, self.weights, self.bias,
                               np.ascontiguousarray(state), self._K)

    def _params(self) -> dict[str, Any]:
        """The file's order: ``transition`` before ``bias``, the triangle's rows last."""
        return {"input_range": [float(x) for x in self.input_range],
                "transition": float(self.transition), "bias": float(self.bias),
                "weights": self.rows()}

    @classmethod
    def _own(cls, spec) -> dict[str, Any]:
        return {"weights": [list(r) for r in spec.weights], **super()._own(spec)}


def _schema() -> type:
    """Model file of kind ``preisach``: the keys derived from the fields, and ``weights`` (the
    triangle's rows) after ``input_range``."""
    own = derived_keys(PreisachModel)
    return derived_schema(PreisachModel, {"input_range": own.pop("input_range"),
                                          "weights": (list[list[float]], Field(min_length=1)),
                                          **own})


PreisachModel.Schema = _schema()


# -- the exact inverse (moved with the model: its compiled solve is the model's own) -------


def check_preisach(model: PreisachModel) -> None:
    """Raise :class:`NotInvertibleError` unless (I2) holds and the hysterons tile the bands.

    The message names the reason: a transition below 1 (flat output between switching bands;
    piecewise constant for ideal relays) or the first level whose slope can vanish.
    """
    t = model.transition
    if t < 1.0:
        what = ("ideal relays (transition 0): the output is piecewise constant in the input"
                if t == 0.0 else
                f"transition {t:g} < 1: the hysterons switch over only part of each band, so "
                "the output is flat between the switching parts")
        raise NotInvertibleError(
            f"preisach: not invertible: {what}, and a target between two of its values is "
            "reached by no input (or by a whole interval of them); the exact inverse needs "
            "transition 1 (hysterons that switch across their whole band)"
        )
    W = model.matrix()
    K = model.n_levels
    L = model.levels
    for lvl in range(K):
        row = W[lvl, :lvl]
        col = W[lvl + 1:, lvl]
        worst = W[lvl, lvl] + np.minimum(row, 0.0).sum() + np.minimum(col, 0.0).sum()
        if not worst > 0.0:
            detail = (f"its diagonal weight mu(L, L) = {W[lvl, lvl]:.6g}"
                      if (row >= 0).all() and (col >= 0).all() else
                      f"diagonal weight {W[lvl, lvl]:.6g} plus the negative weights of its row "
                      f"and column = {worst:.6g}")
            raise NotInvertibleError(
                f"preisach: not invertible: level {lvl + 1} of {K} (band centred at "
                f"u = {L[lvl]:.6g}): {detail} <= 0, so the output can stay flat (or fall) while "
                "the input crosses that band; every level needs a positive reversible "
                "(diagonal) weight (identify with constraint='invertible')"
            )


@njit(inline="always", cache=True)
def edge_output(l_edge, w, b, g, n_levels):
    """``f`` at the lower edge of band ``l_edge`` (``u = lo + l_edge h``; ``l_edge = K``: hi)."""
    acc = b
    q = 0
    for i in range(n_levels):
        for j in range(i + 1):
            if i < l_edge:
                acc += w[q]
            elif j < l_edge:
                acc += w[q] * g[q]
            q += 1
    return acc


@njit(inline="always", cache=True)
def _idx(i, j):
    return i * (i + 1) // 2 + j


@njit(inline="always", cache=True)
def _band_solve(target, f0, lvl, w, g, n_levels):
    # walk the pieces of (I1) from x = 0 with value f0 = f_l(0); the root of the piece that
    # holds the target
    x0 = 0.0
    v0 = f0
    for _ in range(n_levels + 2):
        slope = w[_idx(lvl, lvl)]
        nxt = 1.0
        for j in range(lvl):
            q = _idx(lvl, j)
            s = g[q]
            if s <= x0:
                slope += w[q]
            elif s < nxt:
                nxt = s
        for i in range(lvl + 1, n_levels):
            q = _idx(i, lvl)
            s = g[q]
            if s > x0:
                slope += w[q]
                if s < nxt:
                    nxt = s
        v1 = v0 + slope * (nxt - x0)
        if v1 >= target or nxt >= 1.0:
            if slope > 0.0:
                x = x0 + (target - v0) / slope
                return min(max(x, x0), nxt)
            return x0
        x0 = nxt
        v0 = v1
    return x0


@njit(inline="always", cache=True)
def solve_step(target, lo, h, w, b, g, rho):
    """Input ``u`` whose output is ``target``; advances the states ``g`` in place (forward step).

    Parameters
    ----------
    target : float
        Desired output, output units.
    lo, h : float
        Grid start and band width, input units (transition 1).
    w : ndarray, shape (m,)
        Hysteron weights, satisfying (I2).
    b : float
        Output offset.
    g : ndarray, shape (m,)
        Hysteron states before this sample; overwritten with the states after it.
    rho : ndarray, shape (K,)
        Scratch.

    Returns
    -------
    u : float
        Input units; ``lo`` or ``lo + K h`` for a target beyond the model's reach.
    """
    n_levels = rho.shape[0]
    f_lo = b
    f_hi = edge_output(n_levels, w, b, g, n_levels)
    if target <= f_lo:
        u = lo
    elif target >= f_hi:
        u = lo + n_levels * h
    else:
        # band l with f(edge l) <= target < f(edge l + 1)
        a = 0
        c = n_levels
        fa = f_lo
        while c - a > 1:
            mid = (a + c) // 2
            fm = edge_output(mid, w, b, g, n_levels)
            if fm <= target:
                a = mid
                fa = fm
            else:
                c = mid
        x = _band_solve(target, fa, a, w, g, n_levels)
        u = lo + (a + x) * h
    preisach_step(u, lo, h, 1.0, w, b, g, rho)
    return u


@njit(inline="always", cache=True)
def preisach_map(u, state, params):
    """One sample of eqs. P1-P3 (:mod:`hystctl.models.compiled`);
    ``params = (lo, h, t, w, b, m)``, ``state = [g (m), rho (K, scratch)]``."""
    m = params[5]
    return preisach_step(u, params[0], params[1], params[2], params[3], params[4], state[:m],
                         state[m:])


@njit(inline="always", cache=True)
def preisach_map_solve(z, state, params):
    """The input whose output is ``z`` (:func:`solve_step`, transition 1)."""
    m = params[5]
    return solve_step(z, params[0], params[1], params[3], params[4], state[:m], state[m:])
