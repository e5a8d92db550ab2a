"""Reproducible calibration of the DEA twin: Table I when identified, the DIHC column of Table II.

The twin is the actuator whose identification *by the paper's procedure* returns the paper's
Table I, and whose DIHC tracking errors are the paper's DIHC column. Three steps, every one
seeded and deterministic:

1. **The internal MPIM, by fixed point** (:func:`calibrate_mpim`). The twin's hysteresis is
   the exact inverse of an internal MPIM. Identify the twin's output exactly as the report does
   (``experiments/dea/identify.yaml``: three eq. 1 staircases at 0.1 Hz, the stable region,
   linear least squares, :func:`hystctl.engine.track.identify_model`), compare the identifiable
   parameters (a2..a5, g1, g2 + a1, g3) with Table I, shift the internal model by the
   difference, repeat (at least :data:`MIN_ROUNDS` rounds, until within
   :data:`FIXED_POINT_TOL`; the map is nearly the identity plus an offset from creep and
   dynamics, so each round shrinks the error several fold). ``a1`` of the internal model stays
   Table I's: only ``g2 + a1`` is identifiable.
2. **Creep and mode, together, on the DIHC column's e_rms and e_m** (:func:`search`): a grid
   over creep fraction x creep time constant x mode frequency x damping, each candidate with
   its own fixed-point internal MPIM, so the DIHC controller identified on it is Table I;
   cost: mean over the ten frequencies of ``log(ours / paper)^2`` of e_rms and of e_m.
3. **The sensor noise on one cell**, DIHC+PI e_rms at 0.1 Hz (:func:`fit_noise`).

Then the whole table (none, DIHC, DIHC+PI, PI alone) on the calibrated twin: the DIHC+PI
column except its 0.1 Hz cell, and PI alone, are *predictions*.

``--check`` recomputes step 1 with the twin's defaults and exits 1 when the documented
numbers (the internal MPIM in ``hystctl/plants/dea_twin.py``, Table I within 0.01) moved.
``--chase`` tries the extra error sources of docs/twin.md (a second creep time constant, a
fast viscoelastic branch, an output lag), each calibrated on the DIHC column only, and prints
what each *predicts* for DIHC+PI. ``--pi-units`` prints PI-only e_m at 0.1 Hz for the gain
readings of docs/twin.md. ``--fig4`` evaluates the two resonances of DEA Fig. 4.

Usage (``nice -n 10``, ``OPENBLAS_NUM_THREADS=1``)::

    .venv/bin/python scripts/calibrate_twin.py --check    # step 1 with the defaults, ~1 min
    .venv/bin/python scripts/calibrate_twin.py --table    # Table II with the defaults
    .venv/bin/python scripts/calibrate_twin.py            # steps 1-3 + table, ~15 min
    .venv/bin/python scripts/calibrate_twin.py --chase    # the extra error sources, ~10 min
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.controllers import make_controller
from hystctl.engine.track import identify_model, preroll
from hystctl.errors import HystctlError
from hystctl.loop import simulate
from hystctl.metrics.tracking import score
from hystctl.models import MPIM, TABLE_I
from hystctl.plants import DEATwin
from hystctl.signals import sine, time_vector
from hystctl.spec.load import load_spec

DT = 1e-3
FREQS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
DURATION = 60.0
PREROLL = {"ramp": 2.0, "hold": 30.0}
SEED = 2024
#: fixed-point rounds: at least MIN_ROUNDS, then until every identifiable parameter is within
#: FIXED_POINT_TOL of Table I (at most MAX_ROUNDS; a strong creep converges more slowly)
MIN_ROUNDS = 3
MAX_ROUNDS = 10
FIXED_POINT_TOL = 2e-4
IDENTIFY_SPEC = Path(__file__).resolve().parents[1] / "experiments" / "dea" / "identify.yaml"
#: the acceptance of issue-level Table I: every identifiable parameter within this of the paper
TABLE_I_TOL = 0.01

#: DEA paper, Table II: e_rms / e_m in % (without controller, DIHC, DIHC+PI)
PAPER = pd.DataFrame(
    {
        "frequency_hz": FREQS,
        "none_e_rms": [27.04, 27.38, 27.63, 27.19, 27.52, 27.33, 27.55, 28.38, 27.36, 27.52],
        "none_e_m": [38.14, 38.50, 38.79, 38.71, 39.25, 39.56, 39.79, 40.40, 40.47, 40.63],
        "feedforward_e_rms": [1.73, 1.53, 1.59, 1.85, 1.98, 1.94, 1.98, 1.86, 1.95, 2.93],
        "feedforward_e_m": [4.75, 4.34, 4.41, 4.95, 5.07, 5.03, 5.06, 4.71, 4.85, 6.61],
        "combined_e_rms": [0.19, 0.37, 0.74, 1.16, 1.38, 1.33, 1.64, 1.86, 1.80, 0.92],
        "combined_e_m": [1.24, 1.36, 1.81, 2.53, 3.02, 2.98, 3.65, 3.86, 3.95, 2.48],
    }
)

#: the joint creep x mode grid. Bounds are physical priors from the paper's text (docs/twin.md):
#: creep "dominates the first few cycles and then becomes ignorable" (5-10 s); the sweep's
#: amplitude falls rapidly beyond 4.5 Hz (mode <= 5 Hz); damping >= 0.10 (lighter makes the
#: paper's own PI ring on the twin, against Fig. 12)
GRID = {
    "creep_fraction": [0.08, 0.10, 0.12],
    "creep_tau": [5.0, 7.5, 10.0],
    "mode_hz": [4.5, 5.0],
    "mode_zeta": [0.10, 0.20, 0.30],
}
#: sensor noise candidates (fraction of y_range), fitted on the 0.1 Hz DIHC+PI e_rms
NOISE_GRID = [0.0004, 0.0005, 0.0006, 0.0007, 0.0008, 0.0009, 0.0010, 0.0011, 0.0012,
              0.0014, 0.0016]

#: the noise the first creep x mode search runs with (the previous calibration's); the noise is
#: then fitted and the search run again with it
START_NOISE = 0.0011

#: the extra error sources of ``--chase``: each a grid of the element's own parameters, added
#: to the calibrated twin (the creep and mode of the defaults), scored on the DIHC column only
CHASE = {
    # a slower second time constant (20 s and more) is refused by the paper's own procedure:
    # the staircase response still drifts after three staircases (no stable region)
    "second creep time constant": {"creep2_fraction": [0.02, 0.04, 0.06],
                                   "creep2_tau": [1.0, 2.0, 10.0]},
    "fast viscoelastic branch (rate-dependent)": {"creep2_fraction": [0.02, 0.04, 0.08],
                                                  "creep2_tau": [0.05, 0.1, 0.3]},
    "output lag": {"lag_tau": [0.005, 0.01, 0.02, 0.04]},
}

#: the two-resonance twin of DEA Fig. 4 (1.5 Hz and 3.0 Hz): dampings and the second's weight
FIG4_GRID = {
    "mode_zeta": [0.1, 0.2, 0.4],
    "mode2_zeta": [0.1, 0.2, 0.4],
    "mode2_fraction": [0.2, 0.5, 0.8],
}

#: PI gain factors of docs/twin.md: the readings of the paper's 0.4 + 4/s in our normalized
#: units (1: normalized error -> normalized voltage; 5/3: mm -> kV at y_range 5 mm; ...)
PI_FACTORS = {"1/3": 1 / 3, "1/2": 1 / 2, "1": 1.0, "5/3": 5 / 3, "10/3": 10 / 3}


# -- step 1: the internal MPIM -------------------------------------------------------------------
def identifiable(m: MPIM) -> np.ndarray:
    """``[a2, a3, a4, a5, g1, g2 + a1, g3]`` of an MPIM with thresholds 0, 0.1, 0.2, 0.4, 0.9."""
    a = np.asarray(m.weights, dtype=float)
    g = np.asarray(m.poly, dtype=float)
    return np.concatenate([a[1:], [g[0], g[1] + a[0], g[2]]])


IDENTIFIABLE = ("a2", "a3", "a4", "a5", "g1", "g2 + a1", "g3")
TARGET = identifiable(TABLE_I)


def identify(twin: DEATwin) -> MPIM:
    """The inverse MPIM identified from ``twin`` exactly as ``hystctl report`` does
    (``experiments/dea/identify.yaml``: its seed, staircases, stable region and fit)."""
    return identify_model(load_spec(IDENTIFY_SPEC), plant=twin).model_


def shifted(m: MPIM, d: np.ndarray) -> MPIM:
    """``m`` with ``d`` (in :func:`identifiable` order) added; the ``g2 + a1`` part goes to
    ``g2``, ``a1`` is kept."""
    w = np.asarray(m.weights, dtype=float).copy()
    g = np.asarray(m.poly, dtype=float).copy()
    w[1:] += d[:4]
    g += d[4:]
    return replace(m, weights=w, poly=g, notes="DEA twin internal MPIM (fixed-point calibrated)")


def calibrate_mpim(params: dict, start: MPIM = TABLE_I, max_rounds: int = MAX_ROUNDS):
    """Fixed point: the internal MPIM whose identified model is Table I.

    Returns the internal model, the largest |identified - Table I| of every identification
    (the first: of ``start``; the last: of the returned model) and the last identified
    parameters (:func:`identifiable` order).
    """
    internal = start
    got = identifiable(identify(DEATwin(model=internal, **params)))
    errors = [float(np.max(np.abs(got - TARGET)))]
    for k in range(max_rounds):
        if k >= MIN_ROUNDS and errors[-1] <= FIXED_POINT_TOL:
            break
        internal = shifted(internal, TARGET - got)
        got = identifiable(identify(DEATwin(model=internal, **params)))
        errors.append(float(np.max(np.abs(got - TARGET))))
    return internal, errors, got


# -- step 2: tracking -----------------------------------------------------------------------------
def track(twin: DEATwin, kind: str, f: float, model=None, seed: int = SEED, **params) -> dict:
    """Pre-roll, then 60 s at ``f`` Hz; e_rms, e_m of the last cycle (% of the range) and
    whether the run reached periodic steady state."""
    slow = max(twin.creep_tau, twin.creep2_tau if twin.creep2_fraction > 0 else 0.0)
    t = time_vector(max(DURATION, 12.0 * slow), DT)
    r_n = sine(t, amplitude=0.4, offset=0.5, frequency=f, phase=-np.pi / 2)
    nz = twin.normalization
    c = make_controller(kind, model=model, dt=DT, limits=twin.limits, normalization=nz, **params)
    r = nz.y_from_n(r_n)
    pre = {**PREROLL, "hold": max(PREROLL["hold"], 6.0 * slow)}
    state, _ = preroll(twin, c, r, DT, seed=seed, **pre)
    res, _ = simulate(twin, c, r, DT, seed=seed, state=state)
    s = score(res.t, res.r_n, res.y_n, frequency=f, cycles="last")
    return {"e_rms": s["e_rms_pct"], "e_m": s["e_m_pct"], "steady": s["steady"]}


def column(twin: DEATwin, model: MPIM, kind: str = "feedforward", **kw) -> pd.DataFrame:
    """e_rms, e_m at every Table II frequency for one controller."""
    rows = [track(twin, kind, f, model, **kw) for f in FREQS]
    return pd.DataFrame(rows, index=list(FREQS))


def cost(col: pd.DataFrame, kind: str = "feedforward") -> float:
    """Mean squared log-ratio to the paper's column, e_rms and e_m together."""
    p_rms = PAPER[f"{kind}_e_rms"].to_numpy()
    p_m = PAPER[f"{kind}_e_m"].to_numpy()
    return float(np.mean(np.log(col["e_rms"].to_numpy() / p_rms) ** 2)
                 + np.mean(np.log(col["e_m"].to_numpy() / p_m) ** 2)) / 2.0


