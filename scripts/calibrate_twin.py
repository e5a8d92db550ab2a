"""Reproducible calibration of the DEA twin on the DIHC feedforward column of Table II.

Protocol (the same as ``experiments/dea/identify.yaml`` and ``tracking.yaml``):

1. Build a :class:`~hystctl.plants.DEATwin` with candidate creep / mode / noise parameters
   (hysteresis: inverse of the Table I MPIM).
2. Drive it open loop with the DEA eq. 1 staircase at 0.1 Hz (0.5–3.5 kV), three staircases in
   a row; find the stable region (the repetitions after the response stops drifting,
   :func:`hystctl.metrics.stable_region`) and identify an inverse MPIM (normalized
   displacement -> normalized voltage, thresholds 0, 0.1, 0.2, 0.4, 0.9, linear least squares)
   on it alone: the controller never sees the twin's own parameters.
3. Track ``r_n = 0.5 - 0.4 cos(2 pi f t)`` (0.1–0.9 of the normalized range) with the DIHC
   feedforward at f = 0.1, ..., 1.0 Hz: pre-roll (ramp to r(0) in 2 s, hold 30 s), then 60 s
   recorded; score the last complete cycle (e_rms / e_m, DEA eqs. 6, 7) and check that the run
   is in periodic steady state (:func:`hystctl.metrics.settling`).
4. Cost: mean squared log-ratio of our feedforward e_rms to the paper's (Table II, DIHC).

A block-coordinate search over coarse grids (creep fraction x creep time constant, then mode
frequency x damping, repeated until the choice is stable) starts from DESIGN.md's values; the
sensor noise is set apart (``--noise``, docs/twin.md says how it was chosen). Then, with the
chosen parameters, the whole table (none, DIHC, DIHC+PI and PI alone) is computed: the
DIHC+PI and PI-only columns are predictions, never targets.

``--fig4`` evaluates instead a twin with the two resonances of DEA Fig. 4 (1.5 and 3 Hz) over
a grid of dampings and weights, to say with numbers whether such a twin can reproduce the
DIHC column (docs/twin.md).

Usage::

    .venv/bin/python scripts/calibrate_twin.py            # grid search + table
    .venv/bin/python scripts/calibrate_twin.py --table    # table with the twin's defaults
    .venv/bin/python scripts/calibrate_twin.py --fig4     # the two-resonance twin
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
import pandas as pd

from hystctl.controllers import make_controller
from hystctl.identify import fit
from hystctl.loop import simulate
from hystctl.metrics import score, stable_region
from hystctl.plants import DEATwin
from hystctl.runner import preroll
from hystctl.signals import sine, staircase, time_vector

DT = 1e-3
FREQS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
THRESHOLDS = [0.0, 0.1, 0.2, 0.4, 0.9]
DURATION = 60.0
PREROLL = {"ramp": 2.0, "hold": 30.0}
REPEATS = 3
SEED = 2024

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

#: the coarse grids (creep fraction, creep tau in s; mode Hz, damping ratio)
CREEP_GRID = {
    "creep_fraction": [0.04, 0.06, 0.08, 0.10, 0.12],
    # 5-10 s: the paper's creep "dominates the response in the first few cycles and then
    # becomes ignorable" (Sec. I; Figs. 5B, 13): settled (3 tau) within a few 0.1 Hz cycles;
    # faster "creep" acts as a rate-dependent lag instead (docs/twin.md shows both optima)
    "creep_tau": [5.0, 10.0],
}
MODE_GRID = {
    # <= 5 Hz: the sweep's amplitude falls off rapidly beyond 4.5 Hz (DEA Fig. 4, iii)
    "mode_hz": [3.5, 4.0, 4.5, 5.0],
    # >= 0.10: lighter damping makes the paper's own PI (0.4 + 4/s) oscillate on the twin
    # (measured: zeta 0.05 at 5 Hz gives 0.55-4.8 % DIHC+PI e_rms at 0.1 Hz, growing with the
    # noise), which contradicts the paper's Fig. 12 (docs/twin.md)
    "mode_zeta": [0.10, 0.13, 0.18, 0.25],
}
#: sensor noise candidates (fraction of y_range), fitted on the 0.1 Hz DIHC+PI e_rms
NOISE_GRID = [0.0004, 0.0006, 0.0008, 0.0009, 0.0010, 0.0011, 0.0012, 0.0013, 0.0014, 0.0016,
              0.0018, 0.0020]
GRID = {**CREEP_GRID, **MODE_GRID}
#: starting point: DESIGN.md's reading notes (creep 6 %, 20 s; mode 4 Hz, zeta 0.13)
START = {"creep_fraction": 0.06, "creep_tau": 20.0, "mode_hz": 4.0, "mode_zeta": 0.13}

#: the two-resonance twin of DEA Fig. 4 (1.5 Hz and 3.0 Hz): dampings and the second's weight
FIG4_GRID = {
    "mode_zeta": [0.05, 0.1, 0.2, 0.4],
    "mode2_zeta": [0.05, 0.1, 0.2, 0.4],
    "mode2_fraction": [0.2, 0.5, 0.8],
}


def identify(twin: DEATwin, seed: int = SEED):
    """Inverse MPIM identified on the stable region of 0.1 Hz staircases (DEA eq. 1): three
    in a row, more when a slow creep has not settled by then (``repeats`` of the spec)."""
    for repeats in (REPEATS, 2 * REPEATS, 4 * REPEATS):
        _, u = staircase(0.1, DT, amplitudes=[0.5, 0.75, 1.0, 1.25, 1.5] * repeats,
                         offsets=[1.0, 1.25, 1.5, 1.75, 2.0] * repeats)
        y, _ = twin.respond(u, DT, seed=seed)
        nz = twin.normalization
        y_n, u_n = nz.y_to_n(y), nz.u_to_n(u)
        period = u.size // repeats
        first = stable_region(y_n, period)["first_stable"]
        if first is not None:
            break
    else:
        raise RuntimeError(f"the staircase response does not settle in {repeats} staircases")
    # the transition region is the fit's warm-up: the model runs over it, nothing is fitted there
    stop = repeats * period
    res = fit("mpim", y_n[:stop], u_n[:stop], thresholds=THRESHOLDS, direction="inverse",
              warmup=first * period)
    return res.model_


def track(twin: DEATwin, kind: str, f: float, model=None, seed: int = SEED, **params) -> dict:
    """Pre-roll, then 60 s at ``f`` Hz (12 creep time constants when longer); e_rms, e_m of the
    last cycle (% of the range) and whether the run reached periodic steady state."""
    t = time_vector(max(DURATION, 12.0 * twin.creep_tau), DT)
    r_n = sine(t, amplitude=0.4, offset=0.5, frequency=f, phase=-np.pi / 2)
    nz = twin.normalization
    c = make_controller(kind, model=model, dt=DT, limits=twin.limits, normalization=nz, **params)
    r = nz.y_from_n(r_n)
    pre = {**PREROLL, "hold": max(PREROLL["hold"], 6.0 * twin.creep_tau)}
    state, _ = preroll(twin, c, r, DT, seed=seed, **pre)
    res, _ = simulate(twin, c, r, DT, seed=seed, state=state)
    s = score(res.t, res.r_n, res.y_n, frequency=f, cycles="last")
    return {"e_rms": s["e_rms_pct"], "e_m": s["e_m_pct"], "steady": s["steady"]}


def feedforward_column(twin: DEATwin) -> np.ndarray:
    """Our DIHC e_rms at every Table II frequency."""
    model = identify(twin)
    return np.array([track(twin, "feedforward", f, model)["e_rms"] for f in FREQS])


def cost(ours: np.ndarray) -> float:
    """Mean squared log-ratio to the paper's DIHC e_rms."""
    return float(np.mean(np.log(ours / PAPER["feedforward_e_rms"].to_numpy()) ** 2))


