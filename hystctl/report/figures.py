"""The DEA paper's figures, redrawn from run data (matplotlib, Agg backend).

Each function draws one figure of the paper from plain arrays/frames: it takes ``axes=`` (the
axes to draw into, in panel order) or creates its own figure, and returns a :class:`Drawn`
(the figure, the axes in panel order and the artists by name). Nothing here saves a file or
shows a window; :mod:`hystctl.report.dea` saves PNG and PDF.

Data frames are a run's ``data.csv``: ``t`` [s], ``r`` reference displacement [mm], ``u``
actuator voltage [kV], ``y`` displacement [mm]. Long runs are thinned to at most
:data:`MAX_POINTS` points per line (every k-th sample) so the vector PDFs stay small; the
metrics are always computed on every sample, never from the plotted points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

__all__ = [
    "Drawn",
    "COLORS",
    "LABELS",
    "MAX_POINTS",
    "last_cycles",
    "cycle_extrema",
    "cycle_means",
    "fig4_sweep",
    "fig5_staircase",
    "fig8_identification",
    "fig10_feedforward",
    "fig12_combined",
    "fig13_creep",
    "fig14_controllers",
]

#: most points drawn per line (longer runs are thinned by an integer stride)
MAX_POINTS = 5000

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


@dataclass
class Drawn:
    """What a figure function drew: the figure, its axes (panel order) and named artists."""

    figure: object
    axes: list = field(default_factory=list)
    artists: dict = field(default_factory=dict)


def _pyplot():
    import matplotlib

    # Agg: no display needed, byte-stable PNGs; only if pyplot was not set up by the caller
    if "matplotlib.pyplot" not in __import__("sys").modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: default figure margins in inches: (left, right, bottom, top, column gap, row gap); fixed
#: margins instead of matplotlib's constrained layout, which cost about a third of the
#: report's drawing time and is not needed for figures whose contents are known
MARGINS = (0.8, 0.2, 0.55, 0.35, 0.85, 0.85)


def _axes(axes, n: int, *, layout=None, figsize=(7.0, 4.5), margins=MARGINS):
    """The caller's axes, or a new figure with ``n`` panels (``layout`` = mosaic spec)."""
    if axes is not None:
        axes = list(np.ravel(axes)) if not hasattr(axes, "plot") else [axes]
        if len(axes) < n:
            raise ValueError(f"expected {n} axes, got {len(axes)}")
        return axes[0].figure, axes[:n]
    plt = _pyplot()
    layout = [[str(k)] for k in range(n)] if layout is None else layout
    nrows, ncols = len(layout), len(layout[0])
    w, h = figsize
    left, right, bottom, top, gap_w, gap_h = margins
    ax_w = (w - left - right - (ncols - 1) * gap_w) / ncols
    ax_h = (h - bottom - top - (nrows - 1) * gap_h) / nrows
    grid = dict(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                wspace=gap_w / ax_w, hspace=gap_h / ax_h)
    # titles at a fixed height: matplotlib's automatic title placement re-measures every tick
    # label at each draw
    with plt.rc_context({"axes.titley": 1.0, "axes.titlepad": 4.0}):
        fig = plt.figure(figsize=figsize)
        mosaic = fig.subplot_mosaic(layout, gridspec_kw=grid)
    names = sorted(mosaic, key=lambda k: (len(k), k)) if layout[0][0].isdigit() else sorted(mosaic)
    return fig, [mosaic[k] for k in names]


def _thin(*arrays: np.ndarray, max_points: int = MAX_POINTS):
    n = len(arrays[0])
    step = max(1, int(np.ceil(n / max_points)))
    return [np.asarray(a)[::step] for a in arrays]


def _legend_above(ax) -> None:
    """Legend in one row above the axes' right corner, off the data."""
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, fontsize="small",
              frameon=False, borderaxespad=0.1)


def _panel(ax, letter: str, text: str = "") -> None:
    """Panel letter (bold) and an optional short description, at the top left."""
    ax.set_title(f"({letter})", loc="left", fontsize="medium", fontweight="bold")
    if text:
        # a second left title, offset past the letter, in normal weight
        ax.annotate(text, xy=(0, 1), xycoords="axes fraction", xytext=(26, 5),
                    textcoords="offset points", fontsize="small", va="bottom", ha="left")


def last_cycles(data: pd.DataFrame, period: float, cycles: float = 1.0) -> pd.DataFrame:
    """The last ``cycles`` periods of a run (the paper's "stable region").

    Parameters
    ----------
    data : DataFrame
        Run data with a ``t`` column in s.
    period : float
        Length of one cycle in s.
    cycles : float
        How many cycles to keep from the end.
    """
    t = data["t"].to_numpy()
    start = t[-1] - cycles * period
    # half a sample of slack so a window of exactly k periods keeps k*N samples
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return data[t > start - 0.5 * dt]


