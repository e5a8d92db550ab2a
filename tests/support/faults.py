"""Helpers of the fault-injection tests (tests/system/test_outputs_never_replace_inputs.py,
test_stops_keep_whole_rows.py, test_oversized_input_refused.py,
test_io_faults_are_one_message.py, and the hostile-input tests): the specs they run, real
``hystctl`` processes and their workers, and what a run folder must hold after any fault.

Plain functions and constants; each test module defines its own fixtures from them (a
module-scoped fixture defined in the test module keeps its users on one pytest-xdist worker:
tests/conftest.py). Every wait has a timeout.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from typer.testing import CliRunner

import hystctl.engine.track as runner
from hystctl.cli import app
from hystctl.rundir.folder import TERMINAL, read_data_csv

#: four runs of 12 s at 1 ms, written in chunks of 2 rows (6000 writes a run: slow enough to
#: be stopped in the middle, about 0.8 s a run on a 2-core machine of 2026; in chunks of 10 rows
#: a run took 0.25 s there and a killed parent's workers finished theirs before noticing); the
#: model is Table I's, given inline
SLOW = """\
experiment: faults
plant: {kind: dea_twin}
seed: 7
dt: 0.001
chunk: 0.002
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 12
sweep:
  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]
"""
ROWS = 12_000
#: rows SLOW writes at a time (its chunk: 0.002 s at 1 ms)
ROWS_PER_CHUNK = 2
RUN_IDS = ("000-none", "001-feedforward", "002-pi", "003-combined")

#: an identification spec on the twin: a 1 Hz staircase (5 s), fitted in milliseconds
IDENT = """\
experiment: ident
plant: {kind: dea_twin}
seed: 3
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 1.0}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}
"""


@contextmanager
def deadline(seconds: int = 60):
    """Fail instead of hanging (pytest-timeout is not installed): SIGALRM after ``seconds``."""

    def boom(signum, frame):
        raise TimeoutError(f"test exceeded its {seconds} s deadline")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def cli(*args, cwd: Path | None = None):
    """``hystctl ARGS`` in this process (typer's runner), in ``cwd`` if given."""
    if cwd is None:
        return CliRunner().invoke(app, [str(a) for a in args])
    old = os.getcwd()
    os.chdir(cwd)
    try:
        return CliRunner().invoke(app, [str(a) for a in args])
    finally:
        os.chdir(old)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def reference_runs(tmp_path_factory) -> dict[str, bytes]:
    """data.csv of each run of SLOW, run undisturbed in this process, in chunks of 10 s
    instead of 2 ms (a run gives the same samples however it is chunked)."""
    folder = tmp_path_factory.mktemp("reference")
    spec = write(folder / "slow.yaml", SLOW.replace("chunk: 0.002", "chunk: 10"))
    df = runner.run_spec(spec, folder / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"] * 4
    return {rid: (folder / "out" / rid / "data.csv").read_bytes() for rid in RUN_IDS}


def can_mount(tmp_path_factory) -> bool:
    """Whether a tmpfs can be mounted in a private mount namespace here (root and unshare);
    skips the test where not."""
    d = tmp_path_factory.mktemp("probe")
    probe = subprocess.run(["unshare", "--mount", "sh", "-c",
                            f"mount -t tmpfs -o size=64k tmpfs {d} && umount {d}"],
                           capture_output=True, timeout=10) if shutil.which("unshare") else None
    if probe is None or probe.returncode != 0:
        pytest.skip("cannot mount a small file system here (needs root and unshare)")
    return True


def refused_fast(args, needles, seconds: float = 5.0):
    """``hystctl ARGS`` refused (exit 2, no traceback, every needle said) within ``seconds``
    of this process's CPU time.

    The command runs in this process, and what is bounded is the work done before the
    refusal (a model built, a file parsed whole), which is CPU time: the wall clock also
    counts the time other processes hold the core, and a test timed on it failed under load
    at 5.15 s of wall time. A hang is caught by the tests' own deadlines.
    """
    t0 = time.process_time()
    res = cli(*args)
    elapsed = time.process_time() - t0
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    for needle in needles:
        assert needle in res.output, res.output
    assert elapsed < seconds, elapsed
    return res


# -- helpers: processes ------------------------------------------------------------------
def start(exe: Path, *args, cwd: Path) -> subprocess.Popen:
    """``hystctl ARGS`` in its own session (its own process group, as a shell job)."""
    return subprocess.Popen([str(exe), *map(str, args)], cwd=cwd, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen, timeout: float = 30) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"hystctl did not end within {timeout} s:\n{err}")
    return proc.returncode, out, err


def wait_for_rows(proc: subprocess.Popen, out: Path, nbytes: int = 250_000,
                  timeout: float = 40) -> None:
    """Until some run's data.csv holds ``nbytes`` (a run is in the middle of writing)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        sizes = [p.stat().st_size for p in out.glob("*/data.csv") if p.exists()]
        if sizes and max(sizes) >= nbytes:
            return
        if proc.poll() is not None:
            pytest.fail(f"hystctl ended before writing {nbytes} bytes: {proc.communicate()}")
        time.sleep(0.005)
    pytest.fail(f"no data.csv reached {nbytes} bytes in {timeout} s")


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                text = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(text[text.rfind(")") + 2:].split()[1]) == pid:
                kids.append(int(d))
    return kids


def alive(pid: int) -> bool:
    """Running (a zombie nobody reaped counts as dead)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rfind(")") + 2] not in "ZX"


