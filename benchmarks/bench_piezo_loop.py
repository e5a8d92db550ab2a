"""Closed-loop throughput on one core: piezo twin + inverse CRPI compensator, network in the loop.

Times :func:`hystctl.loop.simulate` of the piezo twin (amplifier, two discrete Preisach
stages, coupling, creep + mode, two noise channels) under the ``crpi_split`` compensator (analytic
eqs. 19–21 for the voltage and eq. 15 for the load, the eq. 8 coupling network evaluated
inline every sample; ``crpi_split`` reads no plant output, so the loop computes every command
first and then the twin over them, :func:`hystctl.loop.compiled.open_loop_for`, the same samples as
the per-sample loop), against the plain-Python reference of the same pair in the same run:
:func:`hystctl.loop.simulate_reference`, the Python loop over the twin's Python step
(:meth:`PiezoTwin.output`, :meth:`PiezoTwin.update`) and the compensator's
(:meth:`CRPICompensator.step`), which agree with the compiled path to 1e-12.

For information it also times each part alone in a compiled micro-loop on the signals of the
timed run (the twin's update on the applied inputs, each Preisach stage on its input, the
compensator's step, the network, each analytic inverse), in ns per sample of CPU time: where
the loop's time goes. The micro-loops call each part as :func:`crpi_ff_step` calls it (the
inverses with their precomputed constants, the rate-free load model and the unclamped network
where the parameters say so), so they need a checkout with these functions first on
``PYTHONPATH``.

Targets: >= 1e7 samples/s (the project's goal for this loop) and >= 100x the plain reference.
"""

from __future__ import annotations

import time

import _pin  # noqa: F401  (first: pins threads)
import numpy as np
from numba import njit

from hystctl.controllers.crpi_ff import CRPISplit, crpi_ff_step
from hystctl.inverse.crpi import pi_inverse_step_pre, rdpi_inverse_step_pre
from hystctl.loop import loop_path, simulate, simulate_reference
from hystctl.loop.borrow import borrow, borrow_tuple
from hystctl.models import CouplingNetwork, CRPIModel, RDPIModel, Signal
from hystctl.models.network import network_eval, network_eval_in_range
from hystctl.models.preisach_banded import AUX, banded_step_at
from hystctl.plants.piezo_twin import PiezoTwin, piezo_update

TARGET_RATE = 1e7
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


@njit
def _twin_alone(u, state, params):
    inputs = np.zeros(2)
    sb, pb, ub = borrow(state), borrow_tuple(params), borrow(inputs)
    acc = 0.0
    for k in range(u.shape[0]):
        ub[0] = u[k, 0]
        ub[1] = u[k, 1]
        piezo_update(ub, sb, pb)
        acc += sb[2]
    return acc


@njit
def _voltage_stage_alone(u, state, p):
    sb, p = borrow(state), borrow_tuple(p)
    acc = 0.0
    v = 0.0
    for k in range(u.shape[0]):
        v = p[1] * v + (1.0 - p[1]) * u[k, 0]  # the amplifier: the stage's input
        acc += banded_step_at(v, p[5], p[6], 1.0, p[8], 0.0, sb, p[10], sb, p[31], p[29], p[7])
    return acc


@njit
def _load_stage_alone(u, state, p):
    sb, p = borrow(state), borrow_tuple(p)
    acc = 0.0
    for k in range(u.shape[0]):
        acc += banded_step_at(u[k, 1], p[11], p[12], 1.0, p[14], 0.0, sb, p[16], sb,
                              p[31] + AUX, p[30], p[13])
    return acc


@njit
def _compensator_alone(ref, state, params):
    sb, pb, rb = borrow(state), borrow_tuple(params), borrow(ref)
    out, y = np.zeros(2), np.zeros(2)
    acc = 0.0
    for k in range(ref.shape[0]):
        crpi_ff_step(rb, k, y, sb, pb, out)
        acc += out[0]
    return acc


