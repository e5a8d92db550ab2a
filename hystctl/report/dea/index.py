"""The DEA section's part of the index document (``reports/README.md``).

Only formatting lives here: every number of ours comes from the tables just written or from
:mod:`hystctl.report.dea.facts` (the run folders), every number of the paper's from
:mod:`hystctl.report.dea.paper`. A statement whose runs are missing is left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.report.dea import facts, paper
from hystctl.report.index import link, rel
from hystctl.report.section import SectionResult, repo_root

__all__ = ["index_part", "differences_text", "text_checks"]


def _pct(v: float) -> str:
    return f"{v:.2f} %"


def _rng(r: tuple[float, float] | None) -> str:
    return "–" if r is None else f"{r[0]:.2f}–{r[1]:.2f} %"


def _paper_range(kind: str, col: str = "e_rms_pct") -> tuple[float, float]:
    p = paper.table_ii()
    v = p.loc[p["controller"] == kind, col]
    return float(v.min()), float(v.max())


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
        worst = int(np.nanargmax(np.abs(d_rms)))
        lines.append(
            f"- **{paper.CONTROLLER_LABELS[kind]}** ({kind}, {s['role'].iloc[0]}): ours "
            f"e_rms {s['e_rms_pct'].min():.2f}–{s['e_rms_pct'].max():.2f} % against the "
            f"paper's {s['paper_e_rms_pct'].min():.2f}–{s['paper_e_rms_pct'].max():.2f} %; "
            f"mean |difference| {np.mean(np.abs(d_rms[ok])):.2f} percentage points (pp) in "
            f"e_rms, {np.nanmean(np.abs(d_m)):.2f} pp in e_m; largest at "
            f"{float(s['frequency_hz'].iloc[worst]):.1f} Hz ({d_rms[worst]:+.2f} pp)."
        )
    bound = paper.TEXT["fig14_pi_only_e_m_min"]
    for _, row in t2[t2["controller"] == "pi"].iterrows():
        verdict = "agrees with" if row["e_m_pct"] > bound else "does NOT reach"
        lines.append(
            f"- **PI only** at {row['frequency_hz']:.1f} Hz (prediction): e_m "
            f"{row['e_m_pct']:.2f} % {verdict} the paper's \"more than {bound:g} %\" "
            f"(e_rms {row['e_rms_pct']:.2f} %, not published)."
        )
    return lines


def text_checks(t2: pd.DataFrame) -> list[str]:
    """The paper's in-text numbers (Figs. 10, 12, the abstract) beside ours, as a table."""
    idx = t2.set_index(["controller", "frequency_hz"])
    T = paper.TEXT
    f10, (f12a, f12b) = paper.FIGURE_HZ["fig10"][0], paper.FIGURE_HZ["fig12"]

    def get(kind, f, col):
        return float(idx.loc[(kind, f), col]) if (kind, f) in idx.index else float("nan")

    def both(kind, f):
        return get(kind, f, "e_rms_pct"), get(kind, f, "e_m_pct")

    rows = [
        (f"Fig. 10, {f10:g} Hz, DIHC e_rms / e_m",
         (T["fig10_dihc_e_rms"], T["fig10_dihc_e_m"]), both("feedforward", f10)),
        (f"Fig. 10, {f10:g} Hz, without controller e_rms / e_m",
         (T["fig10_without_e_rms"], T["fig10_without_e_m"]), both("none", f10)),
        (f"Fig. 12, {f12a:g} Hz, DIHC+PI e_rms / e_m",
         (T["fig12_0.1hz_combined_e_rms"], T["fig12_0.1hz_combined_e_m"]),
         both("combined", f12a)),
        (f"Fig. 12, {f12b:g} Hz, DIHC e_rms / e_m",
         (T["fig12_1hz_dihc_e_rms"], T["fig12_1hz_dihc_e_m"]), both("feedforward", f12b)),
        (f"Fig. 12, {f12b:g} Hz, DIHC+PI e_rms / e_m",
         (T["fig12_1hz_combined_e_rms"], T["fig12_1hz_combined_e_m"]), both("combined", f12b)),
    ]
    (ff, ffm), (cb, cbm) = both("feedforward", f12a), both("combined", f12a)
    red = (100 * (1 - cb / ff), 100 * (1 - cbm / ffm)) if ff > 0 and ffm > 0 else (np.nan,
                                                                                    np.nan)
    rows.append((f"Fig. 12, {f12a:g} Hz, reduction DIHC -> DIHC+PI e_rms / e_m",
                 (T["fig12_0.1hz_reduction_e_rms"], T["fig12_0.1hz_reduction_e_m"]), red))
    if {"none", "combined"} <= set(t2["controller"]):
        body = t2[t2["controller"] != "pi"]
        lo, hi = body["frequency_hz"].min(), body["frequency_hz"].max()
        mx = body.groupby("controller")[["e_rms_pct", "e_m_pct"]].max()
        rows.append((f"Abstract, worst over {lo:g}–{hi:g} Hz, without e_rms / e_m",
                     (T["abstract_e_rms_without"], T["abstract_e_m_without"]),
                     tuple(mx.loc["none"])))
        rows.append((f"Abstract, worst over {lo:g}–{hi:g} Hz, DIHC+PI e_rms / e_m",
                     (T["abstract_e_rms_combined"], T["abstract_e_m_combined"]),
                     tuple(mx.loc["combined"])))
    out = ["| quoted in the paper's text | paper [%] | ours [%] |", "| :--- | ---: | ---: |"]
    for label, p, o in rows:
        o_txt = " / ".join("–" if not np.isfinite(v) else f"{v:.2f}" for v in o)
        out.append(f"| {label} | {p[0]:.2f} / {p[1]:.2f} | {o_txt} |")
    return out


