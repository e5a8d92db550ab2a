"""The paced real-time loop against ``hystctl emulate``: lateness at 1 kHz, and how fast it holds.

This process is the host: it runs ``hystctl.rig.session.run_rig_spec`` on a rig spec (the DEA twin
served by a ``hystctl emulate`` subprocess on loopback; DIHC + PI 0.4 + 4/s, the compiled
controller step; the default 20 ms reply timeout) and reads the run's ``meta.json`` timing:
lateness (cycle start - deadline) and round trip median / p99 / max, overruns, lost samples
(planned - recorded; a lost frame also fails the run: the emulator checks every sequence
number). The load average is printed with every figure: on a shared 2-core machine it is the
first thing that moves them.

1. **1 kHz for 60 s**, both ends under ``SCHED_FIFO`` on one CPU (the rig's
   ``realtime_priority`` and ``cpu``, the emulator's ``--realtime-priority --cpu``) when the
   process may (root or CAP_SYS_NICE; otherwise normal scheduling, and said so);
2. **the highest rate that holds**: 2, 5, 10, 20 kHz for 10 s each (same set-up);
3. for reference, 1 kHz for 10 s under normal scheduling (no priority, no pinning; a 100 ms
   reply timeout, so that the run shows its lateness instead of failing at the first stall).

Target: at 1 kHz for 60 s, p99 lateness <= 200 us and no lost sample.

    .venv/bin/python benchmarks/bench_paced.py [--seconds 60] [--cpu 1] [--priority 50]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import _pin  # (before numpy: pins the thread pools)

ROOT = Path(__file__).resolve().parents[1]
HYSTCTL = ROOT / ".venv" / "bin" / "hystctl"
TARGET_P99_US = 200.0

SPEC = """\
experiment: bench-paced
plant:
  kind: rig
  params:
    url: {url}
    inputs: [{{name: u, unit: kV, range: [0.5, 3.5], slew: 1000.0, safe: 0.5}}]
    outputs: [{{name: y, unit: mm, range: [-2.0, 8.0]}}]
    normalization: {{u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}}
    connect_timeout: 10.0
{sched}
seed: 5
dt: {dt}
chunk: 1.0
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {{kind: combined, kp: 0.4, ki: 4.0}}
reference: {{kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
             phase: -1.5707963267948966}}
