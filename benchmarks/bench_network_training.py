"""Training the coupling network of eq. 8: L-BFGS (the default) against the paper's SDBP.

The data are the report's: the coupling data ``lambda = y(u, F) - y(u, 0) - y(0, F)`` of
``experiments/piezo/identify.yaml``'s identification stage (:func:`hystctl.stages.crpi.
coupling_data`, the same runs and seeds), trained on exactly as the stage trains (every 4th
sample, 6 hidden units, the stage's seed), by both methods of
:func:`hystctl.identify.network.train_network`:

* ``lbfgs``: scipy's L-BFGS-B to the gradient tolerance, seeded restarts, Newton polish;
* ``sdbp``: the paper's steepest descent (eq. 12, learning rate 0.01), 5000 epochs as the
  stage runs it, and again for as long as L-BFGS took (epochs from its measured rate): the
  error each method reaches in the same time.

Printed per method: the performance function ``E`` (eq. 12, scaled output), rms / max error
on all coupling samples in um, iterations, wall time (best of 3). This is where the
report's comparison gets its times (``reports/README.md`` keeps the deterministic numbers).

Target: in the time L-BFGS takes, it reaches a lower error than the paper's method.
"""

from __future__ import annotations

import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads)
import numpy as np

from hystctl.identify.network import train_network
from hystctl.spec import builders
from hystctl.spec.expand import derive_seed
from hystctl.spec.load import load_spec
from hystctl.stages.crpi import coupling_data

SPEC = Path(__file__).resolve().parents[1] / "experiments" / "piezo" / "identify.yaml"


def main() -> int:
    _pin.header("bench_network_training")
    loaded = load_spec(SPEC, check=False)
    net = loaded.spec.model.network
    seed = derive_seed(loaded.spec.seed, 1)
    plant = builders.build_plant(loaded.spec.plant)
    (u, F, lam), _ = coupling_data(loaded, plant)  # (u(k), F(k)) -> lambda(k + 1)
    train_network(u[:100], F[:100], lam[:100], max_iter=2)  # compiles the loss, untimed
    sl = slice(None, None, net.stride)

    def train(method, iters=None):
        best, res = float("inf"), None
        for _ in range(3):
            t0 = time.perf_counter()
            res = train_network(u[sl], F[sl], lam[sl], n_hidden=net.hidden, method=method,
                                seed=seed, max_iter=iters)
            best = min(best, time.perf_counter() - t0)
        e = np.abs(res.model_.predict(np.column_stack([u, F]))[0] - lam)
        return res, best, float(np.sqrt(np.mean(e ** 2))), float(e.max())

    rows = {"lbfgs": train("lbfgs"), "sdbp (5000 epochs, the stage's)": train("sdbp", 5000)}
    lb, t_lb = rows["lbfgs"][0], rows["lbfgs"][1]
    sd, t_sd = rows["sdbp (5000 epochs, the stage's)"][0:2]
    epochs = max(1, int(round(sd.iterations * t_lb / t_sd)))
    rows[f"sdbp ({epochs} epochs: L-BFGS's time)"] = train("sdbp", epochs)
    print(f"{'method':36s} {'E (scaled)':>11s} {'rms':>8s} {'max':>8s} {'iter':>6s} "
          f"{'time [s]':>9s}")
    for name, (res, secs, rms, mx) in rows.items():
        print(f"{name:36s} {res.mse_scaled:11.3e} {rms:8.4f} {mx:8.4f} {res.iterations:6d} "
              f"{secs:9.3f}")
    same_time = rows[f"sdbp ({epochs} epochs: L-BFGS's time)"][0]
    passed = lb.mse_scaled < same_time.mse_scaled
    print(f"{'ok' if passed else 'MISSED'} (L-BFGS's error below steepest descent's in the "
          f"same time: {lb.mse_scaled:.3e} vs {same_time.mse_scaled:.3e})")
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