def _twin_table(twin: dict) -> list[str]:
    lines = ["| twin parameter | value |", "| :--- | ---: |"]
    for k in sorted(twin):
        v = twin[k]
        if not isinstance(v, dict | list):
            lines.append(f"| `{k}` | {v} |")
    return lines if len(lines) > 2 else []


def _gains_text(gains: tuple[float, float] | None) -> str:
    pk, pi_ = paper.PI_GAINS["kp"], paper.PI_GAINS["ki"]
    if gains is None:
        return f"the paper's eq. 8 gives {pk:g} + {pi_:g}/s"
    same = np.allclose(gains, (pk, pi_), rtol=0, atol=0)
    return (f"{gains[0]:g} + {gains[1]:g}/s ("
            + ("the paper's eq. 8)" if same else f"not the paper's eq. 8, {pk:g} + {pi_:g}/s)"))


def _twin_section(result: SectionResult, base: Path) -> list[str]:
    runs = result.runs
    twin = facts.twin_params(runs)
    spec = facts.first_spec(runs, "tracking")
    twin_link = link(repo_root() / "docs" / "twin.md", base, "docs/twin.md")
    dt = spec.get("dt")
    window = (f"amplifier window {twin['u_min']:g}–{twin['u_max']:g} kV, "
              if {"u_min", "u_max"} <= set(twin) else "")
    sampled = f"sampled at {1000 * float(dt):g} ms: " if dt else ""
    L = [
        "### The twin and how it was calibrated",
        "",
        "The twin (`hystctl.plants.DEATwin`, plant kind `dea_twin`) is the paper's conical DEA "
        f"as a simulation, {sampled}{window}hysteresis equal to the exact inverse of the "
        "paper's Table I MPIM (the paper identifies the MPIM inverse, displacement -> voltage), "
        "a slow first-order creep, a lightly damped mechanical mode and seeded sensor noise. "
        "The creep (fraction, time constant) and the mode (frequency, damping) were "
        "calibrated, once, against the **feedforward (DIHC) column of Table II**, within "
        f"bounds taken from the paper's text (see {twin_link}); the sensor noise level was "
        "then **fitted on one cell**, DIHC+PI at 0.1 Hz, where the combined controller's error "
        "is mostly the noise's floor (that cell is a calibration target, not a prediction). "
        "The controllers were never tuned to the table: the PI gains are "
        f"{_gains_text(facts.pi_gains(runs))}, acting on the normalized error and giving "
        "normalized voltage (the units of Table I; the paper does not state the PI's units, "
        "this is our reading), and the feedforward model is identified from the twin's data. "
        f"Model, parameters, calibration protocol and script: {twin_link}.",
        "",
    ]
    tw = _twin_table(twin)
    if tw:
        L += ["Parameters of the twin used for this report (from the runs' `meta.json`):", ""]
        L += tw + [""]
    floor = facts.noise_floor(runs)
    t2 = result.tables.get("table2")
    f0 = paper.FIGURE_HZ["fig12"][0]
    if floor is not None and t2 is not None:
        row = t2[(t2["controller"] == "combined") & np.isclose(t2["frequency_hz"], f0)]
        if not row.empty:
            L += [
                f"**The noise sets a floor.** The sensor noise alone gives e_rms = "
                f"{floor:.2f} % (its standard deviation over the reference's range); the "
                f"DIHC+PI cell at {f0:g} Hz is {_pct(float(row['e_rms_pct'].iloc[0]))} here "
                f"and {_pct(float(row['paper_e_rms_pct'].iloc[0]))} in the paper. At the lowest "
                "frequency that cell measures the noise level more than the controller, which is "
                "why the noise was fitted on it (and why it is marked as a calibration target in "
                "Table II).",
                "",
            ]
    return L