def evaluate(params: dict) -> dict:
    """A candidate twin: its fixed-point internal MPIM, its DIHC column and cost (infinite,
    with the reason, when the paper's procedure refuses the twin or no increasing internal
    MPIM gives Table I)."""
    try:
        internal, errors, _ = calibrate_mpim(params)
    except HystctlError as exc:
        return {**params, "cost": np.inf, "table_i_err": np.nan, "ff_rms_ratio": "-",
                "ff_m_ratio": "-", "_model": None, "refused": exc.message[-90:]}
    twin = DEATwin(model=internal, **params)
    ff = column(twin, TABLE_I)
    return {**params, "cost": cost(ff), "table_i_err": errors[-1],
            "ff_rms_ratio": "-".join(f"{v:.2f}" for v in (
                (ff["e_rms"] / PAPER["feedforward_e_rms"].to_numpy()).agg(["min", "max"]))),
            "ff_m_ratio": "-".join(f"{v:.2f}" for v in (
                (ff["e_m"] / PAPER["feedforward_e_m"].to_numpy()).agg(["min", "max"]))),
            "_model": internal}


def search(noise_std: float) -> tuple[dict, pd.DataFrame]:
    """Every candidate of :data:`GRID` with ``noise_std``; the best and the sorted list."""
    rows = []
    keys = list(GRID)
    for values in itertools.product(*(GRID[k] for k in keys)):
        p = {**dict(zip(keys, values, strict=True)), "noise_std": noise_std}
        rows.append(evaluate(p))
        print(f"  {values}: cost {rows[-1]['cost']:.4f}, Table I within "
              f"{rows[-1]['table_i_err']:.1e}", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows).sort_values("cost").reset_index(drop=True)
    best = {k: df.loc[0, k] for k in [*keys, "noise_std"]}
    return best, df


