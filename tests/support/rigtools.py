"""Helpers of the rig tests: ``hystctl emulate`` subprocesses, rig specs, guarded calls.

Every call that talks to a subprocess is bounded: an emulator is started with a deadline for
its "listening on" line and killed (by its pid) at the end; a track run in this process runs in
a thread joined with a timeout; a ``hystctl track`` subprocess is waited for with a timeout.
The rigs' own timeouts are generous (a loaded machine must never fake a fault): the faults the
tests see are the injected ones.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HYSTCTL = ROOT / ".venv" / "bin" / "hystctl"
#: seconds a subprocess may take to start or to finish before the test fails
START_S = 120.0
RUN_S = 180.0

#: the DEA experiment compared with its simulation: DIHC (Table I-like model) + PI 0.4 + 4/s
DEA_SPEC = """\
experiment: {name}
plant: {plant}
seed: 5
dt: 0.001
chunk: 0.1
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {controller}
reference: {{kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: {freq},
             phase: -1.5707963267948966}}
cycles: {cycles}
{extra}"""

RIG = ("{{kind: rig, params: {{url: '{url}', "
       "inputs: [{{name: u, unit: kV, range: [0.5, 3.5], slew: {slew}, safe: 0.5}}], "
       "outputs: [{{name: y, unit: mm, range: {yrange}}}], "
       "normalization: {{u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}}, "
       "timeout: {timeout}, connect_timeout: {connect}{more}}}}}")


def rig_plant(url: str, *, slew: float = 1000.0, timeout: float = 2.0, connect: float = 5.0,
              more: str = "", yrange: str = "[-1.0, 6.0]") -> str:
    """The flow-style ``plant:`` of a DEA rig at ``url`` (generous timeouts)."""
    return RIG.format(url=url, slew=slew, timeout=timeout, connect=connect, yrange=yrange,
                      more=(", " + more) if more else "")


def dea_spec(path: Path, plant: str, *, name: str = "rig", controller: str =
             "{kind: combined, kp: 0.4, ki: 4.0}", freq: float = 1.0, cycles: int = 1,
             extra: str = "") -> Path:
    """Write a DEA tracking spec (``DEA_SPEC``) to ``path``."""
    path.write_text(DEA_SPEC.format(name=name, plant=plant, controller=controller, freq=freq,
                                    cycles=cycles, extra=extra), encoding="utf-8")
    return path


class EmulatorProcess:
    """A ``hystctl emulate`` subprocess; :attr:`url` once it listens."""

    def __init__(self, *args: str, record: Path | None = None) -> None:
        if not HYSTCTL.exists():
            pytest.skip("no .venv/bin/hystctl; run `make setup`")
        self.record = record
        cmd = [str(HYSTCTL), "emulate", "--port", "0", *map(str, args)]
        if record is not None:
            cmd += ["--record", str(record)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.url: str | None = None
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            m = re.search(r"listening on (socket://127\.0\.0\.1:\d+)", line)
            if m:
                self.url = m.group(1)

    def wait_ready(self, timeout: float = START_S) -> str:
        end = time.monotonic() + timeout
        while self.url is None:
            if self.proc.poll() is not None:
                raise AssertionError("hystctl emulate ended: " + "\n".join(self.lines))
            if time.monotonic() > end:
                self.stop()
                raise AssertionError(f"hystctl emulate not listening after {timeout} s")
            time.sleep(0.02)
        return self.url

    def stop(self, timeout: float = 20.0) -> int | None:
        """SIGTERM (the emulator flushes its record and exits), SIGKILL if it does not."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        self._reader.join(5)
        return self.proc.returncode


def start_emulators(root: Path, wanted: dict[str, list]) -> dict[str, EmulatorProcess]:
    """Start ``{name: emulate options}`` (dea_twin unless ``--plant`` is given), each with a
    record ``root/NAME.csv``: one per plant first (it compiles the plant's kernel into the
    cache after an edit of hystctl), then the others at once (they load it)."""
    procs: dict[str, EmulatorProcess] = {}

    def start(name: str) -> None:
        opts = [str(o) for o in wanted[name]]
        given = "--plant" in opts or (opts and opts[0].endswith(".yaml"))
        args = opts if given else ["--plant", "dea_twin", *opts]
        procs[name] = EmulatorProcess(*args, record=root / f"{name}.csv")

    try:
        firsts: dict[str, str] = {}
        for name, opts in wanted.items():
            plant = opts[opts.index("--plant") + 1] if "--plant" in opts else "dea_twin"
            if opts and str(opts[0]).endswith(".yaml"):
                continue  # a spec's plant: started with the rest
            firsts.setdefault(plant, name)
        for name in firsts.values():
            start(name)
        for p in procs.values():
            p.wait_ready()
        for name in wanted:
            if name not in procs:
                start(name)
        for p in procs.values():
            p.wait_ready()
    except BaseException:
        stop_all(procs)
        raise
    return procs


def stop_all(procs: dict[str, EmulatorProcess]) -> None:
    for p in procs.values():
        p.stop()


def guarded(fn, *args, timeout: float = RUN_S, **kw):
    """``fn(*args, **kw)`` in a thread joined with ``timeout``: a hang fails the test."""
    out: dict = {}

    def target() -> None:
        try:
            out["value"] = fn(*args, **kw)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        raise AssertionError(f"{getattr(fn, '__name__', fn)} did not return within {timeout} s")
    if "error" in out:
        raise out["error"]
    return out["value"]


def invoke(*args, timeout: float = RUN_S):
    """``hystctl ARGS`` in this process (typer's runner), guarded; the result."""
    from typer.testing import CliRunner

    from hystctl.cli import app

    return guarded(CliRunner().invoke, app, [str(a) for a in args], timeout=timeout)


def track_subprocess(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    """``hystctl track SPEC --out OUT --quiet`` as a subprocess (for signals)."""
    return subprocess.Popen([str(HYSTCTL), "track", str(spec), "--out", str(out), "--quiet",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def python() -> str:
    return sys.executable
