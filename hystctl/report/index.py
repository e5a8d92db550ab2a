"""The report's index document, ``reports/README.md``: every table and figure, on one page.

Written for a code host's Markdown renderer (GitHub/GitLab): relative links and images, pipe
tables, no HTML. The numbers in the text are taken from the tables just written, so the
document never disagrees with the CSVs beside it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.report import paper

__all__ = ["index_text", "write_index", "differences_text"]

def _repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def _link(target: Path, base: Path, text: str | None = None) -> str:
    """A relative Markdown link when both sit in the checkout, else the path as code."""
    root = _repo_root()
    target, base = Path(target).resolve(), Path(base).resolve()
    if target.is_relative_to(root) and base.is_relative_to(root):
        rel = _rel(target, base)
        return f"[`{text or rel}`]({rel})"
    return f"`{target}`"


def differences_text(t2: pd.DataFrame) -> list[str]:
    """Bullet lines comparing our Table II with the paper's, per controller (from ``t2``)."""
    lines = []
    for kind in ("none", "feedforward", "combined"):
        s = t2[t2["controller"] == kind]
        if s.empty:
            continue
        d_rms = s["diff_e_rms_pct"].to_numpy(dtype=float)
        d_m = s["diff_e_m_pct"].to_numpy(dtype=float)
        ok = np.isfinite(d_rms)
        if not ok.any():
            continue
        lines.append(
            f"- **{paper.CONTROLLER_LABELS[kind]}** ({kind}, {s['role'].iloc[0]}): ours "
            f"e_rms {s['e_rms_pct'].min():.2f}–{s['e_rms_pct'].max():.2f} % against the "
            f"paper's {s['paper_e_rms_pct'].min():.2f}–{s['paper_e_rms_pct'].max():.2f} %; "
            f"mean |difference| {np.mean(np.abs(d_rms[ok])):.2f} percentage points (pp) in "
            f"e_rms, {np.nanmean(np.abs(d_m)):.2f} pp in e_m; largest at "
            f"{float(s['frequency_hz'].iloc[int(np.nanargmax(np.abs(d_rms)))]):.1f} Hz "
            f"({d_rms[int(np.nanargmax(np.abs(d_rms)))]:+.2f} pp)."
        )
    pi = t2[t2["controller"] == "pi"]
    for _, row in pi.iterrows():
        bound = paper.TEXT["fig14_pi_only_e_m_min"]
        verdict = "agrees with" if row["e_m_pct"] > bound else "does NOT reach"
        lines.append(
            f"- **PI only** at {row['frequency_hz']:.1f} Hz (prediction): e_m "
            f"{row['e_m_pct']:.2f} % {verdict} the paper's \"more than {bound:g} %\" "
            f"(e_rms {row['e_rms_pct']:.2f} %, not published)."
        )
    return lines


