"""The figure of a Monte-Carlo study: the bands of e_rms and e_m over the variations.

:func:`plot_bands` draws, from ``study.csv`` and ``summary.csv`` (:mod:`hystctl.engine.study`),

- (A) e_rms and (B) e_m in %: for each controller the band from p5 to p95 of the variations,
  the median (p50) and the worst variation; against the reference frequency when the study
  sweeps it, else one band per run; on a logarithmic axis when the bands span more than two
  decades, and with a worst variation far beyond a linear axis written as a note at its top;
- (C) the distribution of e_rms over the variations (empirical CDF) of every run, with the
  p5 / p50 / p95 levels.

It returns a :class:`~hystctl.report.figure.Drawn` (the plotted arrays by name, so that a test
can check them against the study); :func:`save_bands` writes ``bands.png`` and ``bands.pdf``
into the study's folder, each whole or not at all.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hystctl.report.figure import Drawn, new_axes, panel, pyplot

__all__ = ["plot_bands", "save_bands"]

_METRICS = (("e_rms_pct", "e_rms [%]"), ("e_m_pct", "e_m [%]"))


def _groups(table) -> list[tuple[str, list[int]]]:
    """``(controller, row positions)`` in the order the runs come."""
    out: dict[str, list[int]] = {}
    for k, c in enumerate(table["controller"]):
        out.setdefault(str(c), []).append(k)
    return list(out.items())


def _top(table, metric: str) -> float:
    """The y limit: above every worst variation, unless one is far beyond the bands (more
    than four times the largest p95), where the bands would shrink to a line."""
    worst = float(np.nanmax(table[f"{metric}_worst"]))
    p95 = float(np.nanmax(table[f"{metric}_p95"]))
    # room above the worst for the legend
    return 1.7 * worst if not worst > 4 * p95 else 2.0 * p95


def _log(table, metric: str) -> bool:
    """A logarithmic axis when the bands themselves span more than two decades (a run whose
    p95 is far beyond another's p5: a linear axis would show one of them as a line)."""
    lo = float(np.nanmin(table[f"{metric}_p5"]))
    hi = float(np.nanmax(table[f"{metric}_p95"]))
    return lo > 0 and hi / lo > 100


def _worst_points(table, metric: str, freq, by_freq: bool):
    xs = freq if by_freq else np.arange(len(table), dtype=float)
    return zip(xs, table[f"{metric}_worst"].astype(float), strict=True)


def plot_bands(table, summary, *, axes=None) -> Drawn:
    """Draw a study's bands (module docstring).

    Parameters
    ----------
    table : pandas.DataFrame
        ``study.csv``: one row per run with ``controller``, ``frequency_hz`` and
        ``<metric>_p5 / _p50 / _p95 / _worst``.
    summary : pandas.DataFrame
        ``summary.csv``: one row per run and variation (``run``, ``status``, ``e_rms_pct``).
    axes : sequence of 3 Axes, optional
        Where to draw (a new figure otherwise).

    Returns
    -------
    Drawn
        ``data`` holds ``"<metric> <controller> p50"`` / ``"... worst"`` (x, y),
        ``"<metric> <controller> band"`` (x, p5 as ``y``, p95 as ``y2``) and
        ``"ecdf <run>"`` (sorted e_rms, cumulative fraction); ``info`` the x axis used and
        the worst variations beyond the drawn scale (``"<metric> off scale"``: x, value).
    """
    fig, axs = new_axes(axes, 3, layout=[["0", "1", "2"]], figsize=(11.0, 3.8),
                        margins=(0.7, 0.2, 0.6, 0.55, 0.75, 0.6))
    drawn = Drawn(fig, list(axs))
    groups = _groups(table)
    freq = table["frequency_hz"].astype(float).to_numpy()
    by_freq = all(len(set(freq[idx])) == len(idx) for _, idx in groups) and \
        any(len(idx) > 1 for _, idx in groups)
    drawn.info["x"] = "frequency_hz" if by_freq else "run"
    colors = pyplot().rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (metric, label), letter in zip(axs[:2], _METRICS, "AB", strict=True):
        for g, (ctrl, idx) in enumerate(groups):
            color = colors[g % len(colors)]
            sub = table.iloc[idx]
            x = freq[idx] if by_freq else np.array(idx, dtype=float)
            order = np.argsort(x, kind="stable")
            x = x[order]
            p5, p50, p95, worst = (sub[f"{metric}_{s}"].astype(float).to_numpy()[order]
                                   for s in ("p5", "p50", "p95", "worst"))
            if by_freq:
                ax.fill_between(x, p5, p95, color=color, alpha=0.25, lw=0,
                                label=f"{ctrl} p5-p95")
            else:
                ax.vlines(x, p5, p95, color=color, lw=8, alpha=0.35, label=f"{ctrl} p5-p95")
            drawn.data[f"{metric} {ctrl} band"] = {"x": x, "y": p5, "y2": p95}
            drawn.line(f"{metric} {ctrl} p50", ax, x, p50, color=color,
                       marker="o", ms=4, lw=1.2 if by_freq else 0, label=f"{ctrl} p50")
            drawn.line(f"{metric} {ctrl} worst", ax, x, worst, color=color, marker="x", ms=6,
                       lw=0, label=f"{ctrl} worst")
        if by_freq:
            ax.set_xlabel("reference frequency [Hz]")
        else:
            names = [str(c) if len(table) == 1 else f"{c}\n{r}"
                     for c, r in zip(table["controller"], table["run"], strict=True)]
            ax.set_xticks(range(len(table)), names, fontsize="small")
            ax.set_xlim(-0.6, len(table) - 0.4)
        ax.set_ylabel(label)
        log = _log(table, metric)
        drawn.info[f"{metric} log"] = log
        top = float(np.nanmax(table[f"{metric}_worst"])) * 3 if log else _top(table, metric)
        if log:
            ax.set_yscale("log")
            ax.set_ylim(bottom=0.5 * float(np.nanmin(table[f"{metric}_p5"])), top=top)
        else:
            ax.set_ylim(bottom=0, top=top)
        off = [(float(x), float(w)) for x, w in _worst_points(table, metric, freq, by_freq)
               if w > top]
        for x, w in off:  # a variation far beyond the others: said, not drawn off the scale
            ax.annotate(f"worst {w:.3g}", xy=(x, top), xytext=(0, -12),
                        textcoords="offset points", ha="center", fontsize="x-small",
                        color="0.3", arrowprops={"arrowstyle": "->", "color": "0.5"})
        drawn.info[f"{metric} off scale"] = off
        panel(ax, letter, "p5-p95 band, p50, worst")
    if len(groups) <= 4:
        axs[0].legend(loc="upper center", ncols=2, fontsize="x-small", frameon=False)
    ax = axs[2]
    ok = summary[summary["status"] == "COMPLETED"]
    n = int(table["variations"].iloc[0]) if len(table) else 0
    # row index = run index x n + variation (hystctl.engine.study.Plan.index)
    which = ok["index"].astype(int).to_numpy() // max(n, 1)
    runs = [str(r) for r in table["run"]]
    for k, run in enumerate(runs):
        vals = np.sort(ok["e_rms_pct"].astype(float).to_numpy()[which == k])
        if not vals.size:
            continue
        frac = np.arange(1, vals.size + 1) / vals.size
        drawn.line(f"ecdf {run}", ax, vals, frac, drawstyle="steps-post", lw=1.2,
                   color=colors[k % len(colors)], label=str(table["controller"].iloc[k])
                   + ("" if len(runs) == 1 else f" {run}"))
    for q in (0.05, 0.5, 0.95):
        ax.axhline(q, color="0.6", lw=0.6, ls=":")
    if len(table):
        lo = float(np.nanmin(table["e_rms_pct_p5"]))
        if _log(table, "e_rms_pct"):
            ax.set_xscale("log")
            ax.set_xlim(0.5 * lo, 3 * float(np.nanmax(table["e_rms_pct_worst"])))
        else:
            ax.set_xlim(0.8 * lo, _top(table, "e_rms_pct"))
    ax.set_xlabel("e_rms [%]")
    ax.set_ylabel("fraction of variations")
    ax.set_ylim(0, 1.02)
    panel(ax, "C", f"e_rms over {n} variations")
    if len(runs) <= 6:
        ax.legend(loc="lower right", fontsize="small", frameon=False)
    drawn.info["variations"] = n
    drawn.info["failed"] = int(table["failed"].sum()) if len(table) else 0
    return drawn


def save_bands(folder, table, summary) -> dict[str, Path]:
    """Draw :func:`plot_bands` and write ``folder/bands.png`` and ``bands.pdf``.

    Each file is written to a temporary name beside it and renamed into place
    (:func:`hystctl.safeio.temp_path`), so a stop leaves the old file or the new one.

    Returns
    -------
    dict
        ``{"png": path, "pdf": path}``.
    """
    from hystctl.safeio import io_errors, temp_path

    plt = pyplot()
    folder = Path(folder)
    drawn = plot_bands(table, summary)
    out = {}
    try:
        for fmt, meta in (("png", {"Software": None}),
                          ("pdf", {"CreationDate": None, "Producer": None})):
            target = folder / f"bands.{fmt}"
            tmp = temp_path(target)
            with io_errors(target, "write"):
                try:
                    drawn.figure.savefig(tmp, format=fmt, dpi=110, metadata=meta)
                    os.replace(tmp, target)
                finally:
                    if tmp.exists():
                        tmp.unlink()
            if fmt == "png":
                drawn.figure.set_layout_engine("none")
            out[fmt] = target
    finally:
        plt.close(drawn.figure)
    return out