def _roles_text(result: SectionResult) -> list[str]:
    runs = result.runs
    t2 = result.tables["table2"]
    ours_map = facts.baseline_map(runs, "tracking")
    other = runs.experiment("baseline")
    other_map = facts.baseline_map(runs, "baseline")
    p_lo, p_hi = _paper_range("none")
    ours_none = facts.error_range(t2, controller="none")
    text = (
        "**What is a prediction and what is a target.** The *feedforward* (DIHC) column is the "
        "calibration target of the twin's creep and mode, and the DIHC+PI cell at 0.1 Hz the "
        "target of its noise level. The rest of the *combined* (DIHC + PI) column and the "
        "*PI-only* row are **predictions**: nothing was adjusted to make them match (Table II's "
        "`role` column says which is which). *Without controller* has no definition in the "
        "paper; ours is the controller kind `none`"
    )
    if ours_map is not None:
        text += f" with map `{ours_map[0]}`: {ours_map[1]}"
    text += (f" (`hystctl.controllers.OPEN_LOOP_MAPS`), {_rng(ours_none)} e_rms against the "
             f"paper's {p_lo:.2f}–{p_hi:.2f} %. That map was chosen among the documented ones "
             "because it lands near the paper's column (its `role`: *chosen reading*), so its "
             "differences to the paper measure the choice, not the actuator")
    if other is not None and other_map is not None:
        text += (f"; map `{other_map[0]}` ({other_map[1]}) gives "
                 f"{_rng(facts.error_range(other.summary))} on the same twin (experiment "
                 "`baseline`)")
    return [text + ".", ""]


def _region_text(result: SectionResult) -> list[str]:
    """Which samples the identification used (the stable region of DEA Sec. II.C)."""
    region = facts.identification_region(result.runs)
    if not region or region.get("kind") != "stable":
        return []
    reps, first = region.get("repetitions"), region.get("first_stable")
    drift = [d for d in region.get("drift", []) if d is not None]
    warm = region.get("warmup_samples")
    before = "the first staircase" if first == 1 else f"the first {first} staircases"
    how = (f"{before} ran as the fit's warm-up (the model's operators carry that history; "
           "nothing there is fitted)" if warm else "fitted alone")
    return [
        f"As the paper does (Sec. II.C), the model is fitted on the **stable region**: the "
        f"twin was driven with {reps} staircases of eq. 1 in a row, and the first staircase "
        f"whose mean displacement differs from the previous one's by at most "
        f"{100 * region.get('drift_tol', 0):.2g} % of the range starts it (measured drifts "
        + ", ".join(f"{100 * d:+.3f} %" for d in drift)
        + f"): t = {region['t_start_s']:g}–{region['t_end_s']:g} s, "
        f"{region.get('samples_used', 0)} samples; {how}. Fig. 5B and Fig. 8 show the region.",
        "",
    ]


