"""Make a benchmark single-core: import this first, before numpy or numba.

Sets every thread-pool size (numba, OpenMP, BLAS) to 1, so that the process computes on one
core at a time and the figures are single-core figures. The process is *not* bound to a fixed
CPU by default: on a shared machine a fixed CPU may be the busy one; set
``HYSTCTL_BENCH_CPU=N`` to bind it to CPU ``N``.
"""

from __future__ import annotations

import os
import sys
import time

if "numpy" in sys.modules:  # thread pools are sized at numpy's import: too late to pin
    raise RuntimeError("import _pin before numpy: BLAS threads would share the pinned core")

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

CORE = None
if os.environ.get("HYSTCTL_BENCH_CPU") and hasattr(os, "sched_setaffinity"):
    CORE = int(os.environ["HYSTCTL_BENCH_CPU"])
    os.sched_setaffinity(0, {CORE})


def best_of(fn, repeat: int, number: int = 1) -> float:
    """Smallest wall time of ``repeat`` runs of ``number`` calls, per call, in s.

    The minimum is the figure least disturbed by other load on the machine.
    """
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def header(title: str) -> None:
    where = f"bound to cpu {CORE}" if CORE is not None else "not bound to a cpu"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"== {title} (threads=1, {where}; {os.cpu_count()} cpus, load average {load:.1f})")
