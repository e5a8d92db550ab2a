"""The CRPI model (piezo eq. 9) identified from one recording of voltage, load and displacement.

The paper identifies its parts from separate experiments (``hystctl.stages.crpi``, the
spec stage ``identify_crpi``: ``u`` alone for ``H1``, ``F`` alone for ``H2``, and both together
for the coupling ``lambda``). A measured recording in which ``u`` and ``F`` act together is
identified here in two steps:

1. ``H1[u] + H2[F]`` by one linear least-squares fit: with the thresholds fixed, eqs. 6 and 7
   are linear in their offsets and slopes, so the regressor is the two RDPI regressors side by
   side (:func:`hystctl.identify.regressors.design`) with one constant column (the bias, kept
   in ``H1``; ``H2``'s is 0). ``h1="pi"`` fits a classical ``H1`` (eq. 5) instead.
2. the coupling network ``lambda(u, F)`` (eq. 8) trained on what step 1 leaves,
   ``y - H1[u] - H2[F]`` (:func:`hystctl.identify.network.train_network`); not when ``u``
   and ``F`` lie on one line, nor when ``H1`` and ``H2`` are confounded (what step 1 leaves
   is then how it split the confounded directions, not the coupling).

From one recording the coupling cannot be told apart from what ``H1`` and ``H2`` miss of the
voltage and load hysteresis alone: the network learns both. The separate-experiment stage is
the paper's procedure; this is what a single measured file allows. Pairs are taken sample by
sample, ``(u(k), F(k)) -> y(k)``, as every ``hystctl identify --data`` fit.
"""

from __future__ import annotations

import time

import numpy as np

from hystctl.errors import InputError
from hystctl.identify.confounding import (
    CONFOUNDED,
    block_report,
    rate_explained,
    separable_directions,
)
from hystctl.identify.linear import scaled_cond, solve
from hystctl.identify.network import train_network
from hystctl.identify.recordings import Recording
from hystctl.identify.regressors import design
from hystctl.identify.result import FitResult, errors
from hystctl.identify.ridge import ridge_gcv
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import CouplingNetwork, CRPIModel, PIModel, RDPIModel, Signal
from hystctl.operators import check_thresholds

__all__ = ["fit_crpi", "fit_crpi_separate", "crpi_diagnostics", "score_against_pi",
           "fit_coupling", "bilinear_coupling", "REGULARIZE"]

#: how a one-recording fit is regularized (:func:`fit_crpi`)
REGULARIZE = ("gcv", "none")


def _column(x, name: str) -> np.ndarray:
    v = np.ascontiguousarray(x, dtype=float)
    if v.ndim != 1 or v.size < 10:
        raise InputError(f"{name}: expected at least 10 samples in one column, got shape "
                         f"{np.shape(x)}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name}: contains NaN or infinite values")
    return v


def _diagnostics(h1: str, d1, A1: np.ndarray, A2: np.ndarray, u: np.ndarray,
                 F: np.ndarray) -> tuple[dict, list[str], bool]:
    """What one recording of ``u`` and ``F`` determines (:mod:`~.confounding`).

    Returns the ``fit.diagnostics`` block, the warnings, and whether the coupling network is
    identifiable (the samples ``(u, F)`` do not lie on one line).
    """
    blocks = block_report(A1, A2, ("H1", "H2"))
    signals = block_report(u[:, None], F[:, None], ("u", "F"))
    diag = {"H1_H2": blocks.to_dict(),
            "u_F_correlation": float(signals.rho[0])}
    warnings = []
    if blocks.confounded:
        warnings.append(
            f"H1 and H2 are confounded on this recording: {blocks.n_confounded} of "
            f"{blocks.rho.size} load direction(s) of H2 are reproduced by H1 (canonical "
            f"correlation up to {float(blocks.rho[0]):.6f} > {blocks.threshold:g}), so the "
            "data cannot say whether the voltage or the load caused them; identify H2 from a "
            "load-only recording (--load-data, --coupled-data) or from a recording where "
            "u and F move independently")
    if h1 == "rdpi":
        m = d1.thresholds.size
        rates = block_report(A1[:, :m], A1[:, m:2 * m], ("offsets", "rate_terms"))
        diag["H1_rate_terms"] = rates.to_dict()
        if rates.confounded:
            warnings.append(
                f"H1's rate terms k_i du/dt p_i (eq. 6) are not identifiable apart from its "
                f"offsets on this recording (canonical correlation {float(rates.rho[0]):.6f}): "
                "one rate profile; fit H1 over recordings at several frequencies")
        else:
            warnings += _one_rate_profile(u, d1, diag)
    coupling_ok = not signals.confounded
    if not coupling_ok:
        warnings.append(
            f"u and F move together on this recording (correlation {float(signals.rho[0]):.6f})"
            ": the coupling network lambda(u, F) would be fitted along one line of the (u, F) "
            "plane and extrapolate off it; the model has no coupling term")
    diag["coupling_identifiable"] = coupling_ok
    return diag, warnings, coupling_ok


