"""Output-error identification of the Bouc–Wen oscillator (``bouc_wen_oscillator``).

The cost is the free-run simulation error: the model runs from the record's initial state
over the whole input, and ``sum (y - y_sim)^2`` over the scored samples is minimized over the
physical parameters by ``scipy.optimize.least_squares`` (trust-region reflective, bounds),
the compiled simulator giving every residual.

Parameters and what the data determine
--------------------------------------
Benchmark form (O1-O2): ``theta = (log m, log c, log k, log alpha, g, e, nu)`` with
``beta gamma = g alpha_s / z_s^nu`` and ``beta delta = e alpha_s / z_s^nu`` (``alpha_s`` the
start's ``alpha``, ``z_s = alpha_s rms(y)`` a scale of the restoring force: ``g, e`` compare
the hysteretic terms of O2 with ``alpha`` and are of order 1; the benchmark has
``g = 0.53``, ``e = -0.73``). ``beta`` itself is not determined (only the products
are): it stays at the value given (option ``beta``, default the benchmark's 1e3). No parameter
enters the benchmark form's output linearly, so there is nothing to project out.

Piezo form (O3-O4): the output is ``d`` times the response with ``d = 1`` (``h`` scales with
``d``), so ``d`` is solved by linear least squares inside every residual (variable projection,
Golub and Pereyra 1973) and ``theta = (log k, log c, log alpha, log beta, gamma / beta)`` with
``m`` fixed at the value given (only ``k / m`` and ``c / m`` are determined) and
``|gamma| <= beta`` (the region where ``h`` stays bounded for every input).

Bounds keep the model stable and passive: ``m, c, k, alpha > 0`` (through the logarithms,
within four decades of the start), ``1 <= nu <= 4``; a simulation that leaves the finite
numbers gives a large residual, so a step there is rejected.

Starting values
---------------
1. A linear ARX(2, 2) fit ``y(k) = -a1 y(k-1) - a2 y(k-2) + b1 u(k-1) + b2 u(k-2)`` gives the
   small-signal mode (``omega_n``, ``zeta``) and static compliance: ``m``, ``c`` and the total
   stiffness ``K = k + alpha`` (the Bouc–Wen force starts as ``alpha x``).
2. The loop's shape: ``alpha / K`` in {0.3, 0.5, 0.7} times ``(g, e)`` on a 3 x 4 grid
   (``g`` in 0.25, 0.5, 1; ``e`` in -1, -0.5, 0, 0.5; jittered by 1 % from ``seed``) are 36
   starts, screened by their cost on a leading part of the record (the first ``short``
   samples, continuation in record length); local searches from the best :data:`N_LOCAL`
   there; the best of those (ties by start index, so the choice is deterministic) is refined
   on the whole record. Piezo form: ``alpha``, ``beta ptp(u)``, ``gamma / beta`` on a 3 x 3 x 3
   grid, the mode from the ARX start.

Convergence is to a tolerance (``ftol = xtol = 1e-12``, ``gtol = 1e-12``), never to an
iteration cap: a search that stops on the evaluation limit raises
:class:`~hystctl.errors.FitError` naming the residual reached. The result does not depend on
the BLAS kernel beyond that tolerance.

Substeps (``substeps="auto"``): the smallest number of RK4 steps per sample with a step of at
most ``1 / (100 f_b)`` and ``0.05 / omega_n``, ``f_b`` the frequency below which 99.9 % of the
input's power lies; 750 Hz samples of a 5-150 Hz multisine give 20 (15 kHz, the benchmark's
integration rate).
"""

from __future__ import annotations

import math
import time

import numpy as np

from hystctl.errors import FitError, InputError
from hystctl.identify.prediction import check_warmup
from hystctl.identify.result import FitResult, errors
from hystctl.identify.signals import count, model_labels, refuse, state_name, training_signals
from hystctl.models.bouc_wen_oscillator import (
    FORM_CODE,
    FORMS,
    INTERPOLATIONS,
    MAX_SUBSTEPS,
    BoucWenOscillator,
    decimate_output,
    fine_input,
    osc_simulate,
)