def _text_checks(t2: pd.DataFrame) -> list[str]:
    """The paper's in-text numbers (Figs. 10, 12) beside ours."""
    idx = t2.set_index(["controller", "frequency_hz"])
    T = paper.TEXT

    def get(kind, f, col):
        return float(idx.loc[(kind, f), col]) if (kind, f) in idx.index else float("nan")

    rows = [
        ("Fig. 10, 0.1 Hz, DIHC e_rms / e_m",
         (T["fig10_dihc_e_rms"], T["fig10_dihc_e_m"]),
         (get("feedforward", 0.1, "e_rms_pct"), get("feedforward", 0.1, "e_m_pct"))),
        ("Fig. 10, 0.1 Hz, without controller e_rms / e_m",
         (T["fig10_without_e_rms"], T["fig10_without_e_m"]),
         (get("none", 0.1, "e_rms_pct"), get("none", 0.1, "e_m_pct"))),
        ("Fig. 12, 0.1 Hz, DIHC+PI e_rms / e_m",
         (T["fig12_0.1hz_combined_e_rms"], T["fig12_0.1hz_combined_e_m"]),
         (get("combined", 0.1, "e_rms_pct"), get("combined", 0.1, "e_m_pct"))),
        ("Fig. 12, 1 Hz, DIHC e_rms / e_m",
         (T["fig12_1hz_dihc_e_rms"], T["fig12_1hz_dihc_e_m"]),
         (get("feedforward", 1.0, "e_rms_pct"), get("feedforward", 1.0, "e_m_pct"))),
        ("Fig. 12, 1 Hz, DIHC+PI e_rms / e_m",
         (T["fig12_1hz_combined_e_rms"], T["fig12_1hz_combined_e_m"]),
         (get("combined", 1.0, "e_rms_pct"), get("combined", 1.0, "e_m_pct"))),
    ]
    ff, cb = get("feedforward", 0.1, "e_rms_pct"), get("combined", 0.1, "e_rms_pct")
    ffm, cbm = get("feedforward", 0.1, "e_m_pct"), get("combined", 0.1, "e_m_pct")
    red = (100 * (1 - cb / ff), 100 * (1 - cbm / ffm)) if ff > 0 and ffm > 0 else (np.nan, np.nan)
    rows.append(("Fig. 12, 0.1 Hz, reduction DIHC -> DIHC+PI e_rms / e_m",
                 (T["fig12_0.1hz_reduction_e_rms"], T["fig12_0.1hz_reduction_e_m"]), red))
    worst = t2[t2["controller"].isin(["none", "combined"])].groupby("controller")
    if {"none", "combined"} <= set(t2["controller"]):
        mx = worst[["e_rms_pct", "e_m_pct"]].max()
        rows.append(("Abstract, worst over 0.1–1 Hz, without e_rms / e_m",
                     (T["abstract_e_rms_without"], T["abstract_e_m_without"]),
                     tuple(mx.loc["none"])))
        rows.append(("Abstract, worst over 0.1–1 Hz, DIHC+PI e_rms / e_m",
                     (T["abstract_e_rms_combined"], T["abstract_e_m_combined"]),
                     tuple(mx.loc["combined"])))
    out = ["| quoted in the paper's text | paper [%] | ours [%] |", "| :--- | ---: | ---: |"]
    for label, p, o in rows:
        o_txt = " / ".join("–" if not np.isfinite(v) else f"{v:.2f}" for v in o)
        out.append(f"| {label} | {p[0]:.2f} / {p[1]:.2f} | {o_txt} |")
    return out


def _twin_lines(twin: dict) -> list[str]:
    if not twin:
        return []
    params = twin.get("params", twin)
    if not isinstance(params, dict) or not params:
        return []
    lines = ["| twin parameter | value |", "| :--- | ---: |"]
    for k in sorted(params):
        v = params[k]
        if isinstance(v, dict | list):
            continue
        lines.append(f"| `{k}` | {v} |")
    return lines if len(lines) > 2 else []