def _one_rate_profile(u: np.ndarray, d1, diag: dict) -> list[str]:
    """The warning when an RDPI ``H1``'s recording has one rate profile
    (:func:`~hystctl.identify.confounding.rate_explained`), recorded in ``diag``."""
    r2 = rate_explained(u, d1.rate)
    diag["H1_rate_profile_r2"] = r2
    if r2 <= CONFOUNDED:
        return []
    return [f"H1's rate terms k_i du/dt p_i (eq. 6) are fitted on one rate profile (the voltage "
            f"and its direction explain {r2:.4f} of du/dt): they cannot be told apart from "
            "rate-independent shape the PI class misses, so the model is determined at this "
            "recording's rates only and may be worse than a PI at others; fit H1 over "
            "recordings at several frequencies, or a classical H1 (eq. 5)"]


def crpi_diagnostics(u, F, *, dt: float, thresholds=None, load_thresholds=None,
                     h1: str = "rdpi", n_operators: int = 7, n_load_operators: int = 5
                     ) -> tuple[dict, list[str]]:
    """What one recording of ``u`` and ``F`` can determine, before any fit.

    The report :func:`fit_crpi` records as ``fit.diagnostics`` (the principal angles of the
    ``H1`` and ``H2`` regressors, of ``H1``'s offsets and rate terms, the correlation of
    ``u`` and ``F``) and the warnings it prints; parameters as :func:`fit_crpi`.
    """
    u = _column(u, "--input")
    F = _column(F, "--load")
    if u.size != F.size:
        raise InputError(f"crpi: --input and --load need the same length, got {u.size}, "
                         f"{F.size}")
    r1 = (check_thresholds(thresholds, name="--thresholds") if thresholds is not None
          else uniform_thresholds(h1, u, n_operators))
    r2 = (check_thresholds(load_thresholds, name="--load-thresholds")
          if load_thresholds is not None else uniform_thresholds("rdpi", F, n_load_operators))
    d1 = design(h1, u, r1, dt=dt)
    d2 = design("rdpi", F, r2, dt=dt)
    diag, warnings, _ = _diagnostics(h1, d1, d1.A[:, :-1], d2.A[:, :-1], u, F)
    return diag, warnings


