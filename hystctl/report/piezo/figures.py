"""The piezo section's figures (Figs. 4-8), drawn from the run folders; each returns what it drew.

Loops are drawn against the *commanded* voltage ``u`` (the data's column) except Fig. 4, which
shows the applied voltage (the amplifier output, recomputed exactly from ``u`` with the twin's
recorded cutoff): the paper's loop lengths are those of the applied voltage.

Each figure has one legend, in a row above its panels (:func:`legend_row`), so that no legend
covers a panel's title or its data; errors get panels of their own (on the displacement's
scale they would lie flat on zero).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hystctl.report.figure import MARGINS, Drawn, new_axes, panel
from hystctl.report.piezo import paper
from hystctl.report.rundata import RunSet
from hystctl.report.section import FigureDef

__all__ = ["FIGURES", "applied_voltage", "legend_row"]

#: margins (inches) with room for the legend row above the panels' titles
TOP = 0.75
_MARGINS = (MARGINS[0], MARGINS[1], MARGINS[2], TOP, MARGINS[4], 0.75)


def legend_row(fig, axes) -> None:
    """One legend for the figure, in a row at its top, above every panel title.

    The entries of all ``axes`` (each label once, in drawing order).
    """
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="upper center", ncols=len(labels), frameon=False,
               fontsize="small", bbox_to_anchor=(0.5, 1.0), borderaxespad=0.3,
               columnspacing=1.2, handlelength=1.8)


def applied_voltage(u: np.ndarray, amp_hz: float | None, dt: float) -> np.ndarray:
    """The twin's amplifier output ``v(k)`` for commands ``u`` (exact first-order ZOH)."""
    if amp_hz is None:
        return np.asarray(u, dtype=float)
    a = float(np.exp(-2 * np.pi * amp_hz * dt))
    v = np.zeros(len(u))
    for k in range(1, len(u)):
        v[k] = a * v[k - 1] + (1 - a) * u[k - 1]
    return v


def _plant(e, run) -> dict:
    return e.meta(run).get("plant") or {}


def fig4(runs: RunSet):
    e4a, e4b = runs.experiment("fig4a"), runs.experiment("fig4b")
    if e4a is None or e4b is None:
        return None
    fig, (a, b) = new_axes(None, 2, layout=[["A", "B"]], figsize=(10, 4.4), margins=_MARGINS)
    d = Drawn(fig, [a, b])
    info = {}
    from hystctl.metrics.loops import last_closed_loop, loop_length, loop_width

    for _, row in e4a.summary.iterrows():
        run, f = str(row["run"]), float(row["frequency_hz"])
        data = e4a.data(run)
        v = applied_voltage(data["u"].to_numpy(), _plant(e4a, run).get("amp_hz"), 1e-4)
        # the half-sine repeated: its last period, closed
        v, z = last_closed_loop(v, data["y"].to_numpy(), int(round(0.5 / f / 1e-4)))
        d.line(f"a_{f:g}", a, v, z, label=f"{f:g} Hz")
        info[f"len_{f:g}"], info[f"width_{f:g}"] = loop_length(v), loop_width(v, z)
    a.set_xlabel("applied voltage v [V]")
    a.set_ylabel("y [um] (paper: z)")
    panel(a, "a", "u = 50 sin(2 pi f t), 0 <= t <= T/2, repeated: last loop")
    run = str(e4b.summary.iloc[0]["run"])
    data = e4b.data(run)
    v = applied_voltage(data["u"].to_numpy(), _plant(e4b, run).get("amp_hz"), 1e-4)
    d.line("b", b, v, data["y"].to_numpy(), color="k", label="50, 30, 20 V at 5 Hz")
    b.set_xlabel("applied voltage v [V]")
    b.set_ylabel("y [um] (paper: z)")
    panel(b, "b", "multi-loop: 50, 30, 20 V half sines at 5 Hz")
    legend_row(fig, [a, b])
    d.info = info
    return d


def fig5(runs: RunSet):
    from hystctl.report.piezo.tables import models

    ident = runs.identification("identify")
    if ident is None:
        return None
    m = models(runs)
    data = ident.data
    u, z = data["u"].to_numpy(), data["y"].to_numpy()
    fig, (a, b) = new_axes(None, 2, layout=[["A", "B"]], figsize=(10, 4.4), margins=_MARGINS)
    d = Drawn(fig, [a, b])
    t = data["t"].to_numpy()
    d.line("measured", a, u[:-1], z[1:], color="k", label="twin")
    info = {}
    for key, color in (("pi", "C0"), ("rdpi", "C3")):
        zh = m[key].predict(u, dt=1e-4)[0][:-1]
        label = "classical PI (eq. 5)" if key == "pi" else "rate-dependent PI (eq. 6)"
        d.line(key, a, u[:-1], zh, color=color, ls="--", label=label)
        d.line(f"err_{key}", b, t[1:], np.abs(z[1:] - zh), color=color, lw=0.8, label=label)
        info[f"mean_{key}"] = float(np.mean(np.abs(z[1:] - zh)))
    a.set_xlabel("u [V]")
    a.set_ylabel("y [um] (paper: z)")
    panel(a, "a", "identification, u = 50 sin(5 pi t)")
    b.set_xlabel("t [s]")
    b.set_ylabel("|error| [um]")
    panel(b, "b", "model errors")
    legend_row(fig, [a, b])
    d.info = info
    return d