def wait_dead(pids, timeout: float) -> list[int]:
    """The pids still alive after ``timeout`` seconds."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        left = [p for p in pids if alive(p)]
        if not left:
            return []
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def writers_of(pid: int) -> list[int]:
    """The worker processes of a ``track`` (its children that hold a data.csv open)."""
    found = []
    for k in children(pid):
        try:
            fds = [os.readlink(f"/proc/{k}/fd/{f}") for f in os.listdir(f"/proc/{k}/fd")]
        except OSError:
            continue
        if any(f.endswith("data.csv") for f in fds):
            found.append(k)
    return found


# -- helpers: what a run folder must hold after any fault ---------------------------------
def leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.endswith(".tmp") or p.name == ".hystctl.lock")


def rows_prefix(ref: bytes, rows: int) -> bytes:
    """The header and the first ``rows`` rows of a reference data.csv."""
    end = -1
    for _ in range(rows + 1):
        end = ref.index(b"\n", end + 1)
    return ref[: end + 1]


def check_folder(out: Path, reference: dict[str, bytes]) -> dict[str, dict]:
    """Nothing recorded lost or corrupted; returns each started run's meta.json."""
    assert leftovers(out) == []
    summary = read_summary(out)
    metas = {}
    for rid in RUN_IDS:
        folder = out / rid
        if not folder.exists():
            assert summary[rid]["status"] == "PENDING", summary[rid]
            continue
        meta = json.loads((folder / "meta.json").read_text())
        metas[rid] = meta
        assert meta["status"] in TERMINAL, (rid, meta["status"])
        if meta["status"] != "COMPLETED":
            assert meta["error"], rid
        if not (folder / "data.csv").exists():
            # interrupted before its first sample (building the parts): nothing was recorded
            assert meta["samples"] == 0 and int(summary[rid]["n_samples"]) == 0, rid
            assert summary[rid]["status"] == meta["status"], rid
            continue
        raw = (folder / "data.csv").read_bytes()
        data = read_data_csv(folder / "data.csv")
        assert data.dropped == 0 and raw.endswith(b"\n"), rid  # cut back to a row boundary
        assert meta["samples"] == data.rows, (rid, meta["samples"], data.rows)
        assert raw == rows_prefix(reference[rid], data.rows), rid  # every row right
        assert summary[rid]["status"] == meta["status"], rid
        assert int(summary[rid]["n_samples"]) == data.rows, rid
    return metas


def read_summary(out: Path) -> dict[str, dict]:
    import csv

    with (out / "summary.csv").open(newline="") as fh:
        return {row["run"]: row for row in csv.DictReader(fh)}