def fit_crpi(u, F, y, *, dt: float, thresholds=None, load_thresholds=None, h1: str = "rdpi",
             n_operators: int = 7, n_load_operators: int = 5, n_hidden: int = 6,
             training: str = "lbfgs", seed: int = 0, max_iter: int | None = None,
             input: Signal | None = None, load: Signal | None = None,
             output: Signal | None = None, regularize: str = "gcv") -> FitResult:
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
    regularize : {"gcv", "none"}
        ``"gcv"`` (default): the load directions of ``H2`` that ``H1`` reproduces
        (canonical correlation above :data:`~hystctl.identify.confounding.CONFOUNDED`) are
        left out, and the rest is a ridge fit towards the voltage-only fit (``H1`` alone,
        ``H2 = 0``) with the ridge chosen by generalized cross-validation
        (:func:`~hystctl.identify.ridge.ridge_gcv`); no coupling network when ``u`` and
        ``F`` move together, nor when ``H1`` and ``H2`` are confounded (the residual is then
        not the coupling). ``"none"``: one plain least-squares fit of ``H1 + H2`` and the
        network on its residual, whatever the data.

    Returns
    -------
    FitResult
        ``model_`` a :class:`~hystctl.models.CRPIModel`; errors of the whole model on ``y``;
        ``notes`` gives the network's training summary; ``diagnostics`` the confounding
        report (:mod:`hystctl.identify.confounding`); ``warnings`` what the data could not
        determine.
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
    if regularize not in REGULARIZE:
        raise InputError(f"crpi: regularize must be one of {', '.join(REGULARIZE)}, got "
                         f"{regularize!r}")
    r1 = (check_thresholds(thresholds, name="--thresholds") if thresholds is not None
          else uniform_thresholds(h1, u, n_operators))
    r2 = (check_thresholds(load_thresholds, name="--load-thresholds")
          if load_thresholds is not None else uniform_thresholds("rdpi", F, n_load_operators))
    d1 = design(h1, u, r1, dt=dt)
    d2 = design("rdpi", F, r2, dt=dt)
    A1, A2 = d1.A[:, :-1], d2.A[:, :-1]
    diag, warnings, coupling_ok = _diagnostics(h1, d1, A1, A2, u, F)
    how = []
    if regularize == "none":
        # one constant column: the bias of H1 + H2 (kept in H1)
        A = np.hstack([A1, A2, np.ones((u.size, 1))])
        names = [f"H1 {c}" for c in d1.names[:-1]] + [f"H2 {c}" for c in d2.names[:-1]] + ["1"]
        x, cond = solve(A, y, names=names)
        x1, x2, bias = x[:A1.shape[1]], x[A1.shape[1]:-1], float(x[-1])
        coupling_ok = True
        how.append("H1 + H2 by one plain least-squares fit (no regularization)")
    else:
        # the prior: the voltage-only fit (H1 alone, H2 = 0), the simplest model
        x10, _ = solve(d1.A, y, names=d1.names)
        W, rho = separable_directions(A1, A2)
        A = np.hstack([A1, A2 @ W])
        x, bias, info = ridge_gcv(A, y, np.concatenate([x10[:-1], np.zeros(W.shape[1])]))
        x1, x2 = x[:A1.shape[1]], W @ x[A1.shape[1]:]
        cond = scaled_cond(np.hstack([A, np.ones((u.size, 1))]))
        diag["ridge"] = {"prior": "voltage-only fit (H1 alone, H2 = 0)",
                         "lambda_rel": info["lambda"], "effective_parameters": info["dof"],
                         "damped_directions": info["damped"],
                         "H2_directions_kept": int(W.shape[1]),
                         "H2_directions_dropped": int(A2.shape[1] - W.shape[1])}
        how.append(f"H1 + H2 by ridge towards the voltage-only fit, lambda = "
                   f"{info['lambda']:.3g} s_1^2 by GCV ({info['dof']:.3g} effective "
                   f"parameters); H2 on {W.shape[1]} of {A2.shape[1]} load directions (the "
                   "others confounded with H1)")
        if coupling_ok and diag["H1_H2"]["confounded"]:
            # how H1 and H2 split the confounded directions is arbitrary: the residual is not
            # the coupling, and a network on it learns that split along the recording's path
            coupling_ok = False
            diag["coupling_identifiable"] = False
            warnings.append(
                "no coupling network: with H1 and H2 confounded, what they leave of this "
                "recording is not the coupling lambda(u, F) alone (a network trained on it "
                "learns how the fit split the confounded directions, and extrapolates that to "
                "other phase relations); identify lambda by the paper's procedure "
                "(--load-data, --coupled-data) or from u and F at different frequencies")
    m1, m2 = r1.size, r2.size
    n1 = m1 if h1 == "pi" else 2 * m1
    u_sig = input or Signal("u", "V")
    f_sig = load or Signal("F", "N")
    y_sig = output or Signal("y", "")
    if h1 == "pi":
        part1 = PIModel(thresholds=r1, weights=x1[:m1], bias=bias, input=u_sig, output=y_sig)
    else:
        part1 = RDPIModel(thresholds=r1, weights=x1[:m1], slopes=x1[m1:n1], bias=bias,
                          input=u_sig, output=y_sig)
    part2 = RDPIModel(thresholds=r2, weights=x2[:m2], slopes=x2[m2:2 * m2],
                      bias=0.0, input=f_sig, output=y_sig)
    without = CRPIModel(h1=part1, h2=part2, output=y_sig)
    y12 = without.predict(np.column_stack([u, F]), dt=dt)[0]
    e12 = errors(y, y12)
    notes = f"H1 + H2 alone: rms {e12['rms']:.4g}, max {e12['max_abs']:.4g}"
    net = None
    if coupling_ok:
        net = train_network(u, F, y - y12, n_hidden=n_hidden, method=training, seed=seed,
                            max_iter=max_iter, output=Signal("lambda", y_sig.unit))
        notes += f"; network {net.method}: {net.iterations} iterations, rms {net.rms:.4g}"
        how.append("lambda (eq. 8) on its residual")
    else:
        how.append("no coupling term (not identifiable from this recording)")
    model = CRPIModel(h1=part1, h2=part2, coupling=None if net is None else net.model_,
                      output=y_sig, notes="piezo eq. 9 from one recording: " + "; ".join(how)
                      + " (hystctl.identify.crpi)")
    y_hat = model.predict(np.column_stack([u, F]), dt=dt)[0]
    e = errors(y, y_hat)
    method = "lsq" if regularize == "none" else "ridge-gcv"
    return FitResult(model_=model, method=method + ("+" + net.method if net else ""),
                     cond=float(cond), n_samples=int(y.size), notes=notes,
                     seconds=time.perf_counter() - t0, diagnostics=diag, warnings=warnings,
                     **e)