duration: {seconds}
"""


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def can_realtime() -> bool:
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, old[0], old[1])
        return True
    except (AttributeError, OSError):
        return False


class Emulator:
    def __init__(self, *opts: str) -> None:
        self.proc = subprocess.Popen([str(HYSTCTL), "emulate", "--plant", "dea_twin", "--port",
                                      "0", *opts], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.url = None
        self.head = []
        threading.Thread(target=self._read, daemon=True).start()
        end = time.monotonic() + 180
        while self.url is None:
            if self.proc.poll() is not None or time.monotonic() > end:
                self.stop()
                raise SystemExit("hystctl emulate did not start: " + " | ".join(self.head))
            time.sleep(0.05)

    def _read(self) -> None:
        for line in self.proc.stdout:
            if len(self.head) < 3:
                self.head.append(line.strip())
            m = re.search(r"(socket://127\.0\.0\.1:\d+)", line)
            if m:
                self.url = m.group(1)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()


#: numbers the runs of this benchmark (their spec and output folder names)
_RUN_NUMBER = itertools.count()


def run(url: str, rate: float, seconds: float, sched: dict, folder: Path) -> dict:
    from hystctl.rig.session import run_rig_spec

    lines = "".join(f"    {k}: {v}\n" for k, v in sched.items()).rstrip("\n")
    # a folder of its own per run: a run into a folder holding a result is refused
    spec = folder / f"rig-{next(_RUN_NUMBER):02d}-{int(rate)}hz-{seconds:g}s.yaml"
    spec.write_text(SPEC.format(url=url, dt=repr(1.0 / rate), seconds=seconds, sched=lines))
    out = folder / spec.stem
    before = load()
    summary = run_rig_spec(spec, out)
    meta = json.loads((out / "000" / "meta.json").read_text())
    t = meta["timing"]
    ok = (meta["status"] == "COMPLETED" and t["lost_samples"] == 0
          and t["lateness_us"]["p99"] is not None and t["lateness_us"]["p99"] <= TARGET_P99_US)
    return {"rate": rate, "seconds": seconds, "status": meta["status"], "error": meta["error"],
            "late": t["lateness_us"], "rtt": t["rtt_us"], "overruns": t["overruns"],
            "lost": t["lost_samples"], "cycles": t["cycles"], "scheduling": t["scheduling"],
            "load_before": before, "load_after": load(), "ok": ok,
            "e_rms": float(summary["e_rms_pct"][0]) if ok else None}


def show(r: dict) -> None:
    la, rt = r["late"], r["rtt"]
    print(f"  {r['rate'] / 1e3:5.1f} kHz x {r['seconds']:g} s: {r['status']}, {r['cycles']} "
          f"cycles, lost {r['lost']}; lateness median {la['median']} / p99 {la['p99']} / max "
          f"{la['max']} us; round trip median {rt['median']} / p99 {rt['p99']} / max {rt['max']}"
          f" us; {r['overruns']} overrun(s); {r['scheduling']}")
    print(f"      {r['load_before']} before, {r['load_after']} after"
          + (f"; e_rms {r['e_rms']:.4f} %" if r["e_rms"] is not None else "")
          + ("" if r["status"] == "COMPLETED" else f"; {r['error']}"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--cpu", type=int, default=(os.cpu_count() or 1) - 1)
    ap.add_argument("--priority", type=int, default=50)
    ap.add_argument("--rates", default="2000,5000,10000,20000")
    args = ap.parse_args()
    _pin.header("bench_paced")
    rt = can_realtime()
    sched = {"realtime_priority": args.priority, "cpu": args.cpu} if rt else {}
    emu_opts = ["--realtime-priority", str(args.priority), "--cpu", str(args.cpu)] if rt else []
    where = (f"SCHED_FIFO {args.priority} on cpu {args.cpu}" if rt
             else "normal scheduling (SCHED_FIFO not permitted)")
    print(f"host and emulator: {where}")
    emu = Emulator(*emu_opts)
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix="bench-paced-") as tmp:
            folder = Path(tmp)
            first = run(emu.url, 1000.0, 1.0, sched, folder)  # compile / load every kernel
            print(f"0) warm-up, 1 kHz for 1 s: {first['status']}")
            print(f"1) 1 kHz for {args.seconds:g} s (target: p99 lateness <= "
                  f"{TARGET_P99_US:g} us, no lost sample)")
            main_run = run(emu.url, 1000.0, args.seconds, sched, folder)
            show(main_run)
            print("2) the highest rate that holds (10 s each)")
            best = 1000.0 if main_run["ok"] else None
            for rate in (float(x) for x in args.rates.split(",")):
                r = run(emu.url, rate, 10.0, sched, folder)
                show(r)
                results.append(r)
                if r["ok"]:
                    best = rate
            print(f"   highest rate that holds: {best / 1e3:g} kHz" if best else
                  "   no rate held")
            if rt:
                print("3) reference: 1 kHz for 10 s under normal scheduling (no priority, no cpu, "
                      "timeout 100 ms)")
                emu.stop()
                emu = Emulator()
                run(emu.url, 1000.0, 1.0, {"timeout": 0.1}, folder)
                show(run(emu.url, 1000.0, 10.0, {"timeout": 0.1}, folder))
    finally:
        emu.stop()
    ok = main_run["ok"]
    print("ok" if ok else f"MISSED (p99 {main_run['late']['p99']} us, lost {main_run['lost']}, "
                          f"{main_run['status']})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
