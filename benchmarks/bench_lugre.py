"""The LuGre friction model on one core: the compiled map beside plain Python, the fit time.

1. Forward map (``LuGreModel.predict``, compiled, explicit state ``[x_prev, z]``) on
   1,000,000 samples of a two-tone displacement at 1 kHz, beside the plain-Python
   transcription of eqs. L1-L3 (``tests/support/reference.py``'s ``plain_lugre``) on 5,000
   samples
   of the same record, timed in the same run; samples/s and their ratio. Target: >= 30x.
2. Fit time of ``hystctl.identify.fit("lugre", ...)`` with its defaults (variable
   projection, 3 starts from a 72-point grid) on 50,000 samples of the model's own output
   plus 0.5 % noise. Target: <= 5 s (the Bouc–Wen fit's).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support.reference import plain_lugre  # noqa: E402

from hystctl.identify import fit  # noqa: E402
from hystctl.models.lugre import LuGreModel  # noqa: E402

DT = 1e-3
#: a friction damper in mm and N (the parameters the tests plant)
PLANTED = dict(sigma0=2000.0, fc=40.0, fs=60.0, vs=5.0, sigma1=3.0, sigma2=1.5, bias=0.5)
TARGET_RATIO = 30.0
TARGET_FIT_S = 5.0


def record(n: int) -> np.ndarray:
    t = np.arange(n) * DT
    return 2.0 * np.sin(2 * np.pi * 0.5 * t) + 0.7 * np.sin(2 * np.pi * 1.3 * t)


def main() -> int:
    _pin.header("bench_lugre")
    m = LuGreModel(**PLANTED)
    x = record(1_000_000)
    m.predict(x[:100], dt=DT)  # compile / load the cache outside the timing
    t = _pin.best_of(lambda: m.predict(x, dt=DT), repeat=5)
    xs = x[:5000].tolist()
    t_ref = _pin.best_of(lambda: plain_lugre(xs, PLANTED, (0.0, 0.0), DT), repeat=3)
    np.testing.assert_allclose(m.predict(x[:5000], dt=DT)[0],
                               plain_lugre(xs, PLANTED, (0.0, 0.0), DT), rtol=0, atol=1e-9)
    rate, ref = x.size / t, len(xs) / t_ref
    ok = rate / ref >= TARGET_RATIO
    print(f"{'forward map':30s} {'samples/s':>12s} {'plain Python':>13s} {'ratio':>8s}  target")
    print(f"{'lugre (7 parameters)':30s} {rate:12.3e} {ref:13.3e} {rate / ref:8.1f}  "
          f"{'ok' if ok else 'MISSED'} (>= {TARGET_RATIO:.0f}x)")
    xf = record(50_000)
    y = m.predict(xf, dt=DT)[0]
    y = y + 5e-3 * np.ptp(y) * np.random.default_rng(3).standard_normal(y.size)
    fit("lugre", xf[:2000], y[:2000], dt=DT)  # compile outside the timing
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        res = fit("lugre", xf, y, dt=DT)
        best = min(best, time.perf_counter() - t0)
    passed = best <= TARGET_FIT_S
    ok &= passed
    print(f"\n{'fit on 50,000 samples':30s} {best:10.3f} s, rms {res.rms_pct:.4f} %  "
          f"{'ok' if passed else 'MISSED'} (<= {TARGET_FIT_S:g} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