def fit_crpi_separate(voltage, load_only, coupled, *, dt: float, thresholds=None,
                      load_thresholds=None, h1: str = "rdpi", n_operators: int = 7,
                      n_load_operators: int = 5, n_hidden: int = 6, training: str = "lbfgs",
                      seed: int = 0, max_iter: int | None = None, input: Signal | None = None,
                      load: Signal | None = None, output: Signal | None = None,
                      rate_ridge: str | float = "auto") -> FitResult:
    """The paper's procedure: ``H1``, ``H2`` and ``lambda`` from three recordings.

    Parameters
    ----------
    voltage : (u, y) or sequence of Recording
        A recording driven by the voltage alone (load at rest): ``H1`` (eq. 6 or 5) by least
        squares, its bias the displacement at rest. Several (``Recording`` objects, e.g. at
        different frequencies, so that an RDPI's rate terms are determined): one ``H1`` over
        all of them, each run from its own initial state after its own warm-up
        (:func:`~hystctl.identify.recordings.fit_recordings`, thresholds uniform over all
        their voltages; a recording without ``dt`` takes ``dt``).
    load_only : (F, y)
        A recording driven by the load alone (voltage at rest): ``H2`` (eq. 7) by least
        squares with the recording's own constant, its displacement at rest (measured there,
        not ``H1``'s output at zero voltage: a PI-type ``H1`` fitted over a loop misses the
        displacement at 0 V by its intercept error, which a fit to ``y - H1[0]`` would have
        put into ``H2``'s plays).
    coupled : (u, F, y)
        Both together: the coupling network ``lambda(u, F)`` (eq. 8, product form) trained on
        ``y - H1[u] - H2[F]``. When ``u`` and ``F`` move together there (one line of the
        ``(u, F)`` plane) the network cannot be learnt off that line; ``lambda`` is then its
        lowest-order term, the network with a constant output: ``lambda = theta u F``
        (:func:`bilinear_coupling`), ``theta`` by least squares on the same residual (one
        coefficient: determined along the line, and zero whenever ``u = 0`` or ``F = 0``
        as the paper's definition of ``lambda`` asks).
    dt : float
        Sample time in s of every recording.
    rate_ridge : {"auto", "none"} or float
        An RDPI ``H1``'s rate slopes over several voltage-only recordings (or a number given
        for one): as :func:`~hystctl.identify.recordings.fit_recordings`.
    Other parameters as :func:`fit_crpi`.

    Returns
    -------
    FitResult
        Errors of the whole model on the coupled recording; ``recordings`` the errors of
        ``H1`` on the voltage-only recording(s) (each scored after its warm-up) and of ``H2``
        plus its displacement at rest on the load-only recording; ``diagnostics`` the
        load-only recording's displacement at rest beside ``H1[0]``, ``H1_recordings`` how
        ``H1`` was fitted over several (the rate ridge chosen), and the coupling fitted
        (``"network"`` or ``"bilinear"`` with ``theta``).
    """
    t0 = time.perf_counter()
    several = _voltage_recordings(voltage, dt)
    if several is None:
        uv, yv = (_column(x, n) for x, n in zip(voltage, ("--data input", "--data output"),
                                               strict=True))
    else:  # the range of every voltage (for the thresholds) and the checks below, not a signal
        uv = np.concatenate([r.u for r in several])
        yv = np.concatenate([r.y for r in several])
    fl, yl = (_column(x, n) for x, n in zip(load_only, ("--load-data load", "--load-data output"),
                                           strict=True))
    uc, fc, yc = (_column(x, n) for x, n in zip(coupled, ("--coupled-data input",
                                                         "--coupled-data load",
                                                         "--coupled-data output"),
                                               strict=True))
    for what, arrs in (("--data", (uv, yv)), ("--load-data", (fl, yl)),
                       ("--coupled-data", (uc, fc, yc))):
        if len({a.size for a in arrs}) != 1:
            raise InputError(f"crpi: {what}: its columns need the same length")
    if h1 not in ("rdpi", "pi"):
        raise InputError(f"crpi: h1 must be 'rdpi' or 'pi', got {h1!r}")
    u_sig = input or Signal("u", "V")
    f_sig = load or Signal("F", "N")
    y_sig = output or Signal("y", "")
    r1 = (check_thresholds(thresholds, name="--thresholds") if thresholds is not None
          else uniform_thresholds(h1, uv, n_operators))
    r2 = (check_thresholds(load_thresholds, name="--load-thresholds")
          if load_thresholds is not None else uniform_thresholds("rdpi", fl, n_load_operators))
    warnings: list[str] = []
    diag: dict = {}
    from hystctl.identify.rate_ridge import check_choice

    if several is None and isinstance(check_choice(rate_ridge), str):
        d1 = design(h1, uv, r1, dt=dt)
        x1, c1 = solve(d1.A, yv, names=[f"H1 {c}" for c in d1.names])
        if h1 == "rdpi":
            warnings += _one_rate_profile(uv, d1, diag)
        part1 = d1.model(x1, input=u_sig, output=y_sig)
        e1 = [{"name": "voltage-only (H1)", "n": int(uv.size),
               **errors(yv, part1.predict(uv, dt=dt)[0])}]
    else:
        part1, c1, e1 = _h1_over(several or [Recording(uv, yv, dt, name="voltage-only")], h1,
                                 r1, rate_ridge, u_sig, y_sig, diag, warnings)
    h1_rest = float(part1.predict(np.zeros(1), dt=dt)[0][0])
    # H2 explains what the load adds to the load-only recording's own displacement at rest
    # (its constant column, dropped from the model: the bias is H1's)
    d2 = design("rdpi", fl, r2, dt=dt)
    x2, c2 = solve(d2.A, yl, names=[f"H2 {c}" for c in d2.names[:-1]] + ["rest"])
    m2 = r2.size
    part2 = RDPIModel(thresholds=r2, weights=x2[:m2], slopes=x2[m2:2 * m2], bias=0.0,
                      input=f_sig, output=y_sig)
    without = CRPIModel(h1=part1, h2=part2, output=y_sig)
    y12 = without.predict(np.column_stack([uc, fc]), dt=dt)[0]
    signals = block_report(uc[:, None], fc[:, None], ("u", "F"))
    diag.update({"u_F_correlation_coupled": float(signals.rho[0]),
                 "coupling_identifiable": not signals.confounded,
                 "load_only_rest": float(x2[-1]), "H1_at_zero_voltage": h1_rest})
    if signals.confounded:
        coupling, theta = bilinear_coupling(uc, fc, yc - y12, output=Signal("lambda",
                                                                            y_sig.unit))
        diag["coupling"] = {"form": "bilinear", "theta": theta}
        how = "lambda = theta u F (eq. 8's network at a constant output) on its residual"
        net_note = f"coupling bilinear: theta {theta:.4g} {y_sig.unit or 'output'}/(V N)"
        warnings.append(
            f"u and F move together on the coupled recording (correlation "
            f"{float(signals.rho[0]):.6f}): the coupling network lambda(u, F) would be fitted "
            "along one line of the (u, F) plane and extrapolate off it; lambda is its "
            f"lowest-order product term theta u F (theta = {theta:.4g}) instead (record u and F "
            "at different frequencies or phases for the network)")
    else:
        net = train_network(uc, fc, yc - y12, n_hidden=n_hidden, method=training, seed=seed,
                            max_iter=max_iter, output=Signal("lambda", y_sig.unit))
        coupling = net.model_
        diag["coupling"] = {"form": "network", "hidden": int(n_hidden)}
        how = "lambda (eq. 8) on the coupled recording's residual"
        net_note = f"network {net.method}: {net.iterations} iterations, rms {net.rms:.4g}"
    model = CRPIModel(h1=part1, h2=part2, coupling=coupling, output=y_sig,
                      notes="piezo eq. 9 by the paper's procedure: H1 from "
                      + (f"{len(several)} voltage-only recordings ({part1.notes})"
                         if several else "a voltage-only recording")
                      + ", H2 from a load-only one (its own displacement at rest), "
                      + how + " (hystctl.identify.crpi)")
    y_hat = model.predict(np.column_stack([uc, fc]), dt=dt)[0]
    e = errors(yc, y_hat)
    e2 = errors(yl, float(x2[-1]) + part2.predict(fl, dt=dt)[0])
    e12 = errors(yc, y12)
    per = [*e1,
           {"name": "load-only (its rest + H2)", "n": int(fl.size), **e2},
           {"name": "coupled (H1 + H2, no lambda)", "n": int(uc.size), **e12},
           {"name": "coupled (the model)", "n": int(uc.size), **e}]
    method = "lsq+" + ("bilinear" if signals.confounded else net.method)
    return FitResult(model_=model, method=method, cond=float(max(c1, c2)),
                     n_samples=int(yc.size), seconds=time.perf_counter() - t0, notes=net_note,
                     recordings=per, warnings=warnings, diagnostics=diag, **e)


