"""Monte-Carlo throughput: 10,000 DEA tracking runs serial, on joblib and on a local Dask cluster.

Unlike the other benchmarks this one uses **two processes on purpose**: it measures how a study
(:mod:`hystctl.engine.study`) scales out. ``_pin`` still sets every thread pool to one thread
(each worker computes on one core; numpy's BLAS threads would only fight the workers), but
the process is not bound to a CPU, and the joblib and Dask backends each start two worker
processes on the machine's two cores.

The study: the DEA twin with DIHC + PI (0.4 + 4/s; the Table I MPIM inline, the nominal
plant's own), one cycle of a 1 Hz sine at 1 kHz (1000 samples, scored), on 10,000 variations
drawing the creep fraction, the mode's frequency, the sensor noise and the five hysteresis
weights (no data kept). The
same spec runs three times (a round), into three folders:

* serial: :class:`hystctl.engine.backends.Serial`, in this process;
* joblib: :class:`hystctl.engine.backends.Joblib` with 2 loky workers;
* dask: :class:`hystctl.engine.backends.Dask` on ``local:2`` (a LocalCluster of 2 one-thread
  worker processes).

The pair's compiled loop is loaded (or compiled, after an edit of hystctl) in this process
first and its time printed apart. Printed per backend: the study end to end ("all": the
whole ``run_study``, with the folder's checks and lock, the cluster's start, the workers'
start and warm-up, the variations, the files and the workers' stop), runs/s, the speed-up
over serial and the scaling efficiency (speed-up / 2 workers), both from "all"; beside them
the wall time of the variations alone (``Study.seconds``; on Dask it holds the local
cluster's start, which overlaps the first batch, run meanwhile by a forked process) and the
efficiency from it; the steady rate (from the first finished batch to the last: the workers
warm), the CPU time of this process and its workers over the study (the machinery's cost
beside serial's, which the neighbours' load barely moves), with the load average before and
after. ``bench_dask_phases.py`` breaks the Dask study's fixed cost into its phases.
``HYSTCTL_BENCH_MC_REPEAT=R`` runs the three R times, each round in a fresh interpreter (its
efficiency against its own serial), and prints the spread. On a 2-core machine shared with
other work, a load average above 2 means the two workers do not get two cores: the
efficiency then measures the neighbours as much as the code, which is why it is printed,
not a target.

Target: the three summary.csv (and study.csv) files are byte-identical.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import _pin  # noqa: F401  (first: one thread per process)

N = int(os.environ.get("HYSTCTL_BENCH_MC_N", "10000"))
#: rounds of serial, joblib and Dask, each in a fresh interpreter (its efficiency against its
#: own serial); the spread is printed
REPEAT = max(1, int(os.environ.get("HYSTCTL_BENCH_MC_REPEAT", "1")))
_ROUND_TAG = "round efficiency:"

SPEC = f"""\
experiment: bench-montecarlo
plant: {{kind: dea_twin}}
seed: 11
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {{kind: combined, kp: 0.4, ki: 4.0}}
reference: {{kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}}
cycles: 1
variations:
  n: {N}
  seed: 2024
  draw:
    plant.params.creep_fraction: {{truncnormal: [0.06, 0.01, 0.0, 0.2]}}
    plant.params.mode_hz: {{uniform: [4.5, 5.5]}}
    plant.params.noise_std: {{scale: {{lognormal: [1.0, 0.2]}}}}
    plant.params.model.weights: {{scale: {{normal: [1.0, 0.05]}}}}
