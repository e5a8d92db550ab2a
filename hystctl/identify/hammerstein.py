"""Hammerstein identification: the hysteresis model and the linear dynamics, jointly.

With the thresholds fixed the hysteresis output is linear in its parameters,
``w = Phi theta`` (:mod:`hystctl.identify.regressors`), so (HM-1) of
:mod:`hystctl.models.hammerstein` reads

    A(q^{-1}) y = B(q^{-1}) Phi theta                                         (HM-2)

bilinear in the dynamics ``(a, b)`` and the hysteresis ``theta``. Two stages:

1. **two starts, then alternating rounds**: the over-parametrized least squares of Bai
   (Automatica 34(3), 1998): the products ``b_j theta_l`` of (HM-2) as free coefficients, one
   linear problem, split by the rank-1 SVD (exact on noise-free data of a model of the
   class; skipped when that regressor is rank deficient); and the static least squares with
   the dynamics a pure delay. From each, rounds of: ``theta`` by least squares on the
   *output* error (linear for given dynamics: the columns of ``Phi`` filtered by ``B/A``);
   the dynamics by Steiglitz-McBride (IEEE TAC 10(4), 1965: the ARX problem on the signals
   prefiltered by ``1/A`` of the previous round, whose fixed point is the output error's),
   its poles reflected into the unit circle (:func:`polystab`) and, for FIR dynamics, its
   taps smoothed by a ridge chosen by GCV (:func:`ridge_gcv`); after each the scale is moved
   into ``theta`` so that ``B(1)/A(1) = 1``. The best round of the better start is kept: the
   fit never ends worse than the delayed static model.
2. **separable least squares on the output error** (Golub & Pereyra, variable projection):
   ``min over (a, b) of min over theta || y - G_ab[Phi] theta ||``, the inner problem linear
   (the columns of ``Phi`` filtered by ``B/A`` with :func:`scipy.signal.lfilter`), the outer
   one over the dynamics by :func:`scipy.optimize.least_squares` with the poles parametrized
   by their reflection coefficients (stable for every value). Kept only when it lowers the
   output error.

The output error is fitted over the samples it is scored on, from the model's initial state
(``"zero"``, or ``"input"``: the filter at rest at the first ``w``). :func:`select_dynamics`
chooses the order on held-out samples (``--dynamics auto``); :func:`check_not_worse` refuses a
dynamic model that fits worse than its static part.

Orders: ``("arx", na, nb)`` (``na`` poles, ``nb`` numerator coefficients after the delay
``nk``) or ``("fir", nb)``. An order the data cannot support -- more coefficients than a tenth
of the samples, or an ARX regressor of lower rank than its columns (an input that does not
excite that many dynamics, or poles that cancel zeros) -- is refused with one message.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hystctl.errors import DataError, InputError
from hystctl.identify.regressors import design
from hystctl.identify.result import FitResult, errors
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import Signal
from hystctl.models.hammerstein import HammersteinModel
from hystctl.operators import check_thresholds

__all__ = ["fit_hammerstein", "parse_dynamics", "select_dynamics", "check_not_worse",
           "Selection", "AUTO_ORDERS", "HOLDOUT", "MAX_ROUNDS", "polystab", "ridge_gcv",
           "order_text"]

#: alternating rounds at most (stops earlier when the cost stops falling)
MAX_ROUNDS = 20
#: relative rank tolerance of the column-scaled regressors
RANK_TOL = 1e-10
#: the orders ``auto`` tries (beside no dynamics at all)
AUTO_ORDERS = (("arx", 1, 1), ("arx", 1, 2), ("arx", 2, 2), ("arx", 2, 3), ("arx", 3, 3),
               ("fir", 5), ("fir", 10), ("fir", 20))
#: the fraction at the end of the identification samples ``auto`` holds out
HOLDOUT = 0.3


def parse_dynamics(text: str) -> tuple:
    """``"arx:NA,NB"``, ``"fir:NB"``, ``"auto"`` -> ``("arx", na, nb)`` / ``("fir", nb)`` /
    ``("auto",)``."""
    kind, _, rest = str(text).strip().partition(":")
    kind = kind.strip().lower()
    if kind == "auto" and not rest.strip():
        return ("auto",)
    try:
        nums = [int(p) for p in rest.replace(" ", "").split(",") if p != ""]
    except ValueError:
        nums = None
    if kind == "arx" and nums is not None and len(nums) == 2 and nums[0] >= 1 and nums[1] >= 1:
        return ("arx", nums[0], nums[1])
    if kind == "fir" and nums is not None and len(nums) == 1 and nums[0] >= 1:
        return ("fir", nums[0])
    raise InputError(f"--dynamics: {text!r} is not arx:NA,NB (poles, numerator coefficients, "
                     "each >= 1), fir:NB (taps >= 1) or auto, e.g. arx:3,3, fir:20 or auto")


def _shift(x: np.ndarray, d: int) -> np.ndarray:
    out = np.zeros_like(x)
    if d < x.shape[0]:
        out[d:] = x[:x.shape[0] - d]
    return out


def _lstsq(m: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, int]:
    scale = np.sqrt(np.einsum("ij,ij->j", m, m))
    scale[scale == 0] = 1.0
    x, _, rank, sv = np.linalg.lstsq(m / scale, t, rcond=RANK_TOL)
    return x / scale, int(rank)


def _arx_rows(y, w, na, nb, nk):
    cols = [-_shift(y, i) for i in range(1, na + 1)] + [_shift(w, nk + j) for j in range(nb)]
    return np.column_stack(cols)


def _filter_cols(phi, b, a, rest: bool = False):
    """``B/A`` along the rows of ``phi``; ``rest``: at rest at the first row (else at 0)."""
    from scipy.signal import lfilter, lfilter_zi

    if not rest:
        return lfilter(b, a, phi, axis=0)
    n = max(len(a), len(b))
    bp, ap = np.pad(b, (0, n - len(b))), np.pad(a, (0, n - len(a)))
    try:
        zi = lfilter_zi(bp, ap)
    except np.linalg.LinAlgError:  # a pole at z = 1: no rest state; start from 0
        return lfilter(b, a, phi, axis=0)
    if n == 1:
        return lfilter(bp, ap, phi, axis=0)
    first = phi[0] if phi.ndim > 1 else np.asarray([phi[0]])
    out, _ = lfilter(bp, ap, phi if phi.ndim > 1 else phi[:, None], axis=0,
                     zi=zi[:, None] * first[None, :])
    return out if phi.ndim > 1 else out[:, 0]


def fit_hammerstein(kind: str, u, y, dynamics, *, dt: float, thresholds=None,
                    n_operators: int | None = None, nk: int = 1, warmup: int = 0,
                    rate_tau: float = 0.0, input: Signal | None = None,
                    output: Signal | None = None, direction: str = "forward",
                    refine: bool = True, initial_state: str = "zero") -> FitResult:
    """Identify a Hammerstein model ``H`` then ``B/A`` (module docstring).

    Parameters
    ----------
    kind : {"pi", "mpim", "rdpi"}
        The hysteresis model ``H``.
    u, y : array_like, shape (n,)
        Input and output samples (e.g. kV and mm, or normalized), sampled every ``dt`` s.
    dynamics : tuple or str
        ``("arx", na, nb)``, ``("fir", nb)`` or the text form ``"arx:3,3"``.
    dt : float
        Sample time ``Ts`` in s.
    thresholds, n_operators : see :func:`hystctl.identify.fit`
    nk : int
        Input delay in samples (1: the output is read before the input acts).
    warmup : int
        Leading samples run through the model but not fitted or scored.
    refine : bool
        Run the separable output-error stage.
    initial_state : {"zero", "input"}
        The model's state before the first sample, as fitted and scored: ``"zero"`` the
        papers' (operators at 0, the filter at rest at ``w = 0``), ``"input"`` relaxed at the
        first input (operators at ``u(0)``, the filter at rest at ``w(0)``: a recording that
        starts mid-stroke, with no start-up transient of the dynamics).

    Returns
    -------
    FitResult
        ``model_`` a :class:`~hystctl.models.hammerstein.HammersteinModel`; the errors are the
        *simulated* output's (output error, from ``initial_state``), % of ``ptp(y)``.

    Raises
    ------
    InputError
        Bad orders, too few samples for the order, bad signals.
    DataError
        A regressor of lower rank than its columns: the data do not support the order.
    """
    from hystctl.identify.signals import signal_array as _signal

    t0 = time.perf_counter()
    if kind not in ("pi", "mpim", "rdpi"):
        raise InputError(f"dynamics: the Hammerstein fit takes a hysteresis model that is linear "
                         f"in its parameters (pi, mpim, rdpi), got {kind!r}")
    dyn = parse_dynamics(dynamics) if isinstance(dynamics, str) else tuple(dynamics)
    if dyn[0] not in ("arx", "fir") or any(int(v) < 1 for v in dyn[1:]):
        raise InputError(f"dynamics: {dyn!r} is not ('arx', na, nb) or ('fir', nb)")
    na, nb = (int(dyn[1]), int(dyn[2])) if dyn[0] == "arx" else (0, int(dyn[1]))
    text = f"arx:{na},{nb}" if dyn[0] == "arx" else f"fir:{nb}"
    u = _signal(u, "input")
    y = _signal(y, "output")
    if u.size != y.size:
        raise InputError(f"input/output: lengths differ ({u.size} and {y.size} samples)")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt: the dynamics need the sample time dt > 0 s, got {dt!r}")
    if not (isinstance(nk, int) and nk >= 0):
        raise InputError(f"nk: the delay must be an integer >= 0 samples, got {nk!r}")
    r = (check_thresholds(thresholds, name="thresholds") if thresholds is not None else
         uniform_thresholds(kind, u, n_operators or {"mpim": 5, "pi": 7, "rdpi": 7}[kind]))
    if initial_state not in ("zero", "input"):
        raise InputError(f"initial_state: the Hammerstein fit starts from 'zero' or 'input', "
                         f"got {initial_state!r}")
    rest = initial_state == "input"
    from hystctl.operators import initial_state as _ops_state

    d = design(kind, u, r, dt=dt if kind == "rdpi" else None, rate_tau=rate_tau,
               state=_ops_state(r, float(u[0]), initial_state))
    phi = d.A
    n_dyn = na + nb
    start = max(na, nk + nb - 1, 0) + int(warmup)
    rows = u.size - start
    if n_dyn > rows // 10:
        raise InputError(f"dynamics {text}: {n_dyn} coefficients need at least {10 * n_dyn} "
                         f"fitted samples (ten per coefficient); the data have {max(rows, 0)}"
                         " -- lower the order")
    common = {"direction": direction}
    if input is not None:
        common["input"] = input
    if output is not None:
        common["output"] = output
    sl = slice(start, None)  # the equation-error steps need na, nk + nb - 1 past samples
    oe = slice(int(warmup), None)  # the output error is scored from the first sample after

    parts = [(phi, y, sl, oe, rest)]
    a, b, theta, notes = identify_parts(parts, na, nb, nk, refine=refine)
    notes[0] = f"Hammerstein {kind} + {text} (delay {nk}): {notes[0]}"
    model = HammersteinModel(static=d.model(theta, **_static_common(common)), b=b, a=a,
                             dt=float(dt), dynamics=dyn[0], **common)
    y_hat = _filter_cols(phi @ theta, b, a, rest)
    e = errors(y[int(warmup):], y_hat[int(warmup):])
    note = "; ".join(notes)
    model.notes = note
    return FitResult(model_=model, method="hammerstein", cond=float("nan"),
                     n_samples=int(u.size - warmup), notes=note,
                     seconds=time.perf_counter() - t0, warmup=int(warmup),
                     initial_state=initial_state,
                     state_=model.initial_state(u[0], initial_state), **e)


def identify_parts(parts, na: int, nb: int, nk: int, *, refine: bool = True):
    """The Hammerstein fit of ``(a, b, theta)`` on ``parts`` (module docstring, stages 1-2).

    ``parts`` holds, per recording, ``(Phi, y, eq, oe, rest)``: its hysteresis regressor
    (from its own operator state), its output, the rows of its equation-error steps (``eq``:
    after its warm-up and the ``na``, ``nk + nb - 1`` past samples they need), the rows its
    output error is fitted on (``oe``: after its warm-up) and whether its filter starts at
    rest at the first ``w`` (``rest``). The rows of every recording are stacked, the signals
    never joined (each is filtered from its own start), so one recording and several are the
    same fit (:mod:`~.hammerstein_recordings`).

    Returns
    -------
    a, b, theta : ndarray
    notes : list of str
        How the result was obtained: the start and rounds first, then the taps' ridge and
        the refinement.

    Raises
    ------
    DataError
        An ARX regressor of lower rank than its columns: the data do not support the order.
    """
    text = f"arx:{na},{nb}" if na else f"fir:{nb}"
    # two starts, each improved by alternating rounds; the better output error is kept
    starts = [_bai_start(parts, na, nb, nk), _static_start(parts, na, nb, nk)]
    best = None
    for name, (a0, b0, th0, _) in zip(("over-parametrized LS", "the static fit"), starts,
                                      strict=True):
        if a0 is None:
            continue
        cand = _alternate(parts, a0, b0, th0, na, nb, nk)
        if best is None or cand[3] < best[3]:
            best, start_name = cand, name
    a, b, theta, cost, rounds, lam, rank = best
    if na and rank[0] < rank[1]:
        raise DataError(
            f"dynamics {text}: the data do not support this order: the regressor of the "
            f"dynamics has rank {rank[0]} < {rank[1]} columns (the input does not excite that "
            "many dynamics, or the extra poles would cancel zeros) -- lower the order")
    notes = [f"from {start_name}, {rounds} round(s) of output-error theta / Steiglitz-McBride "
             "dynamics (poles reflected into the unit circle)"]
    if lam is not None:
        notes.append(f"taps smoothed by a first-difference ridge, lambda {lam:.3g} (GCV)")
    if refine and na:
        a, b, theta, note = _refine(parts, a, b, theta, na, nb, nk)
        notes.append(note)
    return a, b, theta, notes


def _bai_start(parts, na, nb, nk):
    """The over-parametrized least squares of Bai (Automatica 34(3), 1998), split by SVD.

    The products ``b_j theta_l`` of (HM-2) are free coefficients of one linear problem over
    the stacked rows of every part; the rank-1 split of their matrix is exact on noise-free
    data of a model of the class. Returns ``(a, b, theta, None)`` at unit static gain;
    ``(None, None, None, (rank, columns))`` when the joint regressor is rank deficient (at a
    fast sample rate the shifted copies are nearly collinear: the start is skipped, the rank
    recorded), and ``(None, None, None, None)`` when the split has no static gain.
    """
    phi0 = parts[0][0]
    const = [j for j in range(phi0.shape[1]) if np.all(phi0[:, j] == 1.0)]
    ops = [j for j in range(phi0.shape[1]) if j not in const]
    rows, targets = [], []
    for phi, y, sl, _, _ in parts:
        cols = ([-_shift(y, i) for i in range(1, na + 1)]
                + [_shift(phi[:, c], nk + j) for j in range(nb) for c in ops])
        rows.append(np.column_stack(cols + ([phi[:, const]] if const else []))[sl])
        targets.append(y[sl])
    m = np.vstack(rows)
    coef, rank = _lstsq(m, np.concatenate(targets))
    if rank < m.shape[1]:
        return None, None, None, (rank, m.shape[1])
    a = polystab(np.concatenate([[1.0], coef[:na]]))
    c = coef[na:na + nb * len(ops)].reshape(nb, len(ops))
    uu, sv, vt = np.linalg.svd(c)
    b = np.concatenate([np.zeros(nk), uu[:, 0] * sv[0]])
    theta = np.zeros(phi0.shape[1])
    theta[ops] = vt[0]
    g = b.sum() / a.sum()
    if not (np.isfinite(g) and abs(g) > 1e-12 * max(np.abs(b).max(), 1e-300)):
        return None, None, None, None
    b, theta = b / g, theta * g
    if const:
        theta[const] = coef[na + nb * len(ops):] / a.sum()  # through B/A at unit gain
    return a, b, theta, None


def _static_start(parts, na, nb, nk):
    """The static least squares with the dynamics a pure delay of ``nk`` samples.

    Starting here too means the alternating rounds (which only keep a lower output error)
    end no worse than the delayed static fit: the fit can only gain from its dynamics.
    """
    a = np.concatenate([[1.0], np.zeros(na)])
    b = np.zeros(nk + nb)
    b[nk] = 1.0
    theta, _ = _lstsq(np.vstack([_shift_cols(phi, nk)[sl] for phi, _, sl, _, _ in parts]),
                      np.concatenate([y[sl] for _, y, sl, _, _ in parts]))
    return a, b, theta, None


def _shift_cols(phi, d):
    out = np.zeros_like(phi)
    if d < phi.shape[0]:
        out[d:] = phi[:phi.shape[0] - d]
    return out


def _alternate(parts, a, b, theta, na, nb, nk):
    """Alternating rounds from ``(a, b)``: ``theta`` on the output error, then the dynamics,
    each over the stacked rows of every part (:func:`identify_parts`).

    ``theta`` is linear for given dynamics (the columns of ``Phi`` filtered by ``B/A``); the
    dynamics come from one Steiglitz-McBride step (IEEE TAC 10(4), 1965: the ARX problem on
    the signals prefiltered by ``1/A`` of the previous round, whose fixed point is the output
    error's), with the poles reflected into the unit circle (:func:`polystab`) and, for FIR
    dynamics, the taps smoothed (:func:`ridge_gcv`). The rounds stop when the output error
    stops falling; the best consistent ``(a, b, theta)`` is returned.

    Returns
    -------
    a, b, theta : ndarray
    cost : float
        Sum of squared output errors over the fitted samples.
    rounds : int
    lam : float or None
        The ridge parameter of the last accepted FIR step.
    rank : (int, int)
        The lowest rank of an ARX step's regressor and its columns.
    """
    best = None
    lam = lam_best = None
    rank = (na + nb, na + nb)
    one = np.ones(1)
    for i in range(1, MAX_ROUNDS + 1):
        cols = [(_filter_cols(phi, b, a, rest)[oe], y[oe]) for phi, y, _, oe, rest in parts]
        theta, _ = _lstsq(np.vstack([c for c, _ in cols]), np.concatenate([t for _, t in cols]))
        cost = float(sum(np.sum((t - c @ theta) ** 2) for c, t in cols))
        if best is not None and not cost < best[3] * (1.0 - 1e-6):
            break
        best = (a, b, theta, cost, i)
        lam_best = lam
        rows, targets = [], []
        for phi, y, sl, _, _ in parts:
            yf = _filter_cols(y, one, a)
            wf = _filter_cols(phi @ theta, one, a)
            rows.append(_arx_rows(yf, wf, na, nb, nk)[sl])
            targets.append(yf[sl])
        m, t = np.vstack(rows), np.concatenate(targets)
        if na:
            coef, rk = _lstsq(m, t)
            rank = min(rank, (rk, m.shape[1]))
        else:
            coef, lam = ridge_gcv(m, t)
        a_new = polystab(np.concatenate([[1.0], coef[:na]]))
        b_new = np.concatenate([np.zeros(nk), coef[na:]])
        g = b_new.sum() / a_new.sum()
        if not (np.isfinite(g) and abs(g) > 1e-12 * max(np.abs(b_new).max(), 1e-300)):
            break
        a, b = a_new, b_new / g
    a, b, theta, cost, rounds = best
    return a, b, theta, cost, rounds, lam_best, rank


def ridge_gcv(m: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares with a first-difference (smoothness) penalty chosen by GCV.

    Minimizes ``||t - m x||^2 + lam ||D x||^2``, ``D`` the first differences of ``x``
    (adjacent FIR taps), with ``lam`` on a logarithmic grid minimizing the generalized
    cross-validation score ``n RSS / (n - df)^2``, ``df = tr(m (m'm + lam D'D)^-1 m')``
    (Golub, Heath and Wahba, Technometrics 21(2), 1979). Shifted copies of a slowly varying
    signal (FIR taps at a fast sample rate) are nearly collinear: unpenalized, their
    coefficients alternate in sign with large magnitude and fit the noise; the penalty
    removes exactly that roughness and leaves a smooth impulse response.

    Returns
    -------
    x : ndarray, shape (p,)
    lam : float
        The chosen penalty (0 when ``p == 1``).
    """
    p = m.shape[1]
    if p == 1:
        x, _ = _lstsq(m, t)
        return x, 0.0
    n = m.shape[0]
    dmat = np.diff(np.eye(p), axis=0)
    g = m.T @ m
    h = m.T @ t
    r = dmat.T @ dmat
    scale = float(np.trace(g) / np.trace(r))
    best = None
    for k in np.arange(-14.0, 2.01, 0.5):
        lam = scale * 10.0 ** k
        try:
            x = np.linalg.solve(g + lam * r, h)
            df = float(np.trace(np.linalg.solve(g + lam * r, g)))
        except np.linalg.LinAlgError:
            continue
        res = t - m @ x
        score = n * float(res @ res) / max(n - df, 1.0) ** 2
        if best is None or score < best[0]:
            best = (score, x, lam)
    if best is None:
        x, _ = _lstsq(m, t)
        return x, 0.0
    return best[1], best[2]


def polystab(a: np.ndarray) -> np.ndarray:
    """``A(q^{-1})`` with every root outside the unit circle reflected inside (``1 / conj z``).

    The reflection keeps the magnitude response's shape (up to a gain, which the caller
    normalizes) and makes ``1/A`` stable (as MATLAB's ``polystab``); a root on the circle is
    pulled to radius ``1 - 1e-6``.
    """
    a = np.asarray(a, dtype=float)
    if a.size <= 1:
        return a
    z = np.roots(a)
    mag = np.abs(z)
    if np.all(mag < 1.0):
        return a
    z = np.where(mag > 1.0, 1.0 / np.conj(z), z)
    z = np.where(np.abs(np.abs(z) - 1.0) < 1e-12, z * (1.0 - 1e-6), z)
    return np.real(np.poly(z))


def _refl_to_a(k: np.ndarray) -> np.ndarray:
    """Step-up recursion: reflection coefficients -> ``a = [1, a_1, ...]`` (Schur-Cohn)."""
    a = np.ones(1)
    for km in k:
        a = np.concatenate([a, [0.0]]) + km * np.concatenate([[0.0], a[::-1]])
    return a


def _a_to_refl(a: np.ndarray) -> np.ndarray:
    """Step-down recursion: a stable ``a`` -> its reflection coefficients, each in (-1, 1)."""
    a = np.asarray(a, dtype=float)
    k = np.zeros(a.size - 1)
    for m in range(a.size - 1, 0, -1):
        km = float(np.clip(a[m], -1.0 + 1e-9, 1.0 - 1e-9))
        k[m - 1] = km
        a = (a[:m] - km * a[m:0:-1]) / (1.0 - km * km)
    return k


def _static_common(common: dict) -> dict:
    """The static part's signals: the Hammerstein input, its own output ``w``."""
    out = {"direction": common.get("direction", "forward")}
    if "input" in common:
        out["input"] = common["input"]
    if "output" in common:
        out["output"] = Signal(f"w_{common['output'].name}", common["output"].unit)
    return out


def _refine(parts, a, b, theta, na, nb, nk):
    """Separable least squares on the output error over the dynamics (module docstring).

    The poles are parametrized by ``k_i = tanh(kappa_i)``, the reflection coefficients of
    ``A`` (step-up recursion): ``|k_i| < 1`` for every ``kappa`` is exactly a stable ``1/A``
    (Schur-Cohn), so the search never leaves the stable set and needs no penalty.
    """
    from scipy.optimize import least_squares

    def unpack(p):
        a_ = _refl_to_a(np.clip(np.tanh(p[:na]), -1.0 + 1e-9, 1.0 - 1e-9))
        b_ = np.concatenate([np.zeros(nk), p[na:]])
        return a_, b_

    def inner(p):
        a_, b_ = unpack(p)
        cols = [(_filter_cols(phi, b_, a_, rest)[oe], y[oe]) for phi, y, _, oe, rest in parts]
        th, _ = _lstsq(np.vstack([c for c, _ in cols]), np.concatenate([t for _, t in cols]))
        return a_, b_, th, np.concatenate([t - c @ th for c, t in cols])

    def resid(p):
        return inner(p)[3]

    p0 = np.concatenate([np.arctanh(_a_to_refl(a)), b[nk:]])
    r0 = resid(p0)
    # converged tightly (not stopped on a small evaluation cap): a point reached by the
    # path of the iterations would move with the rounding of the machine
    sol = least_squares(resid, p0, method="lm", x_scale="jac", max_nfev=200 * p0.size,
                        ftol=1e-12, xtol=1e-12, gtol=1e-12)
    best = inner(sol.x)
    if not float(best[3] @ best[3]) < float(r0 @ r0):
        return a, b, theta, "output-error refinement did not lower the error (kept the first)"
    a2, b2, th2, _ = best
    g = b2.sum() / a2.sum()
    if not (np.isfinite(g) and abs(g) > 0):
        return a, b, theta, "output-error refinement lost the static gain (kept the first)"
    return a2, b2 / g, th2 * g, (f"separable output-error LS (stable poles by reflection "
                                 f"coefficients): {sol.nfev} evaluations, rms "
                                 f"{np.sqrt(np.mean(r0**2)):.3g} -> "
                                 f"{np.sqrt(np.mean(best[3] ** 2)):.3g}")


def order_text(dyn) -> str:
    """``("arx", 2, 2)`` -> ``"arx:2,2"``; ``("fir", 10)`` -> ``"fir:10"``; None -> ``"none"``."""
    if dyn is None:
        return "none"
    return f"arx:{dyn[1]},{dyn[2]}" if dyn[0] == "arx" else f"fir:{dyn[1]}"


@dataclass
class Selection:
    """The orders ``--dynamics auto`` tried and the one it chose.

    Attributes
    ----------
    chosen : tuple or None
        The chosen order (``("arx", na, nb)`` / ``("fir", nb)``); None: no dynamics (the
        static model predicted the held-out samples best).
    rows : list of dict
        Per order tried (``"none"`` first): ``order``, ``status`` (``"ok"`` or the reason it
        was refused), ``fit_rms_pct`` (on the selection's training part), ``heldout_rms_pct``
        and ``heldout_max_pct`` (on the held-out part; % of its output's range).
    criterion : str
        How the held-out samples were chosen (for messages and the model file).
    """

    chosen: tuple | None
    rows: list = field(default_factory=list)
    criterion: str = ""

    def to_dict(self) -> dict:
        """Plain data for the model file's ``fit.dynamics_selection``."""
        return {"criterion": self.criterion, "chosen": order_text(self.chosen),
                "candidates": [dict(r) for r in self.rows]}


def select_dynamics(kind: str, u, y, *, dt: float, thresholds, warmup: int = 0, nk: int = 1,
                    initial_state: str = "zero", orders=AUTO_ORDERS, holdout: float = HOLDOUT,
                    validate=None, rate_tau: float = 0.0) -> Selection:
    """Choose the dynamics' order by the output error on held-out samples.

    Every order of ``orders`` (and no dynamics at all: the static least squares with the same
    thresholds) is fitted on the identification samples before the last ``holdout``
    fraction, and scored on that last fraction by running the model over the whole record
    from its initial state (the training part is the held-out part's history). With
    ``validate=(u_v, y_v, warmup_v)`` the orders are fitted on all of ``u, y`` and scored on
    that recording instead (its errors then chose the model: they are no longer an
    independent test). The smallest held-out rms error wins; an order the data refuse
    (rank, too few samples) is listed with the reason and skipped. An information criterion
    is not used: at kHz sample rates the residuals are strongly correlated, so the sample
    count overstates the information and the penalty on the order hardly matters (on the
    piezo twin at 10 kHz, AIC preferred an order that extrapolated four times worse than the
    one chosen on a recording at another frequency, ``docs/learning.md``).

    Returns
    -------
    Selection
    """
    from hystctl.errors import HystctlError
    from hystctl.identify.fitting import fit as _fit

    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if validate is None:
        cut = warmup + int(round((1.0 - holdout) * (u.size - warmup)))
        u_tr, y_tr, u_run, y_run, first = u[:cut], y[:cut], u, y, cut
        criterion = (f"output error on the last {holdout:g} of the identification samples "
                     f"({u.size - cut} samples), the orders fitted on the part before")
    else:
        u_run, y_run = (np.asarray(validate[0], dtype=float),
                        np.asarray(validate[1], dtype=float))
        first = int(validate[2]) if len(validate) > 2 else 0
        u_tr, y_tr = u, y
        criterion = ("output error on the validation recording (which therefore chose the "
                     "order: its errors are not an independent test)")
    rows = []
    best = None
    for dyn in (None, *orders):
        name = order_text(dyn)
        try:
            if dyn is None:
                res = _fit(kind, u_tr, y_tr, thresholds=thresholds, dt=dt, warmup=warmup,
                           initial_state=initial_state, rate_tau=rate_tau)
                y_hat, _ = res.model_.predict(u_run, dt=dt, state=initial_state)
            else:
                res = fit_hammerstein(kind, u_tr, y_tr, dyn, dt=dt, thresholds=thresholds,
                                      warmup=warmup, nk=nk, initial_state=initial_state,
                                      rate_tau=rate_tau)
                y_hat, _ = res.model_.predict(u_run, dt=dt, state=initial_state)
            held = errors(y_run[first:], y_hat[first:])
        except HystctlError as exc:
            rows.append({"order": name, "status": exc.message})
            continue
        if not (np.isfinite(held["rms_pct"])):
            rows.append({"order": name, "status": "the prediction is not finite"})
            continue
        rows.append({"order": name, "status": "ok", "fit_rms_pct": float(res.rms_pct),
                     "heldout_rms_pct": float(held["rms_pct"]),
                     "heldout_max_pct": float(held["max_pct"]),
                     "heldout_rms": float(held["rms"]), "heldout_max_abs": float(held["max_abs"]),
                     "n": int(y_run.size - first)})
        key = (held["rms_pct"], held["max_pct"])
        if best is None or key < best[0]:
            best = (key, dyn)
    if best is None:
        raise DataError("--dynamics auto: no order could be fitted: " + "; ".join(
            f"{r['order']}: {r['status']}" for r in rows))
    return Selection(best[1], rows, criterion)


def check_not_worse(result: FitResult, static_rms_pct: float, static_max_pct: float, *,
                    what: str = "the Hammerstein model") -> None:
    """Refuse a dynamic model whose identification error exceeds its static part's.

    Dynamics that make the fit worse on the very data they were fitted to mean the fit
    failed (or the initial state does not match the recording); such a model is never
    written.

    Raises
    ------
    DataError
        ``result.rms_pct > static_rms_pct``, with both models' numbers and what to try.
    """
    if result.rms_pct > static_rms_pct:
        raise DataError(
            f"dynamics: {what} fits its own identification data worse than the static model "
            f"alone (rms {result.rms_pct:.4g} % against {static_rms_pct:.4g} %, max "
            f"{result.max_pct:.4g} % against {static_max_pct:.4g} %); it was not written. Try "
            "--dynamics auto (which also considers no dynamics), a lower order, or, for a "
            "recording that starts mid-stroke, --initial-state input or --warmup SECONDS")
