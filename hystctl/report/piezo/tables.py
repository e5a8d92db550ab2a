"""The piezo section's tables: Table 2 (identified parameters), Table 3 (model errors on held-out
Case 1 / Case 2 runs, with the PI -> RDPI -> CRPI ordering) and the compensation errors.

Every number of ours is computed here from the run folders: the identified model files and
the held-out runs' ``data.csv`` (the models predict ``y(k+1)``, the paper's z, from ``u(k),
F(k)``, the pairs they were identified on). The paper's numbers come from
:mod:`hystctl.report.piezo.paper`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hystctl.errors import DataError
from hystctl.report.piezo import paper
from hystctl.report.rundata import RunSet
from hystctl.report.section import TableDef
from hystctl.report.tables import Block

__all__ = ["models", "model_errors", "table2", "table3", "compensation", "TABLES", "DT",
           "PAPER_ROW", "PROTOCOLS"]

#: sample time of every piezo experiment [s]
DT = 1e-4
NA = float("nan")


def models(runs: RunSet, name: str = "identify") -> dict:
    """``{"pi", "rdpi", "h2", "crpi"}`` model objects of an identification folder."""
    from hystctl.files.modelfile import load_model

    folder = runs.folder / name
    if not (folder / "model.yaml").is_file():
        raise DataError(f"{folder / 'model.yaml'}: the {name} identification is missing")
    return {k: load_model(folder / f"{'model' if k == 'crpi' else k}.yaml")
            for k in ("pi", "rdpi", "h2", "crpi")}


#: samples at the start of a held-out run left out of ``max_err_late`` (2 ms): the models'
#: first predictions start from rest with no rate history, a spike of the start
SKIP = 20


def _errors(z: np.ndarray, z_hat: np.ndarray) -> tuple[float, float, float, float]:
    e = np.abs(z - z_hat)
    return float(e.max()), float(e.min()), float(e.mean()), float(e[SKIP:].max())


def model_errors(m: dict, data: pd.DataFrame) -> dict[str, tuple[float, float, float, float]]:
    """(max, min, mean, max after the first :data:`SKIP` samples) |z - model| of each
    comparison model on one run's data.

    ``pi`` / ``rdpi``: ``H1 + H2`` with the classical or rate-dependent ``H1``; ``crpi``: the
    full eq. 9 with the coupling network; ``h1_pi`` / ``h1_rdpi``: ``H1`` alone (the paper's
    Case 1 models). Pairs ``(u(k), F(k)) -> z(k + 1)``.
    """
    from hystctl.models import CRPIModel

    u = data["u"].to_numpy()
    F = data["F"].to_numpy()
    z = data["y"].to_numpy()[1:]
    x = np.column_stack([u, F])
    crpi = m["crpi"]
    out = {}
    for key, model in (("pi", CRPIModel(h1=m["pi"], h2=m["h2"])),
                       ("rdpi", CRPIModel(h1=m["rdpi"], h2=m["h2"])),
                       ("crpi", crpi)):
        out[key] = _errors(z, model.predict(x, dt=DT)[0][:-1])
    for key in ("pi", "rdpi"):
        out[f"h1_{key}"] = _errors(z, m[key].predict(u, dt=DT)[0][:-1])
    return out


def table2(runs: RunSet) -> pd.DataFrame:
    """Table 2: identified thresholds and weights beside the paper's, per operator.

    Columns: ``i, r, paper_w, ours_w, table2_mode_w, table2_mode_err`` (the classical fit on the
    Table-2-PI twin mode and its difference from the published weight), ``paper_k, ours_k,
    paper_a, ours_a`` (the rate-dependent PI's slopes and offsets). Units: w, a in
    um / V; k in um s / V^2.
    """
    ours = models(runs)
    mode = models(runs, "table2_pi")
    p = paper.TABLE2
    pi, rd, t2 = ours["pi"], ours["rdpi"], mode["pi"]
    rows = []
    for i, r in enumerate(p["r"]):
        rows.append({"i": i + 1, "r": r, "paper_w": p["w"][i], "ours_w": float(pi.weights[i]),
                     "table2_mode_w": float(t2.weights[i]),
                     "table2_mode_err": float(t2.weights[i] - p["w"][i]),
                     "paper_k": p["k"][i], "ours_k": float(rd.slopes[i]),
                     "paper_a": p["a"][i], "ours_a": float(rd.weights[i])})
    rows.append({"i": 0, "r": NA, "paper_w": NA, "ours_w": float(pi.bias),
                 "table2_mode_w": float(t2.bias), "table2_mode_err": float(t2.bias),
                 "paper_k": NA, "ours_k": NA, "paper_a": NA, "ours_a": float(rd.bias)})
    return pd.DataFrame(rows)


def table3(runs: RunSet) -> pd.DataFrame:
    """Table 3 and the held-out ordering: model errors on every Case 1 and Case 2 run.

    Rows ``case, run, conditions, model`` with ``max_err, max_err_late, min_err, mean_err``
    (um; ``max_err_late`` leaves out the first :data:`SKIP` samples) and the
    paper's Table 3 values where the paper gives them (the RDPI on Case 1 and the CRPI on
    Case 2, the paper's conditions: run 000 of each).
    """
    m = models(runs)
    rows = []
    for case, keys in (("case1", ("h1_pi", "h1_rdpi")), ("case2", ("pi", "rdpi", "crpi"))):
        e = runs.require(case, "Table 3")
        for _, srow in e.summary.iterrows():
            run = str(srow["run"])
            data = e.data(run)
            cond = _conditions(data)
            errs = model_errors(m, data)
            for key in keys:
                pub = (NA, NA, NA)
                if run.startswith("000") and (case, key) in (("case1", "h1_rdpi"),
                                                              ("case2", "crpi")):
                    pub = paper.TABLE3["rdpi" if case == "case1" else "crpi"]
                mx, mn, me, late = errs[key]
                rows.append({"case": case, "run": run, "conditions": cond, "model": key,
                             "max_err": mx, "max_err_late": late, "min_err": mn,
                             "mean_err": me,
                             "paper_max": pub[0], "paper_min": pub[1], "paper_mean": pub[2]})
    return pd.DataFrame(rows)


def _conditions(data: pd.DataFrame) -> str:
    """``u A V, F B N, f Hz``; runs away from the paper's conditions (50 V; 0 or 60 N; 2.5 Hz)
    are marked as beyond the paper."""
    t = data["t"].to_numpy()
    u, F = data["u"].to_numpy(), data["F"].to_numpy()
    f = 0.5 / (t[-1] + (t[1] - t[0]))
    paper_like = (round(u.max()) == paper.TEXT["identification_amplitude_v"]
                  and round(F.max()) in (0, 60)
                  and abs(f - paper.TEXT["identification_frequency_hz"]) < 1e-9)
    return f"u {u.max():.0f} V, F {F.max():.0f} N, {f:g} Hz" + (
        "" if paper_like else " (beyond the paper)")


#: the Fig. 8 row set beside the paper's: u and F both compensated (the paper's Fig. 8a, b)
PAPER_ROW = "crpi"

#: the Fig. 8 experiments, ``protocol -> (run folder, label)``: the paper's experiment as
#: printed (one triangle from 10 um, entered at speed after the pre-roll; the rows compared
#: with the paper) and the triangle repeated, its second scored (beyond the paper: the paper
#: prints no earlier triangle)
PROTOCOLS = {
    "printed": ("fig8", "Fig. 8 as printed: one triangle, entered at speed"),
    "repeated": ("fig8_repeated", "repeated triangle: beyond the paper (the second scored)"),
}


def compensation(runs: RunSet) -> pd.DataFrame:
    """The Fig. 8 triangle: max and mean |z_d - z| per protocol and controller, the reductions
    against the same protocol's ``none``.

    The paper's errors stand beside the printed experiment's ``none`` (without compensator)
    and :data:`PAPER_ROW` (u and F both compensated, as its Fig. 8); its reductions, computed
    from its printed errors (:func:`hystctl.report.piezo.paper.reductions`), beside
    :data:`PAPER_ROW`'s: mean against mean, max against max. The repeated triangle
    (:data:`PROTOCOLS`) has no paper column: the paper has no such run.
    """
    red = paper.reductions()
    rows = []
    for protocol, (name, _) in PROTOCOLS.items():
        e = runs.require(name, "the compensation table")
        s = e.summary.set_index("controller")
        if "none" not in s.index:
            raise DataError(f"{e.folder}: the {name} experiment has no 'none' run")
        base_max, base_mean = float(s.loc["none", "max_abs"]), float(s.loc["none", "mean_abs"])
        printed = protocol == "printed"
        for ctrl, row in s.iterrows():
            mx, me = float(row["max_abs"]), float(row["mean_abs"])
            pub = paper.COMPENSATION["without" if ctrl == "none" else "with"] \
                if printed and ctrl in ("none", PAPER_ROW) else (NA, NA)
            paper_row = printed and ctrl == PAPER_ROW
            rows.append({"protocol": protocol, "controller": ctrl, "max_err": mx,
                         "mean_err": me,
                         "reduction_max_pct": 100 * (1 - mx / base_max),
                         "reduction_mean_pct": 100 * (1 - me / base_mean),
                         "paper_max": pub[0], "paper_mean": pub[1],
                         "paper_reduction_max_pct": red["max_pct"] if paper_row else NA,
                         "paper_reduction_mean_pct": red["mean_pct"] if paper_row else NA})
    return pd.DataFrame(rows)


def _f(v, fmt=".4f"):
    if not np.isfinite(v):
        return NA
    text = format(v, fmt)
    # a number that rounds to zero is written without its sign: the sign of rounding noise
    # (a recovered weight's error, 1e-16) varies with the CPU, the published digits must not
    return text.lstrip("-") if float(text) == 0 else text


def _table2_blocks(t: pd.DataFrame) -> list[Block]:
    d = pd.DataFrame({
        "i": [str(i) if i else "bias" for i in t["i"]],
        "r [V]": [_f(v, "g") for v in t["r"]],
        "PI w paper": [_f(v, ".6f") for v in t["paper_w"]],
        "PI w ours (twin)": [_f(v, ".6f") for v in t["ours_w"]],
        "PI w ours (Table-2 mode)": [_f(v, ".6f") for v in t["table2_mode_w"]],
        # a recovered weight's error is rounding noise (1e-16; its digits vary with the CPU):
        # shown at the weights' own precision
        "mode - paper": [_f(v, ".6f") for v in t["table2_mode_err"]],
        "RDPI k paper": [_f(v, ".6f") for v in t["paper_k"]],
        "RDPI k ours": [_f(v, ".3e") for v in t["ours_k"]],
        "RDPI a paper": [_f(v, ".6f") for v in t["paper_a"]],
        "RDPI a ours": [_f(v, ".6f") for v in t["ours_a"]],
    })
    return [Block("Table 2: identified parameters (um, V, s)", "tab:piezo-table2", d)]


MODEL_LABELS = {"h1_pi": "classical PI", "h1_rdpi": "rate-dependent PI", "pi": "PI + H2",
                "rdpi": "RDPI + H2", "crpi": "CRPI (RDPI + H2 + lambda)"}


def _table3_blocks(t: pd.DataFrame) -> list[Block]:
    d = pd.DataFrame({
        "case": t["case"], "run": t["conditions"],
        "model": [MODEL_LABELS[k] for k in t["model"]],
        "max ours": [_f(v) for v in t["max_err"]],
        "max ours after 2 ms": [_f(v) for v in t["max_err_late"]],
        "max paper": [_f(v) for v in t["paper_max"]],
        "min ours": [_f(v, ".2e") for v in t["min_err"]],
        "min paper": [_f(v, ".2e") for v in t["paper_min"]],
        "mean ours": [_f(v) for v in t["mean_err"]],
        "mean paper": [_f(v) for v in t["paper_mean"]],
    })
    return [Block("Table 3: model errors on held-out runs (um)", "tab:piezo-table3", d)]


def _comp_blocks(t: pd.DataFrame) -> list[Block]:
    d = pd.DataFrame({
        "experiment": [PROTOCOLS[p][1] for p in t["protocol"]],
        "controller": t["controller"],
        "max ours": [_f(v) for v in t["max_err"]], "max paper": [_f(v) for v in t["paper_max"]],
        "mean ours": [_f(v) for v in t["mean_err"]],
        "mean paper": [_f(v) for v in t["paper_mean"]],
        "max reduction ours [%]": [_f(v, ".1f") for v in t["reduction_max_pct"]],
        "max reduction paper [%]": [_f(v, ".1f") for v in t["paper_reduction_max_pct"]],
        "mean reduction ours [%]": [_f(v, ".1f") for v in t["reduction_mean_pct"]],
        "mean reduction paper [%]": [_f(v, ".1f") for v in t["paper_reduction_mean_pct"]],
    })
    return [Block("Fig. 8 triangle: errors with and without the compensator (um)",
                  "tab:piezo-compensation", d)]


#: the section's tables, with (atol, rtol) in the columns' units (um, V, %). The runs are
#: seeded and every fit is run to its minimum (the coupling network too:
#: hystctl.identify.network), so two OpenBLAS kernels agree to about 1e-9 relative
#: (tests/golden/README.md has the measured spread); the compensation table's errors come from
#: the runs' summary.csv, written with 6 significant digits, so they are compared to one unit
#: in that last digit.
TABLES: tuple[TableDef, ...] = (
    TableDef("table2", table2, _table2_blocks, ("i",),
             {**{c: (1e-6, 1e-6) for c in ("ours_w", "ours_a", "table2_mode_w")},
              "ours_k": (1e-9, 1e-6), "table2_mode_err": (1e-6, 0.0)}),
    TableDef("table3", table3, _table3_blocks, ("case", "run", "model"),
             {c: (1e-9, 1e-6) for c in ("max_err", "max_err_late", "min_err", "mean_err")}),
    TableDef("compensation", compensation, _comp_blocks, ("protocol", "controller"),
             {c: (1e-9, 1e-5) for c in ("max_err", "mean_err", "reduction_max_pct",
                                        "reduction_mean_pct")}),
)
