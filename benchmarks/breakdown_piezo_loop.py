"""Where the piezo loop's time goes: ``bench_piezo_loop.py``'s pair, part by part, in its loop.

Not a benchmark with a target (``run_all.py`` runs ``bench_*.py`` only): for information, the
CPU time per sample (best of 3, n = 1M) of

* :func:`hystctl.loop.simulate` of the piezo twin + ``crpi_split`` (as ``bench_piezo_loop.py``),
  the two noise channels alone (:func:`hystctl.noise.noise_matrix`), and the reference
  shifted by the preview (:func:`hystctl.loop.previewed`);
* the pair's generated loop alone (:func:`hystctl.loop.compiled.loop_for`, the noise given):
  the one ``simulate`` runs (``crpi_split`` reads no plant output: every command first, then
  the twin, :func:`hystctl.loop.compiled.open_loop_for`), the per-sample one
  (:func:`hystctl.loop.template.run`), and the per-sample loop with parts swapped for
  stand-ins (``_piezo_loop_parts.py``): the compensator replaced by a replay of the inputs the
  real run applied (the twin sees the same inputs), the twin's update by one without its
  Preisach stages, with one of them, or by none, the output
  by one without noise. Differences of two loops' times are the cost of what was swapped.

Each loop's line also gives one call's user and system time and its page faults: the loop
allocates its outputs (``us``, ``ys``: 2 x 16 MB for 1M samples of two inputs and two outputs)
every call, and glibc returns such blocks to the system when they are freed, so every call
faults them in afresh (system time). Run with
``GLIBC_TUNABLES=glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=4294967296``
to keep freed blocks in the process: the faults, and their system time, go.

Usage: ``PYTHONPATH=. .venv/bin/python benchmarks/breakdown_piezo_loop.py``. The first run
compiles nine loops (over a minute of CPU); later runs load them from the cache.
"""

from __future__ import annotations

import resource
import time

import _pin  # noqa: F401  (first: pins threads)
import numpy as np
from _piezo_loop_parts import (
    linear_update,
    load_stage_update,
    no_update,
    plain_output,
    replay_step,
    voltage_stage_update,
)
from bench_piezo_loop import DT, model

from hystctl.controllers.crpi_ff import CRPISplit
from hystctl.loop import loop_limits, loop_path, loop_sizes, previewed, simulate
from hystctl.loop.compiled import loop_for
from hystctl.noise import noise_matrix
from hystctl.plants.piezo_twin import PiezoTwin


def best_cpu(fn, repeat: int = 3) -> float:
    """Smallest CPU time of ``repeat`` calls, s."""
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def main() -> int:
    _pin.header("breakdown_piezo_loop")
    twin = PiezoTwin()
    ctrl = CRPISplit(model=model(), inverse="analytic", limits=(-30.0, 150.0))
    n = 1_000_000
    t = np.arange(n) * DT
    r = 10 + 36 * (1 - np.abs(2 * np.mod(t / 0.15, 1.0) - 1))
    simulate(twin, ctrl, r[:100], DT)
    _, cp, cc = loop_path(twin, ctrl, DT)
    res, _ = simulate(twin, ctrl, r, DT, seed=1)
    applied = np.ascontiguousarray(np.column_stack([res.inputs["u"], res.inputs["F"]]))
    ahead = previewed(r.reshape(-1, 1), None, 1)
    noise = noise_matrix(1, 0, n, 2)
    exo = np.empty((n, 2))
    lo, hi, rate = loop_limits(twin, ctrl, DT)
    cmd = np.array([0, 1])
    sizes = loop_sizes(2, 2, 2)

    def ns(seconds: float) -> float:
        return seconds / n * 1e9

    print(f"{'part (n=1M)':58s} {'ns/sample CPU':>13s}")
    whole = best_cpu(lambda: simulate(twin, ctrl, r, DT, seed=1))
    print(f"{'simulate (twin + crpi_split)':58s} {ns(whole):13.1f}")
    print(f"{'  noise_matrix, two channels':58s} "
          f"{ns(best_cpu(lambda: noise_matrix(1, 0, n, 2))):13.1f}")
    print(f"{'  previewed reference':58s} "
          f"{ns(best_cpu(lambda: previewed(r.reshape(-1, 1), None, 1))):13.1f}")
    # simulate's loop: crpi_split reads no output, so every command first, then the twin
    # (hystctl.loop.compiled.open_loop_for); the rows below it run the per-sample loop (run)
    open_run = loop_for(cp.output, cp.update, cc.step, reads_outputs=cc.reads_outputs)
    loops = (
        ("loop alone (noise given), commands first, then the twin", cp.output, cp.update,
         cc.step, ahead, open_run),
        ("loop alone per sample: twin + compensator", cp.output, cp.update, cc.step, ahead),
        ("  compensator, no twin update", cp.output, no_update, cc.step, ahead),
        ("  compensator, twin without its Preisach stages", cp.output, linear_update, cc.step,
         ahead),
        ("  compensator, twin with its voltage stage only", cp.output, voltage_stage_update,
         cc.step, ahead),
        ("  compensator, twin with its load stage only", cp.output, load_stage_update, cc.step,
         ahead),
        ("  replayed inputs, twin", cp.output, cp.update, replay_step, applied),
        ("  replayed inputs, twin, output without noise", plain_output, cp.update,
         replay_step, applied),
        ("  replayed inputs, twin without its Preisach stages", cp.output, linear_update,
         replay_step, applied),
        ("  replayed inputs, no twin update (the loop's own work)", cp.output, no_update,
         replay_step, applied),
        ("  the same, output without noise", plain_output, no_update, replay_step, applied),
    )
    for name, out, upd, step, ref, *given in loops:
        run = given[0] if given else loop_for(out, upd, step)

        def call(run=run, ref=ref):
            # the result arrays allocated per call, as simulate does
            return run(ref, exo, noise, cmd, lo, hi, rate, twin.rest_input(),
                       twin.initial_state(), cp.params, ctrl.initial_state(), cc.params,
                       sizes, np.empty((n, 2)), np.empty((n, 2)))

        call()
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        call()
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        one = (f"one call: user {ns(r1.ru_utime - r0.ru_utime):5.1f}, system "
               f"{ns(r1.ru_stime - r0.ru_stime):4.1f} ns, {r1.ru_minflt - r0.ru_minflt} page "
               "faults")
        print(f"{name:58s} {ns(best_cpu(call)):13.1f}   ({one})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
