"""Device-side control end to end: ``hystctl track`` in ``mode: device`` on ``hystctl emulate
--controller``, the DEA twin with DIHC + PI at 10 and 20 kHz for 60 s.

For each rate: the spec's controller is generated (``hystctl codegen``: its ``Ts`` is the
rate's) and compiled, an emulator process serves the DEA twin with that C (the very files a
firmware is built with), and ``hystctl track`` streams the references in blocks of 255
samples and records every data block. Printed: the status, the samples planned / recorded /
lost, the device's own timing (lateness median / p99 / max, overruns), the host's longest wait
for a data frame, the run's wall time against its 60 s of samples (the reference: real time),
and the largest difference of the recorded ``u`` from the generated step recomputed offline on
the recorded ``r`` and ``y`` (ctypes, 0 expected).

Target (the goal of device-side control): COMPLETED with 0 samples lost at both rates and
the device's timing in ``meta.json``. Printed, not targets: the lateness and overruns (on a
shared machine they are the scheduler's: the emulator's burst per block woken late, which a
device's timer interrupt does not see), and the recomputed ``u``'s difference: ``data.csv``
holds 9 decimals, which do not hold the float32 reading of a displacement below 2**-6 mm
exactly (the DEA twin starts at rest, y near 0), so the offline step sees other readings there
than the device did (``tests/system/test_device_mode.py`` checks the equality bit for bit on
readings the CSV holds exactly).

``--seconds S`` shortens the runs; ``--realtime-priority P`` runs the emulator and the host
under ``SCHED_FIFO`` (root or CAP_SYS_NICE).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import _pin  # noqa: F401  (first: pins threads and the core)
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HYSTCTL = Path(sys.executable).with_name("hystctl")

SPEC = """\
experiment: device-{hz}
plant:
  kind: rig
  params:
    url: '{url}'
    mode: device
    block: 255
    lead: 16
    inputs: [{{name: u, unit: kV, range: [0.5, 3.5], slew: 30.0, safe: 0.5}}]
    outputs: [{{name: y, unit: mm, range: [-1.0, 6.0]}}]
    normalization: {{u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}}
    timeout: 1.0
    connect_timeout: 60
{rt}seed: 5
dt: {dt!r}
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {{kind: combined, kp: 0.4, ki: 4.0}}
reference: {{kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}}
duration: {seconds!r}
"""


def _emulator(args: list[str]) -> tuple[subprocess.Popen, str, list[str]]:
    proc = subprocess.Popen([str(HYSTCTL), "emulate", "--port", "0", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: list[str] = []
    found: dict = {}

    def read() -> None:
        for line in proc.stdout:
            lines.append(line.rstrip())
            m = re.search(r"listening on (socket://127\.0\.0\.1:\d+)", line)
            if m:
                found["url"] = m.group(1)

    threading.Thread(target=read, daemon=True).start()
    end = time.monotonic() + 600
    while "url" not in found:
        if proc.poll() is not None or time.monotonic() > end:
            proc.kill()
            raise SystemExit("hystctl emulate did not start:\n" + "\n".join(lines))
        time.sleep(0.05)
    return proc, found["url"], lines


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rates", default="10000,20000")
    ap.add_argument("--realtime-priority", type=int, default=None)
    opts = ap.parse_args()
    _pin.header("bench_device_mode")
    from hystctl import codegen

    tmp = Path(tempfile.mkdtemp(prefix="hystctl-bench-device-mode-"))
    (tmp / "twin.yaml").write_text("kind: dea_twin\n", encoding="utf-8")
    ok = True
    for hz in (int(x) for x in opts.rates.split(",")):
        dt = 1.0 / hz
        rt = (f"    realtime_priority: {opts.realtime_priority}\n"
              if opts.realtime_priority else "")
        gen = tmp / f"gen{hz}.yaml"
        gen.write_text(SPEC.format(hz=hz, url="socket://127.0.0.1:1", rt=rt, dt=dt,
                                   seconds=opts.seconds), encoding="utf-8")
        fw = tmp / f"fw{hz}"
        made = codegen.generate(codegen.plan_from_spec(gen), fw, name="dea", n_test=16)
        lib = codegen.compile_library(fw, "dea")
        emu_args = [str(tmp / "twin.yaml"), "--controller", str(made.manifest)]
        if opts.realtime_priority:
            emu_args += ["--realtime-priority", str(opts.realtime_priority)]
        t0 = time.perf_counter()
        proc, url, lines = _emulator(emu_args)
        t_start = time.perf_counter() - t0
        try:
            spec = tmp / f"spec{hz}.yaml"
            spec.write_text(SPEC.format(hz=hz, url=url, rt=rt, dt=dt, seconds=opts.seconds),
                            encoding="utf-8")
            out = tmp / f"runs{hz}"
            t0 = time.perf_counter()
            res = subprocess.run([str(HYSTCTL), "track", str(spec), "--out", str(out),
                                  "--quiet", "--no-figures"], capture_output=True, text=True,
                                 timeout=opts.seconds * 5 + 600, check=False)
            wall = time.perf_counter() - t0
        finally:
            proc.terminate()
            proc.wait(30)
        folders = sorted(out.glob("000*"))
        if not folders:
            print(f"{hz // 1000} kHz: no run folder (exit {res.returncode}): "
                  f"{res.stderr.strip()[-600:]}")
            ok = False
            continue
        meta = json.loads((folders[0] / "meta.json").read_text())
        t = meta.get("timing", {})
        import pandas as pd

        d = pd.read_csv(folders[0] / "data.csv")
        again, _ = codegen.Library(lib, made.manifest).run(
            d.r.to_numpy().astype(np.float32), d.y.to_numpy())
        du = float(np.max(np.abs(again[:, 0].astype(np.float32)
                                 - d.u.to_numpy().astype(np.float32)))) if len(d) else np.nan
        late = t.get("device_lateness_us", {})
        ulp = float(np.spacing(np.float32(np.max(np.abs(d.u))))) if len(d) else np.nan
        met = (meta["status"] == "COMPLETED" and t.get("lost_samples") == 0
               and t.get("samples_recorded") == int(round(opts.seconds * hz)))
        ok &= met
        print(f"{hz // 1000} kHz, {opts.seconds:g} s: {meta['status']}"
              + (f" ({meta.get('error')})" if meta.get("error") else "")
              + f"; samples planned {t.get('samples_planned')} recorded "
              f"{t.get('samples_recorded')} lost {t.get('lost_samples')}; device lateness "
              f"median {late.get('median')} p99 {late.get('p99')} max {late.get('max')} us, "
              f"overruns {t.get('device_overruns')}; host's longest wait for a D frame "
              f"{t.get('host_longest_wait_ms')} ms; track {wall:.1f} s for "
              f"{opts.seconds:g} s of samples (emulator start {t_start:.1f} s); recomputed u: "
              f"max |du| {du:.3g} kV ({du / ulp:.0f} float32 ulp); load "
              f"{[round(x, 1) for x in t.get('load_average') or []]}"
              + ("" if met else "  (missed)"))
    print(f"targets: COMPLETED, 0 lost, at every rate: "
          f"{'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