def _scoring_text(result: SectionResult) -> str:
    tr = result.runs.experiment("tracking")
    sf = facts.steady_facts(tr) if tr is not None else None
    if sf is None or sf.scored_cycles is None:
        return "over the scored cycles of each run"
    last = "the last cycle" if sf.scored_cycles == 1 else f"the last {sf.scored_cycles} cycles"
    pre = ""
    if sf.preroll:
        pre = (f"each run first brings the twin to the reference's first value (a "
               f"{sf.preroll.get('ramp', 0):g} s ramp and a {sf.preroll.get('hold', 0):g} s "
               "hold, not recorded: no step at t = 0), then records ")
    dur = f"{sf.duration_s:g} s" if sf.duration_s else "the run"
    verdict = (f"every one of the {sf.runs} runs reached periodic steady state (the per-cycle "
               f"e_rms inside its final band by {sf.settled_s:.1f} s at the latest)"
               if sf.steady == sf.runs else
               f"only {sf.steady} of the {sf.runs} runs reached periodic steady state; the "
               "others are marked `steady = False` in Table II's CSV")
    n = (f", N = {sf.samples_min}–{sf.samples_max} samples" if sf.samples_min is not None
         else "")
    return (f"over {last} of each run ({pre}{dur}; {verdict}{n}; "
            "hystctl.metrics.settling, summary.csv's `steady`, `settled_cycle`, `n_scored`)")