def fig6(runs: RunSet):
    from hystctl.models import CRPIModel
    from hystctl.report.piezo.tables import models

    e1, e2 = runs.experiment("case1"), runs.experiment("case2")
    if e1 is None or e2 is None:
        return None
    m = models(runs)
    d1 = e1.data(str(e1.summary.iloc[0]["run"]))
    d2 = e2.data(str(e2.summary.iloc[0]["run"]))
    fig, axes = new_axes(None, 5, layout=[["A", "B", "C"], ["A", "D", "E"]], figsize=(13, 6.4),
                         margins=_MARGINS)
    d = Drawn(fig, axes)
    a, b, c, bd, ce = axes
    d.line("case1", a, d1["u"], d1["y"], color="k", label="twin")
    d.line("case2", a, d2["u"], d2["y"], color="C1", label="twin with load (Case 2)")
    a.set_xlabel("u [V]")
    a.set_ylabel("y [um] (paper: z)")
    panel(a, "a", "measured, without and with load")
    t1 = d1["t"].to_numpy()[1:]
    z1 = d1["y"].to_numpy()[1:]
    zh = m["rdpi"].predict(d1["u"].to_numpy(), dt=1e-4)[0][:-1]
    d.line("rdpi", b, t1, z1, color="k")
    d.line("rdpi_model", b, t1, zh, color="C3", ls="--", label="RDPI (eq. 6)")
    d.line("rdpi_err", bd, t1, np.abs(z1 - zh), color="C3", lw=0.8)
    panel(b, "b", "Case 1 (F = 0)")
    panel(bd, "d", "Case 1: |error| of the RDPI")
    x = d2[["u", "F"]].to_numpy()
    t2 = d2["t"].to_numpy()[1:]
    z2 = d2["y"].to_numpy()[1:]
    zc = m["crpi"].predict(x, dt=1e-4)[0][:-1]
    zr = CRPIModel(h1=m["rdpi"], h2=m["h2"]).predict(x, dt=1e-4)[0][:-1]
    d.line("crpi", c, t2, z2, color="C1")
    d.line("crpi_model", c, t2, zc, color="C2", ls="--", label="CRPI (eq. 9)")
    d.line("rdpi_h2_err", ce, t2, np.abs(z2 - zr), color="C0", lw=0.8,
           label="RDPI + H2, no coupling")
    d.line("crpi_err", ce, t2, np.abs(z2 - zc), color="C2", lw=0.8)
    panel(c, "c", "Case 2 (50 V, 60 N)")
    panel(ce, "e", "Case 2: |error|")
    for ax in (b, c):
        ax.set_ylabel("y [um]")
    for ax in (bd, ce):
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|error| [um]")
    legend_row(fig, axes)
    d.info = {"mean_crpi": float(np.mean(np.abs(z2 - zc))),
              "mean_rdpi_h2": float(np.mean(np.abs(z2 - zr)))}
    return d


#: how the compensators read in the legends
LABELS = {"none": "none (u = z_d / g, F = 0)", "crpi": "u and F (eqs. 14-15, 19-21)",
          "crpi_exact": "u and F, exact CRPI inverse", "u_only": "u only, F = 0 (eq. 14)",
          "u_only_exact": "u only, exact inverse", "crpi_ff": "analytic inverse (eq. 14)"}


