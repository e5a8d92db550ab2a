"""Closed-loop throughput on one core: DEA twin + DIHC + PI, compiled vs plain Python.

Times :func:`hystctl.loop.simulate` (the generic compiled loop of the pair, noise generation
and result assembly included) on the two-level controller of DEA Fig. 11 (identified-like MPIM
feedforward + PI 0.4 + 4/s) driving the DEA twin (MPIM-inverse hysteresis solved per sample,
creep, mode, sensor noise, saturation), and :func:`hystctl.loop.simulate_reference` (plain
Python per-sample loop over ``Controller.step`` and the twin's plain Python step) in the same
run; prints samples/s and the ratio, and how long the first call takes in this process (the
pair's loop loaded from the cache of generated loops, or compiled).

Where the time goes, each part timed alone (wall and CPU time, ns per sample): the loop kernel
(noise pre-generated), the same loop with the twin's hysteresis replaced by the identity
``h = V_n`` (no solve), the same again with the twin's exact solve computed beside the loop's
path instead of on it (its work without its latency; ``_loop_parts.py``), the sensor noise,
and the twin's per-sample inverse (:func:`hystctl.inverse.kernels.solve_step_near`) alone over
the reference's voltages, beside the piece walk it falls back to
(:func:`hystctl.inverse.kernels.solve_step`).

Targets: >= 2e7 samples/s (wall time, best of 5) and >= 100x the plain reference. The CPU
time of each figure is printed beside it: on a shared machine the wall time also counts the
time other processes hold the core.
"""

from __future__ import annotations

import time

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np
from _loop_parts import beside_state, near_sequence, update_beside, update_identity

from hystctl.controllers import make_controller
from hystctl.inverse.kernels import solve_sequence
from hystctl.loop import loop_path, simulate, simulate_reference
from hystctl.loop.compiled import loop_for
from hystctl.models import TABLE_I
from hystctl.noise import noise_matrix, sensor_noise
from hystctl.plants import DEATwin

TARGET_RATE = 2e7
TARGET_RATIO = 100.0
DT = 1e-3


def _tail(n: int):
    """The loop's last arguments for one input, output and command, per call: its ``sizes``
    and fresh result arrays (as :func:`hystctl.loop.simulate` allocates them), or ``n_out,
    n_cmd`` in a checkout from before the loop was compiled for its sizes (this file also
    times other checkouts, put first on ``PYTHONPATH``)."""
    try:
        from hystctl.loop import loop_sizes
    except ImportError:
        return lambda: (1, 1)
    sizes = loop_sizes(1, 1, 1)
    return lambda: (sizes, np.empty((n, 1)), np.empty((n, 1)))


