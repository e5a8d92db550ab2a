"""Analytical inverses of PI models (piezo paper eqs. 16–18) and rate-dependent PI (eqs. 19–21).

Classical PI (eqs. 16–18)
-------------------------
A PI model ``z = sum_i w_i p_{r_i}[u - u_b] + z_b`` with ``r_0 = 0`` and every cumulative
weight sum ``W_i = sum_{j<=i} w_j > 0`` has the exact inverse

.. math:: u = \\sum_i w'_i\\, p_{r'_i}[z - z_b] + u_b,\\quad
          r'_i = \\sum_{j\\le i} w_j (r_i - r_j),\\quad w'_0 = 1/w_0,\\quad
          w'_i = -w_i / (W_i W_{i-1})

which is again a PI model (its ``input_bias`` is the forward ``bias`` and vice versa).

Initial states: the identity ``forward(inverse(z)) = z`` holds to rounding whenever the two
models start from *consistent* states. A forward state ``p`` (operator values of
``u - u_b``) and an inverse state ``q`` (operator values of ``z - z_b``) are consistent when

.. math:: q_i = W_i\\, p_i + \\sum_{j>i} w_j\\, p_j

(:func:`pi_inverse_state`). Both papers' ``"zero"`` convention is consistent (``p = 0``,
``q = 0``), and so is ``"input"`` on both sides (``p_i = u(0) - u_b`` gives
``q_i = W_n (u(0) - u_b) = z(0) - z_b``, the inverse's own ``"input"`` state). Any other
forward history is matched by passing ``pi_inverse_state(model, p)`` as the inverse's state.

Rate-dependent PI (eqs. 19–21)
------------------------------
The forward RDPI model (:mod:`hystctl.models.rdpi`) weights its operators with
``w_i = k_i d + a_i`` where ``d`` is the backward difference ``(u(k) - u(k-1)) / dt``
(optionally low-pass filtered) *including the current sample*, so the map from ``u(k)`` to
``z(k)`` is implicit. The analytic inverse here is causal and open-loop:

1. the rate ``d̂(k)`` is the rate (same estimator as the forward model: backward difference,
   same filter) of the *rate-independent* inverse ``ů = PI_a^{-1}[z]`` (eqs. 16–18 with the
   zero-rate weights ``a``), which uses ``z`` up to and including sample ``k``;
2. eqs. 19–21 give ``r'_i(d̂)``, ``w'_i(d̂)``;
3. the inverse does not keep operator states at the changing thresholds ``r'(d̂)`` (they would
   be inconsistent as soon as the weights change); it keeps the *forward* operator states
   ``p`` and maps them each sample to the consistent inverse states ``q(d̂)`` (formula above),
   applies one play step of eq. 4 with thresholds ``r'(d̂)`` to ``z(k) - z_b`` and sums with
   ``w'(d̂)``.

So, at frozen weights, the output is the exact PI inverse, and
``forward(inverse(z))(k) - z(k) = (d(k) - d̂(k)) sum_i k_i p_i(k)``. With all slopes zero it
reduces to :func:`pi_inverse` (to rounding, 1e-12 in the tests).

Why not the rate of the inverse's own previous outputs (``d̂(k) = d(k-1)``)? That closes a
loop: an error in ``u(k)`` changes ``d(k)`` by ``1/dt`` times as much, and the next sample's
weights by ``k_i/dt``; the loop gain is about ``|sum_i k_i p_i| / (W dt)``, and above 1 it
diverges. Measured (piezo-like model, 10 kHz, 50 V sine with minor loops, slopes ``k * [1,
-0.5, 2, 1, 0.5, -1, 1.5]``): stable with errors 1e-5 .. 1e-3 of the range for k = 1e-8 ..
1e-7, diverging for k >= 1e-6 (gain ~3). The open-loop rate above cannot diverge.

Measured error of this scheme, max |forward(inverse(z)) - z| / range(z), same signal (the
k = 1e-7 row is checked by ``tests/unit/inverse/test_inverse.py``)::

    slopes k   rate term / weights   this inverse   zero-rate inverse (eqs. 16-18 at a)
    1e-8       5e-5                  1.6e-7         3.7e-5
    1e-7       5e-4                  2.0e-5         3.8e-4
    1e-6       5e-3                  2.1e-3         4.3e-3

The exact per-sample solve (:func:`hystctl.inverse.numerical_inverse`) reaches 1e-16 for
k <= 1e-7; see :mod:`hystctl.inverse.numerical` for its limits.

The state is the forward model's state (``m`` operator values, previous input, previous rate)
followed by the rate estimator's (``m`` operator values of ``ů``'s inverse, previous ``ů``,
previous ``d̂``); :func:`rdpi_analytic_state` builds it from a forward state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError, NotInvertibleError
from hystctl.inverse.check import check_pi_weights
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel, rate_step
from hystctl.operators import play_step

__all__ = [
    "pi_inverse_params",
    "pi_inverse",
    "pi_inverse_state",
    "rdpi_analytic",
    "rdpi_analytic_state",
]


def _flip(direction: str) -> str:
    return "inverse" if direction == "forward" else "forward"


def pi_inverse_params(thresholds, weights) -> tuple[np.ndarray, np.ndarray]:
    """Thresholds and weights of the inverse PI model (piezo eqs. 16–18).

    Parameters
    ----------
    thresholds : array_like, shape (m,)
        ``r_i`` in input units, ascending, ``r_0 = 0``.
    weights : array_like, shape (m,)
        ``w_i`` in output units per input unit; every cumulative sum must be > 0.

    Returns
    -------
    r_inv : ndarray, shape (m,)
        ``r'_i`` in output units (eq. 16).
    w_inv : ndarray, shape (m,)
        ``w'_i`` in input units per output unit (eqs. 17, 18).

    Raises
    ------
    NotInvertibleError
        ``r_0 != 0`` or a cumulative weight sum is ``<= 0`` (names the operator).
    """
    r = np.asarray(thresholds, dtype=float)
    w = np.asarray(weights, dtype=float)
    cw = check_pi_weights(r, w, what="pi")
    # eq. 16: r'_i = sum_{j<=i} w_j (r_i - r_j) = W_i r_i - sum_{j<=i} w_j r_j
    r_inv = cw * r - np.cumsum(w * r)
    r_inv[0] = 0.0
    w_inv = np.empty_like(w)
    w_inv[0] = 1.0 / w[0]  # eq. 17
    w_inv[1:] = -w[1:] / (cw[1:] * cw[:-1])  # eq. 18
    return r_inv, w_inv


def pi_inverse(model: PIModel) -> PIModel:
    """The exact inverse of a classical PI model, again a PI model (piezo eqs. 16–18).

    Parameters
    ----------
    model : PIModel
        Forward model, ``thresholds[0] == 0`` and every cumulative weight sum > 0.

    Returns
    -------
    PIModel
        Maps the output (e.g. um) back to the input (e.g. V): thresholds ``r'`` in output
        units, weights ``w'``, ``input_bias = model.bias``, ``bias = model.input_bias``; the
        direction is flipped and ``input``/``output`` are swapped. ``pi_inverse`` of the result
        gives back ``model`` (to rounding).

    Notes
    -----
    ``model.predict(pi_inverse(model).predict(z)[0])[0] == z`` to rounding when both start
    from consistent states: ``"zero"`` on both sides, ``"input"`` on both sides, or the
    inverse state :func:`pi_inverse_state` of the forward state (module docstring).
    """
    if not isinstance(model, PIModel):
        raise InputError(f"pi_inverse: expected a PIModel, got {type(model).__name__}")
    r_inv, w_inv = pi_inverse_params(model.thresholds, model.weights)
    return PIModel(
        thresholds=r_inv,
        weights=w_inv,
        bias=model.input_bias,
        input_bias=model.bias,
        direction=_flip(model.direction),
        input=model.output,
        output=model.input,
        notes=f"analytical inverse (piezo eqs. 16-18) of: {model.notes}" if model.notes
        else "analytical inverse (piezo eqs. 16-18)",
    )


def pi_inverse_state(model: PIModel, state) -> np.ndarray:
    """Operator state of ``pi_inverse(model)`` consistent with a state of ``model``.

    ``q_i = W_i p_i + sum_{j>i} w_j p_j`` with ``W_i`` the cumulative weight sums. Applied to
    ``pi_inverse(model)`` and ``q`` it gives back ``p`` (to rounding).

    Parameters
    ----------
    model : PIModel
    state : array_like, shape (m,)
        Operator values of ``model`` (of ``u - input_bias``), e.g. returned by its ``predict``.

    Returns
    -------
    q : ndarray, shape (m,)
        Operator values of the inverse (of ``z - bias``).
    """
    p = np.asarray(state, dtype=float)
    if p.shape != model.thresholds.shape:
        raise InputError(
            f"pi_inverse_state: state has shape {p.shape}, expected {model.thresholds.shape}"
        )
    return _consistent_state(model.weights, p)


def _consistent_state(w: np.ndarray, p: np.ndarray) -> np.ndarray:
    cw = np.cumsum(w)
    wp = w * p
    tail = np.concatenate([np.cumsum(wp[::-1])[::-1][1:], [0.0]])  # sum_{j>i} w_j p_j
    return cw * p + tail


@njit(cache=True)
def _rdpi_analytic_kernel(z, r, k, a, bias, dt, alpha, r0, w0, st):
    n = z.shape[0]
    m = r.shape[0]
    out = np.empty(n)
    st = st.copy()
    p = st[:m]  # forward operator states (views: updated in place)
    q0 = st[m + 2:2 * m + 2]  # states of the rate-independent inverse (weights a)
    u_prev = st[m]
    d_prev = st[m + 1]
    us_prev = st[2 * m + 2]
    ds_prev = st[2 * m + 3]
    w = np.empty(m)
    cw = np.empty(m)
    q = np.empty(m)
    for t in range(n):
        x = z[t] - bias
        # causal rate estimate: the rate of the rate-independent inverse of z (eqs. 16-18 with
        # w = a), which uses z up to this sample and none of this inverse's own outputs
        us = 0.0
        for i in range(m):
            q0[i] = play_step(x, r0[i], q0[i])
            us += w0[i] * q0[i]
        dh = rate_step(us, us_prev, ds_prev, dt, alpha)
        us_prev = us
        ds_prev = dh
        acc = 0.0
        for i in range(m):
            w[i] = k[i] * dh + a[i]
            acc += w[i]
            cw[i] = acc
            if acc <= 0.0:
                # eqs. 19-21 do not exist at this rate: report the sample and the operator
                return out, st, t, i, dh
        # forward operator states -> consistent inverse states at the current weights
        tail = 0.0
        for i in range(m - 1, -1, -1):
            q[i] = cw[i] * p[i] + tail
            tail += w[i] * p[i]
        u = 0.0
        wr = 0.0
        for i in range(m):
            wr += w[i] * r[i]
            if i == 0:
                ri = 0.0
                wi = 1.0 / w[0]  # eq. 20
            else:
                ri = cw[i] * r[i] - wr  # eq. 19
                wi = -w[i] / (cw[i] * cw[i - 1])  # eq. 21
            u += wi * play_step(x, ri, q[i])
        for i in range(m):
            p[i] = play_step(u, r[i], p[i])
        d = rate_step(u, u_prev, d_prev, dt, alpha)
        out[t] = u
        u_prev = u
        d_prev = d
        st[m] = u_prev
        st[m + 1] = d_prev
        st[2 * m + 2] = us_prev
        st[2 * m + 3] = ds_prev
    return out, st, -1, -1, 0.0


def rdpi_analytic_state(model: RDPIModel, state) -> np.ndarray:
    """Full state of the analytic RDPI inverse from a forward RDPI state (or itself).

    The analytic inverse's state is the forward model's state (``m`` operators, previous
    input, previous rate) followed by the state of the rate-independent inverse that supplies
    the rate estimate (``m`` operators, its previous output and rate). From a forward state
    alone the latter is the consistent state at the zero-rate weights ``a``.
    """
    st = np.array(state, dtype=float).ravel()
    m = model.n_operators
    if st.size == 2 * m + 4:
        return st
    if st.size != m + 2:
        raise InputError(
            f"rdpi inverse: state has {st.size} values, expected {m + 2} (the rdpi model's "
            f"state) or {2 * m + 4} (the analytic inverse's own state)"
        )
    q0 = _consistent_state(model.weights, st[:m])
    return np.concatenate([st, q0, st[m:m + 2]])


def rdpi_analytic(model: RDPIModel, z, *, dt: float, state) -> tuple[np.ndarray, np.ndarray]:
    """Causal analytic inverse of a rate-dependent PI model (eqs. 19–21), one run.

    Parameters
    ----------
    model : RDPIModel
        Forward model; ``thresholds[0] == 0``.
    z : ndarray, shape (n,)
        Desired output in the model's output units.
    dt : float
        Sample time in s.
    state : ndarray, shape (m + 2,) or (2 m + 4,)
        Forward model state (operator values, previous input, previous rate), optionally
        followed by the rate estimator's state (:func:`rdpi_analytic_state`).

    Returns
    -------
    u : ndarray, shape (n,)
        Input in the model's input units.
    state : ndarray, shape (2 m + 4,)
        State after the run (its first ``m + 2`` values are the forward model's state).

    Raises
    ------
    NotInvertibleError
        At some sample a cumulative dynamic weight sum is ``<= 0`` (names sample, rate,
        operator).
    """
    check_pi_weights(model.thresholds, model.weights, what="rdpi (at zero rate)")
    r0, w0 = pi_inverse_params(model.thresholds, model.weights)
    z = np.ascontiguousarray(z, dtype=float)
    u, st, bad_t, bad_i, rate = _rdpi_analytic_kernel(
        z, model.thresholds, model.slopes, model.weights, model.bias, float(dt),
        model.alpha(float(dt)), r0, w0, rdpi_analytic_state(model, state),
    )
    if bad_t >= 0:
        cw = np.cumsum(model.weights_at(rate))
        raise NotInvertibleError(
            f"rdpi inverse: at sample {bad_t} (rate du/dt = {rate:.6g} input units/s) operator "
            f"{bad_i + 1} (r = {model.thresholds[bad_i]:g}): cumulative dynamic weight sum "
            f"{cw[bad_i]:.6g} <= 0, so eqs. 19-21 have no inverse there; keep the reference's "
            "rate within the range where every cumulative sum of k_i*rate + a_i is positive"
        )
    return u, st
