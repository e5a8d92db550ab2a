"""Identification speed on one core, beside plain-numpy references measured in the same run.

1. Fixed thresholds, 50,000 samples (DEA eq. 1 staircase at 0.1 Hz, 1 ms; Table I MPIM with
   5 operators, and a 10-operator PI on the same input): ``hystctl.identify.fit`` wall time
   vs a plain-numpy pipeline (regressor built by a per-sample Python loop vectorized over the
   thresholds, unscaled ``numpy.linalg.lstsq``). Target <= 20 ms.
2. Free thresholds, same data family (staircase at 1 Hz, 1 ms: 5,000 samples; Table I MPIM
   output plus seeded Gaussian noise of 0.2 % of its range, like a measurement), 5 operators,
   on the SAME model class: variable projection with ``free_first=True`` (every threshold
   free, r_1 included: 5 thresholds + 8 linear parameters = 13) vs the DEA paper's
   multi-start bounded least squares (all 13 parameters, 10 random starts in [-3, 3],
   <= 1000 iterations each; unchanged). Both reported residuals are ``FitResult.rms_pct``.
   Each method runs ``REPEATS`` times, interleaved; its best wall time and best CPU time
   (``time.process_time``, less disturbed by other load) are printed. Target: varpro >= 10x
   faster (wall) at equal or better residual. For information, varpro's default (r_1 = 0
   kept fixed, its operator merged into the linear term: 11 parameters) is printed too; it
   is a smaller model class, so its residual is not compared.
3. Bounded memory: ``fit("pi", u, z, n_operators=200)`` on 2,000,000 samples (a 5 kHz
   recording of 400 s: the piezo Table 2 PI model on a multi-loop drive, plus 0.01 noise)
   solved block by block (:mod:`hystctl.identify.streaming`), beside today's in-memory
   solver (the whole regressor, ``design`` + ``linear.solve``, the path ``fit`` took before)
   on 500,000 samples of the same recording. Each in a fresh process: wall time of the fit,
   peak resident memory of the process (``ru_maxrss``, signals included); the answers on the
   common 500,000 samples are compared too. Targets: <= 1 GB peak at 2M x 200, and faster
   than the in-memory 500k x 200.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

from hystctl.identify import fit
from hystctl.models import TABLE_I

TARGET_FIXED_S = 0.020
TARGET_BOUNDED_MB = 1024.0
TARGET_SPEEDUP = 10.0
#: timed runs of each free-threshold method (best wall and best CPU time reported)
REPEATS = 3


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


def _timed(fn) -> tuple[float, float, object]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def free_thresholds() -> bool:
    y = staircase(1.0, 1e-3)
    V, _ = TABLE_I.predict(y)
    V = V + np.random.default_rng(1).normal(0.0, 0.002 * np.ptp(V), V.size)
    at_truth = fit("mpim", y, V, thresholds=TABLE_I.thresholds)
    print(f"free thresholds, n = {y.size}, Table I data + 0.2 % noise, 5 operators, seed 0; "
          f"fixed Table I thresholds give rms {at_truth.rms_pct:.6f} %")
    cases = {  # name: (fit keywords, parameterization)
        "varpro": (dict(method="varpro", free_first=True),
                   "13 free: r_1..r_5 (r_1 free), g1..g3, a_1..a_5"),
        "multistart": (dict(method="multistart"),
                       "13 free: r_1..r_5, g1..g3, a_1..a_5 in [-3, 3]; 10 starts"),
        "varpro r1=0": (dict(method="varpro"),
                        "11 free: r_2..r_5, g1, g2+a_1, g3, a_2..a_5 (r_1 = 0)"),
    }
    for kw, _ in cases.values():  # warm caches (numba, scipy imports)
        fit("mpim", y[:50], V[:50], n_operators=2, max_iter=2, **kw)
    best = {name: [np.inf, np.inf, None] for name in cases}
    for _ in range(REPEATS):  # interleaved: load bursts hit every method alike
        for name, (kw, _) in cases.items():
            wall, cpu, res = _timed(lambda kw=kw: fit("mpim", y, V, n_operators=5, seed=0,
                                                      **kw))
            b = best[name]
            b[0], b[1], b[2] = min(b[0], wall), min(b[1], cpu), res
    print(f"{'method':12s} {'wall [s]':>9s} {'cpu [s]':>8s} {'rms [% range]':>14s}  "
          f"thresholds; parameterization")
    for name, (_, param) in cases.items():
        wall, cpu, res = best[name]
        thr = ", ".join(f"{x:.4f}" for x in res.model_.thresholds)
        print(f"{name:12s} {wall:9.3f} {cpu:8.3f} {res.rms_pct:14.8f}  [{thr}]; {param}")
    (w_vp, c_vp, r_vp), (w_ms, c_ms, r_ms) = best["varpro"], best["multistart"]
    speedup = w_ms / w_vp
    better = r_vp.rms <= r_ms.rms * (1 + 1e-9) + 1e-15
    passed = speedup >= TARGET_SPEEDUP and better
    print(f"varpro (r_1 free) vs multistart (10 starts), same 13-parameter class, best of "
          f"{REPEATS}: speed-up {speedup:.1f}x wall ({c_ms / c_vp:.1f}x cpu), residual "
          f"{r_vp.rms_pct:.8f} % {'<=' if better else '>'} {r_ms.rms_pct:.8f} %: "
          f"{'ok' if passed else 'MISSED'} (>= {TARGET_SPEEDUP:g}x at equal or better residual)")
    return passed


BOUNDED = r"""
import _pin, json, resource, sys, time
import numpy as np
from hystctl.identify import fit
from hystctl.models import PIModel

