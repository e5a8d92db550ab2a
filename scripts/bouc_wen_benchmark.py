"""The Bouc–Wen hysteretic benchmark (Noël and Schoukens 2016), generated and scored here.

Reproduce with ``OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/bouc_wen_benchmark.py
[--out DIR] [--seed S]`` (a few minutes on one core; writes ``DIR/*.csv`` and
``DIR/results.json``, default ``runs/bouc_wen_benchmark``).

The system and its synthesis are the benchmark's (``hystctl.plants.oscillator_twin``:
published parameters, 750 Hz, integration grid 15 kHz, random-phase multisine 5-150 Hz at
50 N rms, 8192 samples per period, FIR decimation 2-2-5, output noise 8e-3 mm rms):

* training: 6 periods of one multisine integrated from rest, the last (the decimation
  filter's edge) dropped: 40 960 samples, with noise;
* test 1: another multisine (one period, 8192 samples, from rest, a filter period after it);
* test 2: a linear sine sweep 20 -> 50 Hz, 50 N amplitude, 153 000 samples (204 s) from rest.

The tests are scored as the benchmark scores: free-run RMSE in m over the whole record from
rest, on the noise-free output (the benchmark's test files carry no noise) and, for the noise
floor, on a noisy copy. Fitted here: the Bouc–Wen oscillator by output error (its model reads
the output through the same decimation chain, and once without it), and the project's earlier
best, static PI and Hammerstein PI + ARX(4, 5), on the same data.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hystctl.identify import fit
from hystctl.plants.oscillator_twin import (
    BENCHMARK_FS,
    BENCHMARK_NOISE,
    BENCHMARK_UP,
    benchmark_record,
)
from hystctl.signals.multisine import linear_sweep, random_phase_multisine

N_PERIOD = 8192
DT = 1.0 / BENCHMARK_FS


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def generate(seed: int):
    """Training and test records (module docstring)."""
    rng = np.random.default_rng(seed)
    fine = random_phase_multisine(N_PERIOD, BENCHMARK_FS, 5.0, 150.0, 50.0, periods=6,
                                  up=BENCHMARK_UP, rng=rng)
    u, y, y0 = benchmark_record(fine, rng=rng)
    train = (u[: 5 * N_PERIOD], y[: 5 * N_PERIOD], y0[: 5 * N_PERIOD])
    fine = random_phase_multisine(N_PERIOD, BENCHMARK_FS, 5.0, 150.0, 50.0, periods=2,
                                  up=BENCHMARK_UP, rng=rng)
    u, y, y0 = benchmark_record(fine, rng=rng)
    multisine = (u[:N_PERIOD], y[:N_PERIOD], y0[:N_PERIOD])
    n_sweep = 153_000
    # 20 -> 50 Hz over the 204 s scored; 2 s more run past the end so that the decimation
    # filter's edge falls outside the scored record
    fine = linear_sweep(n_sweep + 1500, BENCHMARK_FS, 20.0, 50.0, 50.0,
                        duration=n_sweep * DT, up=BENCHMARK_UP)
    u, y, y0 = benchmark_record(fine, rng=rng)
    sweep = (u[:n_sweep], y[:n_sweep], y0[:n_sweep])
    return train, multisine, sweep


def write(out: Path, name: str, rec) -> None:
    u, y, y0 = rec
    pd.DataFrame({"t": np.arange(u.size) * DT, "u": u, "y": y, "y_noise_free": y0}).to_csv(
        out / f"{name}.csv", index=False, float_format="%.17g")


def score(model, tests) -> dict:
    """Free-run RMSE [m] of ``model`` on each test record, from rest."""
    out = {}
    for name, (u, y, y0) in tests.items():
        y_hat, _ = model.predict(u, dt=DT, state="zero")
        out[name] = {"rmse_noise_free_m": _rmse(y_hat, y0), "rmse_noisy_m": _rmse(y_hat, y)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bouc_wen_benchmark"))
    ap.add_argument("--seed", type=int, default=2016)
    ap.add_argument("--skip-baselines", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    train, multisine, sweep = generate(args.seed)
    tests = {"multisine": multisine, "sweep": sweep}
    for name, rec in (("train", train), ("test_multisine", multisine), ("test_sweep", sweep)):
        write(args.out, name, rec)
    results: dict = {"seed": args.seed, "generation_s": time.perf_counter() - t0,
                     "noise_rms_m": BENCHMARK_NOISE,
                     "train_noise_rms_measured_m": _rmse(train[1], train[2]),
                     "train_y_rms_m": float(np.std(train[2])), "models": {}}
    from hystctl.models.bouc_wen_oscillator import BoucWenOscillator

    # the true system read by the model's simulator: what each input reconstruction and
    # output reading costs before any fit
    for interp in ("hold", "linear", "bandlimited"):
        for filt in ("none", "decimate"):
            true = BoucWenOscillator(interpolation=interp, output_filter=filt)
            results["models"][f"true parameters ({interp} input, output {filt})"] = score(
                true, tests)
    u, y, _ = train
    for label, opts in (("bouc_wen_oscillator (decimated output)",
                         {"output_filter": "decimate"}),
                        ("bouc_wen_oscillator (x(t_k))", {"output_filter": "none"})):
        t1 = time.perf_counter()
        res = fit("bouc_wen_oscillator", u, y, dt=DT, options=opts)
        m = res.model_
        results["models"][label] = {
            "fit_s": time.perf_counter() - t1, "train_rmse_m": res.rms,
            "params": {k: getattr(m, k) for k in ("m", "c", "k", "alpha", "beta", "gamma",
                                                   "delta", "nu")},
            "notes": res.notes, **score(m, tests)}
        print(label, json.dumps(results["models"][label], indent=1))
    if not args.skip_baselines:
        from hystctl.identify.hammerstein import fit_hammerstein

        for label, fn in (("pi (static)", lambda: fit("pi", u, y, n_operators=10)),
                          ("hammerstein pi + arx(4,5)",
                           lambda: fit_hammerstein("pi", u, y, "arx:4,5", dt=DT,
                                                   n_operators=10))):
            t1 = time.perf_counter()
            res = fn()
            results["models"][label] = {"fit_s": time.perf_counter() - t1,
                                        "train_rmse_m": res.rms, **score(res.model_, tests)}
            print(label, json.dumps(results["models"][label], indent=1))
    results["total_s"] = time.perf_counter() - t0
    (args.out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.out}/results.json ({results['total_s']:.0f} s)")


if __name__ == "__main__":
    main()
