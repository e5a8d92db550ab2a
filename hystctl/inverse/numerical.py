"""Exact numerical inverses: per-sample solves on the forward model's own operator state.

* PI and MPIM: :func:`hystctl.inverse.kernels.solve_step` at every sample finds the input
  whose output equals the target and advances the operator states exactly as the forward model
  does, so ``forward(numerical_inverse(z)) == z`` to rounding for any history (given the
  same initial state).
* Rate-dependent PI: the forward weights ``k_i d + a_i`` use the backward-difference rate
  ``d(k) = d(k-1) + alpha ((u(k) - u(k-1))/dt - d(k-1))`` *including* ``u(k)``, so at each
  sample ``z(k) = f(u(k))`` is implicit. For fixed operator states ``f`` is piecewise
  *quadratic* in ``u(k)`` (a linear rate times piecewise-linear operators), with breakpoints at
  ``s_i ± r_i``. The kernel forms every piece's quadratic exactly (in the increment
  ``u(k) - u(k-1)``, which keeps it well conditioned), takes the roots that lie on their
  piece, and polishes the chosen one with Newton steps on the forward model's own arithmetic.
  The quadratic can have two roots (a large slope-weighted rate can make ``f`` non-monotone);
  the kernel takes the root nearest the linear extrapolation ``u(k-1) + dt d(k-1)`` of the
  input -- the smooth continuation of the run. No root means the target is unreachable at
  that sample: :class:`NotInvertibleError` names it.

  Limits (measured, piezo-like model at 10 kHz, see :mod:`hystctl.inverse.analytic`): the
  exact inverse is itself a dynamic system -- with ``alpha = 1`` the per-sample equation is
  the implicit Euler step of ``du/dt = (z - A(u)) / K``, ``K = sum_i k_i p_i`` -- which is
  unstable where ``K < 0``. For small slopes (``k <= 1e-7`` there) it recovers the input to
  1e-14; for ``k = 1e-6`` it satisfies ``forward(u) = z`` to 1e-9 of the range while ``u``
  runs away from the input that produced ``z`` (another solution of the same equations).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hystctl.errors import InputError, NotInvertibleError
from hystctl.inverse.families import family_inverse, family_state
from hystctl.inverse.kernels import solve_sequence, solve_step
from hystctl.models.base import HysteresisModel
from hystctl.models.mpim import MPIM
from hystctl.models.pi import PIModel
from hystctl.models.rdpi import RDPIModel, rate_step
from hystctl.operators import play_step

__all__ = ["numerical_inverse", "relaxed_input", "forward_state", "OPERATOR_KINDS"]

#: the kinds this module solves with its own kernels; every other kind brings its compiled
#: solve (:mod:`hystctl.inverse.families`)
OPERATOR_KINDS = ("pi", "mpim", "rdpi")


@njit(cache=True)
def _rdpi_f(u, u_prev, d_prev, dt, alpha, r, k, a, bias, s):
    # forward RDPI output at input u from states s (same arithmetic as the forward kernel)
    d = rate_step(u, u_prev, d_prev, dt, alpha)
    acc = bias
    for j in range(r.shape[0]):
        acc += (k[j] * d + a[j]) * play_step(u, r[j], s[j])
    return acc


@njit(cache=True)
def _rdpi_numerical_kernel(z, r, k, a, bias, dt, alpha, st):
    n = z.shape[0]
    m = r.shape[0]
    out = np.empty(n)
    st = st.copy()
    s = st[:m]
    u_prev = st[m]
    d_prev = st[m + 1]
    br = np.empty(2 * m + 2)
    for t in range(n):
        first = u_prev != u_prev
        ref = 0.0 if first else u_prev
        e0 = 0.0 if first else d_prev * (1.0 - alpha)  # rate = e0 + e1 * delta
        e1 = 0.0 if first else alpha / dt
        anchor = 0.0 if first else d_prev * dt  # extrapolated increment
        # breakpoints in the increment delta = u - ref
        for i in range(m):
            br[2 * i] = s[i] - r[i] - ref
            br[2 * i + 1] = s[i] + r[i] - ref
        nb = 2 * m
        bs = np.sort(br[:nb])
        best = np.nan
        bestdist = np.inf
        bslope = 0.0
        scale = 1.0 + abs(anchor)
        for j in range(nb + 1):
            lo = -np.inf if j == 0 else bs[j - 1]
            hi = np.inf if j == nb else bs[j]
            if hi < lo:
                continue
            if j == 0:
                mid = hi - 1.0
            elif j == nb:
                mid = lo + 1.0
            else:
                mid = 0.5 * (lo + hi)
            # piece: P_i = c_i delta + e_i
            qa = 0.0
            qb = 0.0
            qc = bias - z[t]
            for i in range(m):
                li = s[i] - r[i] - ref
                ui = s[i] + r[i] - ref
                if mid <= li:
                    ci = 1.0
                    ei = ref + r[i]
                elif mid >= ui:
                    ci = 1.0
                    ei = ref - r[i]
                else:
                    ci = 0.0
                    ei = s[i]
                w0 = k[i] * e0 + a[i]
                qa += e1 * k[i] * ci
                qb += w0 * ci + k[i] * e1 * ei
                qc += w0 * ei
            tol = 1e-12 * (scale + abs(lo if np.isfinite(lo) else 0.0)
                           + abs(hi if np.isfinite(hi) else 0.0))
            nr = 0
            x1 = np.nan
            x2 = np.nan
            if qa == 0.0:
                if qb != 0.0:
                    x1 = -qc / qb
                    nr = 1
            else:
                disc = qb * qb - 4.0 * qa * qc
                if disc >= 0.0:
                    sq = np.sqrt(disc)
                    qq = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)
                    if qq != 0.0:
                        x1 = qq / qa
                        x2 = qc / qq
                        nr = 2
                    else:
                        x1 = 0.0
                        nr = 1
            for c in range(nr):
                x = x1 if c == 0 else x2
                if lo - tol <= x <= hi + tol:
                    dist = abs(x - anchor)
                    if dist < bestdist:
                        bestdist = dist
                        best = x
                        bslope = 2.0 * qa * x + qb
        if best != best:
            st[m] = u_prev
            st[m + 1] = d_prev
            return out, st, t
        u = ref + best
        # polish on the forward model's own arithmetic
        if bslope != 0.0:
            for _ in range(3):
                f = _rdpi_f(u, u_prev, d_prev, dt, alpha, r, k, a, bias, s) - z[t]
                if f == 0.0:
                    break
                un = u - f / bslope
                fn = _rdpi_f(un, u_prev, d_prev, dt, alpha, r, k, a, bias, s) - z[t]
                if abs(fn) >= abs(f):
                    break
                u = un
        for i in range(m):
            s[i] = play_step(u, r[i], s[i])
        d = rate_step(u, u_prev, d_prev, dt, alpha)
        out[t] = u
        u_prev = u
        d_prev = d
    st[m] = u_prev
    st[m + 1] = d_prev
    return out, st, -1


def _scale(model: HysteresisModel) -> float:
    r_max = float(model.thresholds[-1])
    return r_max if r_max > 0.0 else 1.0


def relaxed_input(model: HysteresisModel, z0: float) -> float:
    """Input ``u0`` whose output is ``z0`` with every operator relaxed at ``u0`` (``"input"``).

    With the ``"input"`` convention all operators start equal to the first input, so the
    first output lies on the model's relaxed curve: ``W_n (u0 - u_b) + z_b`` (PI),
    ``g1 u0^3 + (g2 + sum a) u0 + g3`` (MPIM), ``sum(a) u0 + z_b`` (RDPI, zero first rate).
    """
    if isinstance(model, PIModel):
        return model.input_bias + (z0 - model.bias) / float(np.sum(model.weights))
    if isinstance(model, RDPIModel):
        return (z0 - model.bias) / float(np.sum(model.weights))
    if isinstance(model, MPIM):
        g1, g2, g3 = (float(x) for x in model.poly)
        empty = np.zeros(0)
        c1 = g2 + float(np.sum(model.weights))
        u0 = float(solve_step(z0, 0.0, empty, empty, g1, c1, g3, np.zeros(0), True,
                              _scale(model)))
        if not abs(g1 * u0**3 + c1 * u0 + g3 - z0) <= 1e-9 * max(1.0, abs(z0)):
            raise NotInvertibleError(
                f"mpim inverse: initial state 'input': the first target {z0:.6g} is not on "
                "the model's relaxed curve g1 y^3 + (g2 + sum a) y + g3 within its rising part"
            )
        return u0
    raise InputError(f"relaxed_input: unsupported model kind {model.kind!r}")


def forward_state(model: HysteresisModel, z0: float, state) -> np.ndarray:
    """Forward-model state for a convention (``"zero"``, ``"input"``) or a given array.

    ``"input"`` relaxes the operators at the input that produces the first target ``z0``
    (:func:`relaxed_input`). An array is the forward model's state, optionally followed (PI,
    MPIM) by the previous solution used as the solver's starting guess. The families of
    :mod:`hystctl.inverse.families` take their forward state only.
    """
    if model.kind not in OPERATOR_KINDS:
        return family_state(model, z0, state)
    if state is None or isinstance(state, str):
        conv = state or "zero"
        u0 = relaxed_input(model, z0) if conv == "input" else 0.0
        return model.initial_state(u0, conv)
    st = np.array(state, dtype=float).ravel()
    n_fwd = model.initial_state(0.0, "zero").size
    if st.size not in (n_fwd, n_fwd + (0 if isinstance(model, RDPIModel) else 1)):
        raise InputError(
            f"numerical_inverse: state has {st.size} values, expected {n_fwd} (the {model.kind} "
            "model's state)" + ("" if isinstance(model, RDPIModel) else f" or {n_fwd + 1} "
                                "(that state and the previous solution)")
        )
    return st


def numerical_inverse(
    model: HysteresisModel, z, *, dt: float | None = None, state=None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact inverse of a forward model by a per-sample solve on its operator state.

    Parameters
    ----------
    model : HysteresisModel
        The model to invert (its output units in, its input units out): PI, MPIM and RDPI
        here, every other kind through its compiled solve
        (:func:`hystctl.inverse.families.family_inverse`).
    z : array_like, shape (n,)
        Desired model output, in the model's output units.
    dt : float, optional
        Sample time in s; required for RDPI.
    state : {"zero", "input"} or ndarray, optional
        Initial state: a convention (default ``"zero"``, the papers'; ``"input"`` relaxes the
        operators at the input that gives ``z[0]``), or the forward model's state (e.g. from
        ``model.predict``), or the state returned by an earlier call.

    Returns
    -------
    u : ndarray, shape (n,)
        Input in the model's input units; ``model.predict(u, dt=dt, state=s0)[0] == z`` to
        rounding, ``s0`` being the forward state the run started from.
    state : ndarray
        PI/MPIM: the forward operator state followed by the last solution in operator
        coordinates (``u - input_bias`` for PI; shape (m+1,));
        RDPI: the forward state (shape (m+2,)). Pass it back to continue the run; the
        result is identical to one call on the whole target.

    Raises
    ------
    NotInvertibleError
        RDPI: a target that no input reaches at some sample (names the sample).
    """
    z = np.ascontiguousarray(z, dtype=float)
    if z.ndim != 1 or z.size == 0:
        raise InputError(f"numerical_inverse: expected a non-empty 1-D target, got {z.shape}")
    if not np.all(np.isfinite(z)):
        raise InputError("numerical_inverse: the target contains NaN or infinite values")
    if model.kind not in OPERATOR_KINDS:
        return family_inverse(model, z, state)
    st = forward_state(model, float(z[0]), state)
    m = model.n_operators
    if isinstance(model, RDPIModel):
        if dt is None or not np.isfinite(dt) or dt <= 0:
            raise InputError("numerical_inverse: rdpi needs a sample time dt > 0 (s)")
        u, st, bad = _rdpi_numerical_kernel(
            z, model.thresholds, model.slopes, model.weights, model.bias, float(dt),
            model.alpha(float(dt)), st,
        )
        if bad >= 0:
            raise NotInvertibleError(
                f"rdpi numerical inverse: no input reaches the target z[{bad}] = {z[bad]:.6g} "
                "at that sample (the rate-dependent weights cannot produce it from the current "
                "operator states); the target is outside the model's reach"
            )
        return u, st
    if isinstance(model, PIModel):
        g1, g2, g3 = 0.0, 0.0, model.bias
        one_sided, shift = False, model.input_bias
    elif isinstance(model, MPIM):
        g1, g2, g3 = (float(x) for x in model.poly)
        one_sided, shift = True, 0.0
    else:
        raise InputError(
            f"numerical_inverse: unsupported model kind {model.kind!r}; valid: pi, mpim, rdpi"
        )
    ops = np.ascontiguousarray(st[:m])
    if st.size == m + 1 and np.isfinite(st[m]):
        v0 = float(st[m])
    else:
        # the zero-threshold operator's state is the previous input (r_0 = 0 in every
        # invertible model); only the speed depends on the guess, not the result
        v0 = float(ops[0])
    x, ops = solve_sequence(z, model.thresholds, model.weights, g1, g2, g3, ops, one_sided,
                            _scale(model), v0)
    u = x + shift
    return u, np.concatenate([ops, [x[-1]]])
