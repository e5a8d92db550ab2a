"""The CRPI model (piezo eq. 9) identified from one recording of voltage, load and displacement.

The paper identifies its parts from separate experiments (``hystctl.identification``, the
spec stage ``identify_crpi``: ``u`` alone for ``H1``, ``F`` alone for ``H2``, and both together
for the coupling ``lambda``). A measured recording in which ``u`` and ``F`` act together is
identified here in two steps:

1. ``H1[u] + H2[F]`` by one linear least-squares fit: with the thresholds fixed, eqs. 6 and 7
   are linear in their offsets and slopes, so the regressor is the two RDPI regressors side by
   side (:func:`hystctl.identify.regressors.design`) with one constant column (the bias, kept
   in ``H1``; ``H2``'s is 0). ``h1="pi"`` fits a classical ``H1`` (eq. 5) instead.
2. the coupling network ``lambda(u, F)`` (eq. 8) trained on what step 1 leaves,
   ``y - H1[u] - H2[F]`` (:func:`hystctl.identify.network.train_network`).

From one recording the coupling cannot be told apart from what ``H1`` and ``H2`` miss of the
voltage and load hysteresis alone: the network learns both. The separate-experiment stage is
the paper's procedure; this is what a single measured file allows. Pairs are taken sample by
sample, ``(u(k), F(k)) -> y(k)``, as every ``hystctl identify --data`` fit.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.linear import solve
from hystctl.identify.network import train_network
from hystctl.identify.regressors import design
from hystctl.identify.result import FitResult, errors
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import CRPIModel, PIModel, RDPIModel, Signal
from hystctl.operators import check_thresholds

__all__ = ["fit_crpi", "fit_coupling"]


def _column(x, name: str) -> np.ndarray:
    v = np.ascontiguousarray(x, dtype=float)
    if v.ndim != 1 or v.size < 10:
        raise InputError(f"{name}: expected at least 10 samples in one column, got shape "
                         f"{np.shape(x)}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name}: contains NaN or infinite values")
    return v


def fit_crpi(u, F, y, *, dt: float, thresholds=None, load_thresholds=None, h1: str = "rdpi",
             n_operators: int = 7, n_load_operators: int = 5, n_hidden: int = 6,
             training: str = "lbfgs", seed: int = 0, max_iter: int | None = None,
             input: Signal | None = None, load: Signal | None = None,
             output: Signal | None = None) -> FitResult:
    """Identify ``H1[u] + H2[F] + lambda(u, F)`` from one recording (module docstring).

    Parameters
    ----------
    u : array_like, shape (n,)
        Voltage in V.
    F : array_like, shape (n,)
        Load in N.
    y : array_like, shape (n,)
        Measured displacement (output units, e.g. um).
    dt : float
        Sample time in s (the rate-dependent weights need it).
    thresholds, load_thresholds : array_like, optional
        Operator thresholds of ``H1`` (V) and ``H2`` (N); default uniform over each input's
        range with ``n_operators`` and ``n_load_operators``.
    h1 : {"rdpi", "pi"}
        Rate-dependent (eq. 6) or classical (eq. 5) voltage part.
    n_hidden : int
        Hidden units of the coupling network.
    training : {"lbfgs", "sdbp"}
        :func:`hystctl.identify.network.train_network`.
    seed : int
        The network's initialization seed.
    max_iter : int, optional
        The network's iterations (default :func:`~hystctl.identify.network.train_network`'s).
    input, load, output : Signal, optional
        Names and units copied into the model.

    Returns
    -------
    FitResult
        ``model_`` a :class:`~hystctl.models.CRPIModel`; errors of the whole model on ``y``;
        ``notes`` gives the network's training summary.
    """
    t0 = time.perf_counter()
    u = _column(u, "--input")
    F = _column(F, "--load")
    y = _column(y, "--output")
    if not (u.size == F.size == y.size):
        raise InputError(f"crpi: --input, --load and --output need the same length, got "
                         f"{u.size}, {F.size}, {y.size}")
    if h1 not in ("rdpi", "pi"):
        raise InputError(f"crpi: h1 must be 'rdpi' or 'pi', got {h1!r}")
    r1 = (check_thresholds(thresholds, name="--thresholds") if thresholds is not None
          else uniform_thresholds(h1, u, n_operators))
    r2 = (check_thresholds(load_thresholds, name="--load-thresholds")
          if load_thresholds is not None else uniform_thresholds("rdpi", F, n_load_operators))
    d1 = design(h1, u, r1, dt=dt)
    d2 = design("rdpi", F, r2, dt=dt)
    # one constant column: the bias of H1 + H2 (kept in H1)
    A = np.hstack([d1.A[:, :-1], d2.A[:, :-1], np.ones((u.size, 1))])
    names = [f"H1 {c}" for c in d1.names[:-1]] + [f"H2 {c}" for c in d2.names[:-1]] + ["1"]
    x, cond = solve(A, y, names=names)
    m1, m2 = r1.size, r2.size
    n1 = m1 if h1 == "pi" else 2 * m1
    bias = float(x[-1])
    u_sig = input or Signal("u", "V")
    f_sig = load or Signal("F", "N")
    y_sig = output or Signal("y", "")
    if h1 == "pi":
        part1 = PIModel(thresholds=r1, weights=x[:m1], bias=bias, input=u_sig, output=y_sig)
    else:
        part1 = RDPIModel(thresholds=r1, weights=x[:m1], slopes=x[m1:n1], bias=bias,
                          input=u_sig, output=y_sig)
    part2 = RDPIModel(thresholds=r2, weights=x[n1:n1 + m2], slopes=x[n1 + m2:n1 + 2 * m2],
                      bias=0.0, input=f_sig, output=y_sig)
    without = CRPIModel(h1=part1, h2=part2, output=y_sig)
    y12 = without.predict(np.column_stack([u, F]), dt=dt)[0]
    net = train_network(u, F, y - y12, n_hidden=n_hidden, method=training, seed=seed,
                        max_iter=max_iter, output=Signal("lambda", y_sig.unit))
    model = CRPIModel(h1=part1, h2=part2, coupling=net.model_, output=y_sig,
                      notes="piezo eq. 9 from one recording: H1 + H2 by one least-squares "
                      "fit, lambda (eq. 8) on its residual (hystctl.identify.crpi)")
    y_hat = model.predict(np.column_stack([u, F]), dt=dt)[0]
    e = errors(y, y_hat)
    e12 = errors(y, y12)
    notes = (f"H1 + H2 alone: rms {e12['rms']:.4g}, max {e12['max_abs']:.4g}; network "
             f"{net.method}: {net.iterations} iterations, rms {net.rms:.4g}")
    return FitResult(model_=model, method="lsq+" + net.method, cond=float(cond),
                     n_samples=int(y.size), notes=notes, seconds=time.perf_counter() - t0, **e)


def fit_coupling(u, F, y, *, n_hidden: int = 6, training: str = "lbfgs", seed: int = 0,
                 output: Signal | None = None) -> FitResult:
    """The coupling network of eq. 8 alone, ``lambda(u, F) = y`` (a ``coupling`` model file).

    ``y`` is the coupling displacement itself (the paper's "difference between the
    displacement under the coupling action and the displacement under u(t) and F(t)
    separately"), e.g. the ``lambda`` column of an ``identify_crpi`` stage's
    ``data_coupling.csv``.
    """
    t0 = time.perf_counter()
    u = _column(u, "--input")
    F = _column(F, "--load")
    y = _column(y, "--output")
    net = train_network(u, F, y, n_hidden=n_hidden, method=training, seed=seed,
                        output=output or Signal("lambda", ""))
    e = errors(y, net.model_.predict(np.column_stack([u, F]))[0])
    return FitResult(model_=net.model_, method=net.method, cond=float("nan"),
                     n_samples=int(y.size), seconds=time.perf_counter() - t0,
                     notes=f"{net.iterations} iterations, converged: {net.converged}", **e)