@njit
def _network_alone(u, p):
    p = borrow_tuple(p)
    acc = 0.0
    for k in range(u.shape[0]):
        if p.net_in_range:  # as crpi_ff_step: without exp's clamp where it cannot act
            acc += network_eval_in_range(u[k, 0], u[k, 1], p.net_a, p.net_b, p.net_c, p.net_w,
                                         p.net_d, p.net_kp, p.net_kb)
        else:
            acc += network_eval(u[k, 0], u[k, 1], p.net_a, p.net_b, p.net_c, p.net_w, p.net_d,
                                p.net_kp, p.net_kb)
    return acc


@njit
def _h1_inverse_alone(ref, state, p):
    sb, p = borrow(state), borrow_tuple(p)
    acc = 0.0
    for k in range(ref.shape[0]):
        # as crpi_ff_step calls it: the target less the bias, the precomputed constants
        acc += rdpi_inverse_step_pre((1.0 - p.rho) * ref[k, 0] - p.b1, sb, 0, p.r1, p.k1, p.a1,
                                     p.inv_dt, p.alpha1, p.r01, p.w01, p.ca1, p.ck1,
                                     p.dh_lo1, p.dh_hi1)
    return acc


@njit
def _h2_inverse_alone(ref, state, p):
    sb, p = borrow(state), borrow_tuple(p)
    acc = 0.0
    for k in range(ref.shape[0]):
        if p.h2_rate_free:  # as crpi_ff_step: without the rate where every slope is 0
            acc += pi_inverse_step_pre(-p.rho * ref[k, 0] - p.b2n, sb, p.o2, p.r2, p.a2n,
                                       p.inv_dt, p.alpha2, p.ca2)
        else:
            acc += rdpi_inverse_step_pre(-p.rho * ref[k, 0] - p.b2n, sb, p.o2, p.r2, p.k2n,
                                         p.a2n, p.inv_dt, p.alpha2, p.r02, p.w02, p.ca2, p.ck2,
                                         p.dh_lo2, p.dh_hi2)
    return acc


def parts(twin, ctrl, r) -> None:
    """Print each part's ns per sample alone (CPU time, best of 3; module docstring)."""
    res, _ = simulate(twin, ctrl, r, DT, seed=1)
    u = np.ascontiguousarray(np.column_stack([res.inputs["u"], res.inputs["F"]]))
    ahead = np.ascontiguousarray(np.r_[r[1:], r[-1:]].reshape(-1, 1))  # preview = 1
    pp = twin.compiled(DT).params
    cp = ctrl.loop_params(twin, DT)
    runs = (
        ("twin update (both stages, amplifier, coupling, creep + mode)",
         lambda: _twin_alone(u, twin.initial_state(), pp)),
        ("  voltage Preisach stage (90 levels)",
         lambda: _voltage_stage_alone(u, twin.initial_state(), pp)),
        ("  load Preisach stage (40 levels)",
         lambda: _load_stage_alone(u, twin.initial_state(), pp)),
        ("compensator step (crpi_split, analytic)",
         lambda: _compensator_alone(ahead, ctrl.initial_state(), cp)),
        ("  network (eq. 8)", lambda: _network_alone(u, cp)),
        ("  H1 inverse (eqs. 19-21)",
         lambda: _h1_inverse_alone(ahead, ctrl.initial_state(), cp)),
        ("  H2 inverse (eq. 15)",
         lambda: _h2_inverse_alone(ahead, ctrl.initial_state(), cp)),
    )
    print("each part alone, ns/sample of CPU time (for information):")
    for name, fn in runs:
        fn()
        best = float("inf")
        for _ in range(3):
            c0 = time.process_time()
            fn()
            best = min(best, time.process_time() - c0)
        print(f"  {name:62s} {best / len(r) * 1e9:6.1f}")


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
    parts(twin, ctrl, r)
    print(f"{'ok' if passed else 'MISSED'} (>= {TARGET_RATE:.0e} samples/s, >= "
          f"{TARGET_RATIO:.0f}x)")
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