def _tracking(runs: RunSet, name: str, controllers: tuple[str, ...], *, load: bool):
    """u, (F,) the desired and the measured displacement, and |z_d - y|, per controller."""
    e = runs.experiment(name)
    if e is None:
        return None
    if load:
        fig, axes = new_axes(None, 4, layout=[["A", "B"], ["C", "D"]], figsize=(11, 7.2),
                             margins=_MARGINS)
        a, b, c, err = axes
    else:
        fig, axes = new_axes(None, 3, layout=[["A", "C", "D"]], figsize=(13, 4.4),
                             margins=_MARGINS)
        (a, c, err), b = axes, None
    d = Drawn(fig, axes)
    info = {}
    first = True
    for i, ctrl in enumerate(controllers):
        run = e.first_run(ctrl)
        if run is None:
            continue
        data: pd.DataFrame = e.data(run)
        t = data["t"].to_numpy()
        # the exact inverses dashed: they lie on their analytic twins (to ~1e-3)
        style = {"color": f"C{i}", "ls": "--" if "exact" in ctrl else "-"}
        d.line(f"u_{ctrl}", a, t, data["u"], lw=1, label=LABELS.get(ctrl, ctrl), **style)
        if b is not None:
            d.line(f"F_{ctrl}", b, t, data["F"], lw=1, **style)
        if first:
            d.line("r", c, t, data["r"], color="k", lw=2.2, label="desired z_d")
            first = False
        d.line(f"y_{ctrl}", c, t, data["y"], lw=1, **style)
        d.line(f"e_{ctrl}", err, t, np.abs(data["r"].to_numpy() - data["y"].to_numpy()),
               lw=0.8, **style)
        row = e.select(ctrl).iloc[0]
        info[f"max_{ctrl}"], info[f"mean_{ctrl}"] = float(row["max_abs"]), float(row["mean_abs"])
        info[f"min_{ctrl}"] = float((e.meta(run).get("score") or {}).get("min_abs", np.nan))
    a.set_ylabel("u [V]")
    c.set_ylabel("y [um] (paper: z)")
    err.set_ylabel("|z_d - y| [um]")
    panels = [(a, "a", "compensated voltage u"), (c, "c" if b is not None else "b",
                                                  "desired and measured displacement"),
              (err, "d" if b is not None else "c", "error")]
    if b is not None:
        b.set_ylabel("F [N]")
        panels.insert(1, (b, "b", "compensated load F"))
    for ax, letter, text in panels:
        ax.set_xlabel("t [s]")
        panel(ax, letter, text)
    legend_row(fig, axes)
    d.info = info
    return d


def fig7(runs: RunSet):
    # Case 1 has no load: the paper's Fig. 7 is (a) the voltage and (b) the displacement
    return _tracking(runs, "fig7", ("crpi_ff",), load=False)


FIG8_RUNS = ("none", "crpi", "crpi_exact", "u_only", "u_only_exact")


def fig8(runs: RunSet):
    return _tracking(runs, "fig8", FIG8_RUNS, load=True)


def _caption8(info):
    (w_max, w_mean), (o_max, o_mean) = paper.COMPENSATION["with"], paper.COMPENSATION["without"]
    return ("The paper's experiment as printed: the triangle 10 -> 46 -> 10 um in 0.15 s, "
            "once (after a pre-roll from rest that joins it at speed, not drawn), all scored. "
            "Max / mean |z_d - y|: "
            + "; ".join(f"{k} {info['max_' + k]:.3f} / {info['mean_' + k]:.3f}"
                        for k in FIG8_RUNS if "max_" + k in info)
            + f" um (paper: {o_max:g} / {o_mean:g} without, {w_max:g} / {w_mean:g} with). The "
            "triangle repeated (beyond the paper) is in the compensation table.")


def _caption4(info):
    parts = [f"{f:g} Hz: length {info[f'len_{f:g}']:.1f} V, max width "
             f"{info[f'width_{f:g}']:.2f} um" for f in paper.FIG4A]
    lengths = ", ".join(f"{v[0]:g}" for v in paper.FIG4A.values())
    widths = ", ".join(f"{v[1]:g}" for v in paper.FIG4A.values())
    return (f"Loops of the twin (paper: lengths {lengths} V; widths about {widths} um): "
            + "; ".join(parts) + ".")


def _caption5(info):
    t = paper.TEXT
    return (f"Identification: mean |error| classical PI {info['mean_pi']:.3f}, rate-dependent PI "
            f"{info['mean_rdpi']:.3f} um (paper: {t['fig5_mean_error_pi']:g}, "
            f"{t['fig5_mean_error_rdpi']:g}).")


def _caption7(info):
    t = paper.TEXT
    return (f"Compensation of Case 1 (eq. 14): max / mean / min error {info['max_crpi_ff']:.3f} / "
            f"{info['mean_crpi_ff']:.3f} / {info['min_crpi_ff']:.4f} um (paper: mean "
            f"{t['fig7_mean_error']:g}, min {t['fig7_min_error']:g}).")


FIGURES: tuple[FigureDef, ...] = (
    FigureDef("fig4_loops", "Fig. 4", _caption4, fig4),
    FigureDef("fig5_identification", "Fig. 5", _caption5, fig5),
    FigureDef("fig6_cases", "Fig. 6",
              "Held-out Case 1 and Case 2 (50 V, 60 N, 2.5 Hz): mean |error| of the CRPI "
              "{mean_crpi:.3f}, of RDPI + H2 without coupling {mean_rdpi_h2:.3f} um.", fig6),
    FigureDef("fig7_case1_compensation", "Fig. 7", _caption7, fig7),
    FigureDef("fig8_triangle", "Fig. 8", _caption8, fig8),
)