__all__ = ["fit_bouc_wen_oscillator", "fit_bouc_wen_oscillator_recordings", "arx_start",
           "auto_substeps", "DEFAULT_SHORT"]

#: the kind, for messages
KIND = "bouc_wen_oscillator"
#: samples of the leading part the multistart runs on (continuation in record length)
DEFAULT_SHORT = 4096
#: local searches of the multistart (from the best screened starts)
N_LOCAL = 2
#: residual evaluations allowed per local search (a safety limit: reaching it is an error)
MAX_NFEV = 2000
_TOL = 1e-12


def auto_substeps(u: np.ndarray, dt: float, omega_n: float | None = None) -> int:
    """RK4 steps per sample from the input's content (module docstring)."""
    u = np.asarray(u, dtype=float) - np.mean(u)
    p = np.abs(np.fft.rfft(u)) ** 2
    f = np.fft.rfftfreq(u.size, dt)
    c = np.cumsum(p)
    fb = float(f[min(int(np.searchsorted(c, 0.999 * c[-1])), f.size - 1)]) if c[-1] > 0 else 0.0
    n = max(1, math.ceil(dt * 100.0 * fb - 1e-9))
    if omega_n:
        n = max(n, math.ceil(dt * omega_n / 0.05 - 1e-9))
    return int(min(n, MAX_SUBSTEPS))


def arx_start(u, y, dt: float) -> dict[str, float]:
    """``m, c, K`` of the second-order mode of an ARX(2, 2) fit (module docstring, step 1).

    ``u`` and ``y`` may be sequences of recordings (sampled every ``dt``): their rows are
    stacked, each recording's from its own samples.

    Raises
    ------
    FitError
        The ARX poles are not a stable mode (no second-order start from these data).
    """
    us, ys = ((u, y) if isinstance(u, list | tuple) else ([u], [y]))
    A = np.vstack([np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
                   for u, y in zip(us, ys, strict=True)])
    theta, *_ = np.linalg.lstsq(A, np.concatenate([y[2:] for y in ys]), rcond=None)
    a1, a2, b1, b2 = (float(q) for q in theta)
    poles = np.roots([1.0, a1, a2]).astype(complex)
    if np.any(np.abs(poles) >= 1.0) or np.any(np.abs(poles) == 0.0):
        raise FitError(f"bouc_wen_oscillator: the ARX(2, 2) start has poles {poles} (not a "
                       "stable mode): the data do not show a second-order response")
    s = np.log(poles) / dt
    wn = float(np.sqrt(np.abs(np.prod(s))).real)
    zeta = float(-np.sum(s).real / (2.0 * wn))
    gain = (b1 + b2) / (1.0 + a1 + a2)
    if not gain > 0.0:
        raise FitError(f"bouc_wen_oscillator: the ARX(2, 2) static gain is {gain:.4g} (not > "
                       "0): a force-to-displacement oscillator needs a positive compliance")
    K = 1.0 / gain
    m = K / wn**2
    return {"m": m, "c": max(2.0 * zeta * wn * m, 1e-6 * wn * m), "K": K, "wn": wn,
            "zeta": zeta}


