"""Synthetic DEA run folders with planted metric values, for the report tests (no twin)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.report.dea import SECTION

FREQS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
# the paper's Table II typed in again, independently of hystctl.report.paper
PAPER_FF_ERMS = [1.73, 1.53, 1.59, 1.85, 1.98, 1.94, 1.98, 1.86, 1.95, 2.93]
PAPER_COMB_EM = [1.24, 1.36, 1.81, 2.53, 3.02, 2.98, 3.65, 3.86, 3.95, 2.48]
# planted values of the index's extra experiments: e_rms of "without" under the normalized map,
# and e_m of PI alone, which crosses the paper's 12 % bound between 0.3 and 0.4 Hz (0.2 Hz dips
# below again after 0.1 Hz, so "from ... on" must be 0.4 Hz, not 0.1 Hz)
BASELINE_ERMS = [8.11, 8.2, 8.3, 8.4, 8.5, 8.6, 8.7, 8.8, 8.9, 9.37]
PI_SWEEP_EM = [12.5, 11.0, 11.9, 12.3, 14.0, 16.0, 18.0, 20.0, 22.0, 24.0]
# PI alone at 0.1 Hz under each reading of the PI's units: gain factor -> planted e_m
PI_UNITS_EM = {1 / 3: 25.41, 1 / 2: 18.32, 1.0: 9.63, 5 / 3: 5.82, 10 / 3: 53.91}


def planted(kind: str, k: int) -> tuple[float, float]:
    """Planted (e_rms, e_m) of run k of a controller kind (distinct, easy to check)."""
    base = {"none": 9.0, "feedforward": 2.0, "combined": 0.5, "pi": 5.0}[kind]
    return base + 0.01 * k, 2.5 * base + 0.02 * k


# -- synthetic run folders -----------------------------------------------------------------
def _sine_run(f: float, cycles: int, dt: float, *, lag: float, gain: float, drift: float = 0.0):
    t = np.arange(0.0, cycles / f, dt)
    r = 10.0 + 8.0 * np.sin(2 * np.pi * f * t - np.pi / 2)
    y = 10.0 + gain * 8.0 * np.sin(2 * np.pi * f * (t - lag) - np.pi / 2)
    y = y - drift * np.exp(-t / 5.0)
    u = 0.5 + 3.0 * (r / 20.0) ** 0.7
    return pd.DataFrame({"t": t, "r": r, "u": u, "y": y})


#: the controller section of a synthetic run's resolved spec, per controller label
SPEC_CONTROLLERS = {
    "none": {"kind": "none", "name": "none", "map": "no_bias"},
    "feedforward": {"kind": "feedforward"},
    "combined": {"kind": "combined", "kp": 0.4, "ki": 4.0},
    "pi": {"kind": "pi", "kp": 0.4, "ki": 4.0},
}


def _write_experiment(folder: Path, rows: list[dict], data: list[pd.DataFrame],
                      controller: dict | None = None) -> None:
    folder.mkdir(parents=True)
    for row, d in zip(rows, data, strict=True):
        (folder / row["run"]).mkdir()
        d.to_csv(folder / row["run"] / "data.csv", index=False)
        meta = {"status": row["status"], "plant": {"kind": "dea_twin", "params": {"mode_hz": 4.0}}}
        ctrl = controller or SPEC_CONTROLLERS.get(row["controller"])
        if ctrl is not None:
            meta["spec"] = {"dt": 0.01, "controller": ctrl}
        (folder / row["run"] / "meta.json").write_text(json.dumps(meta))
    pd.DataFrame(rows).to_csv(folder / "summary.csv", index=False)


def make_runs(root: Path) -> Path:
    """A complete synthetic ``runs/`` folder (coarse dt so it is fast)."""
    from hystctl.files.modelfile import save_model
    from hystctl.models import MPIM, TABLE_I

    dt = 0.01
    rows, data = [], []
    for kind in ("none", "feedforward", "combined"):
        for k, f in enumerate(FREQS):
            e_rms, e_m = planted(kind, k)
            run = f"{len(rows):03d}-{kind}-f{f:g}"
            rows.append(dict(experiment="dea-table2", run=run, plant="dea_twin", controller=kind,
                             frequency_hz=f, e_rms_pct=e_rms, e_m_pct=e_m, status="COMPLETED"))
            g = {"none": 0.8, "feedforward": 0.97, "combined": 1.0}[kind]
            data.append(_sine_run(f, 3, dt, lag=0.02, gain=g, drift=0.3))
    _write_experiment(root / "tracking", rows, data)
    # the index's extra runs: "without" under the other map, and PI alone over frequency
    _write_experiment(
        root / "baseline",
        [dict(experiment="dea-baseline", run=f"{k:03d}-f{f:g}", plant="dea_twin",
              controller="none", frequency_hz=f, e_rms_pct=BASELINE_ERMS[k],
              e_m_pct=2 * BASELINE_ERMS[k], status="COMPLETED") for k, f in enumerate(FREQS)],
        [_sine_run(f, 3, dt, lag=0.02, gain=0.9) for f in FREQS],
        controller={"kind": "none", "name": "none", "map": "normalized"},
    )
    _write_experiment(
        root / "pi_sweep",
        [dict(experiment="dea-pi-sweep", run=f"{k:03d}-f{f:g}", plant="dea_twin",
              controller="pi", frequency_hz=f, e_rms_pct=PI_SWEEP_EM[k] / 2,
              e_m_pct=PI_SWEEP_EM[k], status="COMPLETED") for k, f in enumerate(FREQS)],
        [_sine_run(f, 3, dt, lag=0.2, gain=0.95) for f in FREQS],
    )
    folder = root / "pi_units"
    for k, (fac, em) in enumerate(PI_UNITS_EM.items()):
        _write_experiment(
            folder / f"part{k}",
            [dict(experiment="dea-pi-units", run=f"00{k}-pi-x{fac:.4g}", plant="dea_twin",
                  controller=f"pi-x{fac:.4g}", frequency_hz=0.1, e_rms_pct=em / 1.6,
                  e_m_pct=em, steady=True, status="COMPLETED")],
            [_sine_run(0.1, 3, dt, lag=0.5, gain=0.95)],
            controller={"kind": "pi", "kp": 0.4 * fac, "ki": 4.0 * fac})
    summaries = []
    for k in range(len(PI_UNITS_EM)):
        part = folder / f"part{k}"
        for run in part.iterdir():
            if run.is_dir():
                shutil.move(str(run), folder / run.name)
        summaries.append(pd.read_csv(part / "summary.csv"))
        shutil.rmtree(part)
    pd.concat(summaries).to_csv(folder / "summary.csv", index=False)
    e_rms, e_m = planted("pi", 0)
    _write_experiment(
        root / "pi_only",
        [dict(experiment="dea-fig14", run=f"00{i}-{k}-f0.1", plant="dea_twin", controller=k,
              frequency_hz=0.1, e_rms_pct=e_rms + i, e_m_pct=e_m + i, status="COMPLETED")
         for i, k in enumerate(("pi", "feedforward", "combined"))],
        [_sine_run(0.1, 3, dt, lag=0.5, gain=0.95), _sine_run(0.1, 3, dt, lag=0.02, gain=0.97),
         _sine_run(0.1, 3, dt, lag=0.0, gain=1.0)],
    )
    _write_experiment(
        root / "creep",
        [dict(experiment="dea-fig13", run=f"00{i}-{k}-f1", plant="dea_twin", controller=k,
              frequency_hz=1.0, e_rms_pct=1.0, e_m_pct=2.0, status="COMPLETED")
         for i, k in enumerate(("feedforward", "combined"))],
        [_sine_run(1.0, 30, dt, lag=0.02, gain=0.97, drift=1.0),
         _sine_run(1.0, 30, dt, lag=0.02, gain=1.0)],
    )
    st_rows, st_data = [], []
    for i, f in enumerate((0.1, 0.5, 1.0)):
        t = np.arange(0.0, 5 / f, dt)
        amp = np.repeat([0.5, 0.75, 1.0, 1.25, 1.5], int(np.ceil(t.size / 5)))[: t.size]
        off = np.repeat([1.0, 1.25, 1.5, 1.75, 2.0], int(np.ceil(t.size / 5)))[: t.size]
        u = amp * np.sin(2 * np.pi * f * t - np.pi / 2) + off
        y = 6.0 * (u - 0.5) ** 1.2
        st_rows.append(dict(experiment="dea-fig5", run=f"00{i}-open_loop-f{f:g}", plant="dea_twin",
                            controller="open_loop", frequency_hz=f, e_rms_pct=np.nan,
                            e_m_pct=np.nan, status="COMPLETED"))
        st_data.append(pd.DataFrame({"t": t, "r": np.nan, "u": u, "y": y}))
    _write_experiment(root / "staircase", st_rows, st_data)
    t = np.arange(0.0, 60.0, dt)
    u = 2.0 + 1.5 * np.sin(2 * np.pi * 0.01 * (10 ** (t / 30.0)) * t)
    _write_experiment(
        root / "sweep",
        [dict(experiment="dea-fig4", run="000-open_loop", plant="dea_twin", controller="open_loop",
              frequency_hz=np.nan, e_rms_pct=np.nan, e_m_pct=np.nan, status="COMPLETED")],
        [pd.DataFrame({"t": t, "r": np.nan, "u": u, "y": 5 * (u - 0.5)})],
    )
    ident = root / "identify"
    ident.mkdir()
    model = MPIM(
        thresholds=TABLE_I.thresholds, weights=np.r_[0.0, TABLE_I.weights[1:]],
        poly=np.array([-0.2657, 1.4658 + 0.01, 0.0012]), direction="inverse",
    )
    save_model(model, ident / "model.yaml")
    (ident / "fit.json").write_text(json.dumps({"rms_pct": 0.5, "max_pct": 1.5}))
    y_n = 0.5 + 0.4 * np.sin(np.linspace(0, 6 * np.pi, 600))
    u_n = TABLE_I.predict(y_n)[0]
    used = (np.arange(y_n.size) >= 100).astype(int)
    pd.DataFrame({"t": np.arange(y_n.size) * dt, "u": 0.5 + 3 * u_n, "y": 5 * y_n, "u_n": u_n,
                  "y_n": y_n, "used": used}).to_csv(ident / "data.csv", index=False)
    return root


def spec_dir(tmp_path: Path) -> Path:
    d = tmp_path / "specs"
    d.mkdir()
    for e in SECTION.experiments:
        (d / e.spec).write_text("experiment: x\n")
    return d