def _envelope(t: np.ndarray, x: np.ndarray, max_points: int = MAX_POINTS):
    """Min/max decimation: per bin of samples the minimum and the maximum, in time order.

    A plain stride aliases a signal faster than the stride (the sweep's last decades); the
    envelope keeps every extreme, so the drawn band is the true amplitude.
    """
    n = t.size
    step = max(1, int(np.ceil(2 * n / max_points)))
    if step == 1:
        return t, x
    m = n // step
    tb = t[: m * step].reshape(m, step)
    xb = x[: m * step].reshape(m, step)
    lo, hi = xb.min(axis=1), xb.max(axis=1)
    tt = np.column_stack([tb[:, 0], tb[:, step // 2]]).ravel()
    xx = np.column_stack([lo, hi]).ravel()
    return tt, xx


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
    """
    fig, (a, b) = _axes(axes, 2, figsize=(8.0, 5.4), margins=(0.8, 0.2, 0.55, 0.85, 0.85, 0.5))
    t_all = data["t"].to_numpy()
    t, u = _envelope(t_all, data["u"].to_numpy())
    _, y = _envelope(t_all, data["y"].to_numpy())
    (lu,) = a.plot(t, u, color="tab:purple", lw=0.6, label="input voltage")
    (ly,) = b.plot(t, y, color=COLORS["data"], lw=0.6, label="output displacement")
    a.set(ylabel=U_LABEL)
    b.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    _panel(a, "A")
    _panel(b, "B")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t_all[0], t_all[-1])
    if sweep is not None:
        f0, f1, T = (float(v) for v in sweep)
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
    return Drawn(fig, [a, b], {"u": lu, "y": ly})


def fig5_staircase(
    runs: Mapping[float, pd.DataFrame], *, main: float = 0.1, axes=None
) -> Drawn:
    """Fig. 5: staircase input (DEA eq. 1), output, loop at ``main`` Hz, loops at all frequencies.

    Parameters
    ----------
    runs : mapping
        ``{frequency_hz: data}`` of open-loop staircase runs (``t``, ``u`` [kV], ``y`` [mm]).
    main : float
        Frequency of panels A-C (the paper: 0.1 Hz).
    axes : sequence of 4 Axes, optional
        Panels A (input over time), B (output over time), C (the loops of the last staircase
        at ``main``), D (the largest, last loop at every frequency).
    """
    fig, ax = _axes(axes, 4, layout=[["A", "B"], ["C", "D"]], figsize=(10.0, 7.0))
    a, b, c, d = ax
    freqs = sorted(runs)
    main = min(freqs, key=lambda f: abs(f - main))
    m = runs[main]
    t, u, y = _thin(m["t"].to_numpy(), m["u"].to_numpy(), m["y"].to_numpy())
    artists = {}
    (artists["u"],) = a.plot(t, u, color="tab:purple", lw=0.8)
    a.set(xlabel=T_LABEL, ylabel=U_LABEL)
    (artists["y"],) = b.plot(t, y, color=COLORS["data"], lw=0.8)
    b.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    # one staircase (eq. 1) lasts five periods; the last one is the stable region
    stable = last_cycles(m, 5.0 / main)
    lu, ly = _thin(stable["u"].to_numpy(), stable["y"].to_numpy())
    (artists["loop"],) = c.plot(lu, ly, color=COLORS["data"], lw=0.8, label=f"{main:g} Hz")
    c.set(xlabel=U_LABEL, ylabel=Y_LABEL)
    c.legend(loc="upper left", fontsize="small")
    cmap = _pyplot().get_cmap("viridis")
    for k, f in enumerate(freqs):
        # the largest (last) loop of each staircase: the loops' shape against frequency
        s = last_cycles(runs[f], 1.0 / f)
        lu, ly = _thin(s["u"].to_numpy(), s["y"].to_numpy())
        color = cmap(k / max(1, len(freqs) - 1) * 0.9)
        (artists[f"loop_{f:g}"],) = d.plot(lu, ly, lw=0.8, color=color, label=f"{f:g} Hz")
    d.set(xlabel=U_LABEL, ylabel=Y_LABEL)
    d.legend(loc="upper left", fontsize="small", ncols=2)
    for k, axk in zip("ABCD", ax, strict=True):
        _panel(axk, k)
        axk.grid(True, alpha=0.3)
    return Drawn(fig, ax, artists)


def fig8_identification(
    y: np.ndarray, v: np.ndarray, v_model: np.ndarray, *, t: np.ndarray | None = None,
    axes=None, y_label: str = "displacement $y_n$ [normalized]",
    v_label: str = "voltage $V_n$ [normalized]",
) -> Drawn:
    """Fig. 8: identified MPIM against the data, and the identification error.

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
    """
    fig, (a, b) = _axes(axes, 2, layout=[["A", "B"]], figsize=(10.0, 4.0))
    yy, vv, vm = _thin(np.asarray(y), np.asarray(v), np.asarray(v_model))
    (ld,) = a.plot(yy, vv, color=COLORS["data"], lw=1.6, label="data (twin)")
    (lm,) = a.plot(yy, vm, color=COLORS["model"], lw=0.9, ls="--", label="identified MPIM")
    a.set(xlabel=y_label, ylabel=v_label)
    a.legend(loc="upper left", fontsize="small")
    span = float(np.ptp(v)) or 1.0
    err = (np.asarray(v_model) - np.asarray(v)) / span * 100.0
    x = np.arange(err.size) if t is None else np.asarray(t)
    xx, ee = _thin(x, err)
    (le,) = b.plot(xx, ee, color="tab:red", lw=0.7)
    b.set(xlabel=T_LABEL if t is not None else "sample [-]",
          ylabel="model error $V_{MPIM} - V_n$ [% of range]")
    for k, axk in zip("AB", (a, b), strict=True):
        _panel(axk, k)
        axk.grid(True, alpha=0.3)
    return Drawn(fig, [a, b], {"data": ld, "model": lm, "error": le})


def _relations(axs, data: pd.DataFrame, color_y: str):
    r, u, y = _thin(data["r"].to_numpy(), data["u"].to_numpy(), data["y"].to_numpy())
    a, b, c = axs
    (l1,) = a.plot(r, u, color="black", lw=0.8)
    a.set(xlabel=R_LABEL, ylabel=U_LABEL, title="$y_d$ vs $u$ (inverse model)")
    (l2,) = b.plot(u, y, color="tab:blue", lw=0.8)
    b.set(xlabel=U_LABEL, ylabel=Y_LABEL, title="$u$ vs $y$ (actuator)")
    (l3,) = c.plot(r, y, color=color_y, lw=0.8)
    lo, hi = float(np.min(r)), float(np.max(r))
    c.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":", label="$y = y_d$")
    c.set(xlabel=R_LABEL, ylabel=Y_LABEL, title="$y_d$ vs $y$ (compensated)")
    c.legend(loc="upper left", fontsize="small")
    for ax in axs:
        ax.title.set_fontsize("small")
    return l1, l2, l3


def fig10_feedforward(data: pd.DataFrame, *, frequency: float, axes=None) -> Drawn:
    """Fig. 10: DIHC (feedforward) tracking and its three input/output relations.

    Parameters
    ----------
    data : DataFrame
        Feedforward run: ``t`` [s], ``r`` [mm], ``u`` [kV], ``y`` [mm].
    frequency : float
        Reference frequency in Hz (the relations use the last cycle).
    axes : sequence of 4 Axes, optional
        A (time response), B1 (y_d vs u), B2 (u vs y), B3 (y_d vs y).
    """
    fig, ax = _axes(axes, 4, layout=[["A", "A", "A"], ["B1", "B2", "B3"]], figsize=(10.0, 6.5))
    a, b1, b2, b3 = ax
    t, r, y = _thin(data["t"].to_numpy(), data["r"].to_numpy(), data["y"].to_numpy())
    (lr,) = a.plot(t, r, color=COLORS["reference"], lw=1.0, ls="--", label="reference $y_d$")
    (ly,) = a.plot(t, y, color=COLORS["feedforward"], lw=0.8, label="displacement $y$ (DIHC)")
    a.set(xlabel=T_LABEL, ylabel=Y_LABEL)
    _legend_above(a)
    _panel(a, "A")
    stable = last_cycles(data, 1.0 / frequency)
    l1, l2, l3 = _relations([b1, b2, b3], stable, "tab:red")
    _panel(b1, "B")
    for axk in ax:
        axk.grid(True, alpha=0.3)
    return Drawn(fig, ax, {"r": lr, "y": ly, "r_u": l1, "u_y": l2, "r_y": l3})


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
    """
    freqs = sorted(combined)[:2]
    fig, ax = _axes(axes, 3 * len(freqs), layout=[["A", "B", "C"], ["D", "E", "F"]][: len(freqs)],
                    figsize=(11.0, 3.4 * len(freqs)))
    artists = {}
    for row, f in enumerate(freqs):
        a, b, c = ax[3 * row : 3 * row + 3]
        d = combined[f]
        t, r, y = _thin(d["t"].to_numpy(), d["r"].to_numpy(), d["y"].to_numpy())
        a.plot(t, r, color=COLORS["reference"], lw=1.0, ls="--", label="$y_d$")
        (artists[f"y_{f:g}"],) = a.plot(t, y, color=COLORS["combined"], lw=0.8, label="$y$")
        a.set(xlabel=T_LABEL, ylabel=Y_LABEL)
        _legend_above(a)
        s = last_cycles(d, 1.0 / f)
        sr, sy = _thin(s["r"].to_numpy(), s["y"].to_numpy())
        (artists[f"ry_{f:g}"],) = b.plot(sr, sy, color=COLORS["combined"], lw=0.8)
        lo, hi = float(np.min(sr)), float(np.max(sr))
        b.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":")
        b.set(xlabel=R_LABEL, ylabel=Y_LABEL)
        if feedforward and f in feedforward:
            ff = feedforward[f]
            te, ee = _thin(ff["t"].to_numpy(), (ff["r"] - ff["y"]).to_numpy())
            (artists[f"e_ff_{f:g}"],) = c.plot(te, ee, color=COLORS["feedforward"], lw=0.6,
                                               label=LABELS["feedforward"])
        te, ee = _thin(d["t"].to_numpy(), (d["r"] - d["y"]).to_numpy())
        (artists[f"e_{f:g}"],) = c.plot(te, ee, color=COLORS["combined"], lw=0.6,
                                        label=LABELS["combined"])
        c.set(xlabel=T_LABEL, ylabel=E_LABEL)
        c.legend(loc="upper right", fontsize="small")
        texts = (f"{f:g} Hz", f"{f:g} Hz: $y_d$ vs $y$, last cycle",
                 f"{f:g} Hz: tracking errors")
        for k, axk, txt in zip("ABCDEF"[3 * row : 3 * row + 3], (a, b, c), texts, strict=True):
            _panel(axk, k, txt)
            axk.grid(True, alpha=0.3)
    return Drawn(fig, ax, artists)


def _cycle_index(t: np.ndarray, frequency: float) -> tuple[np.ndarray, int]:
    """Cycle number of every sample and the number of whole cycles.

    A run of N samples covers ``N dt`` seconds (its last sample starts the last interval), so a
    cycle is whole when its samples reach one ``dt`` short of its end.
    """
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    k = np.floor((t - t[0]) * frequency + 1e-9).astype(np.int64)
    n = int(np.floor((t[-1] - t[0] + dt) * frequency + 1e-9))
    return k, n


def cycle_extrema(t: np.ndarray, y: np.ndarray, frequency: float):
    """Peak and trough of ``y`` in every whole cycle of ``frequency`` [Hz].

    Returns
    -------
    tc, peak, trough : ndarray, shape (k,)
        Cycle centres [s] and the maximum and minimum of ``y`` over each cycle.
    """
    k, n = _cycle_index(t, frequency)
    keep = k < n
    k, yk = k[keep], y[keep]
    peak = np.full(n, -np.inf)
    trough = np.full(n, np.inf)
    np.maximum.at(peak, k, yk)
    np.minimum.at(trough, k, yk)
    tc = t[0] + (np.arange(n) + 0.5) / frequency
    return tc, peak, trough


def cycle_means(t: np.ndarray, x: np.ndarray, frequency: float):
    """Mean of ``x`` over every whole cycle of ``frequency`` [Hz]: ``(centres [s], means)``."""
    k, n = _cycle_index(t, frequency)
    keep = k < n
    sums = np.bincount(k[keep], weights=x[keep], minlength=n)
    counts = np.bincount(k[keep], minlength=n)
    return t[0] + (np.arange(n) + 0.5) / frequency, sums / np.maximum(counts, 1)


def fig13_creep(runs: Mapping[str, pd.DataFrame], *, frequency: float, axes=None) -> Drawn:
    """Fig. 13: creep with DIHC alone (A) and with DIHC + PI (B), and the drift itself (C).

    A and B draw the response thin with each cycle's peak and trough (thick); C draws each
    cycle's mean of ``y - y_d``: the slow creep drift that the feedforward leaves and the PI
    feedback removes.

    Parameters
    ----------
    runs : mapping
        ``{"feedforward": data, "combined": data}`` (``t`` [s], ``r``, ``y`` [mm]).
    frequency : float
        Reference frequency in Hz (for the per-cycle statistics).
    axes : sequence of 3 Axes, optional
    """
    kinds = [k for k in ("feedforward", "combined") if k in runs]
    fig, ax = _axes(axes, len(kinds) + 1, figsize=(9.0, 2.9 * (len(kinds) + 1)),
                    margins=(0.95, 0.2, 0.55, 0.35, 0.85, 0.85))
    artists = {}
    drift_ax = ax[-1]
    for k, (kind, axk) in enumerate(zip(kinds, ax[:-1], strict=True)):
        d = runs[kind]
        t_all, r_all, y_all = (d[c].to_numpy() for c in ("t", "r", "y"))
        t, y = _thin(t_all, y_all)
        axk.plot(t, y, color=COLORS[kind], lw=0.4, alpha=0.35)
        tc, rp, rt = cycle_extrema(t_all, r_all, frequency)
        tc, yp, yt = cycle_extrema(t_all, y_all, frequency)
        axk.plot(tc, rp, color=COLORS["reference"], lw=1.0, ls="--",
                 label="reference $y_d$: peak / trough")
        axk.plot(tc, rt, color=COLORS["reference"], lw=1.0, ls="--")
        (artists[kind],) = axk.plot(tc, yp, color=COLORS[kind], lw=2.0,
                                    label=f"{LABELS[kind]}: peak / trough of $y$")
        axk.plot(tc, yt, color=COLORS[kind], lw=2.0)
        axk.set(xlabel=T_LABEL, ylabel=Y_LABEL)
        _legend_above(axk)
        tm, em = cycle_means(t_all, y_all - r_all, frequency)
        (artists[f"drift_{kind}"],) = drift_ax.plot(tm, em, color=COLORS[kind], lw=1.5,
                                                    marker="o", ms=2.5, label=LABELS[kind])
        _panel(axk, "AB"[k])
    drift_ax.axhline(0.0, color="0.5", lw=0.6, ls=":")
    drift_ax.set(xlabel=T_LABEL, ylabel="cycle mean of $y - y_d$ [mm]")
    _legend_above(drift_ax)
    _panel(drift_ax, "ABC"[len(kinds)])
    for axk in ax:
        axk.grid(True, alpha=0.3)
        axk.set_xlim(runs[kinds[0]]["t"].iloc[0], runs[kinds[0]]["t"].iloc[-1])
    return Drawn(fig, ax, artists)


def fig14_controllers(
    runs: Mapping[str, pd.DataFrame], *, frequency: float, axes=None,
    order: Sequence[str] = ("pi", "feedforward", "combined"),
) -> Drawn:
    """Fig. 14: controllers compared: y vs y_d (A) and tracking errors over time (B).

    Parameters
    ----------
    runs : mapping
        ``{controller kind: data}`` at the same reference.
    frequency : float
        Reference frequency in Hz (panel A shows the last cycle).
    axes : sequence of 2 Axes, optional
    order : sequence of str
        Drawing order of the kinds present in ``runs``.
    """
    fig, (a, b) = _axes(axes, 2, layout=[["A", "B"]], figsize=(10.0, 4.2))
    artists = {}
    kinds = [k for k in order if k in runs] + [k for k in runs if k not in order]
    lo = hi = None
    for kind in kinds:
        d = runs[kind]
        s = last_cycles(d, 1.0 / frequency)
        sr, sy = _thin(s["r"].to_numpy(), s["y"].to_numpy())
        lo = float(np.min(sr)) if lo is None else min(lo, float(np.min(sr)))
        hi = float(np.max(sr)) if hi is None else max(hi, float(np.max(sr)))
        color = COLORS.get(kind, None)
        (artists[f"ry_{kind}"],) = a.plot(sr, sy, color=color, lw=0.8,
                                          label=LABELS.get(kind, kind))
        te, ee = _thin(d["t"].to_numpy(), (d["r"] - d["y"]).to_numpy())
        (artists[f"e_{kind}"],) = b.plot(te, ee, color=color, lw=0.6,
                                         label=LABELS.get(kind, kind))
    if lo is not None:
        a.plot([lo, hi], [lo, hi], color="0.5", lw=0.6, ls=":", label="$y = y_d$")
    a.set(xlabel=R_LABEL, ylabel=Y_LABEL)
    b.set(xlabel=T_LABEL, ylabel=E_LABEL)
    a.legend(loc="upper left", fontsize="small")
    texts = (f"{frequency:g} Hz, last cycle", f"{frequency:g} Hz, whole run (colours as in A)")
    for k, axk, txt in zip("AB", (a, b), texts, strict=True):
        _panel(axk, k, txt)
        axk.grid(True, alpha=0.3)
    return Drawn(fig, [a, b], artists)