def best_cpu(fn, repeat: int) -> float:
    """Smallest CPU time (``time.process_time``) of ``repeat`` calls, in s.

    On a shared, loaded machine the wall time also counts the time other processes hold the
    core; the CPU time is the figure of the code itself. Both are printed.
    """
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> int:
    _pin.header("bench_loop")
    twin = DEATwin()
    nz = twin.normalization
    # a controller model that is not the twin's own (as if identified): weights off by 10 %
    model = TABLE_I.copy(weights=TABLE_I.weights * 0.9)
    c = make_controller("combined", model=model, kp=0.4, ki=4.0, dt=DT, normalization=nz)
    n = 1_000_000
    t = np.arange(n) * DT
    r = nz.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * 0.5 * t))
    t0 = time.perf_counter()
    simulate(twin, c, r[:100], DT)  # compile / load the cache outside the timing
    first = time.perf_counter() - t0
    t_fast = _pin.best_of(lambda: simulate(twin, c, r, DT, seed=1), repeat=5)
    rate = n / t_fast
    cpu_fast = best_cpu(lambda: simulate(twin, c, r, DT, seed=1), repeat=5)

    _, cp, cc = loop_path(twin, c, DT)
    kargs = (r.reshape(-1, 1), np.full((n, 1), 0.5), noise_matrix(1, 0, n, 1),
             np.array([0]), np.array([0.5]), np.array([3.5]), np.array([np.inf]),
             np.array([0.5]), twin.initial_state(), cp.params, c.initial_state(), cc.params)
    beside = kargs[:8] + (beside_state(twin),) + kargs[9:]
    tail = _tail(n)
    run = loop_for(cp.output, cp.update, cc.step)
    run_identity = loop_for(cp.output, update_identity, cc.step)
    run_beside = loop_for(cp.output, update_beside, cc.step)
    v_n = (0.5 - 0.4 * np.cos(2 * np.pi * 0.5 * t))
    m = twin.model
    run_identity(*kargs, *tail())  # compile / load outside the timing
    run_beside(*beside, *tail())
    near_sequence(v_n[:10], m.thresholds, m.weights, *m.poly, np.zeros(5), True, 1.0, 0.0)
    parts = {
        "loop kernel alone (noise given)": lambda: run(*kargs, *tail()),
        "  the same, hysteresis h = V_n (no solve)": lambda: run_identity(*kargs, *tail()),
        "  the same, the solve beside the path": lambda: run_beside(*beside, *tail()),
        "sensor_noise alone": lambda: sensor_noise(1, 0, n),
        "twin inverse solve_step_near alone (sequence)": lambda: near_sequence(
            v_n, m.thresholds, m.weights, *m.poly, np.zeros(5), True, 1.0, 0.0),
        "  solve_step (the piece walk) alone": lambda: solve_sequence(
            v_n, m.thresholds, m.weights, *m.poly, np.zeros(5), True, 1.0, 0.0),
    }
    times = {name: (_pin.best_of(fn, repeat=5), best_cpu(fn, repeat=5))
             for name, fn in parts.items()}

    n_ref = 20_000
    t_ref = _pin.best_of(lambda: simulate_reference(twin, c, r[:n_ref], DT, seed=1), repeat=2)
    ref = n_ref / t_ref
    ratio = rate / ref
    cpu_ref = best_cpu(lambda: simulate_reference(twin, c, r[:n_ref], DT, seed=1), repeat=2)
    a, _ = simulate(twin, c, r[:n_ref], DT, seed=1)
    b, _ = simulate_reference(twin, c, r[:n_ref], DT, seed=1)
    agree = float(max(np.abs(a.u - b.u).max(), np.abs(a.y - b.y).max()))

    passed = rate >= TARGET_RATE and ratio >= TARGET_RATIO
    print(f"{'path':44s} {'samples/s (wall, best of)':>26s} {'CPU':>10s}")
    print(f"{'simulate (twin + DIHC + PI, n=1M)':44s} {rate:26.3e} {n / cpu_fast:10.3e}")
    print(f"{'simulate_reference (plain Python, n=20k)':44s} {ref:26.3e} {n_ref / cpu_ref:10.3e}")
    print(f"ratio {ratio:.1f}x (CPU {(n / cpu_fast) / (n_ref / cpu_ref):.1f}x); compiled vs "
          f"reference max |diff| {agree:.2e} (u kV, y mm)")
    print(f"first call in this process (loop loaded or compiled): {first:.2f} s")
    print(f"{'where the time goes (n=1M)':44s} {'ns/sample (wall, best of)':>26s} {'CPU':>10s}")
    print(f"{'simulate':44s} {1e9 * t_fast / n:26.1f} {1e9 * cpu_fast / n:10.1f}")
    for name, (wall, cpu) in times.items():
        print(f"{name:44s} {1e9 * wall / n:26.1f} {1e9 * cpu / n:10.1f}")
    verdict = "ok" if passed else "MISSED"
    print(f"{verdict} (>= {TARGET_RATE:.0e} samples/s wall, >= {TARGET_RATIO:.0f}x; the CPU-time "
          f"figure is {n / cpu_fast / TARGET_RATE:.2f} of the rate target)")
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
