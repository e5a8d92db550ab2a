"""Figure of a learning run: e_rms per iteration against the noise floor, and the table.

:func:`learning_figure` draws from a run folder's ``learning.csv`` / ``ilc_table.csv``
(:mod:`hystctl.engine.learn`) or from a :class:`hystctl.learning.LearningResult`: panel A the
e_rms of each iteration (DEA eq. 6, % of the reference range, the last period of the
iteration) on a log axis, with the sensor-noise floor, panel B the learned table [kV] over one
period. It returns a :class:`~hystctl.report.figure.Drawn`; nothing is saved.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.report.figure import Drawn, new_axes

__all__ = ["learning_figure", "read_learning"]


def read_learning(folder: str | Path) -> dict:
    """``{"iteration", "e_rms_pct", "t", "u_ilc", "noise_floor_pct"}`` of a run folder."""
    import json

    import pandas as pd

    folder = Path(folder)
    it = pd.read_csv(folder / "learning.csv")
    tab = pd.read_csv(folder / "ilc_table.csv")
    meta = json.loads((folder / "meta.json").read_text())
    return {"iteration": it["iteration"].to_numpy(), "e_rms_pct": it["e_rms_pct"].to_numpy(),
            "t": tab["t"].to_numpy(), "u_ilc": tab["u_ilc"].to_numpy(),
            "noise_floor_pct": (meta.get("learning") or {}).get("noise_floor_pct")}


def learning_figure(source, *, dt: float | None = None, axes=None, label: str = "") -> Drawn:
    """e_rms per iteration (A) and the learned table (B).

    Parameters
    ----------
    source : LearningResult, dict or path
        A result of :func:`hystctl.learning.learn` (with ``dt``), the dict of
        :func:`read_learning`, or a run folder.
    dt : float, optional
        Sample time in s (with a LearningResult).
    axes : two Axes, optional
    label : str
        Legend label of the e_rms line.

    Returns
    -------
    Drawn
        ``data["e_rms"]`` (iteration, %), ``data["floor"]``, ``data["table"]`` (t [s], kV).
    """
    if isinstance(source, str | Path):
        source = read_learning(source)
    if not isinstance(source, dict):
        res = source
        step = 1e-3 if dt is None else float(dt)
        source = {"iteration": np.arange(res.e_rms_pct.size), "e_rms_pct": res.e_rms_pct,
                  "t": np.arange(res.table.size) * step, "u_ilc": res.table,
                  "noise_floor_pct": res.noise_floor_pct}
    fig, (ax_e, ax_u) = new_axes(axes, 2, layout=[["A", "B"]], figsize=(9.0, 3.6))
    d = Drawn(fig, [ax_e, ax_u])
    it = np.asarray(source["iteration"], dtype=float)
    d.line("e_rms", ax_e, it, source["e_rms_pct"], marker="o", label=label or "e_rms")
    floor = source.get("noise_floor_pct")
    if floor:
        d.line("floor", ax_e, it, np.full(it.size, float(floor)), ls="--", color="0.4",
               label=f"sensor-noise floor {float(floor):.3g} %")
    ax_e.set_yscale("log")
    from matplotlib.ticker import FixedLocator, NullFormatter, StrMethodFormatter

    ax_e.yaxis.set_major_locator(FixedLocator([0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20]))
    ax_e.yaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
    ax_e.yaxis.set_minor_formatter(NullFormatter())
    ax_e.set_xlabel("iteration")
    ax_e.set_ylabel("e_rms [% of range]")
    ax_e.set_title("A  tracking error per iteration", loc="left")
    ax_e.legend(fontsize=8)
    d.line("table", ax_u, source["t"], source["u_ilc"], color="C1")
    ax_u.set_xlabel("t in the period [s]")
    ax_u.set_ylabel("learned u_ilc [kV]")
    ax_u.set_title("B  learned table", loc="left")
    d.info["final_e_rms_pct"] = float(np.asarray(source["e_rms_pct"])[-1])
    return d
