"""Pin a benchmark to one core: import this first, before numpy or numba.

Sets every thread-pool size (numba, OpenMP, BLAS) to 1 and, where the OS allows it, the
process affinity to a single CPU, so that figures are single-core figures.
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
if hasattr(os, "sched_setaffinity"):
    _cpus = sorted(os.sched_getaffinity(0))
    CORE = _cpus[-1]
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
    print(f"== {title} (one core: {'cpu ' + str(CORE) if CORE is not None else 'unpinned'}, "
          f"threads=1)")