"""


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def _cpu() -> float:
    """CPU seconds of this process and of its ended children (the workers, once stopped)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> int:
    _pin.header("bench_montecarlo (2 worker processes on purpose; threads=1 per process)")
    from hystctl.engine.backends import Dask, Joblib, Serial
    from hystctl.engine.study import run_study
    from hystctl.spec.load import load_spec

    tmp = Path(tempfile.mkdtemp(prefix="hystctl-bench-mc-"))
    spec = tmp / "study.yaml"
    spec.write_text(SPEC, encoding="utf-8")
    t0 = time.perf_counter()
    loaded = load_spec(spec)
    t_load = time.perf_counter() - t0
    print(f"{N:,} variations x 1 run, 1000 samples each (1 s at 1 kHz, 1 Hz); spec loaded, "
          f"drawn and every plant built in {t_load:.2f} s")
    from hystctl.engine.study import make_plan, warm
    from hystctl.spec import builders

    t0 = time.perf_counter()
    warm(make_plan(loaded, builders.build_model(loaded.spec.model, loaded.path, loaded.doc)))
    print(f"the pair's loop loaded (or compiled) in this process in "
          f"{time.perf_counter() - t0:.2f} s")
    results, cpus = {}, {}
    # Dask last: it leaves a thread in this process (its offload pool), and a process with
    # threads starts its workers by spawn, not fork (hystctl.engine.backends._may_fork)
    for name, make in (("serial", Serial), ("joblib", lambda: Joblib(2)),
                       ("dask", lambda: Dask("local:2", timeout=60))):
        backend = make()
        before = _load()
        ticks: list[tuple[float, int]] = []

        def tick(samples, total, label, _ticks=ticks):
            _ticks.append((time.perf_counter(), samples // 1000))

        c0 = _cpu()
        t0 = time.perf_counter()
        study = run_study(loaded, tmp / name, backend, on_progress=tick)
        wall = time.perf_counter() - t0
        cpus[name] = _cpu() - c0
        steady = (sum(n for _, n in ticks[1:]) / (ticks[-1][0] - ticks[0][0])
                  if len(ticks) > 2 else float("nan"))
        results[name] = (study, wall, before, _load(), steady)
        print(f"  {name}: done ({study.backend}) in {wall:.1f} s", flush=True)
    base, base_all = results["serial"][0].seconds, results["serial"][1]
    print(f"{'backend':8s} {'workers':>7s} {'variations [s]':>14s} {'all [s]':>8s} "
          f"{'runs/s':>8s} {'speed-up':>8s} {'efficiency':>10s} {'eff. (var.)':>11s} "
          f"{'steady runs/s':>13s} {'cpu [s]':>8s} {'load before/after':>18s}")
    for name, (study, wall, before, after, steady) in results.items():
        workers = 1 if name == "serial" else 2
        speed = base_all / wall
        print(f"{name:8s} {workers:7d} {study.seconds:14.2f} {wall:8.2f} {N / wall:8.0f} "
              f"{speed:8.2f} {speed / workers:10.2f} {base / study.seconds / workers:11.2f} "
              f"{steady:13.0f} {cpus[name]:8.2f} {before:8.1f} / {after:.1f}")
    same = all((tmp / n / f).read_bytes() == (tmp / "serial" / f).read_bytes()
               for n in ("joblib", "dask") for f in ("summary.csv", "study.csv"))
    table = results["serial"][0].table
    print(f"e_rms over the variations: p5 {table['e_rms_pct_p5'][0]:.3f}, p50 "
          f"{table['e_rms_pct_p50'][0]:.3f}, p95 {table['e_rms_pct_p95'][0]:.3f}, worst "
          f"{table['e_rms_pct_worst'][0]:.4g} % ({table['worst_variation'][0]})")
    print("'all [s]': run_study end to end (the folder checked and locked, the cluster "
          "started, the workers started and warmed, the variations run, the files written, "
          "the workers stopped); 'efficiency': serial's 'all' / (2 x this 'all'), the figure "
          "of the target; 'variations [s]': the variations only (Study.seconds; Dask's "
          "with its cluster's start, which overlaps the first batch), 'eff. "
          "(var.)' from it; 'steady': from the first finished batch to the last; 'cpu': "
          "the CPU time of this process and of the workers over 'all' (what the backend "
          "costs beyond serial's, whatever the neighbours do)")
    effs = {n: base_all / results[n][1] / 2 for n in ("joblib", "dask")}
    print(f"{_ROUND_TAG} joblib {effs['joblib']:.4f} dask {effs['dask']:.4f} same {same}")
    print(f"summaries serial / joblib / dask byte-identical: {same}")
    print(f"{'ok' if same else 'MISSED'} (identical summaries); folders in {tmp}")
    return 0 if same else 1


def rounds() -> int:
    """:func:`main` in ``REPEAT`` fresh interpreters, one after the other; the spread."""
    import subprocess

    env = {**os.environ, "HYSTCTL_BENCH_MC_REPEAT": "1"}
    effs: dict[str, list[float]] = {"joblib": [], "dask": []}
    same = True
    for r in range(REPEAT):
        print(f"-- round {r + 1}/{REPEAT}", flush=True)
        out = subprocess.run([sys.executable, __file__], env=env, capture_output=True,
                             text=True, check=False)
        print(out.stdout, end="", flush=True)
        tags = [ln.split() for ln in out.stdout.splitlines() if ln.startswith(_ROUND_TAG)]
        if out.returncode not in (0, 1) or not tags:
            print(out.stderr, end="")
            return 1
        words = tags[-1]
        effs["joblib"].append(float(words[words.index("joblib") + 1]))
        effs["dask"].append(float(words[words.index("dask") + 1]))
        same = same and words[-1] == "True"
    for name, got in effs.items():
        print(f"{name} efficiency (end to end) over {REPEAT} rounds: "
              + ", ".join(f"{e:.2f}" for e in got)
              + f" (min {min(got):.2f}, median {statistics.median(got):.2f}, "
              f"max {max(got):.2f})")
    print(f"summaries byte-identical in every round: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(rounds() if REPEAT > 1 else main())
