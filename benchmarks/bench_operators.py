"""Play-operator kernel throughput on one core, beside a plain-Python loop.

Prints operator-samples per second (samples x thresholds / s) for the compiled kernels of
:mod:`hystctl.operators` and for a plain-Python transcription of the same recursion
(piezo eq. 4, DEA eq. 3) timed in the same run, and their ratio.

Targets: >= 2e8 operator-samples/s and >= 30x the plain reference.
"""

from __future__ import annotations

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

from hystctl.operators import one_sided_play, one_sided_play_sum, play, play_sum

TARGET_RATE = 2e8
TARGET_RATIO = 30.0


def plain_play(u, r, one_sided):
    s = [0.0] * len(r)
    out = []
    for uk in u:
        row = []
        for i, ri in enumerate(r):
            up = uk if one_sided else uk + ri
            s[i] = max(uk - ri, min(up, s[i]))
            row.append(s[i])
        out.append(row)
    return out


def main() -> int:
    _pin.header("bench_operators")
    rng = np.random.default_rng(0)
    m = 10
    r = np.linspace(0.0, 0.9, m)
    u_ident = np.cumsum(rng.normal(0.0, 0.05, 50_000))  # identification-size regressor
    u_long = np.cumsum(rng.normal(0.0, 0.05, 1_000_000))
    w = rng.normal(0.0, 1.0, m)
    u_plain = u_ident[:5_000].tolist()
    r_plain = r.tolist()

    cases = [
        ("play        (matrix, n=50k)", lambda: play(u_ident, r), u_ident.size, False),
        ("one_sided   (matrix, n=50k)", lambda: one_sided_play(u_ident, r), u_ident.size, True),
        ("play_sum    (weighted, n=1M)", lambda: play_sum(u_long, r, w), u_long.size, False),
        ("one_sided_sum (weighted, n=1M)", lambda: one_sided_play_sum(u_long, r, w),
         u_long.size, True),
    ]
    ok = True
    print(f"{'kernel':32s} {'op-samples/s':>14s} {'plain Python':>14s} {'ratio':>8s}  target")
    for name, fn, n, one_sided in cases:
        fn()  # compile / load the cache outside the timing
        t = _pin.best_of(fn, repeat=15)
        rate = n * m / t
        t_ref = _pin.best_of(lambda os_=one_sided: plain_play(u_plain, r_plain, os_), repeat=3)
        ref = len(u_plain) * m / t_ref
        ratio = rate / ref
        passed = rate >= TARGET_RATE and ratio >= TARGET_RATIO
        ok &= passed
        print(f"{name:32s} {rate:14.3e} {ref:14.3e} {ratio:8.1f}  "
              f"{'ok' if passed else 'MISSED'} (>= {TARGET_RATE:.0e}, >= {TARGET_RATIO:.0f}x)")
    print(f"thresholds m = {m}; plain reference on {len(u_plain)} samples; best of repeats")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
