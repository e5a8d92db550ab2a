"""The hysteresis families on one core: forward maps beside plain Python, fit times, the loop.

1. Forward map of each family (``model.predict``, compiled, explicit state) on 1,000,000
   samples of a random walk with minor loops, beside the plain-Python transcription of its
   equations (``tests/support/reference.py``: eqs. P1-P3, G1, B2) on 5,000 samples of the same walk,
   timed in the same run; samples/s and their ratio. Models: a 12-level Preisach grid (78
   hysterons), a generalized PI with 7 plays and a cubic, a Bouc–Wen model with 2 RK4
   substeps per sample with exponent n = 1 (the piezo literature's usual choice) and
   n = 1.5. Target: the compiled map >= 30x the plain reference; >= 5x for Bouc–Wen with a
   non-integer exponent, whose every sample needs 8 evaluations of ``|w|^n`` (exp and log),
   which cost about as much in compiled code as in CPython's C math library, so the ratio is
   bounded by the interpreter overhead it removes (measured on this VM: 8-13x; the same
   kernel runs 5x faster with ``|w|^2`` written as ``w*w``, and n = 1 needs no power).
2. Fit time of each family on 50,000 samples of the same kind of input (its own model's
   output plus 0.05 % noise): ``hystctl.identify.fit`` with its defaults (Preisach: NNLS on a
   12-level grid; GPI: 7 plays, degree 3, linear least squares; Bouc–Wen: variable projection,
   3 starts). Targets: Preisach <= 1 s, GPI <= 50 ms, Bouc–Wen <= 5 s.
3. For information: DIHC from each family's exact inverse on a ``hysteresis_twin`` of the same
   family, the compiled loop against the plain Python loop (samples/s), 20,000 samples.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support.reference import plain_bouc_wen, plain_gpi, plain_preisach, reversal_input  # noqa: E402

from hystctl.identify import fit  # noqa: E402
from hystctl.models import BoucWenModel, GPIModel, PreisachModel  # noqa: E402

TARGET_RATIO = 30.0
#: Bouc-Wen with a non-integer exponent (module docstring)
TARGET_RATIO_POW = 5.0
TARGET_FIT_S = {"preisach": 1.0, "gpi": 0.050, "bouc_wen": 5.0}


def models() -> dict:
    rng = np.random.default_rng(0)
    K = 12
    rows = [list(rng.uniform(0.05, 1.0, i + 1)) for i in range(K)]
    return {
        "preisach": PreisachModel(weights=rows, input_range=(0.0, 10.0), bias=0.1),
        "gpi": GPIModel(thresholds=np.linspace(0.0, 4.3, 7),
                        weights=np.array([0.5, 0.2, 0.15, 0.1, 0.05, 0.05, 0.03]),
                        poly=np.array([0.0, 0.01, -0.001]), bias=1.0, input_range=(0.0, 10.0)),
        "bouc_wen": BoucWenModel(kx=1.0, kw=-0.3, rho=0.8, sigma=0.7, n=1.5, bias=0.2,
                                 substeps=2),
    }


def plain(kind: str, m, u: list[float]):
    if kind == "preisach":
        return plain_preisach(u, *m.input_range, m.rows(), m.bias, m.transition)
    if kind == "gpi":
        return plain_gpi(u, m.thresholds.tolist(), m.weights.tolist(), m.poly.tolist(), m.bias)
    return plain_bouc_wen(u, m.kx, m.kw, m.rho, m.sigma, m.n, m.bias, m.substeps)


def walk(n: int, seed: int) -> np.ndarray:
    """``n`` samples of a random walk with minor loops (no jumps), 25 samples per input unit."""
    u = reversal_input(seed, 0.0, 10.0, n_reversals=n // 40 + 10, per_unit=25.0)
    assert u.size >= n
    return u[:n]


def forward_maps(ms: dict) -> bool:
    u_long = walk(1_000_000, 1)
    u_plain = u_long[:5_000].tolist()
    ok = True
    print(f"{'forward map':34s} {'samples/s':>12s} {'plain Python':>13s} {'ratio':>8s}  target")
    rows = [("preisach (12 levels, 78 hysterons)", "preisach", ms["preisach"], TARGET_RATIO),
            ("gpi (7 plays + cubic)", "gpi", ms["gpi"], TARGET_RATIO),
            ("bouc_wen (n = 1, 2 RK4 substeps)", "bouc_wen", ms["bouc_wen"].copy(n=1.0),
             TARGET_RATIO),
            ("bouc_wen (n = 1.5, 2 RK4 substeps)", "bouc_wen", ms["bouc_wen"],
             TARGET_RATIO_POW)]
    for what, kind, m, target in rows:
        m.predict(u_long[:100])  # compile / load the cache outside the timing
        t = _pin.best_of(lambda m=m: m.predict(u_long), repeat=5)
        t_ref = _pin.best_of(lambda k=kind, m=m: plain(k, m, u_plain), repeat=3)
        rate, ref = u_long.size / t, len(u_plain) / t_ref
        # the same samples: the compiled map is the equations
        np.testing.assert_allclose(m.predict(u_long[:5000])[0], plain(kind, m, u_plain),
                                   rtol=0, atol=1e-9)
        passed = rate / ref >= target
        ok &= passed
        print(f"{what:34s} {rate:12.3e} {ref:13.3e} {rate / ref:8.1f}  "
              f"{'ok' if passed else 'MISSED'} (>= {target:.0f}x)")
    return ok


def fit_times(ms: dict) -> bool:
    u = walk(50_000, 2)
    rng = np.random.default_rng(3)
    ok = True
    print(f"\n{'fit on 50,000 samples':34s} {'wall s':>10s} {'rms %':>8s}  target")
    for kind, m in ms.items():
        y = m.predict(u)[0]
        y = y + 5e-4 * np.ptp(y) * rng.standard_normal(y.size)
        fit(kind, u[:2000], y[:2000])  # compile / load the caches outside the timing
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            res = fit(kind, u, y)
            best = min(best, time.perf_counter() - t0)
        passed = best <= TARGET_FIT_S[kind]
        ok &= passed
        print(f"{kind:34s} {best:10.3f} {res.rms_pct:8.4f}  "
              f"{'ok' if passed else 'MISSED'} (<= {TARGET_FIT_S[kind]:g} s)  [{res.notes[:60]}]")
    return ok


def loops(ms: dict) -> None:
    from hystctl.controllers.feedforward import Feedforward
    from hystctl.loop import simulate, simulate_reference
    from hystctl.plants import HysteresisTwin

    n = 20_000
    dt = 1e-3
    t = np.arange(n) * dt
    print(f"\n{'DIHC on the twin (information)':34s} {'compiled/s':>12s} {'Python/s':>13s} "
          f"{'ratio':>8s}")
    for kind, m in ms.items():
        twin = HysteresisTwin(model=m, u_min=0.0, u_max=10.0)
        y0, y1 = m.predict(np.array([0.0, 10.0]))[0]
        r = y0 + (0.2 + 0.6 * (0.5 - 0.5 * np.cos(2 * np.pi * t))) * (y1 - y0)
        ff = Feedforward(model=m, dt=dt, limits=(0.0, 10.0))
        simulate(twin, ff, r[:10], dt)  # compile the loop of this pair (cached on disk)
        tc = _pin.best_of(lambda tw=twin, c=ff, r=r: simulate(tw, c, r, dt), repeat=5)
        tp = _pin.best_of(lambda tw=twin, c=ff, r=r: simulate_reference(tw, c, r[:2000], dt),
                          repeat=1)
        print(f"{kind:34s} {n / tc:12.3e} {2000 / tp:13.3e} {(n / tc) / (2000 / tp):8.0f}")


def main() -> int:
    _pin.header("bench_families")
    ms = models()
    ok = forward_maps(ms)
    ok &= fit_times(ms)
    loops(ms)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
