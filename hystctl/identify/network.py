"""Training the coupling network of eq. 8: L-BFGS (default) or the paper's steepest descent.

Both methods fit the same network (:class:`~hystctl.models.CouplingNetwork`: two inputs
``(u, F)``, ``n`` logistic hidden units, a linear output) to the same data, with the inputs
scaled to [-1, 1] as MATLAB's ``mapminmax`` (the scaling becomes part of the model),
minimizing the paper's performance function ``E = (1/n) sum (y_i - Lambda_i)^2`` (eq. 12's
``E(k)``) plus a small penalty ``alpha |theta|^2`` on every coefficient, biases included:

``form="product"`` (default)
    ``lambda = (u / U)(F / P) N(u, F)``: zero whenever ``u = 0`` or ``F = 0``, the paper's own
    definition ``lambda = z(u, F) - z(u, 0) - z(0, F)`` (:mod:`hystctl.models.network`).
``form="plain"``
    eq. 8 as printed.

``"lbfgs"`` (default)
    scipy's L-BFGS-B on the whole batch with the exact gradient, run until the largest
    gradient component is below ``gtol`` (not to an iteration cap: a cap stops a non-convex
    descent at a point that depends on the last bits of the arithmetic, so another BLAS kernel
    stopped elsewhere), from ``restarts`` seeded Glorot-uniform initializations; the restart
    with the lowest ``E`` is kept, ties within 1e-9 relative going to the lowest restart index
    (a rule that does not depend on the rounding), then polished by Newton steps to the
    stationary point itself. The penalty makes each minimum isolated (every direction has a
    curvature of at least ``2 alpha``): without it a saturated or unused hidden unit is a flat
    valley (its bias, or its weights once its output weight is 0) along which the end point
    wanders with the rounding while the in-sample error does not move.
``"sdbp"``
    the paper's steepest-descent back-propagation (eq. 12): ``x(k+1) = x(k) - alpha g(k)``
    on the whole batch with the learning rate ``alpha = 0.01`` (the paper's default), from
    the first restart's initialization, for ``max_iter`` epochs or until ``E`` falls below
    ``goal``. Kept for comparison: :class:`TrainResult` records the error reached, the
    iterations and the time of either method.

The loss and its gradient are :func:`loss_and_gradient` (one function for both methods).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from hystctl.errors import InputError
from hystctl.models.base import Signal
from hystctl.models.network import FORMS, CouplingNetwork

__all__ = ["TRAINING", "TrainResult", "train_network", "minmax_scaling", "loss_and_gradient"]

#: training methods of :func:`train_network`
TRAINING = ("lbfgs", "sdbp")

#: the weight penalty of :func:`train_network` (on the scaled problem, whose output is O(1))
ALPHA = 1e-5


@dataclass
class TrainResult:
    """A trained network and how it was reached.

    Attributes
    ----------
    model_ : CouplingNetwork
    method : str
        ``"lbfgs"`` or ``"sdbp"``.
    mse_scaled : float
        The performance function ``E`` on the scaled output (what both methods minimize).
    rms, max_abs, min_abs, mean_abs : float
        Training errors in output units.
    iterations : int
        Iterations (L-BFGS, of the restart kept) or epochs (steepest descent) run.
    seconds : float
        Wall time of the training.
    converged : bool
        L-BFGS: the kept restart's largest gradient component is below ``gtol``; steepest
        descent: reached ``goal``.
    grad_max : float
        The largest component of the loss gradient at the end (scaled problem).
    restarts : list of float
        L-BFGS: the loss ``E + penalty`` each restart reached, in restart order.
    """

    model_: CouplingNetwork
    method: str
    mse_scaled: float
    rms: float
    max_abs: float
    min_abs: float
    mean_abs: float
    iterations: int
    seconds: float
    converged: bool
    grad_max: float = float("nan")
    restarts: tuple = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the ``fit:`` block of the network's model file)."""
        return {"method": self.method, "mse_scaled": float(self.mse_scaled),
                "rms": float(self.rms), "max_abs": float(self.max_abs),
                "min_abs": float(self.min_abs), "mean_abs": float(self.mean_abs),
                "iterations": int(self.iterations), "seconds": float(self.seconds),
                "converged": bool(self.converged), "n_hidden": self.model_.n_hidden,
                "form": self.model_.form, "grad_max": float(self.grad_max),
                "restarts": [float(v) for v in self.restarts]}


