"""Hammerstein identification: the hysteresis model and the linear dynamics, jointly.

With the thresholds fixed the hysteresis output is linear in its parameters,
``w = Phi theta`` (:mod:`hystctl.identify.regressors`), so (HM-1) of
:mod:`hystctl.models.hammerstein` reads

    A(q^{-1}) y = B(q^{-1}) Phi theta                                         (HM-2)

bilinear in the dynamics ``(a, b)`` and the hysteresis ``theta``. Two stages:

1. **a start, then alternating rounds**: first the over-parametrized least squares of Bai
   (Automatica 34(3), 1998): the products ``b_j theta_l`` of (HM-2) as free coefficients, one
   linear problem, split by the rank-1 SVD (exact on noise-free data of a model of the
   class). Then rounds of: ``theta`` by least squares on the *output* error (linear for given
   dynamics: the columns of ``Phi`` filtered by ``B/A``); the dynamics by Steiglitz-McBride
   (IEEE TAC 10(4), 1965: the ARX problem on the signals prefiltered by ``1/A`` of the previous
   round, whose fixed point is the output error's); after each the scale is moved into
   ``theta`` so that ``B(1)/A(1) = 1``. The rounds stop when the output error stops falling.
2. **separable least squares on the output error** (Golub & Pereyra, variable projection):
   ``min over (a, b) of min over theta || y - G_ab[Phi] theta ||``, the inner problem linear
   (the columns of ``Phi`` filtered by ``B/A`` with :func:`scipy.signal.lfilter`), the outer
   one over the few dynamics coefficients by :func:`scipy.optimize.least_squares`, from the
   first stage's solution, which Steiglitz-McBride approaches but need not reach exactly.
   Kept only when it lowers the output error.

Orders: ``("arx", na, nb)`` (``na`` poles, ``nb`` numerator coefficients after the delay
``nk``) or ``("fir", nb)``. An order the data cannot support -- more coefficients than a tenth
of the samples, or a regressor of lower rank than its columns (an input that does not excite
that many dynamics, or poles that cancel zeros) -- is refused with one message.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import DataError, InputError
from hystctl.identify.regressors import design
from hystctl.identify.result import FitResult, errors
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import Signal
from hystctl.models.hammerstein import HammersteinModel
from hystctl.operators import check_thresholds

__all__ = ["fit_hammerstein", "parse_dynamics", "MAX_ROUNDS"]

#: alternating rounds at most (stops earlier when the cost stops falling)
MAX_ROUNDS = 20
#: relative rank tolerance of the column-scaled regressors
RANK_TOL = 1e-10


def parse_dynamics(text: str) -> tuple:
    """``"arx:NA,NB"``, ``"fir:NB"`` -> ``("arx", na, nb)`` / ``("fir", nb)``."""
    kind, _, rest = str(text).strip().partition(":")
    kind = kind.strip().lower()
    try:
        nums = [int(p) for p in rest.replace(" ", "").split(",") if p != ""]
    except ValueError:
        nums = None
    if kind == "arx" and nums is not None and len(nums) == 2 and nums[0] >= 1 and nums[1] >= 1:
        return ("arx", nums[0], nums[1])
    if kind == "fir" and nums is not None and len(nums) == 1 and nums[0] >= 1:
        return ("fir", nums[0])
    raise InputError(f"--dynamics: {text!r} is not arx:NA,NB (poles, numerator coefficients, "
                     "each >= 1) or fir:NB (taps >= 1), e.g. arx:3,3 or fir:20")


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


def _filter_cols(phi, b, a):
    from scipy.signal import lfilter

    return lfilter(b, a, phi, axis=0)


def fit_hammerstein(kind: str, u, y, dynamics, *, dt: float, thresholds=None,
                    n_operators: int | None = None, nk: int = 1, warmup: int = 0,
                    rate_tau: float = 0.0, input: Signal | None = None,
                    output: Signal | None = None, direction: str = "forward",
                    refine: bool = True) -> FitResult:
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

    Returns
    -------
    FitResult
        ``model_`` a :class:`~hystctl.models.hammerstein.HammersteinModel`; the errors are the
        *simulated* output's (output error, from the zero state), % of ``ptp(y)``.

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
    d = design(kind, u, r, dt=dt if kind == "rdpi" else None, rate_tau=rate_tau)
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
    sl = slice(start, None)

    # stage 1a: over-parametrized ARX (Bai, Automatica 34(3), 1998): the products b_j theta_l
    # as free coefficients, one least-squares problem, then the rank-1 split by SVD
    const = [j for j in range(phi.shape[1]) if np.all(phi[:, j] == 1.0)]
    ops = [j for j in range(phi.shape[1]) if j not in const]
    cols = ([-_shift(y, i) for i in range(1, na + 1)]
            + [_shift(phi[:, c], nk + j) for j in range(nb) for c in ops])
    m = np.column_stack(cols + ([phi[:, const]] if const else []))
    coef, rank = _lstsq(m[sl], y[sl])
    if rank < m.shape[1]:
        raise DataError(
            f"dynamics {text}: the data do not support this order: the regressor of the "
            f"dynamics and the hysteresis has rank {rank} < {m.shape[1]} columns (the input "
            "does not excite that many dynamics, or the extra poles would cancel zeros) -- "
            "lower the order")
    a = np.concatenate([[1.0], coef[:na]])
    c = coef[na:na + nb * len(ops)].reshape(nb, len(ops))
    uu, sv, vt = np.linalg.svd(c)
    b = np.concatenate([np.zeros(nk), uu[:, 0] * sv[0]])
    theta = np.zeros(phi.shape[1])
    theta[ops] = vt[0]
    g = b.sum() / a.sum()
    if not (np.isfinite(g) and abs(g) > 0):
        raise DataError(f"dynamics {text}: the identified dynamics have no static gain "
                        "(B(1) = 0); the hysteresis and the dynamics cannot be separated")
    b, theta = b / g, theta * g
    if const:
        theta[const] = coef[na + nb * len(ops):] / a.sum()  # through B/A at unit gain
    # stage 1b: alternating least squares from there: theta on the output error (linear for
    # given dynamics), the dynamics by Steiglitz-McBride (the ARX problem on the signals
    # prefiltered by 1 / A of the previous round, whose fixed point is the output error's)
    prev = np.inf
    rounds = 0
    for i in range(1, MAX_ROUNDS + 1):
        rounds = i
        cols = _filter_cols(phi, b, a)
        theta, _ = _lstsq(cols[sl], y[sl])
        cost = float(np.sum((y[sl] - cols[sl] @ theta) ** 2))
        if not cost < prev * (1.0 - 1e-6):
            break
        prev = cost
        one = np.ones(1)
        yf = _filter_cols(y, one, a)
        wf = _filter_cols(phi @ theta, one, a)
        coef, _ = _lstsq(_arx_rows(yf, wf, na, nb, nk)[sl], yf[sl])
        a_new = np.concatenate([[1.0], coef[:na]])
        if na and np.max(np.abs(np.roots(a_new))) >= 1.0:
            break  # an unstable step: keep the last stable dynamics
        a = a_new
        b = np.concatenate([np.zeros(nk), coef[na:]])
        g = b.sum() / a.sum()
        b, theta = b / g, theta * g
    notes = [f"Hammerstein {kind} + {text} (delay {nk}): over-parametrized LS, then "
             f"{rounds} round(s) of output-error theta / Steiglitz-McBride dynamics"]

    def simulate(a_, b_, th):
        return _filter_cols(phi @ th, b_, a_)

    if refine and na:
        a, b, theta, note = _refine(phi, y, a, b, theta, na, nb, nk, sl)
        notes.append(note)
    model = HammersteinModel(static=d.model(theta, **_static_common(common)), b=b, a=a,
                             dt=float(dt), dynamics=dyn[0], **common)
    y_hat = simulate(a, b, theta)
    e = errors(y[int(warmup):], y_hat[int(warmup):])
    note = "; ".join(notes)
    model.notes = note
    return FitResult(model_=model, method="hammerstein", cond=float("nan"),
                     n_samples=int(u.size - warmup), notes=note,
                     seconds=time.perf_counter() - t0, warmup=int(warmup),
                     state_=model.initial_state(u[0], "zero"), **e)


def _static_common(common: dict) -> dict:
    """The static part's signals: the Hammerstein input, its own output ``w``."""
    out = {"direction": common.get("direction", "forward")}
    if "input" in common:
        out["input"] = common["input"]
    if "output" in common:
        out["output"] = Signal(f"w_{common['output'].name}", common["output"].unit)
    return out