def fit_noise(params: dict, model: MPIM) -> tuple[float, pd.DataFrame]:
    """The sensor noise whose 0.1 Hz DIHC+PI e_rms is nearest the paper's 0.19 % (the one
    fitted cell of that column: at 0.1 Hz the combined error is mostly the noise's floor)."""
    target = float(PAPER.loc[0, "combined_e_rms"])
    rows = []
    for sigma in NOISE_GRID:
        twin = DEATwin(model=model, **{**params, "noise_std": sigma})
        e = track(twin, "combined", 0.1, TABLE_I, kp=0.4, ki=4.0)
        rows.append({"noise_std": sigma, "combined_0.1_e_rms": e["e_rms"],
                     "log_ratio": abs(np.log(e["e_rms"] / target))})
    df = pd.DataFrame(rows)
    return float(df.loc[df["log_ratio"].idxmin(), "noise_std"]), df


def table(twin: DEATwin, model: MPIM | None = None) -> pd.DataFrame:
    """Every controller of Table II (and PI alone) on ``twin``, the paper's values beside."""
    model = identify(twin) if model is None else model
    rows = []
    for f in FREQS:
        row = {"frequency_hz": f}
        for label, kind, kw in (
            ("none", "none", {"map": "no_bias"}),
            ("feedforward", "feedforward", {}),
            ("combined", "combined", {"kp": 0.4, "ki": 4.0}),
            ("pi", "pi", {"kp": 0.4, "ki": 4.0}),
        ):
            e = track(twin, kind, f, model if kind in ("feedforward", "combined") else None,
                      **kw)
            row[f"{label}_e_rms"], row[f"{label}_e_m"] = e["e_rms"], e["e_m"]
            row[f"{label}_steady"] = e["steady"]
        rows.append(row)
    return pd.DataFrame(rows).merge(PAPER, on="frequency_hz", suffixes=("", "_paper"))