def search(noise_std: float, rounds: int = 3) -> tuple[dict, pd.DataFrame]:
    """Block-coordinate grid search: the creep grid with the mode fixed, then the mode grid
    with the creep fixed, repeated until the choice stops changing (at most ``rounds``).

    Returns the best parameters and every evaluated candidate with its cost.
    """
    seen: dict[tuple, dict] = {}

    def evaluate(p):
        key = tuple(p[k] for k in GRID)
        if key not in seen:
            ff = feedforward_column(DEATwin(**p, noise_std=noise_std))
            ratio = ff / PAPER["feedforward_e_rms"].to_numpy()
            seen[key] = {**p, "noise_std": noise_std, "cost": cost(ff),
                         "max_ratio": float(np.max(np.maximum(ratio, 1 / ratio)))}
        return seen[key]["cost"]

    best = dict(START)
    for _ in range(rounds):
        before = dict(best)
        for block in (CREEP_GRID, MODE_GRID):
            keys = list(block)
            cands = [dict(best, **dict(zip(keys, v, strict=True)))
                     for v in itertools.product(*(block[k] for k in keys))]
            best = min(cands, key=evaluate)
        if best == before:
            break
    df = pd.DataFrame(list(seen.values())).sort_values("cost").reset_index(drop=True)
    return {**best, "noise_std": noise_std}, df