R2 = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0]
W2 = [0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367]
how, n, m = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
t = np.arange(2_000_000) / 5000.0
u = 60.0 * (0.55 + 0.45 * np.cos(2 * np.pi * t / 400.0 * 37.0)) * np.sin(2 * np.pi * t)
z = PIModel(thresholds=R2, weights=W2).predict(u)[0]
z = z + 0.01 * np.random.default_rng(0).standard_normal(u.size)
u, z = u[:n].copy(), z[:n].copy()
fit("pi", u[:2000], z[:2000], n_operators=4)  # compiled kernels loaded before timing
t0 = time.perf_counter()
if how == "blocks":
    res = fit("pi", u, z, n_operators=m)
    x, cond = np.concatenate([res.model_.weights, [res.model_.bias]]), res.cond
else:  # today's path: the whole regressor in memory
    from hystctl.identify.linear import solve
    from hystctl.identify.regressors import design
    from hystctl.identify.thresholds import uniform_thresholds

    d = design("pi", u, uniform_thresholds("pi", u, m))
    x, cond = solve(d.A, z, names=d.names)
seconds = time.perf_counter() - t0
print(json.dumps({"s": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                  / 1024, "cond": cond, "x": [float(v) for v in x]}))
"""


def _child(*args) -> dict:
    out = subprocess.run([sys.executable, "-c", BOUNDED, *map(str, args)],
                         cwd=Path(__file__).resolve().parent, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout)


def bounded_memory() -> bool:
    m = 200
    ref = _child("memory", 500_000, m)
    big = _child("blocks", 2_000_000, m)
    same = _child("blocks", 500_000, m)
    x0, x1 = np.array(ref["x"]), np.array(same["x"])
    rel = float(np.max(np.abs(x1 - x0)) / np.max(np.abs(x0)))
    print(f"bounded memory, pi with {m} operators (each in a fresh process; peak = the "
          f"process, signals included)")
    print(f"{'solver':40s} {'samples':>9s} {'fit [s]':>8s} {'peak [MB]':>10s} {'cond':>9s}")
    for name, n, r in (("in memory (today's path, reference)", 500_000, ref),
                       ("block by block", 500_000, same), ("block by block", 2_000_000, big)):
        print(f"{name:40s} {n:9d} {r['s']:8.2f} {r['peak_mb']:10.0f} {r['cond']:9.3g}")
    passed = big["peak_mb"] <= TARGET_BOUNDED_MB and big["s"] < ref["s"]
    print(f"2M x {m} block by block vs 500k x {m} in memory: {ref['s'] / big['s']:.1f}x faster, "
          f"{big['peak_mb']:.0f} MB peak; same answers on 500k: max relative difference "
          f"{rel:.1e}: {'ok' if passed else 'MISSED'} (<= {TARGET_BOUNDED_MB:g} MB and faster)")
    return passed


def main() -> int:
    _pin.header("bench_identify")
    ok = fixed_thresholds()
    ok &= free_thresholds()
    ok &= bounded_memory()
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