class _Problem:
    """The output-error residual of one form over recordings (scaled by ``1 / rms(y)``).

    ``parts`` are ``(u, y, dt, state, first)`` of each recording: each is simulated from its
    own state with its own sample time and scored from its own ``first`` sample; the
    residual is their concatenation (:mod:`~.multirec`).
    """

    def __init__(self, form, parts, substeps, interpolation, output_filter, fixed):
        self.form = form
        self.parts = parts
        self.N = substeps
        self.ufs = [fine_input(u, substeps, interpolation) for u, _, _, _, _ in parts]
        self.linear = interpolation != "hold"
        self.decim = output_filter == "decimate" and substeps > 1
        self.fixed = fixed
        self.y = np.concatenate([y[first:] for _, y, _, _, first in parts])
        self.scale = float(np.sqrt(np.mean((self.y - np.mean(self.y)) ** 2))) or 1.0
        self.nfev = 0

    def params(self, theta) -> np.ndarray:
        f = self.fixed
        if self.form == "benchmark":
            m, c, k, alpha = (math.exp(q) for q in theta[:4])
            g, e = float(theta[4]), float(theta[5])
            nu = float(theta[6]) if len(theta) > 6 else f["nu"]
            sc = f["a_s"] / f["z_s"] ** nu / f["beta"]
            return np.array([m, c, k, alpha, f["beta"], g * sc, e * sc, nu, 1.0])
        k, c, alpha, beta = (math.exp(q) for q in theta[:4])
        return np.array([f["m"], c, k, alpha, beta, beta * float(theta[4]), 0.0, 1.0, 1.0])

    def simulate(self, p) -> np.ndarray:
        """The scored samples of every recording's simulated output, concatenated."""
        out = []
        for uf, (_, _, dt, st0, first) in zip(self.ufs, self.parts, strict=True):
            y, xf, _ = osc_simulate(FORM_CODE[self.form], p, uf, self.linear, self.N, dt, st0,
                                    self.decim)
            if self.decim:
                y = decimate_output(xf, self.N)
            out.append(y[first:])
        return np.concatenate(out)

    def solve(self, theta):
        """``(p, y_sim)``: the parameters (``d`` projected for the piezo form) and the scored
        output."""
        p = self.params(theta)
        ys = self.simulate(p)
        if self.form == "piezo":
            with np.errstate(over="ignore", invalid="ignore"):
                den = float(ys @ ys)
            d = float(ys @ self.y) / den if den > 0.0 else 1.0
            p[8] = d
            ys = d * ys
            # h scales with d (module docstring): x(d) = d x(1) exactly
        return p, ys

    def residual(self, theta):
        self.nfev += 1
        _, ys = self.solve(theta)
        r = (ys - self.y) / self.scale
        if not np.all(np.isfinite(r)):
            return np.full(r.size, 1e6)
        return r


def _bounds(theta0, form):
    lo = np.array(theta0, dtype=float)
    hi = np.array(theta0, dtype=float)
    nlog = 4
    lo[:nlog] -= math.log(1e4)
    hi[:nlog] += math.log(1e4)
    if form == "benchmark":
        lo[4:6], hi[4:6] = -50.0, 50.0
        if lo.size > 6:
            lo[6], hi[6] = 1.0, 4.0
    else:
        lo[4], hi[4] = -1.0, 1.0
    return lo, hi


def _local(prob, theta0, lo, hi):
    from scipy.optimize import least_squares

    theta0 = np.clip(theta0, lo + 1e-12 * np.abs(lo), hi - 1e-12 * np.abs(hi))
    return least_squares(prob.residual, theta0, bounds=(lo, hi), method="trf", x_scale="jac",
                         ftol=_TOL, xtol=_TOL, gtol=_TOL, max_nfev=MAX_NFEV)