def fit_noise(params: dict) -> tuple[float, pd.DataFrame]:
    """The sensor noise whose 0.1 Hz DIHC+PI e_rms is nearest the paper's 0.19 % (a fitted
    cell: at 0.1 Hz the combined controller's error is mostly the noise floor)."""
    target = float(PAPER.loc[PAPER["frequency_hz"] == 0.1, "combined_e_rms"].iloc[0])
    rows = []
    for sigma in NOISE_GRID:
        twin = DEATwin(**{**params, "noise_std": sigma})
        e = track(twin, "combined", 0.1, identify(twin), kp=0.4, ki=4.0)
        rows.append({"noise_std": sigma, "combined_0.1_e_rms": e["e_rms"],
                     "combined_0.1_e_m": e["e_m"],
                     "log_ratio": abs(np.log(e["e_rms"] / target))})
    df = pd.DataFrame(rows)
    return float(df.loc[df["log_ratio"].idxmin(), "noise_std"]), df


def fig4_search(base: dict) -> pd.DataFrame:
    """The two-resonance twin (1.5 and 3.0 Hz, DEA Fig. 4) over :data:`FIG4_GRID`."""
    rows = []
    for z1, z2, w in itertools.product(*FIG4_GRID.values()):
        p = {**base, "mode_hz": 1.5, "mode_zeta": z1, "mode2_hz": 3.0, "mode2_zeta": z2,
             "mode2_fraction": w}
        ff = feedforward_column(DEATwin(**p))
        rows.append({"mode_zeta": z1, "mode2_zeta": z2, "mode2_fraction": w, "cost": cost(ff),
                     "ff_0.1": ff[0], "ff_0.5": ff[4], "ff_1.0": ff[-1]})
    return pd.DataFrame(rows).sort_values("cost").reset_index(drop=True)


def table(twin: DEATwin) -> pd.DataFrame:
    """Every controller of Table II (and PI alone) on ``twin``, the paper's values beside."""
    model = identify(twin)
    rows = []
    for f in FREQS:
        row = {"frequency_hz": f}
        for label, kind, kw in (
            ("none", "none", {"map": "no_bias"}),
            ("none_normalized", "none", {"map": "normalized"}),
            ("feedforward", "feedforward", {}),
            ("combined", "combined", {"kp": 0.4, "ki": 4.0}),
            ("pi", "pi", {"kp": 0.4, "ki": 4.0}),
        ):
            m = model if kind in ("feedforward", "combined") else None
            e = track(twin, kind, f, m, **kw)
            row[f"{label}_e_rms"] = e["e_rms"]
            row[f"{label}_e_m"] = e["e_m"]
            row[f"{label}_steady"] = e["steady"]
        rows.append(row)
    ours = pd.DataFrame(rows)
    return ours.merge(PAPER, on="frequency_hz", suffixes=("", "_paper"))


