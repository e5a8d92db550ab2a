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

__all__ = ["index_part", "differences_text", "miss_text", "roles_by_cell", "text_checks",
           "pi_units_text", "PI_READINGS"]


def _pct(v: float) -> str:
    return f"{v:.2f} %"


def _rng(r: tuple[float, float] | None) -> str:
    return "–" if r is None else f"{r[0]:.2f}–{r[1]:.2f} %"


def _paper_range(kind: str, col: str = "e_rms_pct") -> tuple[float, float]:
    p = paper.table_ii()
    v = p.loc[p["controller"] == kind, col]
    return float(v.min()), float(v.max())


def _freqs(f) -> str:
    """``0.1 Hz`` or ``0.2–1.0 Hz`` (a contiguous run of Table II frequencies) or a list."""
    f = sorted(float(v) for v in f)
    if len(f) == 1:
        return f"{f[0]:.1f} Hz"
    step = np.diff(f)
    if len(f) > 2 and np.allclose(step, step[0], atol=1e-9):
        return f"{f[0]:.1f}–{f[-1]:.1f} Hz"
    return ", ".join(f"{v:.1f}" for v in f[:-1]) + f" and {f[-1]:.1f} Hz"


def roles_by_cell(t2: pd.DataFrame, kind: str) -> str:
    """Each role of one Table II column with the frequencies of its cells, e.g.
    ``fitted (sensor noise) at 0.1 Hz, predicted at 0.2–1.0 Hz``."""
    s = t2[t2["controller"] == kind]
    parts = []
    for r in dict.fromkeys(s["role"]):
        parts.append(f"{r} at {_freqs(s.loc[s['role'] == r, 'frequency_hz'])}")
    return "; ".join(parts)


def differences_text(t2: pd.DataFrame) -> list[str]:
    """Bullet lines comparing our Table II with the paper's, per controller and, within a
    column, per role of its cells (a fitted cell is never averaged with predicted ones)."""
    lines = []
    for kind in ("none", "feedforward", "combined"):
        col = t2[t2["controller"] == kind]
        for r in dict.fromkeys(col["role"]):
            s = col[col["role"] == r]
            d_rms = s["diff_e_rms_pct"].to_numpy(dtype=float)
            d_m = s["diff_e_m_pct"].to_numpy(dtype=float)
            ok = np.isfinite(d_rms)
            if not ok.any():
                continue
            worst = int(np.nanargmax(np.abs(d_rms)))
            where = _freqs(s["frequency_hz"])
            if len(s) == 1:
                lines.append(
                    f"- **{paper.CONTROLLER_LABELS[kind]}** ({kind}) at {where}, *{r}*: ours "
                    f"e_rms {s['e_rms_pct'].iloc[0]:.2f} % / e_m {s['e_m_pct'].iloc[0]:.2f} % "
                    f"against the paper's {s['paper_e_rms_pct'].iloc[0]:.2f} % / "
                    f"{s['paper_e_m_pct'].iloc[0]:.2f} %.")
                continue
            ratio = (s["e_rms_pct"] / s["paper_e_rms_pct"]).to_numpy(dtype=float)
            lines.append(
                f"- **{paper.CONTROLLER_LABELS[kind]}** ({kind}) at {where}, *{r}*: ours "
                f"e_rms {s['e_rms_pct'].min():.2f}–{s['e_rms_pct'].max():.2f} % against the "
                f"paper's {s['paper_e_rms_pct'].min():.2f}–{s['paper_e_rms_pct'].max():.2f} % "
                f"(ours / paper {np.nanmin(ratio):.2f}–{np.nanmax(ratio):.2f}); "
                f"mean |difference| {np.mean(np.abs(d_rms[ok])):.2f} percentage points (pp) in "
                f"e_rms, {np.nanmean(np.abs(d_m)):.2f} pp in e_m; largest at "
                f"{float(s['frequency_hz'].iloc[worst]):.1f} Hz ({d_rms[worst]:+.2f} pp)."
            )
    lines += miss_text(t2)
    bound = paper.TEXT["fig14_pi_only_e_m_min"]
    for _, row in t2[t2["controller"] == "pi"].iterrows():
        verdict = "agrees with" if row["e_m_pct"] > bound else "does NOT reach"
        lines.append(
            f"- **PI only** at {row['frequency_hz']:.1f} Hz ({row['role']}): e_m "
            f"{row['e_m_pct']:.2f} % {verdict} the paper's \"more than {bound:g} %\" "
            f"(e_rms {row['e_rms_pct']:.2f} %, not published)."
        )
    return lines


#: a predicted cell "misses" when ours and the paper's differ by more than this factor
MISS_FACTOR = 1.5


