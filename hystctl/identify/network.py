"""Training the coupling network of eq. 8: L-BFGS (default) or the paper's steepest descent.

Both methods fit the same network (:class:`~hystctl.models.CouplingNetwork`: two inputs
``(u, F)``, ``n`` logistic hidden units, a linear output) to the same data, scaled to [-1, 1]
as MATLAB's ``mapminmax`` (the scaling becomes part of the model), minimizing the paper's
performance function ``E = (1/n) sum (y_i - Lambda_i)^2`` (eq. 12's ``E(k)``):

``"lbfgs"`` (default)
    scikit-learn's :class:`~sklearn.neural_network.MLPRegressor` with ``solver="lbfgs"``
    (a quasi-Newton method on the whole batch), a negligible L2 penalty (``alpha = 1e-8``,
    only to keep the problem well posed) and scikit-learn's own Glorot initialization from
    ``seed``. The trained coefficients are copied out; scikit-learn is not used to predict.
``"sdbp"``
    the paper's steepest-descent back-propagation (eq. 12): ``x(k+1) = x(k) - alpha g(k)``
    on the whole batch with the learning rate ``alpha = 0.01`` (the paper's default), from
    the same kind of initialization (Glorot uniform, bound ``sqrt(2 / (fan_in + fan_out))``
    as scikit-learn uses for the logistic activation), for ``max_iter`` epochs or until
    ``E`` falls below ``goal``. Kept for comparison: :class:`TrainResult` records the error
    reached, the iterations and the time of either method.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from hystctl.errors import InputError
from hystctl.models.base import Signal
from hystctl.models.network import CouplingNetwork

__all__ = ["TRAINING", "TrainResult", "train_network", "minmax_scaling"]

#: training methods of :func:`train_network`
TRAINING = ("lbfgs", "sdbp")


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
        Iterations (L-BFGS) or epochs (steepest descent) run.
    seconds : float
        Wall time of the training.
    converged : bool
        L-BFGS: stopped by its tolerance; steepest descent: reached ``goal``.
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

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the ``fit:`` block of the network's model file)."""
        return {"method": self.method, "mse_scaled": float(self.mse_scaled),
                "rms": float(self.rms), "max_abs": float(self.max_abs),
                "min_abs": float(self.min_abs), "mean_abs": float(self.mean_abs),
                "iterations": int(self.iterations), "seconds": float(self.seconds),
                "converged": bool(self.converged), "n_hidden": self.model_.n_hidden}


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


def _sdbp(xs, ys, n_hidden, rng, lr, max_iter, goal):
    n = xs.shape[0]
    bound1 = np.sqrt(2.0 / (2 + n_hidden))
    bound2 = np.sqrt(2.0 / (n_hidden + 1))
    w1 = rng.uniform(-bound1, bound1, (n_hidden, 2))
    b1 = rng.uniform(-bound1, bound1, n_hidden)
    w2 = rng.uniform(-bound2, bound2, n_hidden)
    b2 = float(rng.uniform(-bound2, bound2))
    e = np.inf
    it = 0
    for epoch in range(1, max_iter + 1):
        it = epoch
        a = 1.0 / (1.0 + np.exp(-(xs @ w1.T + b1)))
        r = a @ w2 + b2 - ys
        e = float(r @ r) / n
        if e <= goal:
            break
        # gradients of E = mean(r^2) (eq. 12's g(k))
        g_out = 2.0 * r / n
        g_w2 = a.T @ g_out
        g_b2 = float(g_out.sum())
        g_hid = np.outer(g_out, w2) * a * (1.0 - a)
        g_w1 = g_hid.T @ xs
        g_b1 = g_hid.sum(axis=0)
        w1 -= lr * g_w1
        b1 -= lr * g_b1
        w2 -= lr * g_w2
        b2 -= lr * g_b2
    a = 1.0 / (1.0 + np.exp(-(xs @ w1.T + b1)))
    r = a @ w2 + b2 - ys
    e = float(r @ r) / n
    return (w1, b1, w2, b2), it, e, e <= goal