def minmax_scaling(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(offset, scale)`` mapping each column of ``x`` onto [-1, 1] (mapminmax)."""
    lo, hi = x.min(axis=0), x.max(axis=0)
    scale = (hi - lo) / 2.0
    scale = np.where(scale > 0, scale, 1.0)
    return (hi + lo) / 2.0, scale


def _check(u, F, y) -> tuple[np.ndarray, np.ndarray]:
    try:
        x = np.column_stack([np.asarray(u, dtype=float).ravel(),
                             np.asarray(F, dtype=float).ravel()])
        y = np.asarray(y, dtype=float).ravel()
    except ValueError:
        raise InputError("network: u, F and the target must have the same length") from None
    if x.shape[0] != y.size or y.size < 10:
        raise InputError(f"network: u, F and the target need the same length >= 10, got "
                         f"{x.shape[0]} and {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InputError("network: the training data contain NaN or infinite values")
    return x, y


def _unpack(theta, h):
    w1 = theta[:2 * h].reshape(h, 2)
    b1 = theta[2 * h:3 * h]
    w2 = theta[3 * h:4 * h]
    return w1, b1, w2, theta[4 * h]


@njit(cache=True)
def _loss_grad(theta, xs, factor, ys, h, alpha, grad):
    # one pass over the samples, no BLAS call: the same sums in the same order on every CPU
    m = ys.size
    loss = 0.0
    for i in range(grad.size):
        grad[i] = 0.0
    a = np.empty(h)
    for n in range(m):
        acc = theta[4 * h]
        for j in range(h):
            z = theta[2 * j] * xs[n, 0] + theta[2 * j + 1] * xs[n, 1] + theta[2 * h + j]
            a[j] = 1.0 / (1.0 + math.exp(-z))
            acc += theta[3 * h + j] * a[j]
        r = factor[n] * acc - ys[n]
        loss += r * r
        g_n = 2.0 * r * factor[n]
        grad[4 * h] += g_n
        for j in range(h):
            grad[3 * h + j] += a[j] * g_n
            g_z = g_n * theta[3 * h + j] * a[j] * (1.0 - a[j])
            grad[2 * j] += g_z * xs[n, 0]
            grad[2 * j + 1] += g_z * xs[n, 1]
            grad[2 * h + j] += g_z
    pen = 0.0
    for i in range(grad.size):
        grad[i] = grad[i] / m + 2.0 * alpha * theta[i]
        pen += theta[i] * theta[i]
    return loss / m + alpha * pen


def loss_and_gradient(theta, xs, factor, ys, n_hidden: int, alpha: float):
    """The training loss and its exact gradient.

    Parameters
    ----------
    theta : ndarray, shape (4 n + 1,)
        ``W`` (n x 2, row-major), hidden biases (n), output weights (n), output bias.
    xs : ndarray, shape (m, 2)
        Scaled inputs in [-1, 1].
    factor : ndarray, shape (m,)
        The output factor: 1 (plain form) or ``(u / U)(F / P)`` (product form).
    ys : ndarray, shape (m,)
        Scaled target.
    n_hidden : int
    alpha : float
        Penalty on every coefficient (weights and biases).

    Returns
    -------
    (float, ndarray)
        ``E + alpha |theta|^2`` with ``E = mean((factor N - ys)^2)`` (eq. 12), and its
        gradient in ``theta``'s layout.
    """
    theta = np.ascontiguousarray(theta, dtype=float)
    grad = np.empty_like(theta)
    loss = _loss_grad(theta, xs, factor, ys, int(n_hidden), float(alpha), grad)
    return loss, grad


def _glorot(rng, h) -> np.ndarray:
    """Glorot-uniform weights and biases (bound ``sqrt(2 / (fan_in + fan_out))``, as for a
    logistic layer)."""
    b_in = np.sqrt(2.0 / (2 + h))
    b_out = np.sqrt(2.0 / (h + 1))
    return np.concatenate([rng.uniform(-b_in, b_in, 3 * h), rng.uniform(-b_out, b_out, h + 1)])


def _sdbp(theta, xs, factor, ys, h, lr, max_iter, goal):
    e = np.inf
    it = 0
    for epoch in range(1, max_iter + 1):
        it = epoch
        e, g = loss_and_gradient(theta, xs, factor, ys, h, 0.0)
        if e <= goal:
            break
        theta = theta - lr * g  # eq. 12
    e, g = loss_and_gradient(theta, xs, factor, ys, h, 0.0)
    return theta, it, e, float(np.max(np.abs(g))), e <= goal


def _lbfgs(theta, xs, factor, ys, h, alpha, max_iter, gtol):
    from scipy.optimize import minimize

    res = minimize(loss_and_gradient, theta, args=(xs, factor, ys, h, alpha), jac=True,
                   method="L-BFGS-B",
                   options={"maxiter": max_iter, "maxfun": 4 * max_iter, "gtol": gtol,
                            "ftol": 0.0, "maxcor": 20})
    loss, g = loss_and_gradient(res.x, xs, factor, ys, h, alpha)
    g_max = float(np.max(np.abs(g)))
    return res.x, int(res.nit), loss, g_max, g_max <= gtol


def _polish(theta, xs, factor, ys, h, alpha, steps: int = 8):
    """Newton steps from an L-BFGS end point to the minimum itself (module docstring).

    L-BFGS stops where the gradient is small, not where it is zero; along the flattest
    direction of the minimum (curvature about ``2 alpha``) that end point still moves with the
    rounding of the path. Newton's method with the Hessian (central differences of the exact
    gradient) converges quadratically to the stationary point, which does not depend on the
    path. A step is kept only if it does not raise the loss beyond rounding.
    """
    loss, g = loss_and_gradient(theta, xs, factor, ys, h, alpha)
    n = theta.size
    for _ in range(steps):
        eps = 1e-6 * (1.0 + np.abs(theta))
        hess = np.empty((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = eps[i]
            hess[:, i] = (loss_and_gradient(theta + e, xs, factor, ys, h, alpha)[1]
                          - loss_and_gradient(theta - e, xs, factor, ys, h, alpha)[1]) / (
                2.0 * eps[i])
        hess = 0.5 * (hess + hess.T)
        try:
            step = np.linalg.solve(hess, g)
        except np.linalg.LinAlgError:
            break
        trial = theta - step
        loss_t, g_t = loss_and_gradient(trial, xs, factor, ys, h, alpha)
        if not loss_t <= loss * (1.0 + 1e-12):
            break
        theta, loss, g = trial, loss_t, g_t
        if np.max(np.abs(step)) <= 1e-13 * (1.0 + np.max(np.abs(theta))):
            break
    return theta, loss, float(np.max(np.abs(g)))


def train_network(u, F, y, *, n_hidden: int = 6, method: str = "lbfgs", seed: int = 0,
                  max_iter: int | None = None, learning_rate: float = 0.01, goal: float = 0.0,
                  gtol: float = 1e-9, restarts: int = 6, alpha: float = ALPHA,
                  form: str = "product", output: Signal | None = None) -> TrainResult:
    """Fit the coupling network ``lambda(u, F)`` of eq. 8 to data.

    Parameters
    ----------
    u : array_like, shape (n,)
        Voltage samples in V.
    F : array_like, shape (n,)
        Load samples in N.
    y : array_like, shape (n,)
        The coupling displacement to learn (output units, e.g. um).
    n_hidden : int
        Hidden units.
    method : {"lbfgs", "sdbp"}
        Module docstring.
    seed : int
        Seeds the restarts' initializations (``numpy.random.SeedSequence(seed).spawn``).
    max_iter : int, optional
        A safety bound on iterations per restart (default 20000 for L-BFGS, which stops by
        ``gtol`` long before on well-posed data; 20000 epochs for steepest descent).
    learning_rate : float
        Steepest descent's ``alpha`` (eq. 12; the paper's default 0.01).
    goal : float
        Steepest descent stops when ``E`` (scaled) reaches it.
    gtol : float
        L-BFGS stops when the largest gradient component is below it.
    restarts : int
        L-BFGS restarts (module docstring).
    alpha : float
        Weight penalty on the scaled problem (module docstring).
    form : {"product", "plain"}
        :mod:`hystctl.models.network`.
    output : Signal, optional
        Name and unit of the output (default ``lambda`` without unit).

    Returns
    -------
    TrainResult
    """
    if method not in TRAINING:
        raise InputError(f"network.training: {method!r} is not valid; use {', '.join(TRAINING)}")
    if form not in FORMS:
        raise InputError(f"network.form: {form!r} is not valid; use {', '.join(FORMS)}")
    if isinstance(n_hidden, bool) or not isinstance(n_hidden, int | np.integer) or n_hidden < 1:
        raise InputError(f"network.hidden: expected an integer >= 1, got {n_hidden!r}")
    if isinstance(restarts, bool) or not isinstance(restarts, int | np.integer) or restarts < 1:
        raise InputError(f"network.restarts: expected an integer >= 1, got {restarts!r}")
    x, y = _check(u, F, y)
    h = int(n_hidden)
    x_off, x_sc = minmax_scaling(x)
    xs = (x - x_off) / x_sc
    if form == "product":
        prod = np.max(np.abs(x), axis=0)
        if np.any(prod == 0):
            raise InputError("network: the product form lambda = (u / U)(F / P) N(u, F) needs "
                             "samples with u != 0 and F != 0; the training data have "
                             + ("u = 0" if prod[0] == 0 else "F = 0") + " throughout")
        factor = (x[:, 0] / prod[0]) * (x[:, 1] / prod[1])
        y_off = 0.0
        y_sc = float(np.max(np.abs(y))) or 1.0
    else:
        prod = None
        factor = np.ones(y.size)
        off, sc = minmax_scaling(y.reshape(-1, 1))
        y_off, y_sc = float(off[0]), float(sc[0])
    ys = np.ascontiguousarray((y - y_off) / y_sc)
    xs = np.ascontiguousarray(xs)
    starts = [_glorot(np.random.default_rng(ss), h)
              for ss in np.random.SeedSequence(int(seed)).spawn(int(restarts))]
    t0 = time.perf_counter()
    if method == "lbfgs":
        runs = [_lbfgs(th, xs, factor, ys, h, float(alpha), int(max_iter or 20000), float(gtol))
                for th in starts]
        losses = [r[2] for r in runs]
        best = min(losses)
        keep = min(i for i, v in enumerate(losses) if v <= best * (1.0 + 1e-9))
        theta, it, _, g_max, _ = runs[keep]
        theta, _, g_max = _polish(theta, xs, factor, ys, h, float(alpha))
        ok = g_max <= float(gtol)
    else:
        theta, it, _, g_max, ok = _sdbp(starts[0], xs, factor, ys, h, float(learning_rate),
                                        int(max_iter or 20000), float(goal))
        losses = []
    seconds = time.perf_counter() - t0
    w1, b1, w2, b2 = _unpack(theta, h)
    e, _ = loss_and_gradient(theta, xs, factor, ys, h, 0.0)
    net = CouplingNetwork(w_in=w1.copy(), b_in=b1.copy(), w_out=w2.copy(), b_out=float(b2),
                          input_offset=x_off, input_scale=x_sc, output_offset=y_off,
                          output_scale=y_sc, form=form,
                          product_scale=prod if prod is not None else np.ones(2),
                          output=output or Signal("lambda", ""),
                          notes=f"eq. 8 network ({form} form), {h} logistic units, trained by "
                          f"{method}")
    e_abs = np.abs(net.predict(x)[0] - y)
    return TrainResult(net, method, e, float(np.sqrt(np.mean(e_abs ** 2))), float(e_abs.max()),
                       float(e_abs.min()), float(e_abs.mean()), it, seconds, bool(ok),
                       g_max, tuple(losses))
