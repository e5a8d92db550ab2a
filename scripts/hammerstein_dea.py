"""Hammerstein vs static models on the DEA twin: held-out errors and feedforward.

Reproduce with ``.venv/bin/python scripts/hammerstein_dea.py [--out DIR]`` (about a minute).

1. Identification record (seed 2024): the calibrated twin driven open loop by three 0.1 Hz
   staircases (DEA eq. 1, 150 s: the first is the creep's transition, run as warm-up) and a
   log sweep 0.1 -> 8 Hz over 60 s at 0.5-3.5 kV, normalized units (V_n -> y_n).
2. Fitted on it: the static forward MPIM (five thresholds of Table I) and the Hammerstein
   model MPIM + dynamics (``--dynamics``, default arx:2,2: the 5 Hz mode; docs/learning.md
   shows arx:3,3 and arx:4,4 too) (:func:`hystctl.identify.hammerstein.fit_hammerstein`).
3. Held out (seed 7, another record): a 1 Hz sine, a 2.5 Hz sine and a sweep 0.2 -> 5 Hz, each
   0.5-3.5 kV, 10 s warm-up not scored; e_rms / e_max in % of the measured range.
4. Feedforward at 1 Hz, open loop, the tracking protocol of experiments/dea/tracking.yaml
   (pre-roll 2 + 30 s, 60 s, last cycle): DIHC (the inverse MPIM identified on the staircases'
   stable region, as Table II) against the Hammerstein inverse (``hammerstein_ff``), and both
   with the PI 0.4 + 4/s.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hystctl.identify import fit, predict
from hystctl.identify.hammerstein import fit_hammerstein
from hystctl.plants import DEATwin
from hystctl.signals import waveforms

DT = 1e-3
THRESHOLDS = [0.0, 0.1, 0.2, 0.4, 0.9]


def identification_record(plant, seed=2024):
    """``(V_n, y_n, warm-up samples)`` of step 1."""
    nz = plant.normalization
    _, one = waveforms.staircase(0.1, DT)
    stair = np.tile(one, 3)
    _, sweep = waveforms.log_sweep(0.1, 8.0, 60.0, DT, amplitude=1.5, offset=2.0)
    u = np.concatenate([stair, sweep])
    y, _ = plant.respond(u, DT, seed=seed)
    return nz.u_to_n(u), nz.y_to_n(y), stair.size // 3


def heldout_records(plant, seed=7):
    """``{name: (V_n, y_n)}`` of step 3."""
    nz = plant.normalization
    t = np.arange(int(40.0 / DT)) * DT
    drives = {
        "sine 1 Hz": 2.0 - 1.5 * np.cos(2 * np.pi * 1.0 * t),
        "sine 2.5 Hz": 2.0 - 1.5 * np.cos(2 * np.pi * 2.5 * t),
        "sweep 0.2-5 Hz": waveforms.log_sweep(0.2, 5.0, 40.0, DT, amplitude=1.5, offset=2.0)[1],
    }
    out = {}
    for i, (name, u) in enumerate(drives.items()):
        y, _ = plant.respond(u, DT, seed=seed + i)
        out[name] = (nz.u_to_n(u), nz.y_to_n(y))
    return out


def compare_models(plant=None, *, dynamics="arx:2,2"):
    """Steps 1-3: the two fits and their held-out errors."""
    plant = plant or DEATwin()
    v, y, warm = identification_record(plant)
    static = fit("mpim", v, y, thresholds=THRESHOLDS, direction="forward", warmup=warm)
    ham = fit_hammerstein("mpim", v, y, dynamics, dt=DT, thresholds=THRESHOLDS, warmup=warm)
    rows = []
    for name, (vh, yh) in heldout_records(plant).items():
        w = int(10.0 / DT)
        es = predict(static.model_, vh, yh, warmup=w).errors
        eh = predict(ham.model_, vh, yh, warmup=w, dt=DT).errors
        rows.append({"data": name, "static_rms_pct": es["rms_pct"],
                     "hammerstein_rms_pct": eh["rms_pct"], "static_max_pct": es["max_pct"],
                     "hammerstein_max_pct": eh["max_pct"]})
    return static, ham, rows


def feedforward_at(frequency, ham_model, out: Path):
    """Step 4 through ``hystctl track``: DIHC vs Hammerstein FF (and + PI) at ``frequency``."""
    from hystctl.engine.track import run_spec
    from hystctl.files.modelfile import save_model

    out.mkdir(parents=True, exist_ok=True)
    save_model(ham_model, out / "hammerstein.yaml")
    common = ("plant: {kind: dea_twin}\nseed: 2024\ndt: 0.001\n"
              "reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, "
              f"frequency: {frequency}, phase: -1.5707963267948966}}\n"
              "preroll: {ramp: 2.0, hold: 30.0}\nduration: 60.0\nscore: {cycles: last}\n")
    (out / "dihc.yaml").write_text(
        "experiment: dihc\n" + common + "model:\n  kind: identify\n  excitation: {kind: "
        "staircase, frequency: 0.1, repeats: 3}\n  fit: {kind: mpim, direction: inverse, "
        "thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], method: lsq}\n  region: stable\n"
        "controller: {kind: feedforward}\nsweep:\n  controller:\n    - {kind: feedforward}\n"
        "    - {kind: combined, kp: 0.4, ki: 4.0}\n")
    (out / "hff.yaml").write_text(
        "experiment: hammerstein-ff\n" + common + "model: {kind: file, path: hammerstein.yaml}\n"
        "controller: {kind: hammerstein_ff}\nsweep:\n  controller:\n"
        "    - {kind: hammerstein_ff, name: hammerstein_ff}\n"
        "    - {kind: hammerstein_ff, name: hammerstein_ff_pi, kp: 0.4, ki: 4.0}\n")
    a = run_spec(out / "dihc.yaml", out / "dihc", jobs=1)
    b = run_spec(out / "hff.yaml", out / "hff", jobs=1)
    return {str(c): float(e) for df in (a, b)
            for c, e in zip(df["controller"], df["e_rms_pct"], strict=True)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/hammerstein_dea"))
    ap.add_argument("--dynamics", default="arx:2,2")
    args = ap.parse_args()
    static, ham, rows = compare_models(dynamics=args.dynamics)
    m = ham.model_
    print(f"identification: static rms {static.rms_pct:.3f} %, hammerstein rms "
          f"{ham.rms_pct:.3f} % ({ham.seconds:.1f} s)")
    print("hammerstein poles [rad/s]:", np.round(m.poles(), 4))
    print("twin poles [rad/s]:", np.round(np.log(np.linalg.eigvals(DEATwin().matrices(DT)[0])
                                              .astype(complex)) / DT, 4))
    for r in rows:
        print(f"  held out {r['data']:16s} static {r['static_rms_pct']:.3f} %  hammerstein "
              f"{r['hammerstein_rms_pct']:.3f} %  (max {r['static_max_pct']:.2f} / "
              f"{r['hammerstein_max_pct']:.2f} %)")
    ff = feedforward_at(1.0, m, args.out)
    print("feedforward at 1 Hz, e_rms %:", json.dumps({k: round(v, 3) for k, v in ff.items()}))


if __name__ == "__main__":
    main()
