"""Where a Dask study's fixed cost goes: the phases of ``bench_montecarlo.py``'s Dask study.

``bench_montecarlo.py`` measures the efficiency end to end, which on the project's shared
2-core machine measures the neighbours' load as much as the code. This prints the fixed
phases of the same study on a local cluster of 2 workers (``local:2``), which depend far less
on the load, each round in a fresh interpreter (the state of ``bench_montecarlo``'s process:
hystctl imported, the pair's loop loaded, a serial study run first), best of the rounds:

* ``import``: ``import dask`` and ``from distributed import Client, LocalCluster`` there (in a
  separate interpreter of the same state, so that the round's own import is not taken away);
* ``cluster``: :class:`hystctl.engine.backends.Dask`'s start of the cluster (imports, scheduler,
  nannies, workers, client, checks), from its first line to its last;
* ``workers busy``: from the start of ``run_study`` to the moment both of the cluster's workers
  have begun their first task (stamped by the task itself);
* ``first task CPU extra``: the CPU time (of its thread) of a worker's first task beyond the
  mean of its later tasks of the same size (what a fresh worker still has to do), the most
  of the two workers;
* ``full collections``: the garbage collector's full collections in the workers' tasks over
  the study, and their CPU time (a forked worker's first one walks every object it
  inherited unless the heap was frozen across the fork);
* ``head start variations``: variations run while the cluster started (by the process forked
  for the first tasks, until the cluster's workers are ready; 0 where the cluster starts
  before any task);
* ``stop``: ``Dask.close`` once every result is in and written;
* ``all - variations``: ``run_study`` whole minus ``Study.seconds``, beside serial's.

``HYSTCTL_BENCH_PHASES_ROUNDS=R`` (default 3) rounds; ``HYSTCTL_BENCH_MC_N`` variations
(default 10,000, the study of ``bench_montecarlo.py``). Run it with ``PYTHONPATH`` set to
another checkout to measure that one the same way. The figures are printed, not a target.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _pin  # noqa: F401  (first: one thread per process)

ROUNDS = max(1, int(os.environ.get("HYSTCTL_BENCH_PHASES_ROUNDS", "3")))
_TAG = "phases:"


def _import_seconds() -> float:
    """``import dask`` and ``distributed`` in a fresh interpreter with hystctl imported."""
    here = str(Path(__file__).parent)
    code = (f"import sys, time; sys.path.insert(0, {here!r}); import _pin; "
            "import hystctl.engine.study, hystctl.engine.backends, joblib; "
            "t = time.perf_counter(); import dask; "
            "from distributed import Client, LocalCluster; "
            "print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


def one_round() -> dict:
    """The phases of one Dask study (and serial's 'all - variations') in this process."""
    import bench_montecarlo as mc

    from hystctl.engine import backends, study
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec

    tmp = Path(tempfile.mkdtemp(prefix="hystctl-bench-phases-"))
    (tmp / "study.yaml").write_text(mc.SPEC, encoding="utf-8")
    loaded = load_spec(tmp / "study.yaml")
    study.warm(study.make_plan(loaded, builders.build_model(loaded.spec.model, loaded.path,
                                                            loaded.doc)))
    t0 = time.perf_counter()
    serial = study.run_study(loaded, tmp / "serial", backends.Serial())
    serial_fixed = time.perf_counter() - t0 - serial.seconds

    got: dict[str, float] = {}
    stamps = tmp / "stamps.jsonl"
    plain = study.run_batch

    def stamped(plan, items):
        import gc

        full = getattr(gc, "_bench_full", None)
        if full is None:  # once per process: the CPU of its full collections
            full = gc._bench_full = [0, 0.0, 0.0]

            def watch(phase, info):
                if info["generation"] == 2:
                    if phase == "start":
                        full[2] = time.thread_time()
                    else:
                        full[0] += 1
                        full[1] += time.thread_time() - full[2]

            gc.callbacks.append(watch)
        t, c = time.monotonic(), time.thread_time()
        out = plain(plan, items)
        with open(stamps, "a", encoding="utf-8") as fh:
            fh.write(json.dumps([os.getpid(), t, time.thread_time() - c, len(items),
                                 full[0], full[1]]) + "\n")
        return out

    dask = backends.Dask
    start = dask._start if hasattr(dask, "_start") else dask.start  # the one that starts it
    close = dask.close

    def timed_start(self, *a, **k):
        t = time.perf_counter()
        start(self, *a, **k)
        got["cluster"] = time.perf_counter() - t

    def timed_close(self, *a, **k):
        t = time.perf_counter()
        close(self, *a, **k)
        got.setdefault("stop", time.perf_counter() - t)

    setattr(dask, start.__name__, timed_start)
    dask.close = timed_close
    study.run_batch = stamped
    try:
        backend = dask("local:2", timeout=60)
        t0, m0 = time.perf_counter(), time.monotonic()
        res = study.run_study(loaded, tmp / "dask", backend)
        wall = time.perf_counter() - t0
    finally:
        setattr(dask, start.__name__, start)
        dask.close = close
        study.run_batch = plain
    rows = [json.loads(line) for line in stamps.read_text(encoding="utf-8").splitlines()]
    workers: dict[int, list] = {}
    for pid, t, cpu, n, full, full_cpu in rows:
        workers.setdefault(pid, []).append((t, cpu, n, full, full_cpu))
    # the head start: the process that began first (before the cluster); its tasks are the
    # first ones, until the cluster's workers are ready
    head = min(workers, key=lambda pid: min(workers[pid])[0]) if len(workers) > 2 else None
    cluster = [sorted(v) for pid, v in workers.items() if pid != head]
    got["workers busy"] = max(v[0][0] for v in cluster) - m0
    extra = []
    for v in cluster:
        first, later = v[0], [c / n for _, c, n, _, _ in v[1:] if n == v[0][2]]
        if later:
            extra.append(first[1] - first[2] * sum(later) / len(later))
    got["first task CPU extra"] = max(extra) if extra else float("nan")
    got["full collections"] = sum(v[-1][3] for v in cluster)
    got["full collections CPU"] = sum(v[-1][4] for v in cluster)
    got["head start variations"] = sum(n for _, _, n, _, _ in workers.get(head, []))
    got["all - variations"] = wall - res.seconds
    got["serial all - variations"] = serial_fixed
    got["all"] = wall
    same = all((tmp / "dask" / f).read_bytes() == (tmp / "serial" / f).read_bytes()
               for f in ("summary.csv", "study.csv"))
    got["identical"] = float(same)
    return got


def main() -> int:
    _pin.header("bench_dask_phases (a local Dask cluster's fixed phases; threads=1)")
    imports = [_import_seconds() for _ in range(ROUNDS)]
    rounds = []
    for r in range(ROUNDS):
        out = subprocess.run([sys.executable, __file__, "--round"], capture_output=True,
                             text=True, check=False, env={**os.environ})
        tags = [ln for ln in out.stdout.splitlines() if ln.startswith(_TAG)]
        if out.returncode != 0 or not tags:
            print(out.stdout + out.stderr)
            return 1
        rounds.append(json.loads(tags[-1][len(_TAG):]))
        print(f"-- round {r + 1}/{ROUNDS}: " + ", ".join(
            f"{k} {v:.3f}" for k, v in rounds[-1].items() if k != "identical"), flush=True)
    print(f"{'phase':26s} {'best [s]':>9s} {'median [s]':>10s}")
    import statistics

    rows = {"import (dask + distributed)": imports}
    for key in ("cluster", "workers busy", "first task CPU extra", "full collections",
                "full collections CPU", "head start variations", "stop", "all - variations",
                "serial all - variations", "all"):
        rows[key] = [r[key] for r in rounds]
    for key, vals in rows.items():
        print(f"{key:26s} {min(vals):9.3f} {statistics.median(vals):10.3f}")
    same = all(r["identical"] for r in rounds)
    print(f"load average {os.getloadavg()[0]:.1f}; summaries dask / serial byte-identical: "
          f"{same}")
    return 0 if same else 1


if __name__ == "__main__":
    if "--round" in sys.argv:
        print(_TAG + json.dumps(one_round()))
        sys.exit(0)
    sys.exit(main())