def fit_bouc_wen_oscillator(u, y, *, dt=None, form: str = "benchmark", substeps="auto",
                            interpolation: str = "bandlimited", output_filter: str = "none",
                            beta: float | None = None, m: float | None = None,
                            fix_nu: float | None = None, short: int | None = None,
                            start: dict | None = None, method: str = "lsq", input=None,
                            output=None, direction: str | None = None, thresholds=None,
                            n_operators=None, constraint: str = "none", n_starts=None,
                            max_iter=None, seed: int = 0, warmup: int = 0,
                            initial_state="zero", **unused) -> FitResult:
    """Identify a Bouc–Wen oscillator by output error (module docstring).

    Parameters
    ----------
    u : array_like, shape (n,)
        Input samples (force [N], benchmark form; voltage [V], piezo form).
    y : array_like, shape (n,)
        Measured displacement [m or the record's unit].
    dt : float
        Sample time [s] (required).
    form : {"benchmark", "piezo"}
    substeps : int or "auto"
        RK4 steps per sample (module docstring).
    interpolation : {"hold", "linear", "bandlimited"}
        The input inside a sample (:mod:`hystctl.models.bouc_wen_oscillator`); default
        ``bandlimited``, a record of a band-limited input as the benchmark's.
    output_filter : {"none", "decimate"}
        Sample ``x(t_k)``, or read it through the benchmark's decimation chain.
    beta : float, optional
        Benchmark form: the normalization of ``beta`` (default 1e3, the benchmark's).
    m : float, optional
        Piezo form: the modal mass the ratios are expressed with (default 1).
    fix_nu : float, optional
        Benchmark form: keep ``nu`` at this value (``>= 1``).
    short : int, optional
        Samples of the multistart's leading part (default :data:`DEFAULT_SHORT`).
    start : dict, optional
        Starting parameters (``m, c, k, alpha, gamma, delta, nu``, or the piezo form's) in
        place of the ARX start and the multistart: the local search runs from them alone.
    seed : int
        Seed of the jitter added to the grid starts (``numpy.random.default_rng``).
    warmup : int
        Leading samples simulated but not scored.
    initial_state : "zero" or ndarray, shape (4,)
        At rest, or ``[x, x', z, u_prev]`` given.

    Returns
    -------
    FitResult
        ``method="output_error"``; ``cond`` of the column-scaled Jacobian at the solution.

    Raises
    ------
    InputError
        Bad signals or options (named).
    FitError
        No stable start, or a local search stopped on its evaluation limit.
    """
    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, n_starts, max_iter, method, constraint, form,
            interpolation, output_filter, unused)
    if dt is None or not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise InputError(f"dt: the {KIND} model is dynamic and needs the sample time dt > 0 "
                         "(s): give --sample-rate HZ or a time column")
    dt = float(dt)
    u, y = training_signals(u, y, min_samples=20)
    labels = model_labels(input, output, direction)
    warmup = check_warmup(warmup, u.size, least=20, what="fitted")
    short = count(short, "short", DEFAULT_SHORT, lo=100)
    rng = _rng(seed)
    st0 = _state(u, initial_state, form)
    model, cond, notes, y_hat = _fit([(u, y, dt, st0, warmup)], form, substeps,
                                     interpolation, output_filter, beta, m, fix_nu, short,
                                     start, rng, labels)
    return FitResult(model_=model, method="output_error", cond=cond,
                     n_samples=int(u.size - warmup), notes=notes,
                     seconds=time.perf_counter() - t0, warmup=warmup,
                     initial_state=state_name(initial_state), state_=st0,
                     **errors(y[warmup:], y_hat))


