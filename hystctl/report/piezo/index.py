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


def _lag(meta: dict) -> float:
    """First-order lags of the twin's linear stages [s]: amplifier 1 / (2 pi f), mode
    2 zeta / w."""
    twin = meta.get("plant") or {}
    lag = 0.0
    if twin.get("amp_hz"):
        lag += 1.0 / (2 * np.pi * float(twin["amp_hz"]))
    if twin.get("mode_hz"):
        lag += 2.0 * float(twin["mode_zeta"]) / (2 * np.pi * float(twin["mode_hz"]))
    return lag


def _printed(runs) -> dict:
    """The printed Fig. 8 experiment (one triangle, entered at speed): how the pre-roll joined
    it, what its first samples do, where the largest error of :data:`PAPER_ROW` sits, and how
    far the exact inverse's voltage is from the analytic one."""
    e = runs.require("fig8", "the compensation paragraph")
    run = e.first_run(PAPER_ROW)
    data = e.data(run)
    meta = e.meta(run)
    pre = meta.get("preroll") or {}
    t, r = data["t"].to_numpy(), data["r"].to_numpy()
    err = np.abs(r - data["y"].to_numpy())
    k = int(np.argmax(err))
    k_peak = int(np.argmax(r))
    exact = e.first_run("crpi_exact")
    du = (np.abs(e.data(exact)["u"].to_numpy() - data["u"].to_numpy())
          if exact is not None else np.full(1, np.nan))
    return {"du": float(du.max()), "du_median": float(np.median(du)),
            "du_t": float(t[int(np.argmax(du))]),
            "max": float(err[k]), "t": float(t[k] - t[0]), "r": float(r[k]),
            "after_peak_ms": 1e3 * float(t[k] - t[k_peak]),
            "first": float(err[0]), "first_20": float(err[:20].max()),
            "after_20": float(err[20:].max()),
            "r0": float(r[0]), "slope": float((r[1] - r[0]) / (t[1] - t[0])),
            "duration": float(t[-1] - t[0] + (t[1] - t[0])), "n": int(t.size),
            "join": str(pre.get("join", "value")), "ramp_s": float(pre.get("ramp_s", 0.0)),
            "hold_s": float(pre.get("hold_s", 0.0)),
            "slope_joined": float(pre.get("slope_joined", float("nan"))),
            "exponent": float(pre.get("exponent", float("nan"))),
            "rest": float(pre.get("rest", float("nan"))),
            "lag_s": _lag(meta)}