def markdown(df: pd.DataFrame) -> str:
    """Table II, ours beside the paper's (e_rms / e_m in %)."""
    head = (
        "| f [Hz] | none (no bias) | none (normalized) | DIHC | DIHC paper | DIHC+PI | "
        "DIHC+PI paper | PI only | none paper |\n|---|---|---|---|---|---|---|---|---|\n"
    )

    def pair(r, p, suffix=""):
        return f"{r[p + '_e_rms' + suffix]:.2f} / {r[p + '_e_m' + suffix]:.2f}"

    lines = []
    for _, r in df.iterrows():
        lines.append(
            f"| {r.frequency_hz:.1f} | {pair(r, 'none')} | {pair(r, 'none_normalized')} | "
            f"{pair(r, 'feedforward')} | {pair(r, 'feedforward', '_paper')} | "
            f"{pair(r, 'combined')} | {pair(r, 'combined', '_paper')} | {pair(r, 'pi')} | "
            f"{pair(r, 'none', '_paper')} |"
        )
    return head + "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="only the table, twin defaults")
    ap.add_argument("--fig4", action="store_true", help="the two-resonance twin of Fig. 4")
    ap.add_argument("--noise", type=float, default=None,
                    help="sensor noise (fraction of y_range; default: the twin's)")
    ap.add_argument("--creep-taus", type=float, nargs="+", default=None,
                    help="override the creep time-constant grid (s)")
    args = ap.parse_args()
    if args.creep_taus:
        CREEP_GRID["creep_tau"] = sorted(args.creep_taus)
        GRID["creep_tau"] = CREEP_GRID["creep_tau"]
    noise = DEATwin().noise_std if args.noise is None else args.noise
    t0 = time.perf_counter()
    defaults = DEATwin().to_dict()
    if args.fig4:
        base = {k: defaults[k] for k in ("creep_fraction", "creep_tau")}
        df = fig4_search({**base, "noise_std": noise})
        print(f"two-resonance twin, {len(df)} candidates in {time.perf_counter() - t0:.1f} s")
        print(df.head(10).to_string(index=False))
        return
    if args.table:
        params = {k: defaults[k] for k in [*GRID, "noise_std"]}
        params["noise_std"] = noise
    else:
        # creep and mode on the DIHC column, then the noise on the 0.1 Hz DIHC+PI cell, then
        # creep and mode again with that noise (the DIHC column depends on it a little)
        params, df = search(noise)
        print(f"grid of {len(df)} candidates searched in {time.perf_counter() - t0:.1f} s")
        print(df.head(8).to_string(index=False))
        if args.noise is None:
            noise, nd = fit_noise(params)
            print(nd.to_string(index=False))
            params, df = search(noise)
            print(f"again with noise_std {noise}: best of {len(df)}")
            print(df.head(8).to_string(index=False))
    print("parameters:", params)
    tab = table(DEATwin(**params))
    print(markdown(tab))
    ff, comb, none = (tab[f"{k}_e_rms"] for k in ("feedforward", "combined", "none"))
    ratio = ff / tab["feedforward_e_rms_paper"]
    steady = all(tab[c].all() for c in tab.columns if c.endswith("_steady"))
    print(
        f"acceptance: none > ff > combined at every f: {bool(((none > ff) & (ff > comb)).all())};"
        f" ff/paper in [{ratio.min():.2f}, {ratio.max():.2f}]; max combined {comb.max():.2f} %;"
        f" every run in steady state: {steady}"
    )
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
