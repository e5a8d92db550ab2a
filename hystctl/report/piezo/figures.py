"""The piezo section's figures (Figs. 4-8), drawn from the run folders; each returns what it drew.

Loops are drawn against the *commanded* voltage ``u`` (the data's column) except Fig. 4, which
shows the applied voltage (the amplifier output, recomputed exactly from ``u`` with the twin's
recorded cutoff): the paper's loop lengths are those of the applied voltage.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hystctl.report.figure import Drawn, legend_above, new_axes, panel
from hystctl.report.rundata import RunSet
from hystctl.report.section import FigureDef

__all__ = ["FIGURES", "applied_voltage"]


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
    fig, (a, b) = new_axes(None, 2, layout=[["A", "B"]], figsize=(10, 4.2))
    d = Drawn(fig, [a, b])
    info = {}
    from hystctl.loopgeometry import loop_length, loop_width

    for _, row in e4a.summary.iterrows():
        run, f = str(row["run"]), float(row["frequency_hz"])
        data = e4a.data(run)
        v = applied_voltage(data["u"].to_numpy(), _plant(e4a, run).get("amp_hz"), 1e-4)
        z = data["y"].to_numpy()
        d.line(f"a_{f:g}", a, v, z, label=f"{f:g} Hz")
        info[f"len_{f:g}"], info[f"width_{f:g}"] = loop_length(v), loop_width(v, z)
    a.set_xlabel("applied voltage v [V]")
    a.set_ylabel("y [paper_um] (paper: z)")
    panel(a, "a", "u = 50 sin(2 pi f t), 0 <= t <= T/2")
    legend_above(a)
    run = str(e4b.summary.iloc[0]["run"])
    data = e4b.data(run)
    v = applied_voltage(data["u"].to_numpy(), _plant(e4b, run).get("amp_hz"), 1e-4)
    d.line("b", b, v, data["y"].to_numpy(), color="k")
    b.set_xlabel("applied voltage v [V]")
    panel(b, "b", "50, 30, 20 V half sines at 5 Hz")
    d.info = info
    return d


def _caption4(info):
    parts = [f"{f} Hz: length {info['len_' + f]:.1f} V, max width {info['width_' + f]:.2f}"
             for f in ("10", "100", "200")]
    return ("Loops of the twin (paper: lengths 50, 42, 30 V; widths about 7, 9, 15): "
            + "; ".join(parts) + ".")


def fig5(runs: RunSet):
    from hystctl.report.piezo.tables import models

    ident = runs.identification("identify")
    if ident is None:
        return None
    m = models(runs)
    data = ident.data
    u, z = data["u"].to_numpy(), data["y"].to_numpy()
    fig, (a, b) = new_axes(None, 2, layout=[["A", "B"]], figsize=(10, 4.2))
    d = Drawn(fig, [a, b])
    t = data["t"].to_numpy()
    d.line("measured", a, u[:-1], z[1:], color="k", label="twin")
    info = {}
    for key, color in (("pi", "C0"), ("rdpi", "C3")):
        zh = m[key].predict(u, dt=1e-4)[0][:-1]
        d.line(key, a, u[:-1], zh, color=color, ls="--", label=key.upper())
        d.line(f"err_{key}", b, t[1:], np.abs(z[1:] - zh), color=color, label=key.upper())
        info[f"mean_{key}"] = float(np.mean(np.abs(z[1:] - zh)))
    a.set_xlabel("u [V]")
    a.set_ylabel("y [paper_um] (paper: z)")
    panel(a, "a", "identification, u = 50 sin(5 pi t)")
    legend_above(a)
    b.set_xlabel("t [s]")
    b.set_ylabel("|error| [paper_um]")
    panel(b, "b", "model errors")
    d.info = info
    return d


def fig6(runs: RunSet):
    from hystctl.report.piezo.tables import models

    e1, e2 = runs.experiment("case1"), runs.experiment("case2")
    if e1 is None or e2 is None:
        return None
    m = models(runs)
    d1 = e1.data(str(e1.summary.iloc[0]["run"]))
    d2 = e2.data(str(e2.summary.iloc[0]["run"]))
    fig, axes = new_axes(None, 3, layout=[["A", "B", "C"]], figsize=(13, 4.2))
    d = Drawn(fig, axes)
    a, b, c = axes
    d.line("case1", a, d1["u"], d1["y"], color="k", label="Case 1 (F = 0)")
    d.line("case2", a, d2["u"], d2["y"], color="C1", label="Case 2 (with load)")
    a.set_xlabel("u [V]")
    a.set_ylabel("y [paper_um] (paper: z)")
    panel(a, "a", "measured")
    legend_above(a)
    from hystctl.models import CRPIModel

    t1 = d1["t"].to_numpy()[1:]
    zh = m["rdpi"].predict(d1["u"].to_numpy(), dt=1e-4)[0][:-1]
    d.line("rdpi", b, t1, d1["y"].to_numpy()[1:], color="k", label="twin")
    d.line("rdpi_model", b, t1, zh, color="C3", ls="--", label="RDPI")
    d.line("rdpi_err", b, t1, np.abs(d1["y"].to_numpy()[1:] - zh), color="C2", label="|error|")
    panel(b, "b", "Case 1, RDPI")
    legend_above(b)
    x = d2[["u", "F"]].to_numpy()
    t2 = d2["t"].to_numpy()[1:]
    z2 = d2["y"].to_numpy()[1:]
    zc = m["crpi"].predict(x, dt=1e-4)[0][:-1]
    zr = CRPIModel(h1=m["rdpi"], h2=m["h2"]).predict(x, dt=1e-4)[0][:-1]
    d.line("crpi", c, t2, z2, color="k", label="twin")
    d.line("crpi_model", c, t2, zc, color="C3", ls="--", label="CRPI")
    d.line("crpi_err", c, t2, np.abs(z2 - zc), color="C2", label="|error| CRPI")
    d.line("rdpi_h2_err", c, t2, np.abs(z2 - zr), color="C0", lw=0.8, label="|error| RDPI+H2")
    panel(c, "c", "Case 2, CRPI")
    legend_above(c)
    for ax in (b, c):
        ax.set_xlabel("t [s]")
    d.info = {"mean_crpi": float(np.mean(np.abs(z2 - zc))),
              "mean_rdpi_h2": float(np.mean(np.abs(z2 - zr)))}
    return d


def _tracking(runs: RunSet, name: str, controllers: tuple[str, ...]):
    e = runs.experiment(name)
    if e is None:
        return None
    fig, axes = new_axes(None, 3, layout=[["A", "B", "C"]], figsize=(13, 4.2))
    d = Drawn(fig, axes)
    a, b, c = axes
    info = {}
    first = True
    for ctrl in controllers:
        run = e.first_run(ctrl)
        if run is None:
            continue
        data: pd.DataFrame = e.data(run)
        t = data["t"].to_numpy()
        d.line(f"u_{ctrl}", a, t, data["u"], label=ctrl)
        d.line(f"F_{ctrl}", b, t, data["F"], label=ctrl)
        if first:
            d.line("r", c, t, data["r"], color="k", lw=2, label="desired")
            first = False
        d.line(f"z_{ctrl}", c, t, data["y"], lw=1, label=ctrl)
        row = e.select(ctrl).iloc[0]
        info[f"max_{ctrl}"], info[f"mean_{ctrl}"] = float(row["max_abs"]), float(row["mean_abs"])
    a.set_ylabel("u [V]")
    b.set_ylabel("F [N]")
    c.set_ylabel("y [paper_um] (paper: z)")
    for ax, letter, text in ((a, "a", "voltage"), (b, "b", "load"), (c, "c", "displacement")):
        ax.set_xlabel("t [s]")
        panel(ax, letter, text)
        legend_above(ax)
    d.info = info
    return d


def fig7(runs: RunSet):
    return _tracking(runs, "fig7", ("crpi_ff",))


def fig8(runs: RunSet):
    return _tracking(runs, "fig8", ("none", "analytic", "exact", "split"))


def _caption8(info):
    return ("The triangle 10 -> 46 -> 10 (after one period held at 10); max / mean |z_d - z|: "
            + "; ".join(f"{k} {info['max_' + k]:.3f} / {info['mean_' + k]:.3f}"
                        for k in ("none", "analytic", "exact", "split") if "max_" + k in info)
            + " paper_um (paper: 3.4861 / 1.7485 without, 0.5284 / 0.1527 with).")


FIGURES: tuple[FigureDef, ...] = (
    FigureDef("fig4_loops", "Fig. 4", _caption4, fig4),
    FigureDef("fig5_identification", "Fig. 5",
              "Identification: mean |error| classical PI {mean_pi:.3f}, rate-dependent PI "
              "{mean_rdpi:.3f} paper_um (paper: 0.8173, 0.3128).", fig5),
    FigureDef("fig6_cases", "Fig. 6",
              "Held-out Case 1 and Case 2 (50 V, 60 N, 2.5 Hz): mean |error| of the CRPI "
              "{mean_crpi:.3f}, of RDPI + H2 without coupling {mean_rdpi_h2:.3f} paper_um.", fig6),
    FigureDef("fig7_case1_compensation", "Fig. 7",
              "Compensation of Case 1 (eq. 14): max / mean error {max_crpi_ff:.3f} / "
              "{mean_crpi_ff:.3f} paper_um (paper: mean 0.3575).", fig7),
    FigureDef("fig8_triangle", "Fig. 8", _caption8, fig8),
)
