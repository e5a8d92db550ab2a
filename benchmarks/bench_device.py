"""Device-side control on the DEA twin: the generated C closing the loop, 10 and 20 kHz, 60 s.

The device side of a rig in device-side control (:mod:`hystctl.rig.device`): the DEA twin's
compiled steps around the generated C of DIHC + PI (Table I MPIM, ``0.4 + 4/s``; ``hystctl
codegen``, double and float), one call per block of 255 samples (the protocol's largest frame),
for 60 s of samples at 10 kHz and at 20 kHz. Printed: the time per sample and per block (the
device's own timing: median / p99 / max of the blocks), the real-time margin (sample time /
time per sample), and the largest difference of ``y`` and ``u`` from ``hystctl.loop.simulate``
with the project's controller on the same samples (the reference, timed in the same run).

This is the loop's work, not the protocol: no frames are exchanged here (the device-side mode
of ``docs/rig_protocol.md`` end to end, frames and recorder included, is
``bench_device_mode.py``).

Targets: 0 difference in double; the median block faster than its real time by a factor of
10 (a block of 255 samples at 20 kHz in under 1.3 ms). The p99 and the slowest block are
printed: on a shared machine they are set by the scheduler (a block preempted for a time
slice), which a device's timer interrupt does not see.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

from hystctl import codegen
from hystctl.controllers import make_controller
from hystctl.loop import simulate
from hystctl.models import MPIM
from hystctl.noise import noise_matrix
from hystctl.plants import PLANTS
from hystctl.rig.device import DeviceKernel

BLOCK = 255
SECONDS = 60.0
TARGET_MARGIN = 10.0
TABLE_I = dict(thresholds=[0.0, 0.1, 0.2, 0.4, 0.9],
               weights=[-0.7243, -0.1067, -0.1150, -0.0415, -0.0435],
               poly=[-0.2657, 2.1901, 0.0012])


def main() -> int:
    _pin.header("bench_device")
    tmp = Path(tempfile.mkdtemp(prefix="hystctl-bench-device-"))
    plant = PLANTS.cls("dea_twin")()
    model = MPIM(**TABLE_I, direction="inverse")
    ok = True
    for hz in (10_000, 20_000):
        dt = 1.0 / hz
        n = int(SECONDS * hz)
        c = make_controller("combined", model=model, dt=dt, limits=(0.5, 3.5),
                            normalization=plant.normalization)
        t = np.arange(n) * dt
        r = plant.normalization.y_from_n(0.5 + 0.4 * np.sin(2 * np.pi * 1.0 * t - np.pi / 2))
        t0 = time.perf_counter()
        res, _ = simulate(plant, c, r, dt, seed=5)
        t_sim = time.perf_counter() - t0
        noise = noise_matrix(5, 0, n, plant.n_noise)
        plan = codegen.plan_for(c, plant, dt)
        for precision in ("float64", "float32"):
            made = codegen.generate(plan, tmp / f"{hz}_{precision}", name="dev",
                                    precision=precision, n_test=16)
            lib = codegen.Library(codegen.compile_library(made.header.parent, "dev"),
                                  made.manifest)
            dev = DeviceKernel(plant, lib, dt)
            dev.run(r[:2], noise[:2])  # compiles the kernel (once per process and library)
            dev.reset()
            ys = np.empty(n)
            us = np.empty(n)
            blocks = []
            bad = 0
            for a in range(0, n, BLOCK):
                b = min(n, a + BLOCK)
                t0 = time.perf_counter_ns()
                y, u, status = dev.run(r[a:b], noise[a:b])
                blocks.append((time.perf_counter_ns() - t0) / (b - a))
                ys[a:b], us[a:b] = y[:, 0], u[:, 0]
                bad += int(status.any())
            per = np.array(blocks)
            margin = dt * 1e9 / np.median(per)
            dy = float(np.max(np.abs(ys - res.y)))
            du = float(np.max(np.abs(us - res.u)))
            met = margin >= TARGET_MARGIN and bad == 0 and (precision == "float32"
                                                            or dy == du == 0.0)
            ok &= met
            print(f"{hz // 1000} kHz {precision}: {n} samples in {len(blocks)} blocks, "
                  f"ns/sample median {np.median(per):.0f} p99 {np.percentile(per, 99):.0f} "
                  f"max {per.max():.0f}; median margin {margin:.0f}x real time; "
                  f"max |dy| {dy:.2g} mm, |du| {du:.2g} kV vs simulate "
                  f"({t_sim:.1f} s with its compilation); faults {bad}"
                  + ("" if met else "  (missed)"))
    print(f"targets: 0 difference in double, median margin >= {TARGET_MARGIN:g}x: "
          f"{'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