def _repeated(runs) -> dict:
    """The repeated triangle (beyond the paper): where the scored second triangle's largest
    error of :data:`PAPER_ROW` sits, counted from the reversal at 10 um it leaves."""
    e = runs.require("fig8_repeated", "the compensation paragraph")
    row = e.select(PAPER_ROW).iloc[0]
    data = e.data(str(row["run"]))
    scored = data["t"].to_numpy() >= float(row["window_start_s"]) - 1e-9
    d = data[scored].reset_index(drop=True)
    err = np.abs(d["r"].to_numpy() - d["y"].to_numpy())
    k = int(np.argmax(err))
    return {"t_ms": 1e3 * float(d["t"].iloc[k] - d["t"].iloc[0]), "r": float(d["r"].iloc[k]),
            "max": float(err[k]), "cycles": int(round(float(data["t"].iloc[-1]) / float(
                row["window_end_s"] - row["window_start_s"])))}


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
    # the rows compared with the paper: its experiment as printed; the repeated triangle apart
    c = comp[comp["protocol"] == "printed"].set_index("controller")
    rep = comp[comp["protocol"] == "repeated"].set_index("controller")
    red = float(c.loc[PAPER_ROW, "reduction_max_pct"])
    red_mean = float(c.loc[PAPER_ROW, "reduction_mean_pct"])
    pred = paper.reductions()
    best = c.drop(index="none")
    best_both = best.loc[[k for k in best.index if k.startswith("crpi")]]
    b_mean = best_both["reduction_mean_pct"].idxmax()
    b_max = best_both["reduction_max_pct"].idxmax()
    reached = (best_both.loc[b_mean, "reduction_mean_pct"] >= pred["mean_pct"]
               and best_both.loc[b_max, "reduction_max_pct"] >= pred["max_pct"])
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
    start, again = _printed(runs), _repeated(runs)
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
        "The paper's Fig. 8 is one triangle, z = 480 t + 10 up to 46 um at 0.075 s and back "
        "down to 10 um at 0.15 s, from 10 um at t = 0, after its identification from rest; it "
        f"prints no earlier triangle. Ours runs that experiment as printed: one triangle "
        f"({start['n']} samples, {start['duration']:g} s, all scored) from z_d(0) = "
        f"{start['r0']:g} um at {start['slope']:.0f} um/s. A pre-roll (not recorded; "
        f"{start['ramp_s']:g} s, the same controller) brings the twin from rest to "
        f"{start['r0']:g} um and joins the ramp at speed (`preroll.join: "
        f"{start['join']}`: z_d = rest + ({start['r0']:g} - rest) ((t + T) / T)^m for -T <= "
        f"t < 0, T = {start['ramp_s']:g} s, m = {start['exponent']:.3f}, from the twin's rest "
        f"output, {start['rest']:.3g} um, at zero velocity to the triangle's first value with "
        f"its slope, {start['slope_joined']:.0f} um/s; no hold, no reversal before it). The first "
        f"samples are the triangle's slope (error {start['first']:.3f} um at the first sample, "
        f"at most {start['first_20']:.3f} over the first 2 ms, {start['after_20']:.3f} after). "
        "The paper's Fig. 8 drives u and F (Fig. 8a, b); so does the row compared with it, "
        f"`{PAPER_ROW}` (a load share of 2 % of z_d commanded to the load, eq. 15; the voltage "
        "the rest, eqs. 14, 19-21). The rows `u_only` drive the voltage alone with F = 0. Every "
        "run sees the same sensor noise (`common_noise`), so the rows differ by the controllers "
        "alone. \"Without compensator\" is not defined by the paper; ours is u = "
        f"z_d / g, g the identified H1's gain from 0 to 50 V ({gain:.4f} um/V), F = 0.",
        "",
        "| reduction | paper (computed from its errors) | ours, `" + PAPER_ROW + "` | "
        "ours, best with u and F | ours, `" + PAPER_ROW + "`, repeated triangle (beyond the "
        "paper) |",
        "| :--- | ---: | ---: | ---: | ---: |",
        f"| mean error | {pred['mean_pct']:.1f} % | {red_mean:.1f} % | "
        f"{best_both.loc[b_mean, 'reduction_mean_pct']:.1f} % (`{b_mean}`) | "
        f"{rep.loc[PAPER_ROW, 'reduction_mean_pct']:.1f} % |",
        f"| max error | {pred['max_pct']:.1f} % | {red:.1f} % | "
        f"{best_both.loc[b_max, 'reduction_max_pct']:.1f} % (`{b_max}`) | "
        f"{rep.loc[PAPER_ROW, 'reduction_max_pct']:.1f} % |",
        "",
        f"The paper's \"about {paper.COMPENSATION['reduction_text_pct']:.0f} %\" is its mean "
        f"reduction (1 - {paper.COMPENSATION['with'][1]:g} / "
        f"{paper.COMPENSATION['without'][1]:g}); its max reduction is {pred['max_pct']:.1f} %. "
        + ("On the twin the paper's experiment as printed reaches both of the paper's "
           "reductions. " if reached else
           "On the twin the paper's experiment as printed does **not** reach the paper's "
           "reductions. ")
        + f"The largest error of `{PAPER_ROW}`, {start['max']:.3f} um, sits "
        f"{start['t']:.4f} s into the triangle (z_d = {start['r']:.1f} um, "
        f"{start['after_peak_ms']:.1f} ms after the reversal at the peak). The exact CRPI "
        f"inverse (`crpi_exact`): max {c.loc['crpi_exact', 'max_err']:.4f}, mean "
        f"{c.loc['crpi_exact', 'mean_err']:.4f} um; its voltage differs from the analytic one "
        f"by {start['du_median']:.3f} V (median; at most {start['du']:.2f} V, at t = "
        f"{start['du_t']:.4f} s). The twin's amplifier and mode lag the hysteresis by "
        f"{1e3 * start['lag_s']:.2f} ms, {start['lag_s'] * start['slope']:.2f} um on the "
        f"{start['slope']:.0f} um/s slopes.",
        "",
        "**Repeated triangle: beyond the paper.** `fig8_repeated.yaml` runs the triangle "
        + ("twice" if again["cycles"] == 2 else f"{again['cycles']} times")
        + " after a half-cosine pre-roll that halts at 10 um and scores "
        "the last, as a periodic triangle's steady state; the paper has no such run. There "
        f"`{PAPER_ROW}` reduces the mean error by {rep.loc[PAPER_ROW, 'reduction_mean_pct']:.1f} "
        f"% and the maximum by {rep.loc[PAPER_ROW, 'reduction_max_pct']:.1f} % (max "
        f"{rep.loc[PAPER_ROW, 'max_err']:.3f}, mean {rep.loc[PAPER_ROW, 'mean_err']:.3f} um). "
        "Why it is lower, measured: the scored triangle leaves the reversal at 10 um after 46 "
        f"um, and its largest error sits {again['t_ms']:.1f} ms after that reversal (z_d = "
        f"{again['r']:.1f} um). The paper's identification input, one half-sine 0 -> 50 -> 0 V "
        "from rest, has no reversal away from 0 V: the branch that leaves one is extrapolated "
        "by the PI family's Masing rule, which the twin's Preisach density (not a PI's) does "
        "not obey; the printed triangle leaves a rise from rest, the branch the identification "
        "saw. The exact static inverse of the twin's own hysteresis, known here, gets past the "
        "paper's numbers on the repeated triangle too; an identified PI-type model does not: "
        f"every variant is measured in {budget}.",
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
