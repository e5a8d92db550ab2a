"""Figures of one run folder and of one experiment folder, drawn from the files ``track`` wrote.

A run folder (``data.csv`` + ``meta.json``, :mod:`hystctl.rundir.folder`) gives :func:`run_figure`:

(a) ``r`` and ``y`` against ``t``, (b) every commanded input against ``t`` with the plant's
limits, (c) the error ``e = r - y`` against ``t`` with the scored window shaded, (d) ``y``
against ``r`` (the scored samples drawn over the rest), (e) the e_rms of every complete cycle
(DEA eq. 6, :func:`hystctl.metrics.tracking.cycle_errors`) with the cycle where steady state begins
(:func:`hystctl.metrics.tracking.settling`, the ``settled_cycle`` of the score), and (f) on a rig
the
paced loop's lateness (measured cycle start minus its deadline ``k Ts``) as a histogram, or
else the run's score as text.

An experiment folder (``summary.csv``) gives :func:`experiment_figure`: e_rms and e_m against
the reference frequency, one line per controller (the shape of the DEA paper's Table II and
Fig. 14), or one bar per run when the runs have no frequency.

Both return a :class:`~hystctl.report.figure.Drawn` with the plotted arrays by name and save
nothing. Long records are thinned for drawing only (:func:`~hystctl.report.figure.thin`); every
number shown is computed on all samples. A controller has the same colour everywhere
(:mod:`hystctl.report.colors`), and every figure carries a footer naming its experiment, run and
spec file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hystctl.errors import DataError
from hystctl.report.colors import color_of
from hystctl.report.figure import Drawn, legend_above, new_axes, panel, thin

__all__ = ["Run", "read_run", "run_figure", "experiment_figure", "footer"]


@dataclass
class Run:
    """A run folder read for drawing: its data columns and its ``meta.json``."""

    folder: Path
    data: object  # pandas.DataFrame
    meta: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return str(self.meta.get("run") or self.folder.name)

    @property
    def controller(self) -> str:
        c = self.meta.get("controller") or {}
        labels = self.meta.get("labels") or {}
        return str(labels.get("controller") or c.get("name") or c.get("kind") or "open loop")

    def unit(self, column: str) -> str:
        """The unit of a data column (``r`` has the unit of the output it tracks)."""
        sig = self.meta.get("signals") or {}
        if column == "r":
            outs = [k for k, v in sig.items() if v.get("role") == "output"]
            column = outs[0] if outs else "y"
        return str((sig.get(column) or {}).get("unit", ""))

    def limits(self, column: str) -> tuple[float, float] | None:
        """The plant's declared range of an input (``<name>_min``, ``<name>_max``)."""
        p = self.meta.get("plant") or {}
        lo, hi = p.get(f"{column}_min"), p.get(f"{column}_max")
        if isinstance(lo, int | float) and isinstance(hi, int | float):
            return float(lo), float(hi)
        return None


def read_run(folder: str | Path) -> Run:
    """A run folder's ``data.csv`` and ``meta.json``.

    Raises
    ------
    DataError
        The folder has no ``data.csv`` (a run that never started, or not a run folder).
    """
    import pandas as pd

    folder = Path(folder)
    data_file = folder / "data.csv"
    if not data_file.is_file():
        raise DataError(f"{folder}: no data.csv here: not a run folder of hystctl track "
                        "(a run folder holds data.csv and meta.json)")
    meta_file = folder / "meta.json"
    meta = {}
    if meta_file.is_file():
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, ValueError) as exc:
            raise DataError(f"{meta_file}: not readable as JSON ({exc})") from None
    try:
        data = pd.read_csv(data_file)
    except (OSError, ValueError) as exc:
        raise DataError(f"{data_file}: not readable as CSV ({exc})") from None
    if "t" not in data.columns or len(data) == 0:
        raise DataError(f"{data_file}: no rows with a 't' column")
    return Run(folder, data, meta)


