"""Play (backlash) and one-sided play operators: pure compiled kernels with explicit state.

Two operators, as the papers define them, for a threshold ``r >= 0`` and the previous operator
value ``s`` (the *state*):

* symmetric play, piezo paper eq. (4)::

      p(k) = max(u(k) - r, min(u(k) + r, p(k-1)))

* one-sided play, DEA paper eq. (3)::

      F(k) = max(u(k) - r, min(u(k), F(k-1)))

  (it follows the input down at once and lags it by ``r`` on the way up; for ``r = 0`` it
  equals its input).

Initial state conventions
-------------------------
``"zero"``
    Both papers: the value before the first sample is 0, so ``p(0) = max(u(0) - r,
    min(u(0) + r, 0))`` (piezo eq. 4) and ``F(0) = max(u(0) - r, min(u(0), 0))`` (DEA eq. 3).
``"input"``
    The operator is relaxed at the first input sample (state = ``u(0)``), so every operator
    output starts equal to ``u(0)``: no memory of an earlier excursion.
an array
    Continue from a given state, e.g. the ``state`` returned by an earlier call: a run split in
    two pieces gives exactly the same output as one call on the whole input.

Every kernel takes ``state`` in and returns the new state; none keeps hidden state. The
scalar steps (:func:`play_step`, :func:`one_sided_step`, :func:`op_step`) are compiled
``inline`` so that other compiled code (inverses, models, controllers, the loops) composes them
without call overhead; every compiled play operator in hystctl is one of these three.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError

__all__ = [
    "play_step",
    "one_sided_step",
    "op_step",
    "play",
    "one_sided_play",
    "play_sum",
    "one_sided_play_sum",
    "initial_state",
    "check_thresholds",
]

KINDS = ("play", "one_sided")


@njit(inline="always", cache=True)
def play_step(u: float, r: float, s: float) -> float:
    """One sample of the symmetric play operator (piezo eq. 4)."""
    return max(u - r, min(u + r, s))


@njit(inline="always", cache=True)
def one_sided_step(u: float, r: float, s: float) -> float:
    """One sample of the one-sided play operator (DEA eq. 3)."""
    return max(u - r, min(u, s))


@njit(inline="always", cache=True)
def op_step(u: float, r: float, s: float, one_sided: bool) -> float:
    """One sample of either operator: one-sided (DEA eq. 3) or symmetric (piezo eq. 4)."""
    if one_sided:
        return one_sided_step(u, r, s)
    return play_step(u, r, s)


@njit(cache=True)
def _play_matrix(u, r, s, one_sided):
    n = u.shape[0]
    m = r.shape[0]
    out = np.empty((n, m))
    s = s.copy()
    for k in range(n):
        uk = u[k]
        if one_sided:
            for j in range(m):
                s[j] = one_sided_step(uk, r[j], s[j])
                out[k, j] = s[j]
        else:
            for j in range(m):
                s[j] = play_step(uk, r[j], s[j])
                out[k, j] = s[j]
    return out, s


@njit(cache=True)
def _play_weighted(u, r, w, s, one_sided):
    n = u.shape[0]
    m = r.shape[0]
    out = np.empty(n)
    s = s.copy()
    for k in range(n):
        uk = u[k]
        acc = 0.0
        if one_sided:
            for j in range(m):
                s[j] = one_sided_step(uk, r[j], s[j])
                acc += w[j] * s[j]
        else:
            for j in range(m):
                s[j] = play_step(uk, r[j], s[j])
                acc += w[j] * s[j]
        out[k] = acc
    return out, s


def check_thresholds(r, *, name: str = "thresholds") -> np.ndarray:
    """Return thresholds as a float array, or raise naming what is wrong.

    Thresholds must be finite, non-negative and strictly increasing.
    """
    r = np.atleast_1d(np.asarray(r, dtype=float))
    if r.ndim != 1 or r.size == 0:
        raise InputError(f"{name}: expected a non-empty list of numbers, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise InputError(f"{name}: every threshold must be a finite number, got {r.tolist()}")
    if np.any(r < 0):
        raise InputError(f"{name}: thresholds must be >= 0, got {r.tolist()}")
    if np.any(np.diff(r) <= 0):
        raise InputError(f"{name}: thresholds must be strictly increasing, got {r.tolist()}")
    return r


def initial_state(r, u0: float = 0.0, convention="zero") -> np.ndarray:
    """Operator state before the first sample.

    Parameters
    ----------
    r : array_like, shape (m,)
        Thresholds, in input units.
    u0 : float
        First input sample (used by the ``"input"`` convention), in input units.
    convention : {"zero", "input"} or array_like, shape (m,)
        See the module docstring. An array is returned as a copy after a shape check.

    Returns
    -------
    state : ndarray, shape (m,)
    """
    r = np.asarray(r, dtype=float)
    if isinstance(convention, str):
        if convention == "zero":
            return np.zeros(r.shape[0])
        if convention == "input":
            return np.full(r.shape[0], float(u0))
        raise InputError(
            f"initial state: unknown convention {convention!r}; valid: 'zero', 'input' or an array"
        )
    s = np.array(convention, dtype=float).ravel()
    if s.shape != r.shape:
        raise InputError(
            f"initial state: expected {r.shape[0]} values (one per threshold), got {s.size}"
        )
    if not np.all(np.isfinite(s)):
        raise InputError("initial state: every value must be finite")
    return s


def _prepare(u, r, state):
    u = np.ascontiguousarray(u, dtype=float)
    if u.ndim != 1:
        raise InputError(f"input: expected a 1-D signal, got shape {u.shape}")
    r = np.ascontiguousarray(check_thresholds(r))
    if state is None:
        state = "zero"
    s = initial_state(r, u[0] if u.size else 0.0, state)
    return u, r, s


def play(u, r, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric play operators (piezo eq. 4) for many thresholds at once.

    Parameters
    ----------
    u : array_like, shape (n,)
        Input samples, in input units (e.g. V).
    r : array_like, shape (m,)
        Thresholds, same units, sorted ascending, ``>= 0``.
    state : {"zero", "input"} or array_like, shape (m,), optional
        Initial state (module docstring); default ``"zero"`` as in the paper.

    Returns
    -------
    p : ndarray, shape (n, m)
        Operator outputs, same units as ``u``.
    state : ndarray, shape (m,)
        Final state; pass it back to continue the run.
    """
    u, r, s = _prepare(u, r, state)
    return _play_matrix(u, r, s, False)


def one_sided_play(u, r, state=None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided play operators (DEA eq. 3) for many thresholds at once.

    Parameters and returns as :func:`play`.
    """
    u, r, s = _prepare(u, r, state)
    return _play_matrix(u, r, s, True)


def play_sum(u, r, w, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted sum of symmetric plays, ``sum_i w_i p_{r_i}[u]`` (piezo eq. 5), without the matrix.

    Parameters
    ----------
    u : array_like, shape (n,)
    r, w : array_like, shape (m,)
        Thresholds and weights.
    state : optional
        As :func:`play`.

    Returns
    -------
    z : ndarray, shape (n,)
    state : ndarray, shape (m,)
    """
    u, r, s = _prepare(u, r, state)
    w = np.ascontiguousarray(w, dtype=float)
    return _play_weighted(u, r, w, s, False)


def one_sided_play_sum(u, r, w, state=None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted sum of one-sided plays, ``sum_i a_i F_{r_i}[u]`` (DEA eq. 4), without the matrix."""
    u, r, s = _prepare(u, r, state)
    w = np.ascontiguousarray(w, dtype=float)
    return _play_weighted(u, r, w, s, True)