def _more_differences(result: SectionResult, base: Path) -> list[str]:
    runs, t2 = result.runs, result.tables["table2"]
    twin = facts.twin_params(runs)
    twin_link = link(repo_root() / "docs" / "twin.md", base, "docs/twin.md")
    L = []
    # the paper's frequency-by-frequency wiggles
    pub = paper.table_ii()
    pc = pub[pub["controller"] == "combined"].sort_values("frequency_hz")
    pf = pub[pub["controller"] == "feedforward"].sort_values("frequency_hz")
    ours = t2[t2["controller"] == "combined"].sort_values("frequency_hz")
    drop = facts.largest_drop(pc["frequency_hz"].to_numpy(), pc["e_rms_pct"].to_numpy())
    gains = facts.pi_gains(runs)
    if drop is not None and not ours.empty:
        i = drop[0]
        fa, fb = pc["frequency_hz"].iloc[i], pc["frequency_hz"].iloc[i + 1]
        shape = ("rises at every step" if facts.is_increasing(ours["e_rms_pct"])
                 else "does not rise at every step either")
        g = f" ({gains[0]:g} + {gains[1]:g}/s)" if gains else ""
        L.append(
            "- The twin is a calibrated simulation, not the authors' actuator: its hysteresis is "
            "the published Table I model and its errors come from the creep, the mode and the "
            f"noise it adds (see {twin_link}). It has nothing that makes one frequency special, "
            "so the frequency-by-frequency wiggles of the paper's columns are not reproduced: "
            f"the paper's DIHC+PI drops from {pc['e_rms_pct'].iloc[i]:.2f} % at {fa:g} Hz to "
            f"{pc['e_rms_pct'].iloc[i + 1]:.2f} % at {fb:g} Hz while its DIHC goes from "
            f"{pf['e_rms_pct'].iloc[i]:.2f} % to {pf['e_rms_pct'].iloc[i + 1]:.2f} %; ours "
            f"{shape} with frequency ({ours['e_rms_pct'].iloc[0]:.2f} % to "
            f"{ours['e_rms_pct'].iloc[-1]:.2f} %), as a PI of fixed gains{g} has less effect "
            "the faster the reference."
        )
    # PI only, over frequency
    bound = paper.TEXT["fig14_pi_only_e_m_min"]
    pio, sweep = runs.experiment("pi_only"), runs.experiment("pi_sweep")
    if pio is not None and not pio.select("pi").empty:
        row = pio.select("pi").iloc[0]
        where = ("stays below" if row["e_m_pct"] <= bound else "exceeds")
        text = (f"- *PI only*: the paper gives only \"more than {bound:g} %\" for e_m and not the "
                f"frequency of Fig. 14; `pi_only.yaml` runs it at {row['frequency_hz']:g} Hz, "
                f"where the twin's PI alone {where} {bound:g} % (e_m {row['e_m_pct']:.2f} %)")
        if sweep is not None:
            fx = facts.crossing_frequency(sweep.summary, "e_m_pct", bound)
            rng = facts.error_range(sweep.summary, "e_m_pct")
            lo, hi = sweep.summary["frequency_hz"].min(), sweep.summary["frequency_hz"].max()
            text += (f"; over {lo:g}–{hi:g} Hz (experiment `pi_sweep`, e_m {_rng(rng)}) it "
                     + (f"exceeds {bound:g} % from {fx:g} Hz on" if fx is not None
                        else f"does not exceed {bound:g} % at {hi:g} Hz"))
        L.append(text + ". The qualitative result is reproduced: the PI removes the creep "
                 "drift but leaves the hysteresis loop (Fig. 14A).")
    # Table I
    ident = runs.identification("identify")
    if ident is not None:
        same = np.array_equal(np.asarray(ident.model.thresholds, dtype=float),
                              np.asarray(paper.TABLE_I["r"], dtype=float))
        method = str(ident.fit.get("method", ""))
        how = {"lsq": "linear least squares", "varpro": "variable projection",
               "multistart": "multi-start least squares"}.get(method, f"method `{method}`")
        L.append(
            "- Table I: the paper identifies its MPIM with lsqnonlin from random starts; we use "
            f"{how}" + (" with the paper's thresholds fixed (exact, milliseconds)" if same
                        else "") + ". The twin's hysteresis *is* Table I, yet the identified "
            "parameters differ from it, because creep and dynamics during the staircase bend "
            "the measured loops; that model error is what the DIHC column measures, and what "
            "the PI feedback then removes."
        )
    # Fig. 4
    sw = runs.experiment("sweep")
    if sw is not None and not sw.summary.empty:
        from hystctl.report.dea.figures import sweep_params

        run = str(sw.summary.iloc[0]["run"])
        params = sweep_params(sw.meta(run))
        if params is not None:
            sf = facts.sweep_facts(sw.data(run), *params, y_range=twin.get("y_range"))
            T = paper.TEXT
            mode = (f"a single mode at {twin['mode_hz']:g} Hz" if "mode_hz" in twin
                    else "a single mode")
            neg = (f"from {sf.negative_hz:.1f} Hz on (y below −{sf.negative_mm:.2f} mm, "
                   f"{100 * facts.NEGATIVE_FRACTION:g} % of the range; the paper: above its "
                   f"{T['fig4_critical_hz']:g} Hz critical frequency)"
                   if sf.negative_hz is not None else
                   f"nowhere (the paper: above its {T['fig4_critical_hz']:g} Hz critical "
                   "frequency)")
            L.append(
                f"- Fig. 4 (sweep): the paper reports two resonances ({T['fig4_resonance_1_hz']:g}"
                f" Hz and {T['fig4_resonance_2_hz']:g} Hz) and calls the natural frequency about "
                f"{T['fig4_natural_hz']:g} Hz; the twin has {mode}, because that is what the "
                "DIHC column of Table II calibrates (a twin with the paper's two resonances "
                "was tried and cannot give its DIHC column: docs/twin.md has the numbers). "
                "Its sweep's largest "
                f"peak-to-peak displacement is {sf.peak_ptp_mm:.2f} mm at {sf.peak_hz:.2f} Hz "
                f"(quasi-static: {sf.low_ptp_mm:.2f} mm), not at "
                f"{T['fig4_resonance_1_hz']:g} and {T['fig4_resonance_2_hz']:g} Hz; negative "
                f"displacement appears {neg}, and the amplitude falls off past the mode, as in the "
                "paper."
            )
    return L


