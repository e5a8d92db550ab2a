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
            net_rows.append(f"| {method} | {nfo['rms_all']:.4f} | {nfo['max_all']:.4f} | "
                            f"{nfo['iterations']} | {nfo['seconds']:.2f} |")
    m = models(runs)
    gain = float(m["rdpi"].predict(np.linspace(0, 50, 501), dt=1e-3)[0][-1] / 50)
    twin = link(repo_root() / "docs" / "piezo_twin.md", base, "docs/piezo_twin.md")
    L = [
        "## Piezo paper: CRPI model and inverse compensation (simulated twin)",
        "",
        f"Everything below runs on the piezo twin ({twin}): an amplifier roll-off, Bouc–Wen "
        "voltage and load hysteresis (not a PI-type model), a voltage/load coupling, a "
        "mechanical mode and sensor noise, calibrated to Fig. 4a and the peak of Table 2's PI. "
        "Work is in **the paper's displacement unit**, written `paper_um` (see the "
        "inconsistencies below). Fitted: the twin's parameters (to Fig. 4a and Table 2's peak). "
        "Predicted: every model error, every compensation error, Table 2's identified weights.",
        "",
        "### The paper's inconsistencies, stated plainly",
        "",
        f"- **Units.** Table 1 gives a {paper.STROKE_UM:g} um open-loop stroke, but Table 2's "
        f"classical PI peaks at {peak_pi:.2f} \"um\" for u = 50 sin(5 pi t), and Fig. 8's "
        "triangle runs 10 -> 46 \"um\": the printed um cannot be micrometres of this actuator. "
        "We reproduce in the paper's unit (`paper_um`).",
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
        f"{held['pi']:.4f}, RDPI + H2 {held['rdpi']:.4f}, CRPI {held['crpi']:.4f} paper_um "
        + ("(CRPI <= RDPI <= PI holds)." if held["crpi"] <= held["rdpi"] <= held["pi"]
           else "(the ordering CRPI <= RDPI <= PI does NOT hold here)."),
        "The other held-out runs move amplitude and frequency away from the identification's "
        "single 2.5 Hz loop; there the rate-dependent models need not win (table): their rate "
        "terms k_i du/dt p_i were fitted on one rate profile.",
        "",
        to_markdown(t3, digits=4),
        "",
        "Coupling network (eq. 8), both trainings on the same data (rms / max error over all "
        "coupling samples, paper_um):",
        "",
        "| training | rms | max | iterations | seconds |",
        "| :--- | ---: | ---: | ---: | ---: |",
        *net_rows,
        "",
        "### Compensation (Fig. 8 triangle)",
        "",
        f"Reduction of the maximum error by the analytic compensator: {red:.1f} % (paper 91 %), "
        f"of the mean error: {red_mean:.1f} %. "
        + ("At least 90 %: met." if red >= 90 else
           "Below the 90 % target: the largest remaining error sits where the identified "
           "PI-type models (one major loop from rest) miss the Bouc–Wen twin's curve near 10 "
           "paper_um; a feedforward without feedback cannot remove it.")
        + f" The exact CRPI inverse: max {c.loc['exact', 'max_err']:.4f}, mean "
        f"{c.loc['exact', 'mean_err']:.4f} against the analytic {c.loc['analytic', 'max_err']:.4f}"
        f" / {c.loc['analytic', 'mean_err']:.4f}. Split rule (load share 2 %, u and F both "
        f"commanded): max {c.loc['split', 'max_err']:.4f}, mean {c.loc['split', 'mean_err']:.4f}."
        " \"Without compensator\" is not defined by the paper; ours is u = z_d / g, g the "
        f"identified H1's gain from 0 to 50 V ({gain:.4f} paper_um/V).",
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
