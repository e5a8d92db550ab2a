"""Loading a large recording: identify's load step beside plain pandas, on one core.

A 2,000,000-row, 3-column CSV (``t,u,y``: a 5 kHz logger for 400 s, fixed-point numbers as
loggers write them, about 60 MB) is written to a temporary folder. Each measurement runs in a
fresh interpreter (so that its peak resident memory, ``ru_maxrss``, is its own): imports
first (numpy, pandas, hystctl.files.datafile: the interpreter's baseline), then the load, timed
with ``time.perf_counter``. Best time of ``REPEATS`` runs; the peak is the largest seen.

* ``hystctl``: :func:`hystctl.files.datafile.read_table` exactly as ``hystctl identify --data FILE
  --input u --output y --time t`` calls it (validated: every row's width, every value finite,
  time increasing).
* ``pandas``: plain ``pandas.read_csv(FILE)``, no checks: the reference.

Both on one thread: ``_pin`` sizes the numeric thread pools, and pandas' own parallel CSV
reader (pandas >= 3.1, threads over byte ranges of a large file) is set to one thread with
``mode.max_threads`` (``hystctl`` itself leaves pandas' default, which may use more cores).

Targets: the load step <= 0.5 s and <= 300 MB peak (the whole process).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)

TARGET_S = 0.5
TARGET_MB = 300.0
ROWS = 2_000_000
REPEATS = 3

CHILD = r"""
import _pin, json, resource, sys, time
import numpy as np, pandas as pd
from hystctl.files.datafile import read_table
pd.set_option("mode.max_threads", 1)  # pandas >= 3.1 parses large files in threads: one core
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
path, what = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
if what == "hystctl":
    df = read_table(path, columns={"u": "u", "y": "y"}, time="t", min_samples=10,
                    labels={"u": "--input", "y": "--output", "t": "--time"})
else:
    df = pd.read_csv(path)
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"s": seconds, "peak_mb": peak / 1024, "base_mb": base / 1024,
                  "rows": len(df)}))
"""


WRITE = r"""
import sys
import numpy as np, pandas as pd
n = int(sys.argv[2])
t = np.arange(n) / 5000.0
u = 25.0 + 25.0 * np.sin(2 * np.pi * 1.0 * t) * (0.6 + 0.4 * np.sin(2 * np.pi * t / 37.0))
y = 0.4 * u + 0.002 * np.random.default_rng(0).standard_normal(n)
pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(sys.argv[1], index=False, float_format="%.6f")
"""


def write_csv(path: Path, n: int) -> None:
    # in its own process: ru_maxrss survives fork and exec, so a parent that held the data
    # would lift every measurement's baseline
    subprocess.run([sys.executable, "-c", WRITE, str(path), str(n)], check=True)


def measure(path: Path, what: str) -> dict:
    here = Path(__file__).resolve().parent
    out = subprocess.run([sys.executable, "-c", CHILD, str(path), what], cwd=here,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main() -> int:
    _pin.header("bench_datafile")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rec.csv"
        write_csv(path, ROWS)
        mb = path.stat().st_size / 1e6
        print(f"{ROWS:,} rows x 3 columns, {mb:.0f} MB CSV; best of {REPEATS} fresh processes")
        runs = {w: [measure(path, w) for _ in range(REPEATS)] for w in ("hystctl", "pandas")}
    print(f"{'load step':34s} {'time [s]':>9s} {'peak [MB]':>10s} {'baseline [MB]':>14s}")
    best = {}
    for what, rs in runs.items():
        assert all(r["rows"] == ROWS for r in rs)
        s = min(r["s"] for r in rs)
        peak = max(r["peak_mb"] for r in rs)
        best[what] = (s, peak)
        name = ("hystctl read_table (validated)" if what == "hystctl"
                else "pandas.read_csv (reference)")
        print(f"{name:34s} {s:9.3f} {peak:10.0f} {rs[0]['base_mb']:14.0f}")
    s, peak = best["hystctl"]
    ok = s <= TARGET_S and peak <= TARGET_MB
    print(f"hystctl / pandas: {s / best['pandas'][0]:.2f}x the time, "
          f"{peak / best['pandas'][1]:.2f}x the peak: {'ok' if ok else 'MISSED'} "
          f"(<= {TARGET_S:g} s and <= {TARGET_MB:g} MB)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
