"""The piezo section's part of the index (``reports/README.md``): our numbers from the tables
just written and the run folders, the paper's from :mod:`hystctl.report.piezo.paper`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hystctl.report.index import link, rel
from hystctl.report.piezo import paper
from hystctl.report.section import SectionResult, repo_root
from hystctl.report.tables import to_markdown

__all__ = ["index_part"]


def _peak_50v(model) -> float:
    u = 50 * np.sin(5 * np.pi * np.arange(2000) * 1e-4)
    return float(model.predict(u, dt=1e-4)[0].max())


def _start_of_max(runs) -> dict:
    """Where the analytic compensator's largest Fig. 8 error sits, and the pre-roll's hold."""
    e = runs.require("fig8", "the compensation paragraph")
    run = e.first_run("analytic")
    data = e.data(run)
    err = np.abs(data["r"].to_numpy() - data["y"].to_numpy())
    k = int(np.argmax(err))
    meta = e.meta(run)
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
    exact = e.first_run("exact")
    du = (np.abs(e.data(exact)["u"].to_numpy() - data["u"].to_numpy()) if exact is not None
          else np.full(1, np.nan))
    return {"du": float(du.max()), "du_median": float(np.median(du)),
            "du_t": float(data["t"].iloc[int(np.argmax(du))]),
            "max": float(err[k]), "t": float(data["t"].iloc[k]), "r": float(data["r"].iloc[k]),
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
    a_ratio = np.array(p["a"][1:]) / np.arange(1, 7)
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
    c = comp.set_index("controller")
    red = float(c.loc["analytic", "reduction_max_pct"])
    red_mean = float(c.loc["analytic", "reduction_mean_pct"])
    fit = (result.runs.identification("identify").fit or {}).get("parts", {})
    net_rows = []
    for method in ("lbfgs", "sdbp"):
        nfo = fit.get(f"network_{method}")
        if nfo:
            # no wall times here: they differ from run to run (benchmarks/ measures them)
            net_rows.append(f"| {method} | {nfo['rms_all']:.4f} | {nfo['max_all']:.4f} | "
                            f"{nfo['iterations']} |")
    start = _start_of_max(runs)
    m = models(runs)
    gain = float(m["rdpi"].predict(np.linspace(0, 50, 501), dt=1e-3)[0][-1] / 50)
    twin = link(repo_root() / "docs" / "piezo_twin.md", base, "docs/piezo_twin.md")
    budget = link(repo_root() / "docs" / "piezo_twin.md", base,
                  "docs/piezo_twin.md (Fig. 8's error budget)")
    L = [
        "## Piezo paper: CRPI model and inverse compensation (simulated twin)",
        "",
        f"Everything below runs on the piezo twin ({twin}): an amplifier roll-off, Bouc–Wen "
        "voltage and load hysteresis (not a PI-type model), a voltage/load coupling, a "
        "mechanical mode and sensor noise, calibrated to Fig. 4a and the peak of Table 2's PI. "
        "Work is in **the paper's displacement unit**, written `um` (see the "
        "inconsistencies below). Fitted: the twin's parameters (to Fig. 4a and Table 2's peak). "
        "Predicted: every model error, every compensation error, Table 2's identified weights.",
        "",
        "### The paper's inconsistencies, stated plainly",
        "",
        f"- **Units.** Table 1 gives a {paper.STROKE_UM:g} um open-loop stroke, but Table 2's "
        f"classical PI peaks at {peak_pi:.2f} \"um\" for u = 50 sin(5 pi t), and Fig. 8's "
        "triangle runs 10 -> 46 \"um\": the printed um cannot be micrometres of this actuator. "
        "We reproduce in the paper's unit (`um`).",
        f"- **Rate-dependent weights of Table 2.** With them the RDPI peaks at {peak_rd:.4g} for "
        f"the same input ({peak_rd / peak_pi:.0f} times the classical PI's); a_i / i = "
        f"{', '.join(f'{v:.4f}' for v in a_ratio)} (i = 2..7): a_i is almost exactly 3.22 i. "
        + (f"Their cumulative dynamic weights fail the invertibility check at "
           f"{', '.join(f'{r:+g}' for r in fails)} V/s (the identification input's largest rate "
           "is 785 V/s)." if fails else "They pass the invertibility check at +-785 V/s."),
        "- **Fig. 8's reference.** \"z = 480t + 82 on [0.075, 0.15]\" would jump from 46 to 118; "
        "only -480t + 82 is continuous: the reference is the triangle 10 -> 46 -> 10.",
        "",
        "### Table 2",
        "",
        f"The classical identification on the twin mode that *is* Table 2's PI recovers the "
        f"published weights to {mode_err:.1e} (acceptance: 1e-6). On the Bouc–Wen twin the "
        "identified weights differ from the paper's (a different actuator); the RDPI's slopes "
        "are four orders smaller than Table 2's.",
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
        "The other held-out runs move amplitude and frequency away from the identification's "
        "single 2.5 Hz loop; there the rate-dependent models need not win (table): their rate "
        "terms k_i du/dt p_i were fitted on one rate profile.",
        "",
        to_markdown(t3, digits=4),
        "",
        "Coupling network (eq. 8), both trainings on the same data (rms / max error over all "
        "coupling samples, um):",
        "",
        "| training | rms | max | iterations |",
        "| :--- | ---: | ---: | ---: |",
        *net_rows,
        "",
        "The time each training takes, and the steepest descent's error after as much time as "
        "L-BFGS took, are measured by `benchmarks/bench_network_training.py` (not here: wall "
        "times differ from run to run, the report does not).",
        "",
        "### Compensation (Fig. 8 triangle)",
        "",
        f"The triangle is recorded and scored as the paper's 0.15 s, after a pre-roll (not "
        f"recorded) that brings the twin to its first value, 10 um, with the same "
        f"controller; every run sees the same sensor noise (`common_noise`), so the rows differ "
        f"by the controllers alone. Reduction of the maximum error by the analytic compensator: "
        f"**{red:.1f} %** (paper 91 %; the issue's acceptance, >= 90 %, is **not met**), of the "
        f"mean error: {red_mean:.1f} %. Its largest error, {start['max']:.3f} um, sits at "
        f"t = {start['t']:.4f} s (z_d = {start['r']:.1f}): the start, where the pre-roll's hold "
        f"has left an offset ({start['hold']:+.3f} um on average over its last "
        f"{start['hold_ms']:.0f} ms: steady, not a start-up transient). The identified RDPI's "
        "zero-rate curve misses the twin's static curve there: on the paper's identification "
        "input (one 2.5 Hz half-sine from rest) the rate is a function of the voltage, so its "
        "offsets and slopes cannot be told apart; the input also stops at "
        f"{start['id_peak']:.1f} um, below the triangle's 46. Neither fix reaches 90 %, "
        "because what is left is the twin's dynamics: its amplifier and mode lag the "
        f"hysteresis by {1e3 * start['lag_s']:.2f} ms, {start['lag_s'] * 480:.2f} um on "
        "the 480 um/s slopes, which no static inverse removes (not even the exact inverse "
        "of the twin's own hysteresis) and eq. 6's rate terms only approximate. The error "
        f"budget, with every variant measured, is in {budget}."
        f" The exact CRPI inverse: max {c.loc['exact', 'max_err']:.4f}, mean "
        f"{c.loc['exact', 'mean_err']:.4f} against the analytic {c.loc['analytic', 'max_err']:.4f}"
        f" / {c.loc['analytic', 'mean_err']:.4f}"
        + (" (at least as good in the maximum)" if c.loc['exact', 'max_err']
           <= c.loc['analytic', 'max_err'] else " (worse in the maximum)")
        + ". The two differ only by where the coupling network is evaluated (the current or "
        "the previous voltage, and the rate estimate's target with or without it; the exact one "
        "inverts the model to 1e-13, `tests/test_piezo.py`): their voltages differ by "
        f"{start['du_median']:.3f} V (median; at most {start['du']:.2f} V, at t = "
        f"{start['du_t']:.4f} s), "
        "far below the model's own error on the twin (about 1 V at the start), so on the twin "
        "they tie to that order. "
        "Split rule (load share 2 %, "
        f"u and F both commanded, as the paper's Fig. 8a, b): max {c.loc['split', 'max_err']:.4f}"
        f", mean {c.loc['split', 'mean_err']:.4f}; with the exact inverse "
        f"{c.loc['split_exact', 'max_err']:.4f} / {c.loc['split_exact', 'mean_err']:.4f}."
        " \"Without compensator\" is not defined by the paper; ours is u = z_d / g, g the "
        f"identified H1's gain from 0 to 50 V ({gain:.4f} um/V).",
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
