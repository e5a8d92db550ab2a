"""The piezo section's part of the index (``reports/README.md``): our numbers from the tables
just written and the run folders, the paper's from :mod:`hystctl.report.piezo.paper`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.report.index import link, rel
from hystctl.report.piezo import paper
from hystctl.report.piezo.tables import PAPER_ROW
from hystctl.report.section import SectionResult, repo_root
from hystctl.report.tables import to_markdown

__all__ = ["index_part"]



def _to_rounding(err: float) -> str:
    """``"to rounding (below 1e-13)"`` for a difference at rounding level, else ``"to
    3.2e-07"``: the digits of a difference near 1e-16 move with any change of summation order
    or CPU kernel (6.9e-16 before the banded Preisach step, 6.8e-16 after), a bound does not."""
    if err < 1e-13:
        return "to rounding (below 1e-13)"
    return f"to {err:.1e}"

def _peak_50v(model) -> float:
    u = 50 * np.sin(5 * np.pi * np.arange(2000) * 1e-4)
    return float(model.predict(u, dt=1e-4)[0].max())


def _start_of_max(runs) -> dict:
    """Where the analytic compensator's largest Fig. 8 error sits, and the pre-roll's hold."""
    e = runs.require("fig8", "the compensation paragraph")
    run = e.first_run(PAPER_ROW)
    data = e.data(run)
    meta = e.meta(run)
    score = meta.get("score") or {}
    t0 = float(e.select(PAPER_ROW).iloc[0]["window_start_s"])  # the scored window's start
    scored = data["t"].to_numpy() >= t0 - 1e-9
    # the first, unscored triangle: it leaves the pre-roll's ramp from rest
    first_tri = {}
    for ctrl in ("none", PAPER_ROW):
        d = e.data(e.first_run(ctrl))
        ef = np.abs(d["r"].to_numpy() - d["y"].to_numpy())[~scored]
        first_tri[ctrl] = (float(ef.max()), float(ef.mean()))
    data = data[scored].reset_index(drop=True)
    err = np.abs(data["r"].to_numpy() - data["y"].to_numpy())
    k = int(np.argmax(err))
    pre = meta.get("preroll") or {}
    twin = meta.get("plant") or {}
    # first-order lags of the twin's linear stages: amplifier 1 / (2 pi f), mode 2 zeta / w
    lag = 0.0
    if twin.get("amp_hz"):
        lag += 1.0 / (2 * np.pi * float(twin["amp_hz"]))
    if twin.get("mode_hz"):
        lag += 2.0 * float(twin["mode_zeta"]) / (2 * np.pi * float(twin["mode_hz"]))
    ident = runs.identification("fig8/identify")  # the model fig8 compensates with
    peak = float(ident.data["y"].max()) if ident is not None else float("nan")
    exact = e.first_run("crpi_exact")
    du = (np.abs(e.data(exact)["u"].to_numpy()[scored] - data["u"].to_numpy())
          if exact is not None else np.full(1, np.nan))
    return {"du": float(du.max()), "du_median": float(np.median(du)),
            "du_t": float(data["t"].iloc[int(np.argmax(du))]),
            "max": float(err[k]), "t": float(data["t"].iloc[k] - data["t"].iloc[0]),
            "r": float(data["r"].iloc[k]), "first": float(err[0]),
            "first_20": float(err[:20].max()), "after_20": float(err[20:].max()),
            "window": str(score.get("window", "")),
            "first_red_max": 100 * (1 - first_tri[PAPER_ROW][0] / first_tri["none"][0]),
            "first_red_mean": 100 * (1 - first_tri[PAPER_ROW][1] / first_tri["none"][1]),
            "hold": float(pre.get("error_hold_mean", float("nan"))),
            "hold_ms": 1e3 * float(pre.get("hold_s", 0.0)), "lag_s": lag, "id_peak": peak}


def index_part(result: SectionResult, *, base: Path) -> str:
    """Markdown of the section (headings, tables, figures, the paper's inconsistencies)."""
    from hystctl.models import PIModel, RDPIModel
    from hystctl.report.piezo.tables import models

    t2, t3, comp = (result.tables[k] for k in ("table2", "table3", "compensation"))
    runs = result.runs
    p = paper.TABLE2
    pi_pub = PIModel(thresholds=p["r"], weights=p["w"])
    rd_pub = RDPIModel(thresholds=p["r"], weights=p["a"], slopes=p["k"])
    peak_pi, peak_rd = _peak_50v(pi_pub), _peak_50v(rd_pub)
    # Table 2's offsets a_i of operators i = 2..7 (1-based) over i - 1
    a_ratio = np.array(p["a"][1:]) / np.arange(1, 7)
    k_ours = t2[t2["i"] > 0]["ours_k"].to_numpy()
    k_paper = np.array(p["k"])
    k_ratio = np.abs(k_paper / k_ours)
    k_signs = int(np.sum(np.sign(k_paper) != np.sign(k_ours)))
    from hystctl.errors import NotInvertibleError
    from hystctl.inverse import check_invertible

    fails = []
    for rate in (-785.0, 785.0):
        try:
            check_invertible(rd_pub, rates=(rate, rate))
        except NotInvertibleError:
            fails.append(rate)
    mode_err = float(np.nanmax(np.abs(t2["table2_mode_err"])))
    idx = t3.set_index(["case", "run", "model"])
    c2 = t3[t3["case"] == "case2"]
    first = sorted(c2["run"].unique())[0]
    held = {m: float(idx.loc[("case2", first, m), "mean_err"]) for m in ("pi", "rdpi", "crpi")}
    runs1 = sorted(t3[t3["case"] == "case1"]["run"].unique())
    h1 = {m: float(idx.loc[("case1", runs1[0], m), "mean_err"]) for m in ("h1_pi", "h1_rdpi")}
    h1_40 = {m: float(idx.loc[("case1", runs1[-1], m), "mean_err"]) for m in ("h1_pi", "h1_rdpi")}
    c2max = {"max": float(idx.loc[("case2", first, "crpi"), "max_err"]),
             "late": float(idx.loc[("case2", first, "crpi"), "max_err_late"])}
    c = comp.set_index("controller")
    red = float(c.loc[PAPER_ROW, "reduction_max_pct"])
    red_mean = float(c.loc[PAPER_ROW, "reduction_mean_pct"])
    pred = paper.reductions()
    best = c.drop(index="none")
    best_both = best.loc[[k for k in best.index if k.startswith("crpi")]]
    b_mean = best_both["reduction_mean_pct"].idxmax()
    b_max = best_both["reduction_max_pct"].idxmax()
    fit = (result.runs.identification("identify").fit or {}).get("parts", {})
    net_rows = []
    for method in ("lbfgs", "sdbp"):
        nfo = fit.get(f"network_{method}")
        if nfo:
            # neither wall times nor L-BFGS's iteration count here: both differ from machine to
            # machine (the count with the CPU's rounding, 229 on one and 243 on another, while
            # the minimum it reaches agrees to 1e-9); benchmarks/ measures them
            if method == "lbfgs":
                stop = (f"its gradient tolerance, best of {len(nfo['restarts'])} seeded "
                        "restarts" if nfo.get("converged") else "NOT converged")
            else:
                stop = f"{nfo['iterations']} epochs (fixed)"
            net_rows.append(f"| {method} | {nfo['rms_all']:.4f} | {nfo['max_all']:.4f} | "
                            f"{stop} |")
    net_max_nm = {m: 1e3 * float(fit[f"network_{m}"]["max_all"]) for m in ("lbfgs", "sdbp")
                  if fit.get(f"network_{m}")}
    start = _start_of_max(runs)
    m = models(runs)
    gain = float(m["rdpi"].predict(np.linspace(0, 50, 501), dt=1e-3)[0][-1] / 50)
    twin = link(repo_root() / "docs" / "piezo_twin.md", base, "docs/piezo_twin.md")
    budget = link(repo_root() / "docs" / "piezo_twin.md", base,
                  "docs/piezo_twin.md (Fig. 8's error budget)")
    L = [
        "## Piezo paper: CRPI model and inverse compensation (simulated twin)",
        "",
        f"Everything below runs on the piezo twin ({twin}): an amplifier roll-off, Preisach "
        "voltage and load hysteresis with return-point memory (their densities are not a PI "
        "model's), a voltage/load coupling, a mechanical mode and sensor noise, calibrated to "
        "Fig. 4a's loops (driven to steady, closed loops) and Table 2's PI on its 2.5 Hz loop. "
        "Units: um of the device under test (the P-841.6 stack), V, N. Table 1 of the paper "
        "lists the load actuator (PSt150/7/20 VS12); the twin takes its input limits and its "
        "stiffness (eq. 1) from it as documented priors. Fitted: the twin's parameters (to "
        "Fig. 4a and Table 2's PI loop). Predicted: every model error, every compensation error, "
        "Table 2's identified weights.",
        "",
        "### What the paper prints that does not add up",
        "",
        f"- **Rate-dependent weights of Table 2.** With them the RDPI peaks at {peak_rd:.4g} um "
        f"for u = 50 sin(5 pi t) ({peak_rd / peak_pi:.0f} times the classical PI's "
        f"{peak_pi:.2f}); a_i / (i - 1) = "
        f"{', '.join(f'{v:.4f}' for v in a_ratio)} (i = 2..7): a_i is within "
        f"{100 * (a_ratio.max() - a_ratio.min()) / a_ratio.mean():.2f} % of "
        f"{a_ratio.mean():.3f} (i - 1). "
        + (f"Their cumulative dynamic weights fail the invertibility check at "
           f"{', '.join(f'{r:+g}' for r in fails)} V/s (the identification input's largest rate "
           "is 785 V/s)." if fails else "They pass the invertibility check at +-785 V/s."),
        "- **Fig. 8's reference.** \"z = 480t + 82 on [0.075, 0.15]\" would jump from 46 to 118; "
        "only -480t + 82 is continuous: the reference is the triangle 10 -> 46 -> 10.",
        "",
        "### Table 2",
        "",
        "The classical identification on the twin mode that *is* Table 2's PI recovers the "
        # the digits of a difference at rounding level move with the CPU: print its decade
        f"published weights {_to_rounding(mode_err)} (the test's bound: 1e-6). On the twin the "
        "identified weights differ from the paper's (a different actuator); the RDPI's slopes "
        f"are {k_ratio.min():.0f} to {k_ratio.max():,.0f} times smaller than Table 2's, and "
        f"{k_signs} of {k_paper.size} signs differ.",
        "",
        to_markdown(result.tables["table2"].assign(
            i=[str(i) if i else "bias" for i in t2["i"]]), digits=6),
        "",
        "### Table 3 and the held-out ordering",
        "",
        f"Held-out Case 2 at the paper's conditions (50 V, 60 N, 2.5 Hz; a new run, the pair "
        f"not among the network's training pairs), mean |error|: classical PI + H2 "
        f"{held['pi']:.4f}, RDPI + H2 {held['rdpi']:.4f}, CRPI {held['crpi']:.4f} um "
        + ("(CRPI <= RDPI <= PI holds)." if held["crpi"] <= held["rdpi"] <= held["pi"]
           else "(the ordering CRPI <= RDPI <= PI does NOT hold here)."),
        f"Against Fig. 5's mean errors (PI {paper.TEXT['fig5_mean_error_pi']:g}, RDPI "
        f"{paper.TEXT['fig5_mean_error_rdpi']:g} um) ours on the held-out Case 1 run are "
        f"{h1['h1_pi']:.3f} and {h1['h1_rdpi']:.3f} um: "
        f"{paper.TEXT['fig5_mean_error_pi'] / h1['h1_pi']:.0f} and "
        f"{paper.TEXT['fig5_mean_error_rdpi'] / h1['h1_rdpi']:.0f} times smaller. The twin is "
        "a model, not the paper's rig: its only measurement error is a 20 nm white sensor "
        "noise, and its hysteresis is smooth where a real stack's is not, so the models fit it "
        "far closer than the paper's fit its data. "
        "Table 3's maximum errors: the column \"max ours after 2 ms\" leaves out the first "
        "samples, where the models start from rest with no rate history. "
        + (f"The CRPI's maximum, {c2max['max']:.4f} um, is not at the start (after 2 ms: "
           f"{c2max['late']:.4f} um); the paper prints {paper.TABLE3['crpi'][0]:g}. "
           if c2max["late"] >= c2max["max"] - 1e-12 else
           f"The CRPI's maximum, {c2max['max']:.4f} um, sits in the first 2 ms (after them: "
           f"{c2max['late']:.4f} um); the paper prints {paper.TABLE3['crpi'][0]:g}, so the "
           "maxima \"agree\" only through that start. ")
        + "Runs marked \"beyond the paper\" (40 V or 45 N) move an amplitude away from the "
        "identification's 50 V / 60 N, 2.5 Hz loops; the paper has no such run. At 40 V the "
        f"RDPI alone ({h1_40['h1_rdpi']:.3f} um mean) does no better than the classical PI "
        f"({h1_40['h1_pi']:.3f}), against {h1['h1_rdpi']:.3f} and {h1['h1_pi']:.3f} at 50 V. "
        "The twin's loops close (return-point memory), so this is not a drift: the 40 V loop "
        "runs at other rates than the one the slopes k_i were fitted on (eq. 6: k_i du/dt "
        "p_i), and on a Preisach density that is not a PI's it is not the Masing image of the "
        "50 V loop either: both are the identification's single loop, extrapolated.",
        "",
        to_markdown(t3, digits=4),
        "",
        "Coupling network (eq. 8), both trainings on the same data (rms / max error over all "
        "coupling samples, um):",
        "",
        "| training | rms | max | stopped by |",
        "| :--- | ---: | ---: | ---: |",
        *net_rows,
        "",
        "The paper's network reaches a maximum training error of "
        f"{paper.TEXT['network_max_train_error_nm']:g} nm (minimum "
        f"{paper.TEXT['network_min_train_error_nm']:g} nm); ours: "
        + ", ".join(f"{m} max {v:.1f} nm" for m, v in net_max_nm.items())
        + " over all coupling samples"
        + (f" ({min(net_max_nm.values()) / paper.TEXT['network_max_train_error_nm']:.0f} times "
           "the paper's)" if net_max_nm else "")
        + ". A minimum |error| over samples is near 0 wherever the fit crosses the data, so it "
        "says nothing of the fit's quality; we do not report one. "
        "The time each training takes, and the steepest descent's error after as much time as "
        "L-BFGS took, are measured by `benchmarks/bench_network_training.py` (not here: wall "
        "times differ from run to run, the report does not).",
        "",
        "### Compensation (Fig. 8 triangle)",
        "",
        "The paper's Fig. 8 drives u and F (Fig. 8a, b); so does the row compared with it, "
        f"`{PAPER_ROW}` (a load share of 2 % of z_d commanded to the load, eq. 15; the voltage "
        "the rest, eqs. 14, 19-21). The rows `u_only` drive the voltage alone with F = 0. A "
        "pre-roll (not recorded; a 0.1 s half-cosine ramp from rest to 10 um with the same "
        "controller, no hold) brings the twin to the triangle's first value; the triangle then "
        "runs twice and the second is scored, so the scored record enters at speed, through "
        "the reversal at 10 um it ends on: the first scored samples are the slope leaving that "
        f"reversal (error {start['first']:.3f} um at the first sample, at most "
        f"{start['first_20']:.3f} over the first 2 ms, {start['after_20']:.3f} after), not a "
        "hold. Every run sees the same sensor noise (`common_noise`), so the rows differ by the "
        "controllers alone. \"Without compensator\" is not defined by the paper; ours is u = "
        f"z_d / g, g the identified H1's gain from 0 to 50 V ({gain:.4f} um/V), F = 0.",
        "",
        "| reduction | paper (computed from its errors) | ours, `" + PAPER_ROW + "` | "
        "ours, best with u and F |",
        "| :--- | ---: | ---: | ---: |",
        f"| mean error | {pred['mean_pct']:.1f} % | {red_mean:.1f} % | "
        f"{best_both.loc[b_mean, 'reduction_mean_pct']:.1f} % (`{b_mean}`) |",
        f"| max error | {pred['max_pct']:.1f} % | {red:.1f} % | "
        f"{best_both.loc[b_max, 'reduction_max_pct']:.1f} % (`{b_max}`) |",
        "",
        f"The paper's \"about {paper.COMPENSATION['reduction_text_pct']:.0f} %\" is its mean "
        f"reduction (1 - {paper.COMPENSATION['with'][1]:g} / "
        f"{paper.COMPENSATION['without'][1]:g}); its max reduction is {pred['max_pct']:.1f} %. "
        f"The largest scored error of `{PAPER_ROW}`, {start['max']:.3f} um, sits "
        f"{start['t']:.4f} s into the scored triangle (z_d = {start['r']:.1f} um). "
        "The exact CRPI inverse "
        f"(`crpi_exact`): max {c.loc['crpi_exact', 'max_err']:.4f}, mean "
        f"{c.loc['crpi_exact', 'mean_err']:.4f} um; its voltage differs from the analytic one "
        f"by {start['du_median']:.3f} V (median; at most {start['du']:.2f} V, at t = "
        f"{start['du_t']:.4f} s). "
        + ("On the twin the paper's reductions are **not reached**. " if (
            best_both.loc[b_mean, "reduction_mean_pct"] < pred["mean_pct"]
            or best_both.loc[b_max, "reduction_max_pct"] < pred["max_pct"]) else
           "On the twin the paper's reductions are reached. ")
        + "Why, measured: on the first, unscored triangle, which leaves the pre-roll's ramp "
        f"from rest, `{PAPER_ROW}` reduces the maximum by {start['first_red_max']:.1f} % and "
        f"the mean by {start['first_red_mean']:.1f} %; the scored one leaves the reversal at "
        f"10 um after 46 um, and its largest error sits {1e3 * start['t']:.1f} ms after that "
        "reversal. The paper's "
        "identification input, one half-sine 0 -> 50 -> 0 V from rest, has no reversal away "
        "from 0 V: the branch that leaves one is extrapolated by the PI family's Masing rule, "
        "which the twin's Preisach density (not a PI's) does not obey. The exact static "
        "inverse of the twin's own hysteresis, known here, gets past the paper's numbers; an "
        f"identified PI-type model does not: every variant is measured in {budget}. The "
        f"twin's amplifier and mode lag the hysteresis by {1e3 * start['lag_s']:.2f} ms, "
        f"{start['lag_s'] * 480:.2f} um on the 480 um/s slopes.",
        "",
        to_markdown(comp, digits=4),
        "",
        "### Figures",
        "",
    ]
    for fr in result.figures.values():
        L += [f"**{fr.label}.** {fr.caption}", "",
              f"![{fr.label}]({rel(result.folder / (fr.stem + '.png'), base)})", ""]
    return "\n".join(L) + "\n"