def footer(fig, *, experiment: str = "", run: str = "", source: str = "") -> None:
    """One line at the figure's bottom left: which experiment, run and spec file it shows."""
    parts = [p for p in (f"experiment {experiment}" if experiment else "",
                         f"run {run}" if run else "", f"spec {source}" if source else "") if p]
    if parts:
        fig.text(0.005, 0.004, " · ".join(parts), fontsize=7, color="0.35", ha="left",
                 va="bottom")


def _window(run: Run) -> tuple[float, float] | None:
    s = run.meta.get("summary") or {}
    a, b = s.get("window_start_s"), s.get("window_end_s")
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return None
    return (a, b) if np.isfinite(a) and np.isfinite(b) else None


def _frequency(run: Run) -> float | None:
    s = run.meta.get("summary") or {}
    try:
        f = float(s.get("frequency_hz"))
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) and f > 0 else None


def _inputs(run: Run) -> list[str]:
    sig = run.meta.get("signals") or {}
    names = [k for k, v in sig.items() if v.get("role") == "input" and k in run.data.columns]
    return names or [c for c in ("u",) if c in run.data.columns]


def run_figure(source, *, axes=None) -> Drawn:
    """The six panels of one run (module docstring).

    Parameters
    ----------
    source : Run or path
        A run folder or what :func:`read_run` read from it.
    axes : sequence of six Axes, optional

    Returns
    -------
    Drawn
        ``data`` holds ``r``, ``y`` (x = t [s]), ``u`` (and each other input), ``e``,
        ``loop`` (x = r, y = y), ``cycle_e_rms`` (x = cycle, y = %) and, on a rig,
        ``lateness`` (bin edges in µs, counts); ``info`` the window, the settled cycle and the
        score.
    """
    run = source if isinstance(source, Run) else read_run(source)
    df = run.data
    t = df["t"].to_numpy(dtype=float)
    fig, axs = new_axes(axes, 6, layout=[["a", "b", "c"], ["d", "e", "f"]],
                        figsize=(13.0, 7.2), margins=(0.85, 0.25, 0.75, 0.45, 0.85, 0.95))
    ax_ry, ax_u, ax_e, ax_loop, ax_cyc, ax_f = axs
    d = Drawn(fig, list(axs))
    color = color_of(run.controller)
    uy = run.unit("y")
    lab_y = f" [{uy}]" if uy else ""
    has_r = "r" in df.columns and df["r"].notna().any()
    y = df["y"].to_numpy(dtype=float) if "y" in df.columns else None
    win = _window(run)
    # (a) r and y
    if has_r:
        r = df["r"].to_numpy(dtype=float)
        tt, rr = thin(t, r)
        d.line("r", ax_ry, tt, rr, color="0.2", lw=1.0, ls="--", label="r (reference)")
    if y is not None:
        tt, yy = thin(t, y)
        d.line("y", ax_ry, tt, yy, color=color, lw=1.0, label=f"y ({run.controller})")
    ax_ry.set_xlabel("t [s]")
    ax_ry.set_ylabel(f"displacement{lab_y}")
    legend_above(ax_ry)
    panel(ax_ry, "a")
    # (b) inputs with limits
    for i, name in enumerate(_inputs(run)):
        v = df[name].to_numpy(dtype=float)
        tt, vv = thin(t, v)
        unit = run.unit(name)
        d.line(name, ax_u, tt, vv, color=color if i == 0 else f"C{i + 3}", lw=1.0,
               label=f"{name} [{unit}]" if unit else name)
        lim = run.limits(name)
        if lim is not None:
            for k, edge in enumerate(lim):
                ax_u.axhline(edge, color="0.45", lw=0.8, ls=":",
                             label=f"{name} limits" if k == 0 else None)
            d.info[f"{name}_limits"] = lim
    names = _inputs(run)
    unit = run.unit(names[0]) if names else ""
    ax_u.set_xlabel("t [s]")
    ax_u.set_ylabel(f"{', '.join(names) or 'u'}" + (f" [{unit}]" if unit else ""))
    legend_above(ax_u)
    panel(ax_u, "b")
    # (c) error with the scored window
    if has_r and y is not None:
        e = r - y
        tt, ee = thin(t, e)
        d.line("e", ax_e, tt, ee, color=color, lw=0.8, label="e = r - y")
        if win is not None:
            ax_e.axvspan(win[0], win[1], color="0.85", zorder=0, label="scored window")
            d.info["window"] = win
        ax_e.axhline(0.0, color="0.5", lw=0.6)
        legend_above(ax_e)
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel(f"e{lab_y}")
    panel(ax_e, "c")
    # (d) y against r
    if has_r and y is not None:
        rr, yy = thin(r, y)
        d.line("loop", ax_loop, rr, yy, color="0.7", lw=0.8, label="whole run")
        if win is not None:
            m = (t >= win[0]) & (t < win[1] + 1e-12)
            rs, ys = thin(r[m], y[m])
            d.line("loop_scored", ax_loop, rs, ys, color=color, lw=1.0, label="scored")
        lo, hi = float(np.nanmin(r)), float(np.nanmax(r))
        ax_loop.plot([lo, hi], [lo, hi], color="0.3", lw=0.6, ls="--", label="y = r")
        ax_loop.legend(loc="upper left", fontsize="small", frameon=False)
    ax_loop.set_xlabel(f"r{lab_y}")
    ax_loop.set_ylabel(f"y{lab_y}")
    panel(ax_loop, "d", "output against reference")
    # (e) e_rms per cycle
    f = _frequency(run)
    score = run.meta.get("score") or {}
    if has_r and y is not None and f is not None:
        from hystctl.metrics.tracking import cycle_errors

        ce = cycle_errors(t, r, y, f)["e_rms_pct"]
        k = np.arange(ce.size)
        d.line("cycle_e_rms", ax_cyc, k, ce, color=color, marker="o", ms=3, lw=1.0,
               label="e_rms of the cycle")
        settled = score.get("settled_cycle")
        if isinstance(settled, int):
            ax_cyc.axvline(settled - 0.5, color="0.4", ls="--", lw=0.8,
                           label=f"steady from cycle {settled}")
            d.info["settled_cycle"] = settled
        if np.isfinite(ce).any() and np.nanmax(ce) > 20 * max(np.nanmin(ce), 1e-12):
            ax_cyc.set_yscale("log")
        ax_cyc.legend(loc="upper right", fontsize="small", frameon=False)
        from matplotlib.ticker import MaxNLocator

        ax_cyc.xaxis.set_major_locator(MaxNLocator(integer=True))  # cycles are whole numbers
        ax_cyc.set_xlabel("cycle")
    else:
        ax_cyc.text(0.5, 0.5, "no periodic reference:\nno cycles to score", ha="center",
                    va="center", transform=ax_cyc.transAxes, color="0.4")
        ax_cyc.set_xlabel("cycle")
    ax_cyc.set_ylabel("e_rms [% of the reference range]")
    panel(ax_cyc, "e")
    # (f) lateness on a rig, else the score
    dt = run.meta.get("dt")
    if "rtt" in df.columns and isinstance(dt, int | float) and dt > 0:
        late = (t - np.arange(t.size) * float(dt)) * 1e6
        late = late[np.isfinite(late)]
        top = max(float(np.percentile(late, 99.9)), 1.0) if late.size else 1.0
        counts, edges = np.histogram(np.clip(late, 0.0, top), bins=60, range=(0.0, top))
        ax_f.stairs(counts, edges, color=color, fill=True, alpha=0.6)
        d.data["lateness"] = {"x": edges, "y": counts}
        ax_f.set_yscale("log")
        ax_f.set_xlabel("lateness of the cycle start [µs]")
        ax_f.set_ylabel("cycles")
        timing = run.meta.get("timing") or {}
        lt = timing.get("lateness_us") or {}
        panel(ax_f, "f", f"paced loop: p99 {lt.get('p99', float('nan'))} µs, "
              f"{timing.get('overruns', 0)} overruns")
    else:
        lines = [f"controller: {run.controller}", f"status: {run.meta.get('status', '?')}"]
        for key, label in (("e_rms_pct", "e_rms"), ("e_m_pct", "e_m")):
            v = score.get(key)
            if isinstance(v, int | float):
                lines.append(f"{label}: {v:.4g} % of the reference range")
        if score.get("window"):
            lines.append(f"scored: {score['window']}")
        if "steady" in score:
            lines.append("steady state: " + ("yes" if score["steady"] else "NOT reached"))
        if run.meta.get("error"):
            lines.append(f"error: {run.meta['error']}")
        ax_f.text(0.02, 0.95, "\n".join(lines), ha="left", va="top", fontsize="small",
                  transform=ax_f.transAxes, wrap=True)
        ax_f.set_axis_off()
        panel(ax_f, "f", "score")
    d.info["score"] = {k: score.get(k) for k in ("e_rms_pct", "e_m_pct", "steady")}
    footer(fig, experiment=str(run.meta.get("experiment", "")), run=run.name,
           source=str(run.meta.get("source", "")))
    return d