def _lbfgs(xs, ys, n_hidden, seed, max_iter, tol):
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor

    net = MLPRegressor(hidden_layer_sizes=(n_hidden,), activation="logistic", solver="lbfgs",
                       alpha=1e-8, max_iter=max_iter, max_fun=10 * max_iter, tol=tol,
                       random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        net.fit(xs, ys)
    w1 = net.coefs_[0].T.copy()
    b1 = net.intercepts_[0].copy()
    w2 = net.coefs_[1][:, 0].copy()
    b2 = float(net.intercepts_[1][0])
    a = 1.0 / (1.0 + np.exp(-(xs @ w1.T + b1)))
    r = a @ w2 + b2 - ys
    return (w1, b1, w2, b2), int(net.n_iter_), float(r @ r) / xs.shape[0], \
        int(net.n_iter_) < max_iter


def train_network(u, F, y, *, n_hidden: int = 6, method: str = "lbfgs", seed: int = 0,
                  max_iter: int | None = None, learning_rate: float = 0.01, goal: float = 0.0,
                  tol: float = 1e-10, output: Signal | None = None) -> TrainResult:
    """Fit the coupling network ``lambda(u, F)`` of eq. 8 to data.

    Parameters
    ----------
    u : array_like, shape (n,)
        Voltage samples in V.
    F : array_like, shape (n,)
        Load samples in N.
    y : array_like, shape (n,)
        The coupling displacement to learn (output units, e.g. paper_um).
    n_hidden : int
        Hidden units.
    method : {"lbfgs", "sdbp"}
        Module docstring.
    seed : int
        Initialization seed.
    max_iter : int, optional
        Iterations (default 2000 for L-BFGS, 20000 epochs for steepest descent).
    learning_rate : float
        Steepest descent's ``alpha`` (eq. 12; the paper's default 0.01).
    goal : float
        Steepest descent stops when ``E`` (scaled) reaches it.
    tol : float
        L-BFGS tolerance on the loss.
    output : Signal, optional
        Name and unit of the output (default ``lambda`` without unit).

    Returns
    -------
    TrainResult
    """
    if method not in TRAINING:
        raise InputError(f"network.training: {method!r} is not valid; use {', '.join(TRAINING)}")
    if isinstance(n_hidden, bool) or not isinstance(n_hidden, int | np.integer) or n_hidden < 1:
        raise InputError(f"network.hidden: expected an integer >= 1, got {n_hidden!r}")
    x, y = _check(u, F, y)
    x_off, x_sc = minmax_scaling(x)
    y_off, y_sc = minmax_scaling(y.reshape(-1, 1))
    xs = (x - x_off) / x_sc
    ys = (y - y_off[0]) / y_sc[0]
    t0 = time.perf_counter()
    if method == "lbfgs":
        coef, it, e, ok = _lbfgs(xs, ys, int(n_hidden), int(seed),
                                 int(max_iter or 2000), float(tol))
    else:
        coef, it, e, ok = _sdbp(xs, ys, int(n_hidden), np.random.default_rng(int(seed)),
                                float(learning_rate), int(max_iter or 20000), float(goal))
    seconds = time.perf_counter() - t0
    w1, b1, w2, b2 = coef
    net = CouplingNetwork(w_in=w1, b_in=b1, w_out=w2, b_out=b2, input_offset=x_off,
                          input_scale=x_sc, output_offset=float(y_off[0]),
                          output_scale=float(y_sc[0]),
                          output=output or Signal("lambda", ""),
                          notes=f"eq. 8 network, {n_hidden} logistic units, trained by {method}")
    e_abs = np.abs(net.predict(x)[0] - y)
    return TrainResult(net, method, e, float(np.sqrt(np.mean(e_abs ** 2))), float(e_abs.max()),
                       float(e_abs.min()), float(e_abs.mean()), it, seconds, bool(ok))
