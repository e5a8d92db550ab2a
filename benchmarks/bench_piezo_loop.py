"""Closed-loop throughput on one core: piezo twin + inverse CRPI compensator, network in the loop.

Times :func:`hystctl.loop.simulate` of the piezo twin (amplifier, two discrete Preisach
stages, coupling, creep + mode, two noise channels) under the ``crpi_split`` compensator (analytic
eqs. 19–21 for the voltage and eq. 15 for the load, the eq. 8 coupling network evaluated
inline every sample), against the plain-Python reference of the same pair in the same run:
:func:`hystctl.loop.simulate_reference`, the Python loop over the twin's Python step
(:meth:`PiezoTwin.output`, :meth:`PiezoTwin.update`) and the compensator's
(:meth:`CRPICompensator.step`), which agree with the compiled path to 1e-12.

Targets: >= 5e6 samples/s and >= 100x the plain reference.
"""

from __future__ import annotations

import time

import _pin  # noqa: F401  (first: pins threads)
import numpy as np

from hystctl.controllers.crpi_ff import CRPISplit
from hystctl.loop import loop_path, simulate, simulate_reference
from hystctl.models import CouplingNetwork, CRPIModel, RDPIModel, Signal
from hystctl.plants.piezo_twin import PiezoTwin

TARGET_RATE = 5e6
TARGET_RATIO = 100.0
DT = 1e-4


def model() -> CRPIModel:
    rng = np.random.default_rng(0)
    h1 = RDPIModel(thresholds=[0, 5, 10, 15, 20, 25, 45],
                   weights=[0.65, 0.16, 0.05, 0.04, 0.01, 0.07, 0.02],
                   slopes=[1e-4, 3e-6, -9e-5, -4e-5, 2e-5, -1e-4, -1e-4], input=Signal("u", "V"))
    h2 = RDPIModel(thresholds=[0, 10, 20, 30, 40], weights=[-0.014, 0, -3e-4, -3e-3, 4e-3],
                   slopes=[0.0] * 5, input=Signal("F", "N"))
    net = CouplingNetwork(w_in=rng.normal(size=(6, 2)), b_in=rng.normal(size=6),
                          w_out=0.1 * rng.normal(size=6), input_offset=[40, 0],
                          input_scale=[40, 90])
    return CRPIModel(h1=h1, h2=h2, coupling=net)


def python_reference(twin, ctrl, r, seed):
    """The plain Python path of the same pair: displacement ``y`` per sample."""
    res, _ = simulate_reference(twin, ctrl, r, DT, seed=seed)
    return res.y


def main() -> int:
    _pin.header("bench_piezo_loop")
    twin = PiezoTwin()
    ctrl = CRPISplit(model=model(), inverse="analytic", limits=(-30.0, 150.0))
    n = 1_000_000
    t = np.arange(n) * DT
    period = 0.15
    r = 10 + 36 * (1 - np.abs(2 * np.mod(t / period, 1.0) - 1))
    t0 = time.perf_counter()
    simulate(twin, ctrl, r[:100], DT)
    first = time.perf_counter() - t0
    assert loop_path(twin, ctrl, DT)[0] == "compiled"
    t_fast = _pin.best_of(lambda: simulate(twin, ctrl, r, DT, seed=1), repeat=5)
    rate = n / t_fast
    # for information: the same on the CPU time the process got (a shared machine's other
    # load takes wall time, not this figure); the verdict is on wall time
    cpu = float("inf")
    for _ in range(3):
        c0 = time.process_time()
        simulate(twin, ctrl, r, DT, seed=1)
        cpu = min(cpu, time.process_time() - c0)
    n_ref = 5_000
    t_ref = _pin.best_of(lambda: python_reference(twin, ctrl, r[:n_ref], 1), repeat=2)
    ref = n_ref / t_ref
    a, _ = simulate(twin, ctrl, r[:n_ref], DT, seed=1)
    b = python_reference(twin, ctrl, r[:n_ref], 1)
    agree = float(np.max(np.abs(a.y - b)))
    ratio = rate / ref
    passed = rate >= TARGET_RATE and ratio >= TARGET_RATIO
    print(f"simulate (piezo twin + crpi_split, network in the loop, n=1M): {rate:.3e} samples/s "
          f"(on CPU time: {n / cpu:.3e})")
    print(f"plain Python reference (n={n_ref}): {ref:.3e} samples/s")
    print(f"ratio {ratio:.1f}x; compiled vs reference max |diff z| {agree:.2e} um")
    print(f"first call in this process (loop loaded or compiled): {first:.2f} s")
    print(f"{'ok' if passed else 'MISSED'} (>= {TARGET_RATE:.0e} samples/s, >= "
          f"{TARGET_RATIO:.0f}x)")
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
