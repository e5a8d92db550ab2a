"""The DEA paper's report: run its experiments on the twin, write its tables and figures.

``build_report("reports")`` does, in order:

1. validate every spec of ``experiments/dea/`` (nothing runs if one is invalid);
2. run them through :func:`hystctl.runner.run_spec` (tracking experiments) and
   :func:`hystctl.runner.identify_spec` (Table I) into ``<staging>/runs/<experiment>/``;
3. :func:`render` the tables (CSV + Markdown + LaTeX) and figures (PNG + PDF) from those run
   folders alone;
4. move the staging folder into place as ``<out>/dea/`` and write ``<out>/README.md``.

Everything is built in a hidden staging folder next to the destination. On any failure the
previous ``<out>/dea/`` is left untouched, the partial build is moved to ``<out>/dea.incomplete/``
with an ``INCOMPLETE.md`` saying which experiment failed and why, and the error propagates
(the CLI prints it and exits non-zero). So nothing half-built ever looks complete.

Run-folder layout consumed by :func:`render` (the D2 contract)::

    runs/<experiment>/summary.csv     experiment, run, plant, controller, frequency_hz,
                                      e_rms_pct, e_m_pct, status
    runs/<experiment>/<run>/data.csv  t [s], r [mm], u [kV], y [mm] (+ normalized columns)
    runs/identify/model.yaml          identified MPIM (model file)
    runs/identify/fit.json            FitResult.to_dict() (rms_pct, max_pct, ...)
    runs/identify/data.csv            identification data: t [s], y, V (normalized)
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.errors import DataError, HystctlError, InputError, RunError
from hystctl.report import paper

__all__ = [
    "EXPERIMENTS",
    "TABLE_EXPERIMENTS",
    "FIGURES",
    "GOLDEN",
    "DeaReport",
    "default_experiments_dir",
    "build_report",
    "run_experiments",
    "render",
    "table_i",
    "table_ii",
    "read_experiment",
]

#: experiments of the DEA report: name -> (spec file, how it is run)
EXPERIMENTS: dict[str, tuple[str, str]] = {
    "identify": ("identify.yaml", "identify"),
    "sweep": ("sweep.yaml", "track"),
    "staircase": ("staircase.yaml", "track"),
    "tracking": ("tracking.yaml", "track"),
    "pi_only": ("pi_only.yaml", "track"),
    "creep": ("creep.yaml", "track"),
}

#: figure file stem -> (paper figure, caption)
FIGURES: dict[str, tuple[str, str]] = {
    "fig04_sweep": ("Fig. 4", "Sweep-frequency test (open loop): input voltage and output "
                    "displacement of the twin."),
    "fig05_staircase": ("Fig. 5", "Staircase input (eq. 1): (A) voltage and (B) displacement "
                        "at 0.1 Hz, (C) hysteresis loop of the stable (last) staircase at "
                        "0.1 Hz, (D) loops at several frequencies."),
    "fig08_identification": ("Fig. 8", "Identification: (A) identified MPIM against the twin's "
                             "data (inverse direction, normalized), (B) model error."),
    "fig10_feedforward": ("Fig. 10", "Feedforward (DIHC) at 0.1 Hz: (A) tracking; (B) the three "
                          "relations y_d-u (inverse model), u-y (actuator), y_d-y (result)."),
    "fig12_combined": ("Fig. 12", "Combined DIHC + PI at 0.1 Hz (A-C) and 1 Hz (D-F): time "
                       "response, y against y_d in the last cycle, tracking errors (DIHC "
                       "alone for comparison)."),
    "fig13_creep": ("Fig. 13", "Creep at 1 Hz from rest: (A) DIHC alone, (B) DIHC + PI "
                    "(response thin, per-cycle peak and trough thick), (C) the drift: each "
                    "cycle's mean of y - y_d; DIHC alone keeps it, the PI feedback removes it."),
    "fig14_controllers": ("Fig. 14", "Controllers compared: (A) y against y_d, (B) tracking "
                          "errors; PI feedback alone leaves the hysteresis."),
}

#: the experiments the two tables need (the golden check runs only these)
TABLE_EXPERIMENTS = ("identify", "tracking", "pi_only")

#: role of each Table II column in our reproduction (see the index document)
ROLES: dict[str, str] = {
    "none": "baseline",
    "feedforward": "calibration target",
    "combined": "prediction",
    "pi": "prediction",
}

#: the only status of a finished run (hystctl.runs: RUNNING -> COMPLETED | FAILED | INTERRUPTED)
_DONE_STATUS = "COMPLETED"

#: golden-table checks: table -> (row key columns, per-column tolerances as (atol, rtol)).
#: Metrics are in % of the reference range; 0.005 pp is below the tables' 2 printed decimals
#: yet far above rounding noise between machines (the runs are seeded and deterministic).
GOLDEN: dict[str, tuple[tuple[str, ...], dict[str, tuple[float, float]]]] = {
    "table2": (
        ("controller", "frequency_hz"),
        {c: (0.005, 0.0) for c in ("e_rms_pct", "e_m_pct", "paper_e_rms_pct", "paper_e_m_pct",
                                   "diff_e_rms_pct", "diff_e_m_pct")},
    ),
    "table1": (("parameter",), {"paper": (0.0, 0.0), "ours": (5e-4, 0.0), "diff": (5e-4, 0.0)}),
}


def default_experiments_dir() -> Path:
    """``experiments/dea/`` of the checkout (the package's parent folder)."""
    return Path(__file__).resolve().parents[2] / "experiments" / "dea"


# -- reading run folders -------------------------------------------------------------------
@dataclass
class Experiment:
    """One experiment's run folder: its ``summary.csv`` and lazy access to run data."""

    name: str
    folder: Path
    summary: pd.DataFrame
    _cache: dict = field(default_factory=dict, repr=False)

    def data(self, run: str) -> pd.DataFrame:
        """``<run>/data.csv`` of one run (t [s], r [mm], u [kV], y [mm], ...)."""
        if run not in self._cache:
            path = self.folder / str(run) / "data.csv"
            if not path.is_file():
                raise DataError(f"{path}: run data missing (experiment {self.name!r})")
            self._cache[run] = pd.read_csv(path)
        return self._cache[run]

    def select(self, controller: str | None = None, frequency: float | None = None) -> pd.DataFrame:
        """Summary rows of one controller kind and/or frequency [Hz]."""
        s = self.summary
        mask = np.ones(len(s), dtype=bool)
        if controller is not None:
            mask &= (s["controller"].astype(str) == controller).to_numpy()
        if frequency is not None:
            mask &= np.isclose(s["frequency_hz"].to_numpy(dtype=float), frequency, atol=1e-9)
        return s[mask]

    def run_data(self, controller: str | None = None, frequency: float | None = None):
        """Data of the first run matching ``controller``/``frequency`` (``None`` if none)."""
        rows = self.select(controller, frequency)
        if rows.empty:
            return None
        return self.data(str(rows.iloc[0]["run"]))

    def by_frequency(self, controller: str | None = None) -> dict[float, pd.DataFrame]:
        """``{frequency_hz: data}`` of the runs of one controller kind."""
        rows = self.select(controller)
        out = {}
        for _, row in rows.iterrows():
            f = float(row["frequency_hz"])
            if np.isfinite(f) and f not in out:
                out[f] = self.data(str(row["run"]))
        return out


def read_experiment(folder: str | Path, name: str | None = None) -> Experiment:
    """Read ``folder/summary.csv`` (the run-folder contract) into an :class:`Experiment`."""
    folder = Path(folder)
    path = folder / "summary.csv"
    if not path.is_file():
        raise DataError(f"{path}: summary missing (was the experiment run?)")
    # run ids such as "000" must stay text
    summary = pd.read_csv(path, dtype={"run": str, "controller": str})
    need = {"run", "controller", "frequency_hz", "e_rms_pct", "e_m_pct"}
    missing = need - set(summary.columns)
    if missing:
        raise DataError(f"{path}: columns missing: {', '.join(sorted(missing))}")
    return Experiment(name or folder.name, folder, summary)


# -- tables ----------------------------------------------------------------------------------
def _controller_kind(label: str) -> str:
    """Controller kind from a summary label (``combined``, or a named ``combined-...``)."""
    for kind in ("combined", "feedforward", "none", "pi"):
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
        paper_e_m_pct, diff_e_rms_pct, diff_e_m_pct, role`` (diff = ours - paper, in
        percentage points); ordered none, feedforward, combined, pi, then by frequency.
        Duplicate (controller, frequency) runs are averaged.
    """
    frames = [tracking.assign(controller=tracking["controller"].astype(str).map(_controller_kind))]
    if pi_only is not None and not pi_only.empty:
        labels = pi_only["controller"].astype(str).map(_controller_kind)
        frames.append(pi_only[labels == "pi"].assign(controller="pi"))
    runs = pd.concat(frames, ignore_index=True)
    runs["frequency_hz"] = runs["frequency_hz"].astype(float).round(9)
    ours = (
        runs.groupby(["controller", "frequency_hz"], sort=False)[["e_rms_pct", "e_m_pct"]]
        .mean()
        .reset_index()
    )
    pub = paper.table_ii().rename(
        columns={"e_rms_pct": "paper_e_rms_pct", "e_m_pct": "paper_e_m_pct"}
    )
    out = ours.merge(pub, on=["controller", "frequency_hz"], how="left")
    out["diff_e_rms_pct"] = out["e_rms_pct"] - out["paper_e_rms_pct"]
    out["diff_e_m_pct"] = out["e_m_pct"] - out["paper_e_m_pct"]
    out["role"] = out["controller"].map(ROLES).fillna("other")
    order = {k: i for i, k in enumerate(("none", "feedforward", "combined", "pi"))}
    out["_o"] = out["controller"].map(order).fillna(len(order))
    out = out.sort_values(["_o", "frequency_hz"], kind="stable").drop(columns="_o")
    return out.reset_index(drop=True)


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
        Columns ``parameter, paper, ours, diff, note``.
    """
    r_p, a_p, g_p = (np.asarray(paper.TABLE_I[k], dtype=float) for k in ("r", "a", "g"))
    r_o = np.asarray(model.thresholds, dtype=float)
    a_o = np.asarray(model.weights, dtype=float)
    g_o = np.asarray(model.poly, dtype=float)
    zero = r_o.size > 0 and r_o[0] == 0.0
    rows: list[tuple[str, float, float, str]] = []
    n = max(r_p.size, r_o.size)

    def get(x, i):
        return float(x[i]) if i < x.size else float("nan")

    for i in range(n):
        rows.append((f"r{i + 1}", get(r_p, i), get(r_o, i), "threshold"))
    for i in range(n):
        if i == 0 and zero:
            rows.append(("a1", get(a_p, 0), float("nan"), "r1 = 0: only g2 + a1 is identifiable"))
        else:
            rows.append((f"a{i + 1}", get(a_p, i), get(a_o, i), "weight"))
    rows.append(("g1", g_p[0], g_o[0], "cubic"))
    if zero:
        rows.append(("g2", g_p[1], float("nan"), "only g2 + a1 is identifiable"))
        rows.append(("g2 + a1", g_p[1] + a_p[0], g_o[1] + a_o[0], "identifiable linear term"))
    else:
        rows.append(("g2", g_p[1], g_o[1], "linear"))
        rows.append(("g2 + a1", g_p[1] + a_p[0], g_o[1] + get(a_o, 0), "linear term"))
    rows.append(("g3", g_p[2], g_o[2], "constant"))
    fit = fit or {}
    fit_rows = (("rms_pct", "fit e_rms [% of V range]"), ("max_pct", "fit e_max [% of V range]"))
    for key, label in fit_rows:
        if key in fit:
            rows.append((label, float("nan"), float(fit[key]), "not published"))
    df = pd.DataFrame(rows, columns=["parameter", "paper", "ours", "note"])
    df.insert(3, "diff", df["ours"] - df["paper"])
    return df


def _table_ii_display(t2: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Wide display of one metric: per controller ours | paper | diff, one row per frequency."""
    cols: dict[tuple[str, str], list] = {("", "f [Hz]"): []}
    freqs = sorted(t2.loc[t2["controller"] != "pi", "frequency_hz"].unique())
    kinds = [k for k in ("none", "feedforward", "combined") if k in set(t2["controller"])]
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
                v = float("nan") if row is None else float(row[src])
                cols[(paper.CONTROLLER_LABELS[k], c)].append(
                    "–" if not np.isfinite(v) else (f"{v:+.2f}" if c == "diff" else f"{v:.2f}")
                )
    df = pd.DataFrame(cols)
    df.columns = pd.MultiIndex.from_tuples(list(cols))
    return df


def _pi_display(t2: pd.DataFrame) -> pd.DataFrame:
    pi = t2[t2["controller"] == "pi"]
    return pd.DataFrame(
        {
            "f [Hz]": [f"{f:.1f}" for f in pi["frequency_hz"]],
            "e_rms ours [%]": [f"{v:.2f}" for v in pi["e_rms_pct"]],
            "e_rms paper [%]": ["–"] * len(pi),
            "e_m ours [%]": [f"{v:.2f}" for v in pi["e_m_pct"]],
            "e_m paper [%]": ["> 12 (text)"] * len(pi),
        }
    )


def _table_i_display(t1: pd.DataFrame) -> pd.DataFrame:
    def f(v, signed=False):
        if not np.isfinite(v):
            return "–"
        return f"{v:+.4f}" if signed else f"{v:.4f}"

    return pd.DataFrame(
        {
            "parameter": t1["parameter"],
            "paper": [f(v) for v in t1["paper"]],
            "ours": [f(v) for v in t1["ours"]],
            "ours - paper": [f(v, True) for v in t1["diff"]],
            "note": t1["note"],
        }
    )


# -- rendering -----------------------------------------------------------------------------
@dataclass
class DeaReport:
    """What :func:`render` wrote: tables (frames), file paths, the identified model."""

    folder: Path
    tables: dict[str, pd.DataFrame]
    files: dict[str, list[Path]]
    figures: dict[str, Path]
    fit: dict
    model: object
    twin: dict
    seconds: dict[str, float] = field(default_factory=dict)
    baseline: str = ""


def _write_markdown_tables(path: Path, blocks: list[tuple[str, pd.DataFrame]]) -> None:
    from hystctl.report.tables import to_markdown

    text = "\n".join(f"**{title}**\n\n{to_markdown(df)}" for title, df in blocks)
    path.write_text(text, encoding="utf-8")


def _write_latex_tables(path: Path, blocks: list[tuple[str, str, pd.DataFrame]]) -> None:
    from hystctl.report.tables import to_latex

    text = "\n".join(to_latex(df, caption=cap, label=lab) for cap, lab, df in blocks)
    path.write_text(text, encoding="utf-8")


def _write_tables(dest: Path, t1: pd.DataFrame, t2: pd.DataFrame) -> dict[str, list[Path]]:
    from hystctl.report.tables import CSV_FLOAT_FORMAT

    files: dict[str, list[Path]] = {}
    p = dest / "table1"
    t1.to_csv(p.with_suffix(".csv"), index=False, float_format=CSV_FLOAT_FORMAT,
              lineterminator="\n")
    d1 = _table_i_display(t1)
    _write_markdown_tables(p.with_suffix(".md"), [("Table I: identified MPIM (normalized)", d1)])
    _write_latex_tables(p.with_suffix(".tex"),
                        [("Identified MPIM beside the paper's Table I", "tab:table1", d1)])
    files["table1"] = [p.with_suffix(s) for s in (".csv", ".md", ".tex")]

    p = dest / "table2"
    t2.to_csv(p.with_suffix(".csv"), index=False, float_format=CSV_FLOAT_FORMAT,
              lineterminator="\n")
    md_blocks = [
        ("Table II (a): e_rms [%]", _table_ii_display(t2, "e_rms_pct")),
        ("Table II (b): e_m [%]", _table_ii_display(t2, "e_m_pct")),
    ]
    tex_blocks = [
        ("Tracking errors e_rms [%] beside the paper's Table II", "tab:table2-erms",
         md_blocks[0][1]),
        ("Tracking errors e_m [%] beside the paper's Table II", "tab:table2-em", md_blocks[1][1]),
    ]
    if (t2["controller"] == "pi").any():
        md_blocks.append(("PI feedback only (Fig. 14)", _pi_display(t2)))
        tex_blocks.append(("PI feedback only (Fig. 14)", "tab:table2-pi", _pi_display(t2)))
    _write_markdown_tables(p.with_suffix(".md"), md_blocks)
    _write_latex_tables(p.with_suffix(".tex"), tex_blocks)
    files["table2"] = [p.with_suffix(s) for s in (".csv", ".md", ".tex")]
    return files


def _save(drawn, dest: Path, stem: str) -> Path:
    import matplotlib.pyplot as plt

    fig = drawn.figure
    png = dest / f"{stem}.png"
    fig.savefig(png, dpi=110, metadata={"Software": None})
    # the layout is solved once (for the PNG); re-solving it for the PDF doubles the cost
    fig.set_layout_engine("none")
    # no creation date: the same data give the same bytes
    fig.savefig(dest / f"{stem}.pdf", metadata={"CreationDate": None, "Producer": None})
    plt.close(fig)
    return png


def _draw(stem: str, exps: dict[str, Experiment], ident: dict):
    """Draw one figure of :data:`FIGURES` from the run folders (``None``: no runs for it)."""
    from hystctl.report import figures as F

    tr = exps.get("tracking")
    if stem == "fig04_sweep":
        e = exps.get("sweep")
        if e is None or e.summary.empty:
            return None
        run = str(e.summary.iloc[0]["run"])
        return F.fig4_sweep(e.data(run), sweep=_sweep_params(e.folder / run / "meta.json"))
    if stem == "fig05_staircase":
        runs = exps["staircase"].by_frequency() if "staircase" in exps else {}
        return F.fig5_staircase(runs) if runs else None
    if stem == "fig08_identification":
        d = ident.get("data")
        if d is None:
            return None
        v_model = ident["model"].predict(d["y"].to_numpy())[0]
        return F.fig8_identification(d["y"].to_numpy(), d["V"].to_numpy(), v_model,
                                     t=d["t"].to_numpy() if "t" in d else None)
    if stem == "fig10_feedforward":
        ff = tr.run_data("feedforward", 0.1) if tr is not None else None
        return F.fig10_feedforward(ff, frequency=0.1) if ff is not None else None
    if stem == "fig12_combined":
        if tr is None:
            return None
        comb = {f: d for f in (0.1, 1.0) if (d := tr.run_data("combined", f)) is not None}
        ffs = {f: d for f in (0.1, 1.0) if (d := tr.run_data("feedforward", f)) is not None}
        return F.fig12_combined(comb, ffs) if comb else None
    if stem == "fig13_creep":
        e = exps.get("creep")
        if e is None or e.summary.empty:
            return None
        runs = {k: d for k in ("feedforward", "combined") if (d := e.run_data(k)) is not None}
        f = float(e.summary["frequency_hz"].iloc[0])
        return F.fig13_creep(runs, frequency=f) if runs else None
    if stem == "fig14_controllers":
        pio = exps.get("pi_only")
        if pio is None or pio.select("pi").empty:
            return None
        f = float(pio.select("pi").iloc[0]["frequency_hz"])
        runs = {}
        for k in ("pi", "feedforward", "combined"):
            # the experiment's own comparison runs, else the tracking run at that frequency
            d = pio.run_data(k, f)
            if d is None and tr is not None:
                d = tr.run_data(k, f)
            if d is not None:
                runs[k] = d
        return F.fig14_controllers(runs, frequency=f)
    raise ValueError(f"unknown figure {stem!r}")


def _sweep_params(meta: Path) -> tuple[float, float, float] | None:
    """``(f0, f1, duration)`` of a sweep run's drive, from its meta.json (``None`` if absent)."""
    try:
        spec = json.loads(meta.read_text(encoding="utf-8")).get("spec") or {}
        drive = spec.get("drive") or {}
        if drive.get("kind") != "sweep":
            return None
        return float(drive["f0"]), float(drive["f1"]), float(spec["duration"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _read_all(runs_dir: Path) -> dict[str, Experiment]:
    return {
        name: read_experiment(runs_dir / name, name)
        for name, (_, how) in EXPERIMENTS.items()
        if how == "track" and (runs_dir / name / "summary.csv").is_file()
    }


def _draw_and_save(stems: list[str], runs_dir: Path, dest: Path) -> dict[str, Path]:
    """Draw and save some figures (also the body of a worker process: reads its own data)."""
    exps = _read_all(runs_dir)
    ident = _read_identification(runs_dir / "identify")
    out = {}
    for stem in stems:
        drawn = _draw(stem, exps, ident)
        if drawn is not None:
            out[stem] = _save(drawn, dest, stem)
    return out


def _figures(runs_dir: Path, dest: Path, *, jobs: int | None = None) -> dict[str, Path]:
    """All figures; with ``jobs`` > 1 split over worker processes (figures are independent)."""
    stems = list(FIGURES)
    n = min(len(stems), jobs if jobs is not None else (os.cpu_count() or 1))
    if n <= 1:
        return _draw_and_save(stems, runs_dir, dest)
    from joblib import Parallel, delayed

    # the costliest figures first, dealt round-robin so the workers finish together
    cost = ["fig12_combined", "fig14_controllers", "fig10_feedforward", "fig05_staircase",
            "fig13_creep", "fig04_sweep", "fig08_identification"]
    ordered = [s for s in cost if s in stems] + [s for s in stems if s not in cost]
    parts = [ordered[k::n] for k in range(n)]
    results = Parallel(n_jobs=n, backend="loky")(
        delayed(_draw_and_save)(p, runs_dir, dest) for p in parts
    )
    merged = {k: v for r in results for k, v in r.items()}
    return {s: merged[s] for s in stems if s in merged}


def _read_identification(folder: Path) -> dict:
    from hystctl.modelfile import load_model

    out: dict = {"model": None, "fit": {}, "data": None}
    if not folder.is_dir():
        return out
    model_file = folder / "model.yaml"
    if model_file.is_file():
        out["model"] = load_model(model_file)
    fit_file = folder / "fit.json"
    if fit_file.is_file():
        out["fit"] = json.loads(fit_file.read_text(encoding="utf-8"))
    elif model_file.is_file():
        import yaml

        out["fit"] = (yaml.safe_load(model_file.read_text(encoding="utf-8")) or {}).get("fit") or {}
    data_file = folder / "data.csv"
    if data_file.is_file() and out["model"] is not None:
        d = pd.read_csv(data_file)
        if "used" in d:
            d = d[d["used"].astype(bool)]
        # the inverse MPIM maps normalized displacement y_n to normalized voltage u_n (= V)
        if {"y_n", "u_n"} <= set(d.columns):
            d = pd.DataFrame({"t": d["t"], "y": d["y_n"], "V": d["u_n"]})
        out["data"] = d.reset_index(drop=True)
    return out


def _read_twin(exps: dict[str, Experiment]) -> dict:
    """The plant section of the first run's meta.json (the twin's resolved parameters)."""
    for e in exps.values():
        if e.summary.empty:
            continue
        meta = e.folder / str(e.summary.iloc[0]["run"]) / "meta.json"
        if meta.is_file():
            try:
                m = json.loads(meta.read_text(encoding="utf-8"))
            except ValueError:
                continue
            plant = m.get("plant") or (m.get("spec") or {}).get("plant")
            if isinstance(plant, dict):
                return plant
    return {}


def _read_baseline(exp: Experiment) -> str:
    """How the tracking experiment's ``none`` controller maps the reference to voltage."""
    rows = exp.select("none")
    if rows.empty:
        return ""
    meta = exp.folder / str(rows.iloc[0]["run"]) / "meta.json"
    try:
        ctrl = (json.loads(meta.read_text(encoding="utf-8")).get("spec") or {}).get("controller")
    except (OSError, ValueError):
        return ""
    if not isinstance(ctrl, dict):
        return ""
    name = str(ctrl.get("map", "normalized"))
    try:
        from hystctl.controllers import OPEN_LOOP_MAPS

        return f"map `{name}`: {OPEN_LOOP_MAPS[name]}"
    except (ImportError, KeyError):
        return f"map `{name}`"


def render(
    runs_dir: str | Path, dest: str | Path, *, figures: bool = True, jobs: int | None = 1
) -> DeaReport:
    """Write Table I, Table II and the figures from finished run folders.

    Parameters
    ----------
    runs_dir : path
        Folder with one sub-folder per experiment (see the module docstring).
    dest : path
        Existing folder for ``table1.*``, ``table2.*`` and ``fig*.png/pdf``.
    figures : bool
        Draw the figures (tables only when false; used by the golden test).
    jobs : int or None
        Worker processes for the figures (default 1: in this process; ``None``: all cores).

    Returns
    -------
    DeaReport
    """
    runs_dir, dest = Path(runs_dir), Path(dest)
    t0 = time.perf_counter()
    exps = _read_all(runs_dir)
    if "tracking" not in exps:
        raise DataError(f"{runs_dir / 'tracking'}: the tracking experiment (Table II) is missing")
    ident = _read_identification(runs_dir / "identify")
    tables: dict[str, pd.DataFrame] = {}
    tables["table2"] = table_ii(
        exps["tracking"].summary, exps["pi_only"].summary if "pi_only" in exps else None
    )
    if ident["model"] is not None:
        tables["table1"] = table_i(ident["model"], ident["fit"])
    else:
        raise DataError(f"{runs_dir / 'identify' / 'model.yaml'}: the identified model is missing")
    files = _write_tables(dest, tables["table1"], tables["table2"])
    seconds = {"tables": time.perf_counter() - t0}
    figs: dict[str, Path] = {}
    if figures:
        t0 = time.perf_counter()
        figs = _figures(runs_dir, dest, jobs=jobs)
        seconds["figures"] = time.perf_counter() - t0
    return DeaReport(dest, tables, files, figs, ident["fit"], ident["model"], _read_twin(exps),
                     seconds, _read_baseline(exps["tracking"]))


# -- running -------------------------------------------------------------------------------
def _fail(name: str, spec: Path, exc: BaseException) -> HystctlError:
    """The error of experiment ``name``, naming it and its spec, keeping the exit code."""
    if isinstance(exc, HystctlError):
        cls = type(exc)
        msg = f"report: experiment {name!r} ({spec}) failed: {exc.message}"
        try:
            return cls(msg, exit_code=exc.exit_code)
        except TypeError:  # a subclass with its own signature
            return RunError(msg, exit_code=exc.exit_code)
    return RunError(f"report: experiment {name!r} ({spec}) failed: {type(exc).__name__}: {exc}")


def _failed_runs(summary: pd.DataFrame, folder: Path) -> list[str]:
    if "status" not in summary.columns:
        return []
    bad = summary[summary["status"].astype(str).str.upper() != _DONE_STATUS]
    out = []
    for _, row in bad.iterrows():
        why = ""
        meta = folder / str(row["run"]) / "meta.json"
        if meta.is_file():
            try:
                m = json.loads(meta.read_text(encoding="utf-8"))
                why = str(m.get("error") or "")
            except ValueError:
                pass
        if not why and "error" in row and isinstance(row["error"], str):
            why = row["error"]
        out.append(f"{row['run']} ({row['status']}{': ' + why if why else ''})")
    return out


def run_experiments(
    experiments_dir: str | Path,
    runs_dir: str | Path,
    *,
    jobs: int | None = 1,
    quiet: bool = True,
    progress: Callable[[str], None] | None = None,
    only: tuple[str, ...] | None = None,
) -> dict[str, float]:
    """Validate, then run every experiment of :data:`EXPERIMENTS` into ``runs_dir/<name>/``.

    Parameters
    ----------
    experiments_dir : path
        Folder with the spec files (``experiments/dea/``).
    runs_dir : path
        Where the run folders go.
    jobs : int or None
        Worker processes per experiment (passed to ``run_spec``; default 1, ``None``: all).
    quiet : bool
        Passed to ``run_spec``.
    progress : callable, optional
        Called with a short line per experiment (the CLI prints it).
    only : tuple of str, optional
        Run only these experiments (e.g. the tables' ``("identify", "tracking", "pi_only")``).

    Returns
    -------
    dict
        Seconds per experiment.

    Raises
    ------
    SpecError, RunError, ...
        The first failure, its message naming the experiment and its spec.
    """
    from hystctl.runner import identify_spec, run_spec
    from hystctl.spec import load_spec

    experiments_dir, runs_dir = Path(experiments_dir), Path(runs_dir)
    specs = {}
    for name, (file, how) in EXPERIMENTS.items():
        if only is not None and name not in only:
            continue
        path = experiments_dir / file
        if not path.is_file():
            raise InputError(f"report: experiment {name!r}: spec {path} not found")
        try:
            load_spec(path)  # validate all before running any
        except Exception as exc:  # noqa: BLE001 - reported with the experiment's name
            raise _fail(name, path, exc) from exc
        specs[name] = (path, how)
    seconds = {}
    for name, (path, how) in specs.items():
        t0 = time.perf_counter()
        out = runs_dir / name
        try:
            if how == "identify":
                out.mkdir(parents=True, exist_ok=True)
                result = identify_spec(path, out)
                _store_identification(result, out)
            else:
                summary = run_spec(path, out, jobs=jobs, quiet=quiet, progress=not quiet)
                bad = _failed_runs(summary, out)
                if bad:
                    raise RunError(f"{len(bad)} run(s) failed: " + "; ".join(bad))
        except Exception as exc:  # noqa: BLE001
            raise _fail(name, path, exc) from exc
        seconds[name] = time.perf_counter() - t0
        if progress:
            progress(f"{name}: {seconds[name]:.1f} s")
    return seconds


def _store_identification(result, out: Path) -> None:
    """Model file, fit summary and identification data of ``identify_spec``'s result."""
    from hystctl.modelfile import save_model

    model = result.model_
    if not (out / "model.yaml").is_file():
        save_model(model, out / "model.yaml")
    fit = result.to_dict()
    (out / "fit.json").write_text(json.dumps(fit, indent=2, sort_keys=True), encoding="utf-8")


def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-", delete=True)
        probe.close()
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write there ({exc.strerror or exc})") from exc


def build_report(
    out_dir: str | Path = "reports",
    *,
    quiet: bool = True,
    experiments_dir: str | Path | None = None,
    jobs: int | None = 1,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Run the DEA experiments and write ``out_dir/dea/`` and ``out_dir/README.md``.

    Parameters
    ----------
    out_dir : path
        Report folder (created if needed).
    quiet : bool
        Passed to the runner.
    experiments_dir : path, optional
        Spec folder (default ``experiments/dea/`` of the checkout).
    jobs : int or None
        Worker processes for the runs and the figures. Default 1: all DEA runs together take
        about 2 s of CPU once compiled, less than starting worker processes costs (measured:
        warm 15 s serial against 23-33 s with two workers on a busy 2-core machine); ``None``
        uses every core.
    figures : bool
        Draw the figures.
    progress : callable, optional
        Receives one line per step.

    Returns
    -------
    Path
        The finished ``out_dir/dea`` folder.

    Raises
    ------
    InputError
        ``out_dir`` cannot be written (exit code 2).
    SpecError, RunError, DataError
        An experiment failed; the message names it. ``out_dir/dea`` is left as it was and the
        partial build is in ``out_dir/dea.incomplete/``.
    """
    from hystctl.report.index import write_index

    out = Path(out_dir)
    _writable(out)
    exp_dir = Path(experiments_dir) if experiments_dir is not None else default_experiments_dir()
    staging = Path(tempfile.mkdtemp(prefix=".dea-building-", dir=out))
    t_start = time.perf_counter()
    try:
        seconds = run_experiments(exp_dir, staging / "runs", jobs=jobs, quiet=quiet,
                                  progress=progress)
        rep = render(staging / "runs", staging, figures=figures, jobs=jobs)
        if progress:
            progress(f"tables: {rep.seconds['tables']:.1f} s"
                     + (f", figures: {rep.seconds['figures']:.1f} s" if figures else ""))
        rep.seconds.update({f"run {k}": v for k, v in seconds.items()})
    except BaseException as exc:
        _keep_incomplete(staging, out, exc)
        raise
    final = out / "dea"
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=".dea-old-", dir=out))
        os.replace(final, old / "dea")
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(out / "dea.incomplete", ignore_errors=True)
    rep.folder = final
    rep.seconds["total"] = time.perf_counter() - t_start
    write_index(out, rep, experiments_dir=exp_dir)
    if progress:
        progress(f"report written to {final} ({rep.seconds['total']:.1f} s)")
    return final


def _keep_incomplete(staging: Path, out: Path, exc: BaseException) -> None:
    """Move a failed build to ``out/dea.incomplete`` with a note saying why."""
    target = out / "dea.incomplete"
    try:
        shutil.rmtree(target, ignore_errors=True)
        os.replace(staging, target)
        (target / "INCOMPLETE.md").write_text(
            "# INCOMPLETE: this report build failed\n\n"
            f"{exc}\n\nNothing here is a finished report; the last complete one (if any) is "
            "in `../dea/`.\n",
            encoding="utf-8",
        )
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