def _refine(phi, y, a, b, theta, na, nb, nk, sl):
    """Separable least squares on the output error over the dynamics (module docstring)."""
    from scipy.optimize import least_squares

    def inner(p):
        a_ = np.concatenate([[1.0], p[:na]])
        b_ = np.concatenate([np.zeros(nk), p[na:]])
        if np.max(np.abs(np.roots(a_))) >= 1.0:
            return None
        cols = _filter_cols(phi, b_, a_)
        th, _ = _lstsq(cols[sl], y[sl])
        return a_, b_, th, y[sl] - cols[sl] @ th

    def resid(p):
        out = inner(p)
        if out is None:
            return np.full(y[sl].size, 1e3 * float(np.ptp(y)))
        return out[3]

    p0 = np.concatenate([a[1:], b[nk:]])
    r0 = resid(p0)
    sol = least_squares(resid, p0, method="lm", x_scale="jac", max_nfev=10 * p0.size)
    best = inner(sol.x)
    if best is None or not float(best[3] @ best[3]) < float(r0 @ r0):
        return a, b, theta, "output-error refinement did not lower the error (kept the first)"
    a2, b2, th2, _ = best
    g = b2.sum() / a2.sum()
    return a2, b2 / g, th2 * g, (f"separable output-error LS: {sol.nfev} evaluations, rms "
                                 f"{np.sqrt(np.mean(r0**2)):.3g} -> "
                                 f"{np.sqrt(np.mean(best[3] ** 2)):.3g}")