def experiment_figure(summary, *, axes=None, source: str = "") -> Drawn:
    """e_rms and e_m per controller against frequency (module docstring).

    Parameters
    ----------
    summary : pandas.DataFrame or path
        An experiment's ``summary.csv`` (or its folder).
    axes : sequence of two Axes, optional
    source : str
        The spec file, for the footer.

    Returns
    -------
    Drawn
        ``data["<controller> e_rms"]`` and ``data["<controller> e_m"]`` (x = frequency in Hz,
        or the run's index when no run has a frequency).
    """
    import pandas as pd

    if not isinstance(summary, pd.DataFrame):
        p = Path(summary)
        p = p / "summary.csv" if p.is_dir() else p
        if not p.is_file():
            raise DataError(f"{p}: no summary.csv: not an experiment folder of hystctl track")
        summary = pd.read_csv(p)
    s = summary[summary["status"] == "COMPLETED"] if "status" in summary else summary
    fig, (ax_r, ax_m) = new_axes(axes, 2, layout=[["a", "b"]], figsize=(10.0, 4.4),
                                 margins=(0.8, 0.2, 0.8, 0.35, 0.85, 0.85))
    d = Drawn(fig, [ax_r, ax_m])
    has_f = "frequency_hz" in s and s["frequency_hz"].notna().any()
    for ctrl, g in s.groupby("controller", sort=False):
        g = g.sort_values("frequency_hz") if has_f else g
        x = g["frequency_hz"].to_numpy(float) if has_f else g["index"].to_numpy(float)
        for ax, col, key in ((ax_r, "e_rms_pct", "e_rms"), (ax_m, "e_m_pct", "e_m")):
            d.line(f"{ctrl} {key}", ax, x, g[col].to_numpy(float), marker="o", ms=4,
                   color=color_of(ctrl), label=str(ctrl))
    for ax, what in ((ax_r, "e_rms"), (ax_m, "e_m")):
        ax.set_xlabel("reference frequency [Hz]" if has_f else "run index")
        ax.set_ylabel(f"{what} [% of the reference range]")
        vals = s["e_rms_pct" if what == "e_rms" else "e_m_pct"].to_numpy(float)
        vals = vals[np.isfinite(vals) & (vals > 0)]
        if vals.size and vals.max() > 20 * vals.min():
            ax.set_yscale("log")
        ax.legend(loc="best", fontsize="small", frameon=False)
    panel(ax_r, "a", "root-mean-square error (DEA eq. 6)")
    panel(ax_m, "b", "maximum error (DEA eq. 7)")
    n_failed = int((summary["status"] != "COMPLETED").sum()) if "status" in summary else 0
    d.info["failed"] = n_failed
    exp = str(summary["experiment"].iloc[0]) if "experiment" in summary and len(summary) else ""
    footer(fig, experiment=exp, source=source,
           run="")
    fig.text(0.995, 0.004, f"{len(s)} completed run(s)" + (f", {n_failed} not completed"
                                                           if n_failed else ""),
             fontsize=7, color="0.35", ha="right", va="bottom")
    return d