def _voltage_recordings(voltage, dt: float) -> list | None:
    """The voltage-only recordings of :func:`fit_crpi_separate` when given as ``Recording``
    objects (their missing sample times ``dt``), else None (one ``(u, y)`` pair)."""
    from dataclasses import replace

    if isinstance(voltage, Recording):
        voltage = [voltage]
    items = list(voltage)
    if not items or not all(isinstance(r, Recording) for r in items):
        if any(isinstance(r, Recording) for r in items):
            raise InputError("--data: give the voltage-only recordings as Recording objects "
                             "or one (u, y) pair, not both")
        return None
    return [r if r.dt is not None else replace(r, dt=dt) for r in items]


def _h1_over(recs, h1, r1, rate_ridge, u_sig, y_sig, diag, warnings):
    """``H1`` over the voltage-only recordings ``recs``, each from its own state
    (:func:`~hystctl.identify.recordings.fit_recordings`); its per-recording errors, the rate
    ridge in ``diag`` and the one-rate-profile warning (all recordings' rates together)."""
    from hystctl.identify.recordings import fit_recordings
    from hystctl.identify.regressors import rate_sequence

    res = fit_recordings(h1, recs, thresholds=r1, rate_ridge=rate_ridge, input=u_sig,
                         output=y_sig)
    diag["H1_recordings"] = res.notes
    if h1 == "rdpi":
        u = np.concatenate([r.u[r.warmup:] for r in recs])
        rate = np.concatenate([rate_sequence(r.u, r.dt)[r.warmup:] for r in recs])
        r2 = rate_explained(u, rate)
        diag["H1_rate_profile_r2"] = r2
        if r2 > CONFOUNDED and not np.all(res.model_.slopes == 0.0):
            warnings.append(
                f"H1's rate terms k_i du/dt p_i (eq. 6) are fitted on one rate profile (the "
                f"voltage and its direction explain {r2:.4f} of du/dt over the {len(recs)} "
                "voltage-only recording(s)): the model is determined at these rates only; "
                "give recordings at several frequencies, or a classical H1 (eq. 5)")
    per = [{**e, "name": f"voltage-only (H1): {e['name']}"} for e in res.recordings]
    return res.model_, float(res.cond), per


