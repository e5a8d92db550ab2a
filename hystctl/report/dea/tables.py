"""The DEA section's tables: Table I (identified MPIM) and Table II (tracking errors).

Each table is built from the run folders as a tidy frame (the CSV, checked against the golden
tables in ``tests/golden/``) and shown as display frames (Markdown, LaTeX). Our numbers sit
beside the paper's (:mod:`hystctl.report.dea.paper`), with the difference ours - paper.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hystctl.report.dea import paper
from hystctl.report.rundata import RunSet
from hystctl.report.section import TableDef
from hystctl.report.tables import Block

__all__ = ["ROLES", "FITTED_CELLS", "KINDS", "role", "table_i", "table_ii", "table_i_from_runs",
           "table_ii_from_runs", "table_i_blocks", "table_ii_blocks", "TABLES"]

#: role of each Table II column's cells in our reproduction (docs/twin.md): the DIHC column
#: is fitted (the twin's creep and mode are calibrated on its e_rms and e_m); "Without" is a
#: reading of an undefined column, chosen among the documented maps because it lands near the
#: paper's; DIHC+PI and PI alone are predicted (nothing was adjusted to them), but for
#: :data:`FITTED_CELLS`
ROLES: dict[str, str] = {
    "none": "chosen reading",
    "feedforward": "fitted (creep, mode)",
    "combined": "predicted",
    "pi": "predicted",
}

#: cells that were fitted although their column is predicted: the twin's sensor noise level
#: was fitted on the 0.1 Hz DIHC+PI cell (docs/twin.md)
FITTED_CELLS: dict[tuple[str, float], str] = {
    ("combined", 0.1): "fitted (sensor noise)",
}


def role(controller: str, frequency_hz: float) -> str:
    """What a Table II cell of ours is: fitted, predicted, or a chosen reading."""
    for (kind, f), text in FITTED_CELLS.items():
        if kind == controller and abs(f - frequency_hz) < 1e-9:
            return text
    return ROLES.get(controller, "other")

#: Table II's controller kinds in display order (the paper's columns, then PI only)
KINDS: tuple[str, ...] = ("none", "feedforward", "combined", "pi")

NA = float("nan")


def _controller_kind(label: str) -> str:
    """Controller kind from a summary label (``combined``, or a named ``combined-...``)."""
    for kind in KINDS:
        if label == kind:
            return kind
    return label


def table_ii(tracking: pd.DataFrame, pi_only: pd.DataFrame | None = None) -> pd.DataFrame:
    """Table II: our e_rms and e_m beside the paper's, one row per (controller, frequency).

    Parameters
    ----------
    tracking : DataFrame
        ``summary.csv`` of the tracking experiment (controllers none/feedforward/combined).
    pi_only : DataFrame, optional
        ``summary.csv`` of the PI-only experiment (Fig. 14); its ``pi`` rows are added (its
        DIHC and DIHC + PI comparison runs repeat the tracking experiment's and are left out).

    Returns
    -------
    DataFrame
        Columns ``controller, frequency_hz, e_rms_pct, e_m_pct, paper_e_rms_pct,
        paper_e_m_pct, diff_e_rms_pct, diff_e_m_pct, role, steady`` (errors in % of the
        reference range, diff = ours - paper in percentage points; ``steady``: every run of
        the cell reached periodic steady state, :func:`hystctl.metrics.tracking.settling`); ordered
        none, feedforward, combined, pi, then by frequency. Duplicate (controller, frequency)
        runs are averaged.
    """
    frames = [tracking.assign(controller=tracking["controller"].astype(str).map(_controller_kind))]
    if pi_only is not None and not pi_only.empty:
        labels = pi_only["controller"].astype(str).map(_controller_kind)
        frames.append(pi_only[labels == "pi"].assign(controller="pi"))
    runs = pd.concat(frames, ignore_index=True)
    runs["frequency_hz"] = runs["frequency_hz"].astype(float).round(9)
    if "steady" not in runs:
        runs["steady"] = np.nan
    runs["steady"] = runs["steady"].map(_truth)
    grouped = runs.groupby(["controller", "frequency_hz"], sort=False)
    ours = grouped[["e_rms_pct", "e_m_pct"]].mean().reset_index()
    ours["steady"] = grouped["steady"].agg(lambda v: bool(np.all(v))).to_numpy()
    pub = paper.table_ii().rename(
        columns={"e_rms_pct": "paper_e_rms_pct", "e_m_pct": "paper_e_m_pct"}
    )
    out = ours.merge(pub, on=["controller", "frequency_hz"], how="left")
    out["diff_e_rms_pct"] = out["e_rms_pct"] - out["paper_e_rms_pct"]
    out["diff_e_m_pct"] = out["e_m_pct"] - out["paper_e_m_pct"]
    out["role"] = [role(c, f) for c, f in zip(out["controller"], out["frequency_hz"],
                                              strict=True)]
    out = out[[c for c in out.columns if c != "steady"] + ["steady"]]
    order = {k: i for i, k in enumerate(KINDS)}
    out["_o"] = out["controller"].map(order).fillna(len(order))
    out = out.sort_values(["_o", "frequency_hz"], kind="stable").drop(columns="_o")
    return out.reset_index(drop=True)


def _truth(v) -> bool:
    """A summary's ``steady`` cell as a bool (True, "True", 1; empty or NaN: False)."""
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1")
    try:
        return bool(v) and not (isinstance(v, float) and np.isnan(v))
    except (TypeError, ValueError):
        return False


def table_i(model, fit: dict | None = None) -> pd.DataFrame:
    """Table I: our identified MPIM beside the paper's.

    ``g2`` and the weight ``a1`` of the zero threshold act only as their sum (the ``r = 0``
    one-sided play equals its input), so the sum is the comparable row; the paper's split is
    shown for reference with our side blank.

    Parameters
    ----------
    model : MPIM
        Identified inverse MPIM (normalized displacement -> normalized voltage).
    fit : dict, optional
        ``FitResult.to_dict()``: ``rms_pct`` and ``max_pct`` become the fit-error rows.

    Returns
    -------
    DataFrame
        Columns ``parameter, paper, ours, diff, note`` (normalized units; fit rows in % of
        the voltage range).
    """
    r_p, a_p, g_p = (np.asarray(paper.TABLE_I[k], dtype=float) for k in ("r", "a", "g"))
    r_o = np.asarray(model.thresholds, dtype=float)
    a_o = np.asarray(model.weights, dtype=float)
    g_o = np.asarray(model.poly, dtype=float)
    zero = r_o.size > 0 and r_o[0] == 0.0
    rows: list[tuple[str, float, float, str]] = []
    n = max(r_p.size, r_o.size)

    def get(x, i):
        return float(x[i]) if i < x.size else NA

    for i in range(n):
        rows.append((f"r{i + 1}", get(r_p, i), get(r_o, i), "threshold"))
    for i in range(n):
        if i == 0 and zero:
            rows.append(("a1", get(a_p, 0), NA, "r1 = 0: only g2 + a1 is identifiable"))
        else:
            rows.append((f"a{i + 1}", get(a_p, i), get(a_o, i), "weight"))
    rows.append(("g1", g_p[0], g_o[0], "cubic"))
    if zero:
        rows.append(("g2", g_p[1], NA, "only g2 + a1 is identifiable"))
        rows.append(("g2 + a1", g_p[1] + a_p[0], g_o[1] + a_o[0], "identifiable linear term"))
    else:
        rows.append(("g2", g_p[1], g_o[1], "linear"))
        rows.append(("g2 + a1", g_p[1] + a_p[0], g_o[1] + get(a_o, 0), "linear term"))
    rows.append(("g3", g_p[2], g_o[2], "constant"))
    fit = fit or {}
    fit_rows = (("rms_pct", "fit e_rms [% of V range]"), ("max_pct", "fit e_max [% of V range]"))
    for key, label in fit_rows:
        if key in fit:
            rows.append((label, NA, float(fit[key]), "not published"))
    df = pd.DataFrame(rows, columns=["parameter", "paper", "ours", "note"])
    df.insert(3, "diff", df["ours"] - df["paper"])
    return df


def table_i_from_runs(runs: RunSet) -> pd.DataFrame:
    """Table I from the ``identify`` run folder."""
    ident = runs.identification("identify")
    if ident is None:
        from hystctl.errors import DataError

        raise DataError(f"{runs.folder / 'identify' / 'model.yaml'}: the identified model is "
                        "missing")
    return table_i(ident.model, ident.fit)


def table_ii_from_runs(runs: RunSet) -> pd.DataFrame:
    """Table II from the ``tracking`` (and, when present, ``pi_only``) run folders."""
    tracking = runs.require("tracking", "Table II")
    pi_only = runs.experiment("pi_only")
    return table_ii(tracking.summary, None if pi_only is None else pi_only.summary)


def _fmt(v: float, fmt: str) -> object:
    """``v`` as text, or NaN (each writer draws its own dash)."""
    return format(v, fmt) if np.isfinite(v) else NA


def _table_ii_display(t2: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Wide display of one metric: per controller ours | paper | diff, one row per frequency."""
    cols: dict[tuple[str, str], list] = {("", "f [Hz]"): []}
    freqs = sorted(t2.loc[t2["controller"] != "pi", "frequency_hz"].unique())
    kinds = [k for k in KINDS[:3] if k in set(t2["controller"])]
    for k in kinds:
        for c in ("ours", "paper", "diff"):
            cols[(paper.CONTROLLER_LABELS[k], c)] = []
    idx = t2.set_index(["controller", "frequency_hz"])
    for f in freqs:
        cols[("", "f [Hz]")].append(f"{f:.1f}")
        for k in kinds:
            row = idx.loc[(k, f)] if (k, f) in idx.index else None
            srcs = (("ours", metric), ("paper", f"paper_{metric}"), ("diff", f"diff_{metric}"))
            for c, src in srcs:
                v = NA if row is None else float(row[src])
                cols[(paper.CONTROLLER_LABELS[k], c)].append(_fmt(v, "+.2f" if c == "diff"
                                                                  else ".2f"))
    df = pd.DataFrame(cols)
    df.columns = pd.MultiIndex.from_tuples(list(cols))
    return df


def _pi_display(t2: pd.DataFrame) -> pd.DataFrame:
    pi = t2[t2["controller"] == "pi"]
    bound = paper.TEXT["fig14_pi_only_e_m_min"]
    return pd.DataFrame(
        {
            "f [Hz]": [f"{f:.1f}" for f in pi["frequency_hz"]],
            "e_rms ours [%]": [f"{v:.2f}" for v in pi["e_rms_pct"]],
            "e_rms paper [%]": [NA] * len(pi),
            "e_m ours [%]": [f"{v:.2f}" for v in pi["e_m_pct"]],
            "e_m paper [%]": [f"> {bound:g} (text)"] * len(pi),
        }
    )


def table_ii_blocks(t2: pd.DataFrame) -> list[Block]:
    """Table II for reading: e_rms and e_m side by side with the paper, and PI only."""
    blocks = [
        Block("Table II (a): e_rms [%]", "tab:table2-erms", _table_ii_display(t2, "e_rms_pct"),
              "Tracking errors e_rms [%] beside the paper's Table II"),
        Block("Table II (b): e_m [%]", "tab:table2-em", _table_ii_display(t2, "e_m_pct"),
              "Tracking errors e_m [%] beside the paper's Table II"),
    ]
    if (t2["controller"] == "pi").any():
        blocks.append(Block("PI feedback only (Fig. 14)", "tab:table2-pi", _pi_display(t2)))
    return blocks


def table_i_blocks(t1: pd.DataFrame) -> list[Block]:
    """Table I for reading: four decimals, the difference signed."""
    return [Block(
        "Table I: identified MPIM (normalized)", "tab:table1",
        pd.DataFrame({
            "parameter": t1["parameter"],
            "paper": [_fmt(v, ".4f") for v in t1["paper"]],
            "ours": [_fmt(v, ".4f") for v in t1["ours"]],
            "ours - paper": [_fmt(v, "+.4f") for v in t1["diff"]],
            "note": t1["note"],
        }),
        "Identified MPIM beside the paper's Table I",
    )]


#: the section's tables. Golden tolerances: metrics are in % of the reference range; 0.005 pp is
#: below the tables' 2 printed decimals yet far above rounding noise between machines (the runs
#: are seeded and deterministic); Table I in normalized units.
TABLES: tuple[TableDef, ...] = (
    TableDef(
        "table1", table_i_from_runs, table_i_blocks, ("parameter",),
        {"paper": (0.0, 0.0), "ours": (5e-4, 0.0), "diff": (5e-4, 0.0)},
    ),
    TableDef(
        "table2", table_ii_from_runs, table_ii_blocks, ("controller", "frequency_hz"),
        {c: (0.005, 0.0) for c in ("e_rms_pct", "e_m_pct", "paper_e_rms_pct", "paper_e_m_pct",
                                   "diff_e_rms_pct", "diff_e_m_pct")},
    ),
)