def markdown(df: pd.DataFrame) -> str:
    """Table II, ours beside the paper's (e_rms / e_m in %)."""
    head = ("| f [Hz] | none (no bias) | DIHC | DIHC paper | DIHC+PI | DIHC+PI paper | PI only |"
            "\n|---|---|---|---|---|---|---|\n")

    def pair(r, p, suffix=""):
        return f"{r[p + '_e_rms' + suffix]:.2f} / {r[p + '_e_m' + suffix]:.2f}"

    return head + "\n".join(
        f"| {r.frequency_hz:.1f} | {pair(r, 'none')} | {pair(r, 'feedforward')} | "
        f"{pair(r, 'feedforward', '_paper')} | {pair(r, 'combined')} | "
        f"{pair(r, 'combined', '_paper')} | {pair(r, 'pi')} |" for _, r in df.iterrows())


def twin_params(twin: DEATwin) -> dict:
    """The twin's linear-stage and noise parameters (everything but the MPIM)."""
    d = twin.to_dict()
    return {k: d[k] for k in ("creep_fraction", "creep_tau", "mode_hz", "mode_zeta",
                              "creep2_fraction", "creep2_tau", "lag_tau", "noise_std")}


# -- the modes of operation ------------------------------------------------------------------------
def check() -> int:
    """Step 1 with the twin's defaults: the documented internal MPIM must give Table I."""
    twin = DEATwin()
    got = identifiable(identify(twin))
    print("identified from DEATwin() by experiments/dea/identify.yaml (fitted on the twin's "
          "staircase):")
    for name, p, o in zip(IDENTIFIABLE, TARGET, got, strict=True):
        print(f"  {name:8s} paper {p:+.4f}  identified {o:+.4f}  diff {o - p:+.5f}")
    worst = float(np.max(np.abs(got - TARGET)))
    internal, errors, _ = calibrate_mpim(twin_params(twin))
    moved = float(np.max(np.abs(identifiable(internal) - identifiable(twin.model))))
    print(f"largest |identified - Table I| = {worst:.5f} (tolerance {TABLE_I_TOL})")
    print("fixed point from Table I: |identified - Table I| per round "
          + ", ".join(f"{e:.5f}" for e in errors)
          + f"; internal MPIM moved by {moved:.2e} from the documented one")
    ok = worst <= TABLE_I_TOL and moved <= 1e-6
    print("OK" if ok else "FAILED: the documented numbers moved (update dea_twin.py and "
          "docs/twin.md, or find why)")
    return 0 if ok else 1