def bilinear_coupling(u, F, r, *, output: Signal | None = None
                      ) -> tuple[CouplingNetwork, float]:
    """``lambda = theta u F`` by least squares on ``r``: eq. 8's product form at a constant
    network output (one hidden unit with zero weights), the coupling's lowest-order term.

    Parameters
    ----------
    u, F : ndarray, shape (n,)
        Voltage [V] and load [N].
    r : ndarray, shape (n,)
        What ``H1 + H2`` leave of the displacement (output units).
    output : Signal, optional
        Name and unit of ``lambda``.

    Returns
    -------
    (CouplingNetwork, float)
        The network (``form="product"``, scales ``U = max|u|``, ``P = max|F|``) and
        ``theta`` in output units per V N.
    """
    a = u * F
    aa = float(a @ a)
    theta = float(a @ r) / aa if aa > 0 else 0.0
    U, P = float(np.max(np.abs(u))) or 1.0, float(np.max(np.abs(F))) or 1.0
    net = CouplingNetwork(w_in=np.zeros((1, 2)), b_in=np.zeros(1), w_out=np.zeros(1),
                          b_out=theta * U * P, form="product", product_scale=[U, P],
                          output=output or Signal("lambda", ""),
                          notes="lambda = theta u F: eq. 8's network at a constant output "
                          "(hystctl.identify.crpi.bilinear_coupling)")
    return net, theta


