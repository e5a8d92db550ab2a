"""Identification speed on one core, beside plain-numpy references measured in the same run.

1. Fixed thresholds, 50,000 samples (DEA eq. 1 staircase at 0.1 Hz, 1 ms; Table I MPIM with
   5 operators, and a 10-operator PI on the same input): ``hystctl.identify.fit`` wall time
   vs a plain-numpy pipeline (regressor built by a per-sample Python loop vectorized over the
   thresholds, unscaled ``numpy.linalg.lstsq``). Target <= 20 ms.
2. Free thresholds, same data family (staircase at 1 Hz, 1 ms: 5,000 samples; Table I MPIM
   output plus seeded Gaussian noise of 0.2 % of its range, like a measurement), 5 operators,
   each method with its defaults: variable projection vs the DEA paper's multi-start bounded
   least squares (all 13 parameters incl. every threshold, 10 random starts, <= 1000
   iterations each). Target: varpro >= 10x faster at equal or better residual. Note that
   varpro keeps ``r_1 = 0`` (12 free parameters) while multistart also frees ``r_1``.
"""

from __future__ import annotations

import time

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

from hystctl.identify import fit
from hystctl.models import TABLE_I

TARGET_FIXED_S = 0.020
TARGET_SPEEDUP = 10.0


def staircase(f: float, dt: float) -> np.ndarray:
    """DEA eq. (1), mapped to normalized displacement [0, 1] (the staircase spans 0.5..3.5)."""
    t = np.arange(int(round(5 / f / dt))) * dt
    c = np.minimum((t * f).astype(int), 4)
    amps = np.array([0.50, 0.75, 1.00, 1.25, 1.50])[c]
    offs = np.array([1.00, 1.25, 1.50, 1.75, 2.00])[c]
    return (amps * np.sin(2 * np.pi * f * t - 0.5 * np.pi) + offs - 0.5) / 3.0


def plain_numpy_fit(kind: str, u: np.ndarray, y: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Reference: per-sample loop (numpy over thresholds) + unscaled lstsq."""
    s = np.zeros(r.size)
    P = np.empty((u.size, r.size))
    for k, uk in enumerate(u):
        upper = uk if kind == "mpim" else uk + r
        s = np.maximum(uk - r, np.minimum(upper, s))
        P[k] = s
    if kind == "mpim":
        A = np.column_stack([u**3, u, np.ones(u.size), P[:, 1:]])
    else:
        A = np.column_stack([P, np.ones(u.size)])
    return np.linalg.lstsq(A, y, rcond=None)[0]


def fixed_thresholds() -> bool:
    y = staircase(0.1, 1e-3)
    V, _ = TABLE_I.predict(y)
    r10 = np.linspace(0.0, 0.45, 10)
    z10 = np.sin(3 * y) + 0.3 * y  # any output: timing only (the fit itself is tested)
    cases = [("mpim, 5 operators (Table I)", "mpim", y, V, TABLE_I.thresholds),
             ("pi, 10 operators", "pi", y, z10, r10)]
    ok = True
    print(f"{'fixed thresholds, n = ' + str(y.size):34s} {'fit [ms]':>9s} {'plain [ms]':>11s} "
          f"{'ratio':>7s} {'cond':>9s}  target")
    for name, kind, u, out, r in cases:
        fit(kind, u, out, thresholds=r)  # compile / load caches
        t = _pin.best_of(lambda k=kind, u=u, o=out, r=r: fit(k, u, o, thresholds=r), repeat=15)
        t_ref = _pin.best_of(lambda k=kind, u=u, o=out, r=r: plain_numpy_fit(k, u, o, r),
                             repeat=3)
        res = fit(kind, u, out, thresholds=r)
        passed = t <= TARGET_FIXED_S
        ok &= passed
        print(f"{name:34s} {1e3 * t:9.2f} {1e3 * t_ref:11.1f} {t_ref / t:7.1f} "
              f"{res.cond:9.3g}  {'ok' if passed else 'MISSED'} (<= {1e3 * TARGET_FIXED_S:g} ms)")
    return ok


def free_thresholds() -> bool:
    y = staircase(1.0, 1e-3)
    V, _ = TABLE_I.predict(y)
    V = V + np.random.default_rng(1).normal(0.0, 0.002 * np.ptp(V), V.size)
    at_truth = fit("mpim", y, V, thresholds=TABLE_I.thresholds)
    print(f"free thresholds, n = {y.size}, Table I data + 0.2 % noise, 5 operators, seed 0; "
          f"fixed Table I thresholds give rms {at_truth.rms_pct:.6f} %")
    rows = []
    for method in ("varpro", "multistart"):
        fit("mpim", y[:50], V[:50], n_operators=2, method=method, max_iter=2)  # warm caches
        t0 = time.perf_counter()
        res = fit("mpim", y, V, n_operators=5, method=method, seed=0)
        rows.append((method, time.perf_counter() - t0, res))
    print(f"{'method':12s} {'time [s]':>9s} {'rms [% range]':>14s}  thresholds")
    for method, t, res in rows:
        thr = ", ".join(f"{x:.4f}" for x in res.model_.thresholds)
        print(f"{method:12s} {t:9.3f} {res.rms_pct:14.8f}  [{thr}]")
    (_, t_vp, r_vp), (_, t_ms, r_ms) = rows
    speedup = t_ms / t_vp
    passed = speedup >= TARGET_SPEEDUP and r_vp.rms <= r_ms.rms * (1 + 1e-9) + 1e-15
    print(f"varpro speed-up {speedup:.1f}x (multistart: 10 starts), residual "
          f"{'<=' if r_vp.rms <= r_ms.rms else '>'} multistart: "
          f"{'ok' if passed else 'MISSED'} (>= {TARGET_SPEEDUP:g}x at equal or better residual)")
    return passed


def main() -> int:
    _pin.header("bench_identify")
    ok = fixed_thresholds()
    ok &= free_thresholds()
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