def fit_bouc_wen_oscillator_recordings(
        recordings, *, form: str = "benchmark", substeps="auto",
        interpolation: str = "bandlimited", output_filter: str = "none",
        beta: float | None = None, m: float | None = None, fix_nu: float | None = None,
        short: int | None = None, start: dict | None = None, method: str = "lsq", input=None,
        output=None, direction: str | None = None, thresholds=None, n_operators=None,
        constraint: str = "none", n_starts=None, max_iter=None, seed: int = 0,
        **unused) -> FitResult:
    """One Bouc–Wen oscillator over several recordings (:mod:`~.multirec`): one output-error
    residual, the concatenation of every recording simulated from its own state (at rest or
    given) with its own sample time and scored after its own warm-up.

    The ARX start is fitted on the stacked rows of the recordings sampled as the first one;
    the multistart screens and searches on the first ``short`` samples of every recording
    and refines on all of them; the substeps (``"auto"``) are the most any recording needs.
    The other options are :func:`fit_bouc_wen_oscillator`'s.

    Returns
    -------
    FitResult
        Errors over all scored samples; per recording in ``recordings``.
    """
    from hystctl.identify.multirec import checked_recordings, recordings_result

    t0 = time.perf_counter()
    _refuse(thresholds, n_operators, n_starts, max_iter, method, constraint, form,
            interpolation, output_filter, unused)
    recs = checked_recordings(KIND, recordings, least=20, need_dt=True, min_samples=20)
    labels = model_labels(input, output, direction)
    short = count(short, "short", DEFAULT_SHORT, lo=100)
    rng = _rng(seed)
    states = []
    for rec in recs:
        try:
            states.append(_state(rec.u, rec.initial_state, form))
        except InputError as exc:
            raise InputError(f"{rec.name}: {exc.message}") from None
    model, cond, notes, _ = _fit([(rec.u, rec.y, rec.dt, st, rec.warmup)
                                  for rec, st in zip(recs, states, strict=True)], form,
                                 substeps, interpolation, output_filter, beta, m, fix_nu,
                                 short, start, rng, labels)
    return recordings_result(model, recs, states, method="output_error", cond=cond,
                             notes=notes, t0=t0)


def _refuse(thresholds, n_operators, n_starts, max_iter, method, constraint, form,
            interpolation, output_filter, unused) -> None:
    refuse(KIND, {"thresholds": thresholds, "n_operators": n_operators, "n_starts": n_starts,
                  "max_iter": max_iter, **unused},
           "form, substeps, interpolation, output_filter, beta, m, fix_nu, short, start")
    if method != "lsq":
        raise InputError(f"method: the {KIND} family is fitted by output-error least squares "
                         f"(method 'lsq'), not {method!r}")
    if constraint != "none":
        raise InputError(f"constraint: the {KIND} fit takes no constraint ({constraint!r})")
    if form not in FORMS:
        raise InputError(f"form: {form!r}; valid: {', '.join(FORMS)}")
    if interpolation not in INTERPOLATIONS:
        raise InputError(f"interpolation: {interpolation!r}; valid: {', '.join(INTERPOLATIONS)}")
    if output_filter not in ("none", "decimate"):
        raise InputError(f"output_filter: {output_filter!r}; valid: none, decimate")


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InputError(f"seed: expected an integer, got {seed!r}")
    return np.random.default_rng(int(seed))


def _state(u, initial_state, form) -> np.ndarray:
    if isinstance(initial_state, str) and initial_state != "zero":
        raise InputError(f"initial_state: the {KIND} fit starts from rest ('zero') or a given "
                         f"state [x, x', z, u_prev], not {initial_state!r} (the rest state "
                         "under the first input depends on the parameters being fitted); use "
                         "a warm-up")
    probe = BoucWenOscillator(form=form)
    return (probe.initial_state(float(u[0]), initial_state) if isinstance(initial_state, str)
            else probe.initial_state(float(u[0]), np.asarray(initial_state, dtype=float)))