def chase(base: DEATwin) -> pd.DataFrame:
    """Each extra error source on the calibrated twin, its parameters calibrated on the DIHC
    column alone (with the internal MPIM recalibrated), then DIHC+PI predicted."""
    params = twin_params(base)
    rows = []
    candidates = [("calibrated twin (none added)", {})]
    for name, grid in CHASE.items():
        keys = list(grid)
        best = None
        for values in itertools.product(*(grid[k] for k in keys)):
            extra = dict(zip(keys, values, strict=True))
            ev = evaluate({**params, **extra})
            print(f"  {name} {extra}: DIHC cost {ev['cost']:.4f} {ev.get('refused', '')}",
                  file=sys.stderr, flush=True)
            if best is None or ev["cost"] < best[1]["cost"]:
                best = (extra, ev)
        candidates.append((name, best[0]))
    for name, extra in candidates:
        p = {**params, **extra}
        internal, errors, _ = calibrate_mpim(p)
        twin = DEATwin(model=internal, **p)
        ff = column(twin, TABLE_I)
        cb = column(twin, TABLE_I, "combined", kp=0.4, ki=4.0)
        ratio = cb["e_rms"].to_numpy() / PAPER["combined_e_rms"].to_numpy()
        mid = slice(2, 9)  # 0.3-0.9 Hz: where the calibrated twin misses
        rows.append({
            "element": name, "parameters": extra or "-",
            "DIHC cost (fitted)": cost(ff),
            "DIHC+PI cost (predicted)": cost(cb, "combined"),
            "DIHC+PI/paper 0.3-0.9 Hz (predicted)":
                f"{ratio[mid].min():.2f}-{ratio[mid].max():.2f}",
            "DIHC+PI/paper 1 Hz": f"{ratio[-1]:.2f}",
            "ordering holds": bool((cb["e_rms"] < ff["e_rms"]).all()),
            "e_m/e_rms DIHC": f"{(ff['e_m'] / ff['e_rms']).mean():.2f}",
        })
    return pd.DataFrame(rows)


def pi_units(twin: DEATwin) -> pd.DataFrame:
    """PI-only e_m at 0.1 Hz for each gain reading of :data:`PI_FACTORS`."""
    rows = []
    for label, k in PI_FACTORS.items():
        e = track(twin, "pi", 0.1, None, kp=0.4 * k, ki=4.0 * k)
        rows.append({"factor": label, "kp": 0.4 * k, "ki": 4.0 * k, "e_rms": e["e_rms"],
                     "e_m": e["e_m"], "steady": e["steady"]})
    return pd.DataFrame(rows)