def miss_text(t2: pd.DataFrame) -> list[str]:
    """The predicted DIHC+PI cells that miss the paper's by more than :data:`MISS_FACTOR`,
    said plainly: where, which way, by how much."""
    s = t2[(t2["controller"] == "combined") & (t2["role"] == "predicted")]
    s = s[np.isfinite(s["paper_e_rms_pct"].to_numpy(dtype=float))]
    if s.empty:
        return []
    ratio = (s["e_rms_pct"] / s["paper_e_rms_pct"]).to_numpy(dtype=float)
    low = ratio < 1.0 / MISS_FACTOR
    high = ratio > MISS_FACTOR
    out = []
    for mask, word in ((low, "low"), (high, "high")):
        if not mask.any():
            continue
        m = s[mask]
        r = ratio[mask]
        fac = (1 / r) if word == "low" else r
        out.append(
            f"- **The prediction misses.** Predicted DIHC+PI e_rms is {fac.min():.1f}–"
            f"{fac.max():.1f}x too {word} at {_freqs(m['frequency_hz'])} (ours "
            f"{m['e_rms_pct'].min():.2f}–{m['e_rms_pct'].max():.2f} % against the paper's "
            f"{m['paper_e_rms_pct'].min():.2f}–{m['paper_e_rms_pct'].max():.2f} %). The twin "
            "lacks an error source that the paper's PI cannot remove; docs/twin.md tries the "
            "candidates (a second creep time constant, a fast viscoelastic branch, an output "
            "lag), each calibrated on the DIHC column only, and says what each predicts."
        )
    ok = ~(low | high)
    if ok.any():
        out.append(f"- Predicted DIHC+PI within a factor {MISS_FACTOR:g} of the paper's at "
                   f"{_freqs(s.loc[ok, 'frequency_hz'])}.")
    return out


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


#: readings of the units of the paper's PI (eq. 8, 0.4 + 4/s) as the factor they put on both
#: gains in our normalized units, at the twin's y_range (5 mm), the 0.5-3.5 kV window, the
#: laser's 0.1 V/mm and the amplifier's 2 kV/V (DEA Sec. II.B)
PI_READINGS: dict[float, str] = {
    1 / 3: "normalized error -> kV (or sensor V -> dSPACE V)",
    1 / 2: "sensor V -> normalized voltage",
    1.0: "normalized error -> normalized voltage (ours)",
    5 / 3: "mm -> kV",
    10 / 3: "mm -> dSPACE control V",
}