def index_part(result: SectionResult, *, base: Path) -> str:
    """The DEA section's Markdown for ``reports/README.md`` (links relative to ``base``).

    Parameters
    ----------
    result : SectionResult
        The rendered section; ``result.folder`` is its final folder, ``result.files`` the
        written tables.
    base : Path
        Folder of the index document.
    """
    sec = result.section
    folder = result.folder
    t2 = result.tables["table2"]
    t1_md = Path(result.files["table1"]["md"]).read_text(encoding="utf-8")
    t2_md = Path(result.files["table2"]["md"]).read_text(encoding="utf-8")
    d = rel(folder, base)
    spec_link = link(sec.experiments_dir(), base, f"experiments/{sec.name}/")
    n_runs = facts.run_count(result.runs, [e.name for e in sec.experiments])
    n_ident = sum(e.how == "identify" for e in sec.experiments)
    L: list[str] = [
        f"## {sec.title}",
        "",
        f"Paper: {paper.CITATION}.",
        "",
        f"The {len(sec.experiments)} experiments of {spec_link} ({n_runs} tracking and open-loop "
        f"runs, {n_ident} identification{'s' if n_ident != 1 else ''}) were run on the "
        "**simulated DEA twin** (no hardware), then tabulated and drawn beside the paper's "
        "published numbers. Every number of ours "
        f"below is computed from the run data in `{d}/runs/` or the tables in [`{d}/`]({d}/); "
        "the paper's are typed once, in `hystctl/report/dea/paper.py`.",
        "",
    ]
    L += _twin_section(result, base)
    L += [
        "The feedforward controller does not use the paper's Table I: as in the paper (Fig. 7), "
        "the MPIM is **identified from the twin's own staircase response** (Table I below) and "
        "that model is the DIHC compensator.",
        "",
    ]
    L += _roles_text(result)
    L += [
        "### Table I — identified MPIM",
        "",
        "Identified in the inverse direction (normalized displacement -> normalized voltage, "
        "eq. 4). The `r = 0` one-sided play operator equals its input, so `g2` and `a1` act only "
        "as their sum `g2 + a1`; the data determine the sum, not the split, so the sum is the "
        "row to compare.",
        "",
        *_region_text(result),
        t1_md.strip(),
        "",
        f"Files: [CSV]({d}/table1.csv) · [Markdown]({d}/table1.md) · [LaTeX]({d}/table1.tex)",
        "",
    ]
    body = t2[t2["controller"] != "pi"]["frequency_hz"]
    L += [
        f"### Table II — tracking errors {body.min():g}–{body.max():g} Hz",
        "",
        "e_rms and e_m (eqs. 6, 7; e_m taken as max |y_d - y|) in % of the reference's "
        f"peak-to-peak range, {_scoring_text(result)}; *diff* = ours − paper in percentage "
        "points.",
        "",
        t2_md.strip(),
        "",
        f"Files: [CSV]({d}/table2.csv) · [Markdown]({d}/table2.md) · [LaTeX]({d}/table2.tex)",
        "",
        "#### The paper's in-text numbers",
        "",
    ]
    L += text_checks(t2) + [""]
    L += ["### Where ours differ from the paper, and why", ""]
    L += differences_text(t2)
    L += [""]
    L += _more_differences(result, base)
    L += ["", "### Figures", ""]
    for fd in sec.figures:
        fr = result.figures.get(fd.stem)
        if fr is None:
            L += [f"**{fd.label}** — not drawn (its experiment produced no runs, or figures "
                  "were not requested).", ""]
            continue
        png = f"{d}/{Path(fr.png).name}"
        pdf = f"{d}/{Path(fr.pdf).name}"
        L += [f"**{fd.label}.** {fr.caption}", "", f"![{fd.label}: {fr.caption}]({png})", "",
              f"[PNG]({png}) · [PDF]({pdf})", ""]
    L += [
        "### Golden tables",
        "",
        "The CI golden tables are `tests/golden/table1.csv` and `tests/golden/table2.csv`; "
        "`make test` fails with a per-value diff when a change moves a number beyond the "
        "per-column tolerances (see `tests/golden/README.md`).",
        "",
    ]
    return "\n".join(L)