def fig4(base: DEATwin) -> pd.DataFrame:
    """The modes of DEA Fig. 4 against the DIHC column: one mode at the Remark's natural
    frequency (3 Hz) and the two resonances (1.5 and 3.0 Hz) over :data:`FIG4_GRID`, each with
    its fixed-point internal MPIM (Table I identified), the calibrated creep and noise."""
    params = {k: v for k, v in twin_params(base).items() if k not in ("mode_hz", "mode_zeta")}
    cands = [{"mode_hz": 3.0, "mode_zeta": z} for z in (0.1, 0.2, 0.4, 0.7)]
    cands += [{"mode_hz": 1.5, "mode_zeta": z1, "mode2_hz": 3.0, "mode2_zeta": z2,
               "mode2_fraction": w} for z1, z2, w in itertools.product(*FIG4_GRID.values())]
    rows = []
    for c in cands:
        p = {**params, **c}
        try:
            internal, _, _ = calibrate_mpim(p, max_rounds=MIN_ROUNDS)
        except HystctlError as exc:
            rows.append({**c, "cost": np.inf, "refused": exc.message[-80:]})
            continue
        ff = column(DEATwin(model=internal, **p), TABLE_I)
        rows.append({**c, "cost": cost(ff), "ff_0.1": ff["e_rms"].iloc[0],
                     "ff_0.5": ff["e_rms"].iloc[4], "ff_1.0": ff["e_rms"].iloc[-1]})
        print(f"  {c}: cost {rows[-1]['cost']:.3f}", file=sys.stderr, flush=True)
    return pd.DataFrame(rows).sort_values("cost").reset_index(drop=True)


def calibrate(documented: DEATwin) -> int:
    """Steps 1-3 and the table; exit code 1 when the result is not ``documented``'s."""
    params, df = search(START_NOISE)
    print(f"{len(df)} candidates (creep x mode, each with its fixed-point MPIM), noise "
          f"{START_NOISE}:")
    print(df.drop(columns="_model").head(6).to_string(index=False))
    noise, nd = fit_noise(params, df.loc[0, "_model"])
    print(nd.to_string(index=False))
    params, df = search(noise)
    print(f"again with the fitted noise {noise}:")
    print(df.drop(columns="_model").head(6).to_string(index=False))
    internal, errors, final = calibrate_mpim(params)
    print("parameters (fitted):", {k: float(v) for k, v in params.items()})
    print("internal MPIM (fixed point, fitted): weights",
          [round(float(v), 6) for v in internal.weights], "poly",
          [round(float(v), 6) for v in internal.poly])
    print("|identified - Table I| per round:", [round(e, 6) for e in errors])
    tab = table(DEATwin(model=internal, **params))
    print(markdown(tab))
    ff, comb, none = (tab[f"{k}_e_rms"] for k in ("feedforward", "combined", "none"))
    print(f"ordering none > DIHC > DIHC+PI at every f: "
          f"{bool(((none > ff) & (ff > comb)).all())}")
    doc = twin_params(documented)
    same = (all(abs(float(params[k]) - doc[k]) < 1e-12 for k in params)
            and np.allclose(internal.weights, documented.model.weights, rtol=0, atol=1e-6)
            and np.allclose(internal.poly, documented.model.poly, rtol=0, atol=1e-6))
    print("the documented twin (DEATwin() defaults):", "unchanged" if same else
          "MOVED - update hystctl/plants/dea_twin.py and docs/twin.md")
    return 0 if same else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="step 1 with the defaults; exit 1 "
                      "when the documented numbers moved")
    mode.add_argument("--table", action="store_true", help="Table II with the twin's defaults")
    mode.add_argument("--chase", action="store_true", help="the extra error sources")
    mode.add_argument("--pi-units", action="store_true", help="PI-only e_m per gain reading")
    mode.add_argument("--fig4", action="store_true", help="the two-resonance twin of Fig. 4")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.check:
        return check()
    base = DEATwin()
    if args.chase:
        print(chase(base).to_markdown(index=False))
    elif args.pi_units:
        print(pi_units(base).to_string(index=False))
    elif args.fig4:
        print(fig4(base).to_string(index=False))
    elif args.table:
        tab = table(base)
        print(markdown(tab))
    else:
        return calibrate(base)
    print(f"total {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