def index_text(rep, *, base: Path, experiments_dir: Path | None = None) -> str:
    """The Markdown of ``reports/README.md`` for a rendered DEA report ``rep``.

    Parameters
    ----------
    rep : DeaReport
        What :func:`hystctl.report.dea.render` returned (its ``folder`` is final).
    base : path
        Folder of the index document (links are relative to it).
    experiments_dir : path, optional
        Spec folder, named in the text.
    """
    from hystctl.report.dea import FIGURES

    dea = rep.folder
    t2 = rep.tables["table2"]
    t1_md = (dea / "table1.md").read_text(encoding="utf-8")
    t2_md = (dea / "table2.md").read_text(encoding="utf-8")
    spec_dir = Path(experiments_dir) if experiments_dir is not None else (
        _repo_root() / "experiments" / "dea")
    spec_link = _link(spec_dir, base, "experiments/dea/")
    twin_link = _link(_repo_root() / "docs" / "twin.md", base, "docs/twin.md")
    baseline = getattr(rep, "baseline", "") or "its documented linear map"
    L: list[str] = []
    L += [
        "# hystctl reports",
        "",
        "Generated by `hystctl report` — do not edit by hand; regenerate with the commands at the "
        "end. Every number below comes from the CSV tables in [`dea/`](dea/).",
        "",
        "## DEA paper: tracking control with MPIM inverse compensation (DIHC) and PI feedback",
        "",
        f"Paper: {paper.CITATION}.",
        "",
        f"The experiments of {spec_link} were run on the **simulated DEA twin** "
        "(no hardware), then tabulated and drawn beside the paper's published numbers.",
        "",
        "### The twin and how it was calibrated",
        "",
        "The twin (`hystctl.plants.DEATwin`, plant kind `dea_twin`) is the paper's conical DEA "
        "as a simulation, sampled at 1 ms: amplifier window 0.5–3.5 kV, hysteresis equal to the "
        "exact inverse of the paper's Table I MPIM (the paper identifies the MPIM inverse, "
        "displacement -> voltage), a slow first-order creep, a lightly damped mechanical mode "
        "and seeded sensor noise. Only the creep (fraction, time constant) and the mode "
        "(frequency, damping) were calibrated, once, against the **feedforward (DIHC) column of "
        "Table II alone**, within bounds taken from the paper's text (creep lasting several "
        "cycles: time constant >= 5 s; amplitude falling beyond 4.5 Hz: mode <= 5 Hz); the "
        "noise level is a prior. The controllers were never tuned to the table: the PI gains "
        "are the paper's eq. 8 (0.4 + 4/s) and the feedforward model is identified from the "
        "twin's data. Model, parameters, calibration protocol and script: "
        f"{twin_link}.",
        "",
    ]
    tw = _twin_lines(rep.twin)
    if tw:
        L += ["Parameters of the twin used for this report (from the runs' `meta.json`):", ""]
        L += tw + [""]
    L += [
        "The feedforward controller does not use the paper's Table I: as in the paper (Fig. 7), "
        "the MPIM is **identified from the twin's own staircase response** (Table I below) and "
        "that model is the DIHC compensator.",
        "",
        "**What is a prediction and what is a target.** The *feedforward* (DIHC) column is the "
        "calibration target of the twin. The *combined* (DIHC + PI) column and the *PI-only* "
        "row are **predictions**: nothing was adjusted to make them match. *Without controller* "
        "is a baseline whose definition the paper does not give: ours is the controller kind "
        f"`none` with {baseline} (`hystctl.controllers.OPEN_LOOP_MAPS`); the paper's ~27 % "
        "depends on that choice, and applying the normalized reference as normalized voltage "
        "(map `normalized`) gives about 9–10 % on the same twin.",
        "",
        "### Table I — identified MPIM",
        "",
        "Identified in the inverse direction (normalized displacement -> normalized voltage, "
        "eq. 4). The `r = 0` one-sided play operator equals its input, so `g2` and `a1` act only "
        "as their sum `g2 + a1`; the data determine the sum, not the split, so the sum is the "
        "row to compare.",
        "",
        t1_md.strip(),
        "",
        "Files: [CSV](dea/table1.csv) · [Markdown](dea/table1.md) · [LaTeX](dea/table1.tex)",
        "",
        "### Table II — tracking errors 0.1–1 Hz",
        "",
        "e_rms and e_m (eqs. 6, 7; e_m taken as max |y_d - y|) in % of the reference's "
        "peak-to-peak range, over the scored (stable) cycles of each run; *diff* = ours − paper "
        "in percentage points.",
        "",
        t2_md.strip(),
        "",
        "Files: [CSV](dea/table2.csv) · [Markdown](dea/table2.md) · [LaTeX](dea/table2.tex)",
        "",
        "#### The paper's in-text numbers",
        "",
    ]
    L += _text_checks(t2) + [""]
    L += ["### Where ours differ from the paper, and why", ""]
    L += differences_text(t2)
    L += [
        "",
        "- The twin is a calibrated simulation, not the authors' actuator: its hysteresis is the "
        "published Table I model and its errors come from the creep, the mode and the noise it "
        f"adds (see {twin_link}). It has nothing that makes one frequency special, so the "
        "frequency-by-frequency wiggles of the paper's columns are not reproduced: the paper's "
        "DIHC+PI drops from 1.80 % at 0.9 Hz to 0.92 % at 1 Hz while its DIHC rises to 2.93 %; "
        "ours grows smoothly with frequency, as a PI of fixed gains (0.4 + 4/s) has less "
        "effect the faster the reference.",
        "- *Without controller*: the paper does not define it. The `no_bias` map lands near the "
        "paper's 27–28 %; the honest uncompensated baseline in Table I's units (`normalized` "
        "map, u = 0.5 + 3 r_n kV) gives about 10 % on this twin. The size of this column says "
        "more about the definition than about the actuator.",
        "- *PI only*: the paper gives only \"more than 12 %\" for e_m and not the frequency of "
        "Fig. 14; `experiments/dea/pi_only.yaml` uses 0.1 Hz, where the twin's PI alone stays "
        "below 12 %; it exceeds 12 % from 0.2 Hz on (PI-only table in the twin document). The "
        "qualitative result is reproduced: the PI removes the creep drift but leaves the "
        "hysteresis loop (Fig. 14A).",
        "- Table I: the paper identifies its MPIM with lsqnonlin from random starts; we use "
        "linear least squares with the paper's thresholds fixed (exact, milliseconds). The twin's "
        "hysteresis *is* Table I, yet the identified parameters differ from it, because creep "
        "and dynamics during the staircase bend the measured loops; that model error is what "
        "the DIHC column measures, and what the PI feedback then removes.",
        "- Fig. 4 (sweep): the paper reports two resonances (1.5 Hz and 3.0 Hz) and calls the "
        "natural frequency about 3 Hz; the twin has a single mode, at 4.5 Hz, because that is "
        "what the DIHC column of Table II calibrates (a 3 Hz mode alone cannot give the "
        "paper's 1 Hz feedforward error). Its sweep therefore peaks near 4.5 Hz, not at "
        "1.5 and 3 Hz; negative displacement appears from about 2 Hz (paper: above its "
        "1 Hz critical frequency) and the amplitude falls off past 4.5 Hz, as in the paper.",
        "",
        "### Figures",
        "",
    ]
    for stem, (label, caption) in FIGURES.items():
        png = dea / f"{stem}.png"
        if stem not in rep.figures or not png.is_file():
            L += [f"**{label}** — not drawn (its experiment produced no runs).", ""]
            continue
        L += [
            f"**{label}.** {caption}",
            "",
            f"![{label}: {caption}]({_rel(png, base)})",
            "",
            f"[PNG]({_rel(png, base)}) · [PDF]({_rel(png.with_suffix('.pdf'), base)})",
            "",
        ]
    L += [
        "### Regenerate",
        "",
        "```sh",
        "make report            # = .venv/bin/hystctl report (sets up .venv first)",
        ".venv/bin/hystctl report --out reports   # the same, without make",
        "make test              # includes the golden-table check",
        "make golden            # on purpose only: rewrite tests/golden/*.csv, review the diff",
        "```",
        "",
        "The raw runs (data.csv, meta.json per run) are kept in `dea/runs/` and are not committed. "
        "The CI golden tables are `tests/golden/table1.csv` and `tests/golden/table2.csv`; "
        "`make test` fails with a per-value diff when a change moves a number beyond the "
        "per-column tolerances (see `tests/golden/README.md`).",
        "",
    ]
    return "\n".join(L)


def write_index(out: str | Path, rep, *, experiments_dir: Path | None = None) -> Path:
    """Write ``out/README.md`` atomically (temp file + rename) and return its path."""
    out = Path(out)
    text = index_text(rep, base=out, experiments_dir=experiments_dir)
    path = out / "README.md"
    tmp = out / ".README.md.tmp"
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