def pi_units_text(result: SectionResult) -> list[str]:
    """The PI-only sensitivity table over the readings of the PI's units, and our choice."""
    kp = paper.PI_GAINS["kp"]
    rows = facts.pi_units_rows(result.runs, kp)
    if rows is None:
        return []
    bound = paper.TEXT["fig14_pi_only_e_m_min"]
    f = rows["frequency_hz"].iloc[0]
    L = ["#### The PI's units", "",
         f"The paper gives its PI as {kp:g} + {paper.PI_GAINS['ki']:g}/s (eq. 8) without the "
         "units of its input and output. Each reading scales both gains in our normalized "
         f"units by a factor; PI alone at {f:g} Hz under each (experiment `pi_units`, "
         f"predicted; the paper: e_m \"more than {bound:g} %\", Fig. 14):", "",
         "| gain factor | reading | kp | ki [1/s] | e_rms [%] | e_m [%] | e_m > "
         f"{bound:g} % |", "| ---: | :--- | ---: | ---: | ---: | ---: | :---: |"]
    for _, r in rows.iterrows():
        name = next((v for k, v in PI_READINGS.items() if abs(k - r["factor"]) < 1e-6), "")
        frac = {1 / 3: "1/3", 1 / 2: "1/2", 5 / 3: "5/3", 10 / 3: "10/3"}
        lab = next((v for k, v in frac.items() if abs(k - r["factor"]) < 1e-6),
                   f"{r['factor']:g}")
        L.append(f"| {lab} | {name} | {r['kp']:.4g} | {r['ki']:.4g} | {r['e_rms_pct']:.2f} | "
                 f"{r['e_m_pct']:.2f} | {'yes' if r['e_m_pct'] > bound else 'no'} |")
    L += ["",
          "The verdict on Fig. 14 depends on the reading. We keep factor 1 because the paper's "
          "text supports it: the two-level controller (Fig. 11) adds the PI's output to the "
          "DIHC's, and the DIHC's output is the MPIM's voltage, which Table I gives \"when the "
          "input and output are in normalized cases\"; the error y_d - y is formed from the "
          "DIHC's own input y_d. A sum of the two commands is consistent only in one unit, the "
          "normalized one. Every other reading also needs the stroke in mm, which the paper "
          "does not give (ours, 5 mm, is a choice). Above factor 1 the PI alone tracks better "
          "and at 10/3 the loop no longer settles to a small error (a large periodic "
          "oscillation).", ""]
    return L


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
        f"as a simulation, {sampled}{window}a hysteresis equal to the exact inverse of an "
        "internal MPIM, a slow first-order creep, a lightly damped mechanical mode and seeded "
        "sensor noise. Table I is the model the paper *identified* on its creeping actuator, so "
        "the internal MPIM is calibrated by fixed point until the paper's identification "
        "procedure, run on the twin, returns Table I (Table I below: **fitted**). The creep "
        "(fraction, time constant) and the mode (frequency, damping) were calibrated together "
        "against the **DIHC column of Table II, e_rms and e_m** (fitted), within bounds taken "
        f"from the paper's text (see {twin_link}); the sensor noise level was then **fitted on "
        "one cell**, DIHC+PI at 0.1 Hz. The controllers were never tuned to the table: the "
        "PI gains are "
        f"{_gains_text(facts.pi_gains(runs))}, acting on the normalized error and giving "
        "normalized voltage (the paper does not state the PI's units; the sensitivity table "
        "below says how much the reading matters and why we chose this one), and the "
        "feedforward model is identified from the twin's data. "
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
                f"**The sensor noise.** The noise alone gives e_rms = {floor:.2f} % (its "
                "standard deviation over the reference's range); the DIHC+PI cell at "
                f"{f0:g} Hz is {_pct(float(row['e_rms_pct'].iloc[0]))} here and "
                f"{_pct(float(row['paper_e_rms_pct'].iloc[0]))} in the paper. The noise level "
                "was fitted on that cell (Table II marks it *fitted*); the rest of the cell is "
                "the error the PI leaves at that frequency, so the cell pins the noise only "
                "loosely (docs/twin.md gives the cell for each noise level tried).",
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
        "**What is fitted and what is predicted, cell by cell** (Table II's CSV `role` "
        "column): "
        + "; ".join(f"*{paper.CONTROLLER_LABELS[k]}* — {roles_by_cell(t2, k)}"
                    for k in ("none", "feedforward", "combined", "pi")
                    if (t2["controller"] == k).any())
        + ". Nothing was adjusted to make a predicted cell match. *Without controller* has no "
        "definition in the paper; ours is the controller kind `none`"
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
            "hystctl.metrics.tracking.settling, summary.csv's `steady`, `settled_cycle`, "
            "`n_scored`)")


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
            "the inverse of an internal MPIM calibrated so that it identifies as Table I, and "
            "its errors come from the creep, the mode and the noise it adds (see "
            f"{twin_link}). It has nothing that makes one frequency special, "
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
        t1 = result.tables.get("table1")
        worst = ""
        if t1 is not None:
            names = ["a2", "a3", "a4", "a5", "g1", "g2 + a1", "g3"]
            d = t1.set_index("parameter").reindex(names)["diff"].to_numpy(dtype=float)
            if np.isfinite(d).all():
                worst = (f"; the largest |ours − paper| over the identifiable parameters is "
                         f"{np.max(np.abs(d)):.4f} ({names[int(np.argmax(np.abs(d)))]})")
        L.append(
            "- Table I: the paper identifies its MPIM with lsqnonlin from random starts; we use "
            f"{how}" + (" with the paper's thresholds fixed (exact, milliseconds)" if same
                        else "") + ". Creep and dynamics during the staircase bend the "
            "measured loops, so a twin whose hysteresis were Table I itself would identify "
            "away from it; the twin's internal MPIM is instead calibrated so that its "
            f"identification returns Table I (fitted, {twin_link}){worst}."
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
            crit = T["fig4_critical_hz"]
            early = sf.negative_hz is not None and sf.negative_hz < crit
            neg = (f"from {sf.negative_hz:.1f} Hz on (y below −{sf.negative_mm:.2f} mm, "
                   f"{100 * facts.NEGATIVE_FRACTION:g} % of the range; the paper: above its "
                   f"{crit:g} Hz critical frequency)"
                   + (f". That is a miss of the twin: its quasi-static minimum is already "
                      f"{sf.low_min_mm:.2f} mm, because the internal MPIM that identifies as "
                      "Table I rests below zero at 0.5 kV (the creep's lag lifts the "
                      "identified loop's bottom, so the static one must sit lower); the "
                      "paper's sweep stays positive below 1 Hz" if early else "")
                   if sf.negative_hz is not None else
                   f"nowhere (the paper: above its {T['fig4_critical_hz']:g} Hz critical "
                   "frequency)")
            L.append(
                f"- Fig. 4 (sweep): the paper reports two resonances ({T['fig4_resonance_1_hz']:g}"
                f" Hz and {T['fig4_resonance_2_hz']:g} Hz) and calls the natural frequency about "
                f"{T['fig4_natural_hz']:g} Hz; the twin has {mode}, because that is what the "
                "DIHC column of Table II calibrates: a twin with the paper's two resonances, or "
                "with one mode at its 3 Hz natural frequency, was tried (each with its own "
                "internal MPIM identifying as Table I) and cannot give that column, its 1 Hz "
                "response lags and overshoots far more than the paper's DIHC error allows "
                "(docs/twin.md has the numbers). "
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
    L += pi_units_text(result)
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
