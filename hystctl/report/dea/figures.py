"""The DEA paper's figures (Figs. 4, 5, 6, 8, 10, 12, 13, 14), redrawn from run data.

Two layers:

* the figure functions (``fig4_sweep`` ... ``fig14_controllers``) draw from plain arrays or
  run data frames into ``axes=`` (or a figure of their own) and return a
  :class:`~hystctl.report.figure.Drawn` holding the plotted arrays by name and what they chose
  (``info``, for the caption); they never save or show;
* :data:`FIGURES` declares each figure for the section: which runs it takes from the run
  folders (:class:`~hystctl.report.rundata.RunSet`) and its caption template.

Conventions, the same in every figure and table: the tracking error is ``y_d - y`` (reference
minus output), a model error is data minus model; "the last cycle" and per-cycle statistics
use the metrics' cycle counter (:mod:`hystctl.report.cycles`). Data frames are a run's
``data.csv``: ``t`` [s], ``r`` reference displacement [mm], ``u`` actuator voltage [kV], ``y``
displacement [mm].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from hystctl.metrics.tracking import cycle_indices, cycle_window, stable_region
from hystctl.report.cycles import cycle_extrema, cycle_means, last_cycle
from hystctl.report.dea import paper
from hystctl.report.figure import (
    Drawn,
    envelope,
    legend_above,
    new_axes,
    panel,
    pyplot,
    thin,
)
from hystctl.report.rundata import RunSet
from hystctl.report.section import FigureDef

__all__ = [
    "COLORS",
    "LABELS",
    "U_LABEL",
    "Y_LABEL",
    "R_LABEL",
    "T_LABEL",
    "E_LABEL",
    "STAIRCASE_CYCLES",
    "fig4_sweep",
    "fig5_staircase",
    "fig6_asymmetry",
    "loop_branches",
    "symmetry_deviation",
    "fig8_identification",
    "fig10_feedforward",
    "fig12_combined",
    "fig13_creep",
    "fig14_controllers",
    "sweep_params",
    "FIGURES",
]

#: one colour per controller kind, the same in every figure
COLORS: dict[str, str] = {
    "reference": "black",
    "none": "0.55",
    "feedforward": "tab:blue",
    "combined": "tab:red",
    "pi": "tab:green",
    "data": "tab:blue",
    "model": "tab:orange",
}

#: legend text of each controller kind (the paper's names in brackets)
LABELS: dict[str, str] = {
    "none": "without controller",
    "feedforward": "feedforward (DIHC)",
    "combined": "combined (DIHC + PI)",
    "pi": "PI feedback only",
}

U_LABEL = "voltage $u$ [kV]"
Y_LABEL = "displacement $y$ [mm]"
R_LABEL = "reference $y_d$ [mm]"
T_LABEL = "time $t$ [s]"
E_LABEL = "tracking error $y_d - y$ [mm]"

#: sine cycles in one staircase of DEA eq. 1 (one per amplitude)
STAIRCASE_CYCLES = 5


def _grid(axes) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)


# -- the figure functions ----------------------------------------------------------------------
def fig4_sweep(data: pd.DataFrame, *, sweep: tuple[float, float, float] | None = None,
               axes=None) -> Drawn:
    """Fig. 4: sweep-frequency test, voltage and displacement over time.

    Parameters
    ----------
    data : DataFrame
        ``t`` [s], ``u`` [kV], ``y`` [mm].
    sweep : (f0, f1, duration), optional
        The logarithmic sweep's start and end frequency [Hz] and duration [s]; adds the
        instantaneous frequency ``f0 (f1/f0)^(t/T)`` as a top axis.
    axes : sequence of 2 Axes, optional

    Returns
    -------
    Drawn
        ``data["u"]``, ``data["y"]``: the min/max envelopes drawn.
    """
    fig, (a, b) = new_axes(axes, 2, figsize=(8.0, 5.4), margins=(0.8, 0.2, 0.55, 0.85, 0.85, 0.5))
    d = Drawn(fig, [a, b])
    t_all = data["t"].to_numpy()
    t, u = envelope(t_all, data["u"].to_numpy())
    _, y = envelope(t_all, data["y"].to_numpy())
    d.line("u", a, t, u, color="tab:purple", lw=0.6, label="input voltage")
    d.line("y", b, t, y, color=COLORS["data"], lw=0.6, label="output displacement")
    a.set(ylabel=U_LABEL)
    b.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    panel(a, "A")
    panel(b, "B")
    for ax in (a, b):
        ax.set_xlim(t_all[0], t_all[-1])
    _grid((a, b))
    if sweep is not None:
        f0, f1, T = (float(v) for v in sweep)
        d.info.update(f0=f0, f1=f1, duration=T)
        ratio = np.log(f1 / f0)

        def t2f(tv):
            return f0 * np.exp(np.asarray(tv, dtype=float) / T * ratio)

        def f2t(fv):
            return T * np.log(np.maximum(np.asarray(fv, dtype=float), 1e-300) / f0) / ratio

        top = a.secondary_xaxis("top", functions=(t2f, f2t))
        ticks = [f for f in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0) if f0 <= f <= f1]
        top.set_xticks(ticks, labels=[f"{f:g}" for f in ticks])
        top.set_xlabel("instantaneous frequency $f$ [Hz]")
        a.set_title("(A)", loc="left", fontsize="medium", fontweight="bold", pad=34)
    return d


def fig5_staircase(
    runs: Mapping[float, pd.DataFrame], *, main: float = 0.1, axes=None
) -> Drawn:
    """Fig. 5: staircase input (DEA eq. 1), output, loop at ``main`` Hz, loops at all frequencies.

    One staircase is :data:`STAIRCASE_CYCLES` sine cycles of growing amplitude. When a run
    holds several staircases, panel B shades the transition and the stable region as measured
    (:func:`hystctl.metrics.tracking.stable_region`: the staircases after the response stops
    drifting)
    and panel C draws the last staircase; a run of one staircase has no stable region apart
    from its transition, and panel C draws that staircase, from rest.

    Parameters
    ----------
    runs : mapping
        ``{frequency_hz: data}`` of open-loop staircase runs (``t``, ``u`` [kV], ``y`` [mm]).
    main : float
        Frequency of panels A-C in Hz (the paper: 0.1 Hz); the nearest run is used.
    axes : sequence of 4 Axes, optional
        Panels A (input over time), B (output over time), C (loop of the last staircase at
        ``main``), D (the last cycle at every frequency: the largest loop).

    Returns
    -------
    Drawn
        ``info``: ``main`` [Hz], ``staircases`` (whole staircases in the run), ``stable``
        (whether C shows a stable region after a transition), ``first_stable`` (the first
        stable staircase, 0-based, or None), ``c_what`` (panel C in words).
    """
    fig, ax = new_axes(axes, 4, layout=[["A", "B"], ["C", "D"]], figsize=(10.0, 7.0))
    a, b, c, dd = ax
    d = Drawn(fig, ax)
    freqs = sorted(runs)
    main = min(freqs, key=lambda f: abs(f - main))
    m = runs[main]
    t_all = m["t"].to_numpy(dtype=float)
    t, u, y = thin(t_all, m["u"].to_numpy(), m["y"].to_numpy())
    d.line("u", a, t, u, color="tab:purple", lw=0.8)
    a.set(xlabel=T_LABEL, ylabel=U_LABEL)
    d.line("y", b, t, y, color=COLORS["data"], lw=0.8)
    b.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    # one staircase lasts STAIRCASE_CYCLES periods: count whole staircases like cycles
    f_stair = main / STAIRCASE_CYCLES
    stairs = cycle_indices(t_all, f_stair, "all")
    first = None
    if len(stairs) > 1:
        period = int(round(1.0 / (f_stair * float(np.median(np.diff(t_all))))))
        first = stable_region(m["y"].to_numpy(dtype=float), period)["first_stable"]
    stable = first is not None
    if stable:
        t_s = t_all[0] + first / f_stair
        t_e = t_all[0] + len(stairs) / f_stair
        if first > 0:
            b.axvspan(t_all[0], t_s, color="0.85", alpha=0.6, lw=0, label="transition")
        b.axvspan(t_s, t_e, color="tab:green", alpha=0.12, lw=0, label="stable")
        b.legend(loc="upper left", fontsize="small")
    sel = m[cycle_window(t_all, f_stair, "last")]
    lu, ly = thin(sel["u"].to_numpy(), sel["y"].to_numpy())
    d.line("loop", c, lu, ly, color=COLORS["data"], lw=0.8, label=f"{main:g} Hz")
    c.set(xlabel=U_LABEL, ylabel=Y_LABEL)
    c.legend(loc="upper left", fontsize="small")
    cmap = pyplot().get_cmap("viridis")
    for k, f in enumerate(freqs):
        s = last_cycle(runs[f], f)
        lu, ly = thin(s["u"].to_numpy(), s["y"].to_numpy())
        color = cmap(k / max(1, len(freqs) - 1) * 0.9)
        d.line(f"loop_{f:g}", dd, lu, ly, lw=0.8, color=color, label=f"{f:g} Hz")
    dd.set(xlabel=U_LABEL, ylabel=Y_LABEL)
    dd.legend(loc="upper left", fontsize="small", ncols=2)
    for k, axk in zip("ABCD", ax, strict=True):
        panel(axk, k)
    _grid(ax)
    if stable:
        c_what = (f"the last of {len(stairs)} staircases (the stable region from staircase "
                  f"{first + 1} on, after the transition)")
    elif len(stairs) > 1:
        c_what = f"the last of {len(stairs)} staircases (the response had not stopped drifting)"
    else:
        c_what = "the run's only staircase, from rest (transition included)"
    d.info.update(main=main, staircases=len(stairs), stable=stable, first_stable=first,
                  c_what=c_what,
                  frequencies=", ".join(f"{f:g}" for f in freqs))
    return d


def loop_branches(x: np.ndarray, y: np.ndarray, n: int = 100
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ascending and descending branch of one hysteresis loop on a common input grid.

    Parameters
    ----------
    x, y : ndarray, shape (m,)
        One cycle that rises from its minimum to its maximum of ``x``, then falls.
    n : int
        Bins over ``x`` normalized to [0, 1]; each branch is the mean of ``y`` in each bin
        (which averages the sensor noise out of the branch).

    Returns
    -------
    s : ndarray, shape (n,)
        Bin centres of the input normalized to the cycle's range, 0..1.
    up, down : ndarray, shape (n,)
        Mean ``y`` of the rising and of the falling part in each bin (NaN for an empty bin).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    k = int(np.argmax(x))
    xs = (x - x.min()) / (x.max() - x.min())
    edges = np.linspace(0.0, 1.0, n + 1)
    s = 0.5 * (edges[:-1] + edges[1:])

    def means(xv, yv):
        idx = np.clip(np.searchsorted(edges, xv, side="right") - 1, 0, n - 1)
        cnt = np.bincount(idx, minlength=n)
        tot = np.bincount(idx, weights=yv, minlength=n)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)

    return s, means(xs[: k + 1], y[: k + 1]), means(xs[k:], y[k:])


def symmetry_deviation(up: np.ndarray, down: np.ndarray) -> np.ndarray:
    """``up(s) + down(1 - s) - (min + max)`` over the loop's range, in %: zero at every ``s``
    for a loop point-symmetric about its centre (the classical Prandtl-Ishlinskii loop)."""
    lo = np.nanmin(np.concatenate([up, down]))
    hi = np.nanmax(np.concatenate([up, down]))
    return 100.0 * (up + down[::-1] - (lo + hi)) / (hi - lo)


def fig6_asymmetry(data: pd.DataFrame, *, frequency: float, u_zero: float, u_max: float,
                   axes=None) -> Drawn:
    """Fig. 6: the loop's asymmetry against the voltage and against a linearized voltage.

    The Maxwell stress that drives a DEA grows with the square of the voltage; the
    *linearized voltage* is that square, normalized over the cycle,
    ``(U^2 - U_min^2) / (U_max^2 - U_min^2)``. The paper's point (Sec. II.C): the loops stay
    asymmetric after that linearization, so the asymmetry is not the quadratic
    voltage-to-stress map alone but the actuator's viscoelasticity.

    Parameters
    ----------
    data : DataFrame
        One cycle that rises from its lowest to its highest voltage and falls back: ``u``
        [kV], ``y`` [mm].
    frequency : float
        The cycle's frequency in Hz (for the caption).
    u_zero, u_max : float
        The voltage window in kV (the normalization's ``V_n = 0`` and 1).
    axes : sequence of 3 Axes, optional
        A: y against V_n; B: y against the linearized voltage; C: the deviation of each loop
        from point symmetry about its centre (:func:`symmetry_deviation`).

    Returns
    -------
    Drawn
        ``info``: ``frequency``, ``asym_v`` and ``asym_lin``: the largest deviation from
        point symmetry [% of the displacement range] against each input (0 for a symmetric
        loop).
    """
    fig, ax = new_axes(axes, 3, layout=[["A", "B", "C"]], figsize=(11.0, 3.8))
    a, b, c = ax
    d = Drawn(fig, list(ax), info={"frequency": float(frequency)})
    u = data["u"].to_numpy(dtype=float)
    y = data["y"].to_numpy(dtype=float)
    v_n = (u - u_zero) / (u_max - u_zero)
    u2 = u * u
    lin = (u2 - u2.min()) / (u2.max() - u2.min())
    xv, yv = thin(v_n, y)
    d.line("loop_v", a, xv, yv, color=COLORS["data"], lw=0.9)
    a.set(xlabel="voltage $V_n$ [normalized]", ylabel=Y_LABEL)
    xl, yl = thin(lin, y)
    d.line("loop_lin", b, xl, yl, color="tab:purple", lw=0.9)
    b.set(xlabel="linearized voltage $(U^2 - U_{min}^2)/(U_{max}^2 - U_{min}^2)$ [-]",
          ylabel=Y_LABEL)
    for name, x, color, label in (("sym_v", v_n, COLORS["data"], "against $V_n$"),
                                  ("sym_lin", lin, "tab:purple",
                                   "against the linearized voltage")):
        sg, up, down = loop_branches(x, y)
        dev = symmetry_deviation(up, down)
        d.line(name, c, sg, dev, color=color, lw=1.2, label=label)
        d.info["asym_" + name.split("_")[1]] = float(np.nanmax(np.abs(dev)))
    c.axhline(0.0, color="0.5", lw=0.6, ls=":", label="a point-symmetric loop")
    c.set(xlabel="input $s$, normalized over the cycle [-]",
          ylabel="$y_{up}(s) + y_{down}(1-s) - (y_{min} + y_{max})$ [% of range]")
    c.legend(loc="best", fontsize="small")
    for k, axk in zip("ABC", ax, strict=True):
        panel(axk, k)
    _grid(ax)
    return d


def fig8_identification(
    y: np.ndarray, v: np.ndarray, v_model: np.ndarray, *, t: np.ndarray | None = None,
    axes=None, y_label: str = "displacement $y_n$ [normalized]",
    v_label: str = "voltage $V_n$ [normalized]",
) -> Drawn:
    """Fig. 8: identified MPIM against the data, and the model error (data minus model).

    The MPIM is identified inverse (DEA eq. 4): input ``y`` (displacement), output ``V``.

    Parameters
    ----------
    y, v : ndarray, shape (n,)
        Identification data: displacement and voltage (units as ``y_label``/``v_label``).
    v_model : ndarray, shape (n,)
        The identified model's voltage for ``y``.
    t : ndarray, optional
        Time [s] for panel B (sample index when omitted).
    axes : sequence of 2 Axes, optional

    Returns
    -------
    Drawn
        ``data["error"]["y"]`` is ``(v - v_model) / ptp(v)`` in %.
    """
    fig, (a, b) = new_axes(axes, 2, layout=[["A", "B"]], figsize=(10.0, 4.0))
    d = Drawn(fig, [a, b])
    y, v, v_model = (np.asarray(x, dtype=float) for x in (y, v, v_model))
    yy, vv, vm = thin(y, v, v_model)
    d.line("data", a, yy, vv, color=COLORS["data"], lw=1.6, label="data (twin)")
    d.line("model", a, yy, vm, color=COLORS["model"], lw=0.9, ls="--", label="identified MPIM")
    a.set(xlabel=y_label, ylabel=v_label)
    a.legend(loc="upper left", fontsize="small")
    span = float(np.ptp(v)) or 1.0
    err = (v - v_model) / span * 100.0
    x = np.arange(err.size) if t is None else np.asarray(t)
    xx, ee = thin(x, err)
    d.line("error", b, xx, ee, color="tab:red", lw=0.7)
    b.set(xlabel=T_LABEL if t is not None else "sample [-]",
          ylabel="model error $V_n - V_{MPIM}$ [% of range]")
    for k, axk in zip("AB", (a, b), strict=True):
        panel(axk, k)
    _grid((a, b))
    if t is not None and len(t) > 1:
        # the record ends one sample interval after its last sample
        t = np.asarray(t, dtype=float)
        d.info.update(t0=float(t[0]), t1=float(t[-1] + np.median(np.diff(t))))
    return d


def _relations(d: Drawn, axs, data: pd.DataFrame, color_y: str) -> None:
    r, u, y = thin(data["r"].to_numpy(), data["u"].to_numpy(), data["y"].to_numpy())
    a, b, c = axs
    d.line("r_u", a, r, u, color="black", lw=0.8)
    a.set(xlabel=R_LABEL, ylabel=U_LABEL, title="$y_d$ vs $u$ (inverse model)")
    d.line("u_y", b, u, y, color="tab:blue", lw=0.8)
    b.set(xlabel=U_LABEL, ylabel=Y_LABEL, title="$u$ vs $y$ (actuator)")
    d.line("r_y", c, r, y, color=color_y, lw=0.8)
    lo, hi = float(np.min(r)), float(np.max(r))
    c.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":", label="$y = y_d$")
    c.set(xlabel=R_LABEL, ylabel=Y_LABEL, title="$y_d$ vs $y$ (compensated)")
    c.legend(loc="upper left", fontsize="small")
    for ax in axs:
        ax.title.set_fontsize("small")


def fig10_feedforward(data: pd.DataFrame, *, frequency: float, axes=None) -> Drawn:
    """Fig. 10: DIHC (feedforward) tracking and its three input/output relations.

    Parameters
    ----------
    data : DataFrame
        Feedforward run: ``t`` [s], ``r`` [mm], ``u`` [kV], ``y`` [mm].
    frequency : float
        Reference frequency in Hz (the relations use the last complete cycle).
    axes : sequence of 4 Axes, optional
        A (time response), B1 (y_d vs u), B2 (u vs y), B3 (y_d vs y).
    """
    fig, ax = new_axes(axes, 4, layout=[["A", "A", "A"], ["B1", "B2", "B3"]],
                       figsize=(10.0, 6.5))
    a, b1, b2, b3 = ax
    d = Drawn(fig, ax, info={"frequency": float(frequency)})
    t, r, y = thin(data["t"].to_numpy(), data["r"].to_numpy(), data["y"].to_numpy())
    d.line("r", a, t, r, color=COLORS["reference"], lw=1.0, ls="--", label="reference $y_d$")
    d.line("y", a, t, y, color=COLORS["feedforward"], lw=0.8, label="displacement $y$ (DIHC)")
    a.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    legend_above(a)
    panel(a, "A")
    _relations(d, [b1, b2, b3], last_cycle(data, frequency), "tab:red")
    panel(b1, "B")
    _grid(ax)
    return d


def fig12_combined(
    combined: Mapping[float, pd.DataFrame],
    feedforward: Mapping[float, pd.DataFrame] | None = None,
    *,
    axes=None,
) -> Drawn:
    """Fig. 12: combined controller at two frequencies (time response, y vs y_d, errors).

    Parameters
    ----------
    combined : mapping
        ``{frequency_hz: data}`` of two combined (DIHC + PI) runs, e.g. 0.1 and 1 Hz.
    feedforward : mapping, optional
        Feedforward runs at the same frequencies, drawn in the error panels for comparison.
    axes : sequence of 6 Axes, optional
        A, B, C for the first frequency; D, E, F for the second.

    Returns
    -------
    Drawn
        ``data["e_<f>"]``: ``y_d - y`` of the combined run at ``f`` Hz; ``info``: ``f1``, ``f2``.
    """
    freqs = sorted(combined)[:2]
    fig, ax = new_axes(axes, 3 * len(freqs),
                       layout=[["A", "B", "C"], ["D", "E", "F"]][: len(freqs)],
                       figsize=(11.0, 3.4 * len(freqs)))
    d = Drawn(fig, ax, info={f"f{k + 1}": f for k, f in enumerate(freqs)})
    for row, f in enumerate(freqs):
        a, b, c = ax[3 * row : 3 * row + 3]
        run = combined[f]
        t, r, y = thin(run["t"].to_numpy(), run["r"].to_numpy(), run["y"].to_numpy())
        d.line(f"r_{f:g}", a, t, r, color=COLORS["reference"], lw=1.0, ls="--", label="$y_d$")
        d.line(f"y_{f:g}", a, t, y, color=COLORS["combined"], lw=0.8, label="$y$")
        a.set(xlabel=T_LABEL, ylabel=Y_LABEL)
        legend_above(a)
        s = last_cycle(run, f)
        sr, sy = thin(s["r"].to_numpy(), s["y"].to_numpy())
        d.line(f"ry_{f:g}", b, sr, sy, color=COLORS["combined"], lw=0.8)
        lo, hi = float(np.min(sr)), float(np.max(sr))
        b.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":")
        b.set(xlabel=R_LABEL, ylabel=Y_LABEL)
        if feedforward and f in feedforward:
            ff = feedforward[f]
            te, ee = thin(ff["t"].to_numpy(), (ff["r"] - ff["y"]).to_numpy())
            d.line(f"e_ff_{f:g}", c, te, ee, color=COLORS["feedforward"], lw=0.6,
                   label=LABELS["feedforward"])
        te, ee = thin(run["t"].to_numpy(), (run["r"] - run["y"]).to_numpy())
        d.line(f"e_{f:g}", c, te, ee, color=COLORS["combined"], lw=0.6, label=LABELS["combined"])
        c.set(xlabel=T_LABEL, ylabel=E_LABEL)
        c.legend(loc="upper right", fontsize="small")
        texts = (f"{f:g} Hz", f"{f:g} Hz: $y_d$ vs $y$, last cycle",
                 f"{f:g} Hz: tracking errors")
        for k, axk, txt in zip("ABCDEF"[3 * row : 3 * row + 3], (a, b, c), texts, strict=True):
            panel(axk, k, txt)
    _grid(ax)
    return d


def fig13_creep(runs: Mapping[str, pd.DataFrame], *, frequency: float, axes=None) -> Drawn:
    """Fig. 13: creep with DIHC alone (A) and with DIHC + PI (B), and the drift itself (C).

    A and B draw the response thin with each cycle's peak and trough (thick); C draws each
    cycle's mean of the tracking error ``y_d - y``: the slow creep drift that the feedforward
    leaves and the PI feedback removes.

    Parameters
    ----------
    runs : mapping
        ``{"feedforward": data, "combined": data}`` (``t`` [s], ``r``, ``y`` [mm]).
    frequency : float
        Reference frequency in Hz (for the per-cycle statistics).
    axes : sequence of 3 Axes, optional

    Returns
    -------
    Drawn
        ``data["drift_<kind>"]``: cycle centres [s] and cycle means of ``y_d - y`` [mm].
    """
    kinds = [k for k in ("feedforward", "combined") if k in runs]
    fig, ax = new_axes(axes, len(kinds) + 1, figsize=(9.0, 2.9 * (len(kinds) + 1)),
                       margins=(0.95, 0.2, 0.55, 0.35, 0.85, 0.85))
    d = Drawn(fig, ax, info={"frequency": float(frequency)})
    drift_ax = ax[-1]
    for k, (kind, axk) in enumerate(zip(kinds, ax[:-1], strict=True)):
        run = runs[kind]
        t_all, r_all, y_all = (run[c].to_numpy() for c in ("t", "r", "y"))
        t, y = thin(t_all, y_all)
        d.line(f"y_{kind}", axk, t, y, color=COLORS[kind], lw=0.4, alpha=0.35)
        tc, rp, rt = cycle_extrema(t_all, r_all, frequency)
        tc, yp, yt = cycle_extrema(t_all, y_all, frequency)
        d.line(f"r_peak_{kind}", axk, tc, rp, color=COLORS["reference"], lw=1.0, ls="--",
               label="reference $y_d$: peak / trough")
        d.line(f"r_trough_{kind}", axk, tc, rt, color=COLORS["reference"], lw=1.0, ls="--")
        d.line(f"peak_{kind}", axk, tc, yp, color=COLORS[kind], lw=2.0,
               label=f"{LABELS[kind]}: peak / trough of $y$")
        d.line(f"trough_{kind}", axk, tc, yt, color=COLORS[kind], lw=2.0)
        axk.set(xlabel=T_LABEL, ylabel=Y_LABEL)
        legend_above(axk)
        tm, em = cycle_means(t_all, r_all - y_all, frequency)
        d.line(f"drift_{kind}", drift_ax, tm, em, color=COLORS[kind], lw=1.5, marker="o",
               ms=2.5, label=LABELS[kind])
        panel(axk, "AB"[k])
    drift_ax.axhline(0.0, color="0.5", lw=0.6, ls=":")
    drift_ax.set(xlabel=T_LABEL, ylabel="cycle mean of $y_d - y$ [mm]")
    legend_above(drift_ax)
    panel(drift_ax, "ABC"[len(kinds)])
    for axk in ax:
        axk.set_xlim(runs[kinds[0]]["t"].iloc[0], runs[kinds[0]]["t"].iloc[-1])
    _grid(ax)
    return d


def fig14_controllers(
    runs: Mapping[str, pd.DataFrame], *, frequency: float, axes=None,
    order: Sequence[str] = ("pi", "feedforward", "combined"),
) -> Drawn:
    """Fig. 14: controllers compared: y vs y_d (A) and tracking errors ``y_d - y`` over time (B).

    Parameters
    ----------
    runs : mapping
        ``{controller kind: data}`` at the same reference.
    frequency : float
        Reference frequency in Hz (panel A shows the last complete cycle).
    axes : sequence of 2 Axes, optional
    order : sequence of str
        Drawing order of the kinds present in ``runs``.
    """
    fig, (a, b) = new_axes(axes, 2, layout=[["A", "B"]], figsize=(10.0, 4.2))
    d = Drawn(fig, [a, b], info={"frequency": float(frequency)})
    kinds = [k for k in order if k in runs] + [k for k in runs if k not in order]
    lo = hi = None
    for kind in kinds:
        run = runs[kind]
        s = last_cycle(run, frequency)
        sr, sy = thin(s["r"].to_numpy(), s["y"].to_numpy())
        lo = float(np.min(sr)) if lo is None else min(lo, float(np.min(sr)))
        hi = float(np.max(sr)) if hi is None else max(hi, float(np.max(sr)))
        color = COLORS.get(kind, None)
        d.line(f"ry_{kind}", a, sr, sy, color=color, lw=0.8, label=LABELS.get(kind, kind))
        te, ee = thin(run["t"].to_numpy(), (run["r"] - run["y"]).to_numpy())
        d.line(f"e_{kind}", b, te, ee, color=color, lw=0.6, label=LABELS.get(kind, kind))
    if lo is not None:
        a.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":", label="$y = y_d$")
    a.set(xlabel=R_LABEL, ylabel=Y_LABEL)
    b.set(xlabel=T_LABEL, ylabel=E_LABEL)
    a.legend(loc="upper left", fontsize="small")
    texts = (f"{frequency:g} Hz, last cycle", f"{frequency:g} Hz, whole run (colours as in A)")
    for k, axk, txt in zip("AB", (a, b), texts, strict=True):
        panel(axk, k, txt)
    _grid((a, b))
    return d


# -- from the run folders ----------------------------------------------------------------------
def sweep_params(meta: dict) -> tuple[float, float, float] | None:
    """``(f0 [Hz], f1 [Hz], duration [s])`` of a sweep run's drive from its meta.json."""
    try:
        spec = meta.get("spec") or {}
        drive = spec.get("drive") or {}
        if drive.get("kind") != "sweep":
            return None
        return float(drive["f0"]), float(drive["f1"]), float(spec["duration"])
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def _from_sweep(runs: RunSet):
    e = runs.experiment("sweep")
    if e is None or e.summary.empty:
        return None
    run = str(e.summary.iloc[0]["run"])
    return fig4_sweep(e.data(run), sweep=sweep_params(e.meta(run)))


def _from_staircase(runs: RunSet):
    e = runs.experiment("staircase")
    by_f = e.by_frequency() if e is not None else {}
    return fig5_staircase(by_f, main=paper.FIGURE_HZ["fig5"][0]) if by_f else None


def _from_staircase_asymmetry(runs: RunSet):
    e = runs.experiment("staircase")
    by_f = e.by_frequency() if e is not None else {}
    if not by_f:
        return None
    f = min(by_f, key=lambda v: abs(v - paper.FIGURE_HZ["fig5"][0]))
    m = by_f[f]
    # the last sine cycle of the last staircase: the largest loop, 0.5-3.5 kV
    sel = last_cycle(m, f)
    from hystctl.report.dea.facts import twin_params

    plant = twin_params(runs)
    return fig6_asymmetry(sel, frequency=f, u_zero=float(plant.get("u_zero", 0.5)),
                          u_max=float(plant.get("u_max", 3.5)))


def _from_identification(runs: RunSet):
    ident = runs.identification("identify")
    d = ident.data if ident is not None else None
    if d is None or not {"y_n", "u_n"} <= set(d.columns):
        return None
    # the inverse MPIM maps normalized displacement y_n to normalized voltage u_n (= V); it
    # runs over the whole record (the transition is the fit's warm-up) and is shown where fitted
    used = d["used"].to_numpy().astype(bool) if "used" in d else np.ones(len(d), dtype=bool)
    v_model = ident.model.predict(d["y_n"].to_numpy())[0][used]
    d = d[used].reset_index(drop=True)
    return fig8_identification(d["y_n"].to_numpy(), d["u_n"].to_numpy(), v_model,
                               t=d["t"].to_numpy() if "t" in d else None)


def _from_tracking_ff(runs: RunSet):
    tr = runs.experiment("tracking")
    f = paper.FIGURE_HZ["fig10"][0]
    ff = tr.run_data("feedforward", f) if tr is not None else None
    return fig10_feedforward(ff, frequency=f) if ff is not None else None


def _from_tracking_combined(runs: RunSet):
    tr = runs.experiment("tracking")
    if tr is None:
        return None
    fs = paper.FIGURE_HZ["fig12"]
    comb = {f: d for f in fs if (d := tr.run_data("combined", f)) is not None}
    ffs = {f: d for f in fs if (d := tr.run_data("feedforward", f)) is not None}
    return fig12_combined(comb, ffs) if comb else None


def _from_creep(runs: RunSet):
    e = runs.experiment("creep")
    if e is None or e.summary.empty:
        return None
    got = {k: d for k in ("feedforward", "combined") if (d := e.run_data(k)) is not None}
    f = float(e.summary["frequency_hz"].iloc[0])
    return fig13_creep(got, frequency=f) if got else None


def _from_pi_only(runs: RunSet):
    pio = runs.experiment("pi_only")
    if pio is None or pio.select("pi").empty:
        return None
    tr = runs.experiment("tracking")
    f = float(pio.select("pi").iloc[0]["frequency_hz"])
    got = {}
    for k in ("pi", "feedforward", "combined"):
        # the experiment's own comparison runs, else the tracking run at that frequency
        d = pio.run_data(k, f)
        if d is None and tr is not None:
            d = tr.run_data(k, f)
        if d is not None:
            got[k] = d
    return fig14_controllers(got, frequency=f)


def _fig4_caption(info: dict) -> str:
    span = (f", {info['f0']:g}–{info['f1']:g} Hz in {info['duration']:g} s" if "f0" in info
            else "")
    return (f"Sweep-frequency test (open loop{span}): input voltage and output displacement "
            "of the twin.")


#: the section's figures, in the paper's order. Captions are templates filled from each
#: figure's ``Drawn.info``; ``cost`` is the measured relative drawing time.
FIGURES: tuple[FigureDef, ...] = (
    FigureDef("fig04_sweep", "Fig. 4", _fig4_caption, _from_sweep, 1.0),
    FigureDef("fig05_staircase", "Fig. 5",
              "Staircase input (eq. 1) at {main:g} Hz: (A) voltage and (B) displacement over "
              "the run, (C) hysteresis loop of {c_what}, (D) the last (largest) loop at "
              "{frequencies} Hz.", _from_staircase, 2.0),
    FigureDef("fig06_asymmetry", "Fig. 6",
              "Asymmetry of the {frequency:g} Hz loop (open loop, the largest cycle of the "
              "last staircase): (A) against the voltage, (B) against the linearized voltage "
              "(its square, as the Maxwell stress), (C) each loop's deviation from point "
              "symmetry about its centre (zero for a symmetric loop): at most {asym_v:.1f} % "
              "of the range against the voltage and {asym_lin:.1f} % against the linearized "
              "voltage.", _from_staircase_asymmetry, 1.0),
    FigureDef("fig08_identification", "Fig. 8",
              "Identification on the fitted samples (t = {t0:g}–{t1:g} s): (A) identified "
              "MPIM against the twin's data (inverse direction, normalized), (B) model error "
              "(data minus model).", _from_identification, 0.5),
    FigureDef("fig10_feedforward", "Fig. 10",
              "Feedforward (DIHC) at {frequency:g} Hz: (A) tracking; (B) the three relations "
              "y_d-u (inverse model), u-y (actuator), y_d-y (result), last cycle.",
              _from_tracking_ff, 2.5),
    FigureDef("fig12_combined", "Fig. 12",
              "Combined DIHC + PI at {f1:g} Hz (A-C) and {f2:g} Hz (D-F): time response, y "
              "against y_d in the last cycle, tracking errors y_d - y (DIHC alone for "
              "comparison).", _from_tracking_combined, 4.0),
    FigureDef("fig13_creep", "Fig. 13",
              "Creep at {frequency:g} Hz from rest: (A) DIHC alone, (B) DIHC + PI (response "
              "thin, per-cycle peak and trough thick), (C) the drift: each cycle's mean of "
              "y_d - y; DIHC alone keeps it, the PI feedback removes it.", _from_creep, 1.5),
    FigureDef("fig14_controllers", "Fig. 14",
              "Controllers compared at {frequency:g} Hz: (A) y against y_d (last cycle), "
              "(B) tracking errors y_d - y; PI feedback alone leaves the hysteresis.",
              _from_pi_only, 3.0),
)
