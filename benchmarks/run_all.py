"""Run every ``bench_*.py`` in this folder, one after the other, and print their output.

Each benchmark runs in its own interpreter (so that its thread pinning applies before numpy
is imported) and prints its own figures beside a reference measured in the same run. The
exit code is 0 when every benchmark met its targets, 1 otherwise; a missed target is
reported, not hidden.

Usage: ``make bench`` or ``.venv/bin/python benchmarks/run_all.py [NAME ...]`` (names
without ``bench_`` / ``.py``, e.g. ``operators identify``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    scripts = sorted(HERE.glob("bench_*.py"))
    if argv:
        wanted = {f"bench_{a.removeprefix('bench_').removesuffix('.py')}.py" for a in argv}
        unknown = wanted - {s.name for s in scripts}
        if unknown:
            names = ", ".join(s.stem.removeprefix("bench_") for s in scripts)
            print(f"run_all: unknown benchmark(s) {', '.join(sorted(unknown))}; "
                  f"available: {names}", file=sys.stderr)
            return 2
        scripts = [s for s in scripts if s.name in wanted]
    status = {}
    for script in scripts:
        t0 = time.perf_counter()
        sys.stdout.flush()
        proc = subprocess.run([sys.executable, str(script)], cwd=HERE)
        status[script.stem] = (proc.returncode, time.perf_counter() - t0)
        print(flush=True)
    print("== summary")
    for name, (rc, seconds) in status.items():
        word = {0: "targets met"}.get(rc, "TARGET MISSED" if rc == 1 else f"FAILED (exit {rc})")
        print(f"{name:24s} {word:18s} {seconds:7.1f} s")
    return 0 if all(rc == 0 for rc, _ in status.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
