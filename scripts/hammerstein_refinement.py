"""Does the Hammerstein fit's output-error refinement generalize? One recording, five times faster.

Reproduce with ``.venv/bin/python scripts/hammerstein_refinement.py OUT`` after
``scripts/generalization_twin.py OUT`` (the piezo twin's recordings, Ts = 0.1 ms). For the
static kinds ``pi`` and ``mpim`` and three ARX orders, :func:`hystctl.identify.hammerstein.
fit_hammerstein` is fitted on ``OUT/f5.csv`` (5 Hz) with and without its stage 2 (the separable
output-error refinement, ``refine``), then predicts ``OUT/f25.csv`` (25 Hz) from rest after a
0.04 s warm-up. Printed per fit: the rms error in % of the output's range on the fitted
samples (``fit``) and on the 25 Hz samples after the warm-up (``held``, *predicted*).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.identify.hammerstein import fit_hammerstein
from hystctl.identify.prediction import predict

ORDERS = (("arx", 1, 1), ("arx", 2, 3), ("arx", 3, 3))
WARMUP = 0.04  # s of the 25 Hz recording run, not scored


def load(path: Path):
    d = pd.read_csv(path)
    return d.u.to_numpy(), d.y.to_numpy(), float(d.t[1] - d.t[0])


def main(out: Path) -> int:
    u, y, dt = load(out / "f5.csv")
    uv, yv, _ = load(out / "f25.csv")
    w = int(round(WARMUP / dt))
    print("static  order       refine   fit rms %   held rms % (25 Hz, predicted)")
    for kind in ("pi", "mpim"):
        for order in ORDERS:
            for refine in (False, True):
                res = fit_hammerstein(kind, u, y, order, dt=dt, refine=refine)
                y_hat = predict(res.model_, uv, yv, dt=dt, warmup=w).y_hat
                held = 100 * np.sqrt(np.mean((y_hat[w:] - yv[w:]) ** 2)) / np.ptp(yv[w:])
                print(f"{kind:7s} {order[0]}:{order[1]},{order[2]:<6} {str(refine):8s} "
                      f"{res.rms_pct:9.3f}   {held:9.3f}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: hammerstein_refinement.py OUT (the folder of "
                         "scripts/generalization_twin.py)")
    raise SystemExit(main(Path(sys.argv[1])))