def _fit(parts, form, substeps, interpolation, output_filter, beta, m, fix_nu, short, start,
         rng, labels):
    """The output-error fit over ``parts`` (``(u, y, dt, state, first)`` per recording,
    :class:`_Problem`): ``(model, cond, notes, scored y_hat)``.

    Raises
    ------
    FitError
        No stable start, or a local search stopped on its evaluation limit.
    """
    kind = KIND
    dt0 = parts[0][2]
    same = [(u[first:], y[first:]) for u, y, dt, _, first in parts if dt == dt0]
    lin = (arx_start([u for u, _ in same], [y for _, y in same], dt0) if start is None
           else None)
    wn = lin["wn"] if lin else None
    if substeps == "auto":
        N = max(auto_substeps(u, dt, wn) for u, _, dt, _, _ in parts)
    else:
        N = count(substeps, "substeps", 20)
        if N > MAX_SUBSTEPS:
            raise InputError(f"substeps: at most {MAX_SUBSTEPS}, got {N}")
    y_sc = np.concatenate([y[first:] for _, y, _, _, first in parts])
    n_all = sum(u.size for u, _, _, _, _ in parts)
    fixed: dict[str, float] = {}
    if form == "benchmark":
        fixed["beta"] = float(beta) if beta is not None else 1.0e3
        if not (math.isfinite(fixed["beta"]) and fixed["beta"] > 0):
            raise InputError(f"beta: the normalization must be > 0, got {beta!r}")
        if m is not None:
            raise InputError("m: the benchmark form fits the mass; m fixes the piezo form's")
        y_rms = float(np.std(y_sc)) or 1.0
    else:
        fixed["m"] = float(m) if m is not None else 1.0
        if beta is not None or fix_nu is not None:
            raise InputError("beta/fix_nu: options of the benchmark form only")

    def theta_of(pd: dict[str, float]) -> np.ndarray:
        if form == "benchmark":
            nu = pd.get("nu", 1.0)
            sc = fixed["a_s"] / fixed["z_s"] ** nu / fixed["beta"]
            return np.array([math.log(pd["m"]), math.log(pd["c"]), math.log(pd["k"]),
                             math.log(pd["alpha"]), pd["gamma"] / sc, pd["delta"] / sc, nu])
        return np.array([math.log(pd["k"]), math.log(pd["c"]), math.log(pd["alpha"]),
                         math.log(pd["beta"]), pd["gamma"] / pd["beta"]])

    starts: list[np.ndarray] = []
    if form == "benchmark":
        if start is not None:
            fixed["a_s"] = float(start["alpha"])
            fixed["z_s"] = fixed["a_s"] * y_rms
            starts.append(theta_of(start))
        else:
            fixed["a_s"] = 0.5 * lin["K"]
            fixed["z_s"] = fixed["a_s"] * y_rms
            nu0 = fix_nu or 1.0
            for frac in (0.3, 0.5, 0.7):
                for g in (0.25, 0.5, 1.0):
                    for e in (-1.0, -0.5, 0.0, 0.5):
                        th = np.array([math.log(lin["m"]), math.log(lin["c"]),
                                       math.log((1.0 - frac) * lin["K"]),
                                       math.log(frac * lin["K"]), g, e, nu0])
                        th[4:6] += 0.01 * rng.standard_normal(2)
                        starts.append(th)
    else:
        if start is not None:
            starts.append(theta_of(start))
        else:
            # the mode of the ARX start: k/m = wn^2, c/m = 2 zeta wn; the loop's shape on a
            # grid: alpha (the hysteretic share), beta ptp(u) (how fast h saturates), gamma/beta
            span = float(np.ptp(np.concatenate([u for u, _, _, _, _ in parts]))) or 1.0
            for a in (0.1, 0.3, 0.6):
                for b in (0.5, 2.0, 8.0):
                    for t in (-0.5, 0.0, 0.5):
                        pd = {"k": fixed["m"] * lin["wn"] ** 2,
                              "c": lin["c"] / lin["m"] * fixed["m"], "alpha": a,
                              "beta": b / span, "gamma": t * b / span}
                        th = theta_of(pd)
                        th[2:4] += 0.01 * rng.standard_normal(2)
                        starts.append(th)

    def make(first_n):  # the first first_n samples of every recording
        return _Problem(form, [(u[:first_n], y[:first_n], dt, st0,
                                min(first, u[:first_n].size - 20))
                               for u, y, dt, st0, first in parts], N, interpolation,
                        output_filter, fixed)

    if form == "benchmark" and fix_nu is not None:
        fixed["nu"] = float(fix_nu)
        if not (math.isfinite(fixed["nu"]) and fixed["nu"] >= 1.0):
            raise InputError(f"fix_nu: the exponent must be >= 1, got {fix_nu!r}")
        starts = [th[:6] for th in starts]
    nfev = 0
    n_tried = len(starts)
    theta = starts[0]
    if len(starts) > 1:
        # screen every start by its cost on the leading part, search locally from the best
        # N_LOCAL of them there, keep the best (ties: the lower start index)
        lead = make(short)
        costs = []
        for i, th in enumerate(starts):
            r = lead.residual(th)
            costs.append((float(r @ r), i))
        results = []
        for _, i in sorted(costs)[:N_LOCAL]:
            lo, hi = _bounds(starts[i], form)
            r = _local(lead, starts[i], lo, hi)
            results.append((float(r.cost) if np.isfinite(r.cost) else math.inf, i, r))
        nfev += lead.nfev
        theta = min(results, key=lambda q: (q[0], q[1]))[2].x
    prob = make(max(u.size for u, _, _, _, _ in parts))
    lo, hi = _bounds(theta, form)
    res = _local(prob, theta, lo, hi)
    nfev += prob.nfev
    if res.status <= 0 or not np.isfinite(res.cost):
        rms = math.sqrt(2.0 * res.cost / max(prob.y.size, 1)) * prob.scale
        raise FitError(f"{kind}: the output-error search did not converge ({res.message}) "
                       f"after {prob.nfev} simulations: rms residual {rms:.4g} (output units) "
                       f"at {prob.params(res.x).round(6).tolist()}; nothing is returned as a "
                       "result")
    p, y_hat = prob.solve(res.x)
    J = res.jac
    nrm = np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(J / np.where(nrm > 0, nrm, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    names = ("m", "c", "k", "alpha", "beta", "gamma", "delta", "nu", "d")
    pd = dict(zip(names, (float(q) for q in p), strict=True))
    notes = (f"output error ({form} form), {n_tried} start(s) screened and the best "
             f"{min(N_LOCAL, n_tried)} searched on the first "
             f"{min(short, parts[0][0].size) if len(parts) == 1 else short} samples"
             + ("" if len(parts) == 1 else " (at most) of each recording")
             + f", then refined on all {n_all}; {nfev} simulations; "
             f"{N} RK4 substeps per sample, input {interpolation}, output {output_filter}; "
             + (f"beta fixed at {fixed['beta']:g} (only beta gamma, beta delta are determined)"
                if form == "benchmark" else
                f"m fixed at {fixed['m']:g} (only k/m, c/m are determined); d projected"))
    model = BoucWenOscillator(form=form, **pd, substeps=N, interpolation=interpolation,
                              output_filter=output_filter, notes=notes, **labels)
    return model, cond, notes, y_hat


def fit_keywords(u, y, *, max_iter=1000, thresholds=None, n_operators=None, constraint="none",
                 n_starts=None, seed=0, dt=None, method="lsq", input=None, output=None,
                 direction=None, warmup=0, initial_state="zero", **kw) -> FitResult:
    """:func:`fit_bouc_wen_oscillator` with :func:`hystctl.identify.fit`'s keywords (the
    registered fitter): fit's default ``max_iter = 1000`` leaves the oscillator's own."""
    return fit_bouc_wen_oscillator(
        u, y, max_iter=None if max_iter == 1000 else max_iter, thresholds=thresholds,
        n_operators=n_operators, constraint=constraint, n_starts=n_starts, seed=seed, dt=dt,
        method=method, input=input, output=output, direction=direction, warmup=warmup,
        initial_state=initial_state, **kw)


def fit_keywords_recordings(recordings, *, max_iter=None, **kw) -> FitResult:
    """:func:`fit_bouc_wen_oscillator_recordings` with the keywords of :func:`fit_keywords`."""
    return fit_bouc_wen_oscillator_recordings(
        recordings, max_iter=None if max_iter == 1000 else max_iter, **kw)


fit_keywords.options_from = fit_bouc_wen_oscillator  # its options: family_options()
fit_keywords.recordings = fit_keywords_recordings  # the fit over several recordings