def score_against_pi(model: CRPIModel, baseline: PIModel | None, u, F, y, *, dt: float,
                     first: int = 0) -> dict:
    """Held-out errors of a two-input model beside the voltage-only PI's on the same samples.

    Parameters
    ----------
    model : CRPIModel or CouplingNetwork
        Run over ``(u, F)`` from the zero state.
    baseline : PIModel or None
        The voltage-only PI fitted on the same identification samples (None: not compared).
    u, F, y : array_like, shape (n,)
        Voltage [V], load [N], measured displacement of the held-out recording.
    dt : float
        Sample time in s.
    first : int
        First scored sample (the earlier ones are run, not scored).

    Returns
    -------
    dict
        The errors of :func:`~hystctl.identify.result.errors`, ``n`` and, with a baseline,
        ``pi_rms_pct`` and ``warning`` (a sentence when the model is worse than the PI, else
        absent).
    """
    u, F, y = (np.asarray(a, dtype=float) for a in (u, F, y))
    y_hat = model.predict(np.column_stack([u, F]), dt=dt)[0]
    e = {**errors(y[first:], y_hat[first:]), "n": int(y.size - first)}
    if baseline is not None:
        e["pi_rms_pct"] = errors(y[first:], baseline.predict(u)[0][first:])["rms_pct"]
        if e["rms_pct"] > e["pi_rms_pct"]:
            e["warning"] = (f"the crpi model's rms error {e['rms_pct']:.4g} % is worse than "
                            f"the voltage-only PI's {e['pi_rms_pct']:.4g} % (fitted on the same "
                            "samples); prefer the PI for this data")
    return e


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
