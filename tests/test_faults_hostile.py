"""Hostile input and faults, round two: the cases a hostile or careless user found in the landed
CLI, each reproduced as it was found (real pipes and process substitution, real subprocesses,
real loopback sockets on 127.0.0.1, real file systems) and checked against an independent
reference: the same command on a regular file, the user's files byte for byte, the rows an
undisturbed run writes, a message naming what is wrong with exit code 2.

The test names say the issue's section: ``test_loss_*`` (data lost or results silently wrong),
``test_bound_*`` (resources without bounds), ``test_message_*`` (a traceback instead of a
message), ``test_refuse_*`` (accepted when it should be refused), ``test_fault_*`` and
``test_security_*``. Every test has a deadline, every wait a timeout, and every temporary
folder and port is its own (``pytest -n 2`` runs them side by side).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hystctl.cli import app

#: a feedforward run of 2 s at 1 ms with Table I's model, inline
SMALL = """\
experiment: small
plant: {kind: dea_twin}
seed: 7
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""

#: a user's controller (docs/parts.md) that misbehaves after ``at`` samples
USER_CONTROLLER = textwrap.dedent('''
    import sys
    from dataclasses import dataclass

    from hystctl.controllers import Controller


    @dataclass
    class Bad(Controller):
        mode: str = "nan"
        at: int = 100
        _k: int = 0

        def reset(self):
            self._k = 0

        def step(self, r, y):
            self._k += 1
            if self._k > self.at:
                if self.mode == "nan":
                    return float("nan")
                if self.mode == "inf":
                    return float("-inf")
                if self.mode == "exit":
                    sys.exit(0)
            return 1.0
''')

USER_SPEC = """\
experiment: user
plant: {kind: dea_twin}
seed: 7
dt: 0.001
controller: {kind: python, target: "userctl:Bad", params: {mode: MODE}}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging: 60 s per test."""

    def boom(signum, frame):
        raise TimeoutError("test exceeded its 60 s deadline")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.fixture(autouse=True)
def _threads(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")


def cli(*args, cwd: Path | None = None):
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


def one_message(res, *needles: str) -> str:
    """Exit code 2, one ``error:`` line, no traceback, every needle in it."""
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and res.exception is None or \
        isinstance(res.exception, SystemExit), res.output
    lines = [line for line in res.output.strip().splitlines() if line.startswith("error:")]
    assert len(lines) == 1, res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def bash(script: str, cwd: Path, timeout: float = 50) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", script], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def user_spec(tmp_path: Path, mode: str) -> Path:
    write(tmp_path / "userctl.py", USER_CONTROLLER)
    return write(tmp_path / f"{mode}.yaml", USER_SPEC.replace("MODE", mode))


# == data loss and silent wrong results ====================================================
def test_loss_a_pipe_is_read_whole_by_identify(tmp_path, hystctl_exe, data_dir):
    """``identify --data <(cat rec.csv)`` fitted on 438 of 5,000 samples (the layout was
    sniffed from the pipe's head, then the path reopened where the first read stopped). The
    fit from the pipe is now the fit from the file: the same model file."""
    rec = data_dir / "dea_staircase.csv"
    args = "--input V --output y --model mpim --operators 5"
    res = bash(f"{hystctl_exe} identify --data <(cat {rec}) {args} --out pipe.yaml && "
               f"{hystctl_exe} identify --data {rec} {args} --out file.yaml", tmp_path)
    assert res.returncode == 0, res.stderr
    import yaml

    pipe = yaml.safe_load((tmp_path / "pipe.yaml").read_text())
    file = yaml.safe_load((tmp_path / "file.yaml").read_text())
    assert pipe["fit"]["n_samples"] == 5000
    for key in ("thresholds", "weights", "poly"):
        assert pipe[key] == file[key], key


def test_loss_stdin_is_read_whole_by_predict(tmp_path, hystctl_exe, data_dir):
    """``cat rec.csv | predict m.yaml --data /dev/stdin`` predicted 438 samples: now all
    5,000, the same file as from the path."""
    rec = data_dir / "dea_staircase.csv"
    model = write(tmp_path / "pi.yaml", "kind: pi\nthresholds: [0, 0.2, 0.5]\n"
                                        "weights: [1.0, 0.3, 0.2]\n")
    res = bash(f"cat {rec} | {hystctl_exe} predict {model} --data /dev/stdin --input V "
               f"--out stdin.csv && {hystctl_exe} predict {model} --data {rec} --input V "
               "--out file.csv", tmp_path)
    assert res.returncode == 0, res.stderr
    stdin = (tmp_path / "stdin.csv").read_bytes()
    assert stdin.count(b"\n") == 5001
    assert stdin == (tmp_path / "file.csv").read_bytes()


def test_loss_force_keeps_a_users_folder_named_like_ours(tmp_path):
    """``track --force`` removed ``OUT/session1/`` holding only ``data.csv`` and
    ``model.yaml`` as "the earlier result of this spec". A folder is ours only when our own
    record says so (a meta.json naming it as its run); the user's is kept byte for byte, and
    our own earlier run folder is still replaced."""
    spec = write(tmp_path / "s.yaml", SMALL + "sweep:\n  reference.amplitude: [0.4, 0.3]\n")
    out = tmp_path / "OUT"
    assert cli("track", spec, "--out", out, "--quiet", "--jobs", "1").exit_code == 0
    user = out / "session1"
    write(user / "data.csv", "t,u\n0,1\n")
    write(user / "model.yaml", "kind: pi\n")
    one = write(tmp_path / "one.yaml", SMALL)  # one run, 000: both earlier run folders removed
    res = cli("track", one, "--out", out, "--quiet", "--jobs", "1", "--force")
    assert res.exit_code == 0, res.output
    assert (user / "data.csv").read_text() == "t,u\n0,1\n"
    assert (user / "model.yaml").read_text() == "kind: pi\n"
    assert sorted(p.name for p in out.iterdir()) == [".hystctl-folder.json", "000",
                                                      "session1", "summary.csv"]


@pytest.mark.parametrize("mode", ["nan", "inf"])
def test_loss_a_non_finite_command_fails_the_run(tmp_path, mode):
    """A user controller returning NaN was mapped to the lower limit (0.5 kV): COMPLETED with
    e_rms 71.7 %, exit 0. The first non-finite command now FAILs the run naming the sample,
    the part and the value; the rows before it are recorded, none holds the bad command."""
    spec = user_spec(tmp_path, mode)
    out = tmp_path / "out"
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", cwd=tmp_path)
    assert res.exit_code == 1, res.output
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "FAILED"
    value = "nan" if mode == "nan" else "-inf"
    assert meta["error"] == (f"sample 100 (t = 0.1 s): controller Bad: step() returned "
                             f"{value} for u, not a finite command; the actuator is left at "
                             "its safe value 0.5")
    import pandas as pd

    data = pd.read_csv(out / "000" / "data.csv")
    assert len(data) == 100 == meta["samples"] and np.isfinite(data["u"]).all()
    assert (data["u"] == 1.0).all()  # the commands the controller gave, unclipped


def test_loss_sys_exit_in_user_code_fails_the_run(tmp_path, hystctl_exe):
    """``sys.exit(0)`` in a controller left meta.json RUNNING, no summary.csv, exit 0. It is
    that part's failure: FAILED with the reason, the summary written, exit code 1."""
    spec = user_spec(tmp_path, "exit")
    out = tmp_path / "out"
    res = subprocess.run([str(hystctl_exe), "track", str(spec), "--out", str(out), "--quiet",
                          "--jobs", "1"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=50)
    assert res.returncode == 1, res.stderr
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "FAILED"
    assert meta["error"] == "sample 100 (t = 0.1 s): a part's code called sys.exit(0)"
    assert "FAILED" in (out / "summary.csv").read_text()


@pytest.mark.parametrize("raised", ["KeyboardInterrupt", "SystemExit(0)"])
def test_loss_user_code_ending_itself_at_import_is_a_message(tmp_path, hystctl_exe, raised):
    """A user module raising KeyboardInterrupt at import made ``validate`` exit 130 (and
    sys.exit(0) exit 0, as if valid). Both are now the module's failure: one message naming
    the target, exit 2, from ``validate --import-user-code`` and from ``track``."""
    write(tmp_path / "userctl.py", f"raise {raised}\n")
    spec = write(tmp_path / "u.yaml", USER_SPEC.replace("MODE", "nan"))
    for args in (["validate", spec, "--import-user-code"],
                 ["track", spec, "--out", tmp_path / "out", "--quiet"]):
        res = subprocess.run([str(hystctl_exe), *map(str, args)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=50)
        assert res.returncode == 2, (args, res.returncode, res.stderr)
        assert "Traceback" not in res.stderr
        assert f"u.yaml:5: controller.target: importing 'userctl' for target 'userctl:Bad' " \
            f"failed: {raised.split('(')[0]}" in res.stderr, res.stderr
    assert not (tmp_path / "out" / "000").exists()


# == resources without bounds ==============================================================
#: peak memory of a child that only reads a small selection [MB]: python, numpy, pandas, h5py
#: and hystctl take about 100 MB; the unbounded reads took 1.7 GB and more than 4 GB
READ_RSS_MB = 400

READER = """
import resource, sys
from hystctl.datafile import read_table
from hystctl.errors import HystctlError
try:
    df = read_table(sys.argv[1], columns={"u": sys.argv[2], "y": "y"}, sample_rate=1.0)
    print("rows", len(df), float(df["u"].sum()))
except HystctlError as exc:
    print("error", exc.message)
print("rss_mb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def _read_in_child(tmp_path: Path, path: Path, column: str) -> tuple[str, float]:
    reader = write(tmp_path / "reader.py", READER)
    res = subprocess.run([sys.executable, str(reader), str(path), column], capture_output=True,
                         text=True, timeout=50)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    return lines[0], float(lines[-1].split()[1])


def test_bound_declared_hdf5_shapes_are_checked_before_reading(tmp_path):
    """A 2.6 kB MATLAB v7.3 file (HDF5 behind a 512-byte header) declaring 2e8 samples took
    more than 4 GB before it was killed. Its declared shape is now checked against the sample
    limit before a value is read: one message, and the reader stays small."""
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "huge.mat"
    with h5py.File(path, "w", userblock_size=512) as f:
        d = f.create_dataset("u", shape=(1, 200_000_000), dtype="f8", chunks=(1, 1 << 20),
                             compression="gzip")  # nothing written: every chunk a fill value
        d.attrs["MATLAB_class"] = np.bytes_(b"double")
        f.create_dataset("y", data=np.arange(10.0).reshape(1, 10))
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM")
    assert path.stat().st_size < 10_000
    got, rss = _read_in_child(tmp_path, path, "u")
    assert got == (f"error {path}: variable 'u' declares shape (200000000, 1), 200,000,000 "
                   "values, beyond the limit of 10,000,000 samples; select a shorter record, "
                   "or raise HYSTCTL_MAX_SAMPLES if this is intended")
    assert rss < READ_RSS_MB, rss


def test_bound_only_the_selected_npz_arrays_are_read(tmp_path):
    """A 1.5 MB .npz decompressed an unselected 1.6 GB array (peak 1.7 GB). Only the selected
    variables are read now: the file's 400 MB array of zeros costs nothing, and selecting it
    is refused from its header (50 M values) before it is decompressed."""
    import io
    import zipfile

    path = tmp_path / "rec.npz"
    n = 50_000_000
    u = np.linspace(0.0, 1.0, 1000)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, a in (("u", u), ("y", 2 * u)):
            b = io.BytesIO()
            np.lib.format.write_array(b, a)
            z.writestr(f"{name}.npy", b.getvalue())
        with z.open("junk.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
            block = bytes(8 << 20)
            for _ in range(n * 8 // len(block)):
                fh.write(block)
    assert path.stat().st_size < 2_000_000
    got, rss = _read_in_child(tmp_path, path, "u")
    assert got == f"rows 1000 {float(u.sum())}"
    assert rss < READ_RSS_MB, rss
    got, rss = _read_in_child(tmp_path, path, "junk")
    assert got.startswith(f"error {path}: variable 'junk' declares shape (50000000,), "
                          "50,000,000 values, beyond the limit of 10,000,000 samples")
    assert rss < READ_RSS_MB, rss


@pytest.mark.parametrize(("fmt", "rate", "needle"), [
    ("csv", "2e8", "is a waveform of 4e+08 points, beyond the limit of 10,000,000 points"),
    ("csv", "1e12", "is a waveform of 2e+12 points, beyond the limit of 10,000,000 points"),
    ("arb", "1e12", "is a waveform of 2e+12 points, beyond the limit of 10,000,000 points"),
])
def test_bound_export_size_is_refused_before_the_run(tmp_path, fmt, rate, needle):
    """``track --export csv --export-rate 2e8`` allocated 1e9 points (more than 4 GB, killed);
    ``--export-rate 1e12`` was a MemoryError traceback (also with ``arb``). Sized from the
    numbers before the run: one message, exit 2, no run folder."""
    spec = write(tmp_path / "s.yaml", SMALL)
    out = tmp_path / "out"
    res = cli("track", spec, "--out", out, "--quiet", "--export", fmt, "--export-rate", rate)
    one_message(res, "--export-rate: run 000 at", needle)
    assert not out.exists()


def test_bound_arb_points_beyond_the_generator_are_refused_before_the_run(tmp_path,
                                                                         monkeypatch):
    """With the sample limit raised, an .arb waveform is still bounded by what a 33500B holds
    (16 M points, docs/rigs.md): refused before the run."""
    monkeypatch.setenv("HYSTCTL_MAX_SAMPLES", "1e9")
    spec = write(tmp_path / "s.yaml", SMALL)
    res = cli("track", spec, "--out", tmp_path / "out", "--quiet", "--export", "arb",
              "--export-rate", "1e7")
    one_message(res, "is 2e+07 points; a 33500B/33600A waveform holds at most 16,000,000")
    assert not (tmp_path / "out").exists()


STUDY = SMALL + """\
variations:
  n: 4
  seed: 7
  draw:
    plant.params.mode_hz: {uniform: [4.5, 5.5]}
"""


class _Listener:
    """A loopback TCP listener on a free port (127.0.0.1 only) that accepts and then sends
    ``reply`` (or nothing, holding the connection open), in a thread of its own."""

    def __init__(self, reply: bytes | None) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.reply = reply
        self.conns: list[socket.socket] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.reply is not None:
                conn.sendall(self.reply)

    def close(self) -> None:
        self.sock.close()
        for c in self.conns:
            c.close()


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return port


@pytest.mark.parametrize("peer", ["closed", "silent", "http"])
def test_bound_scheduler_handshake_is_bounded_and_checked(tmp_path, peer):
    """``--scheduler tcp://127.0.0.1:PORT --scheduler-timeout 3`` hung for more than 60 s on
    a listener that accepts and never answers, and an HTTP reply was Dask's "3 EiB"
    MemoryError traceback. Within the timeout (plus start-up) each is one message, exit 2."""
    spec = write(tmp_path / "study.yaml", STUDY)
    listener = None
    if peer == "closed":
        port = _closed_port()
    else:
        listener = _Listener(None if peer == "silent" else
                             b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nok")
        port = listener.port
    try:
        t0 = time.monotonic()
        res = cli("track", spec, "--out", tmp_path / "out", "--quiet", "--scheduler",
                  f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "3")
        took = time.monotonic() - t0
    finally:
        if listener is not None:
            listener.close()
    want = {"closed": "no Dask scheduler answered within 3 s (Connection refused)",
            "silent": "the peer accepted the connection but sent no Dask handshake within 3 s",
            "http": "the peer is not a Dask scheduler: it answered with something else (it "
                    "sent b'HTTP/1.1')"}[peer]
    one_message(res, f"--scheduler tcp://127.0.0.1:{port}: {want}")
    assert took < 30, took  # 3 s of timeout, the rest loading the spec on a loaded machine


def test_bound_a_dask_scheduler_passes_the_handshake_check():
    """The check above lets a real Dask scheduler through: its greeting is read and known."""
    distributed = pytest.importorskip("distributed")
    from hystctl.execution import _probe_scheduler

    import asyncio

    async def main():
        async with distributed.Scheduler(host="127.0.0.1", port=0, dashboard_address=None) as s:
            await asyncio.get_running_loop().run_in_executor(
                None, _probe_scheduler, "--scheduler", s.address, 10.0)
            return s.address

    assert asyncio.run(main()).startswith("tcp://127.0.0.1:")


def test_bound_a_wide_header_is_read_whole(tmp_path):
    """A 100,000-column header took 42 s and reported a false duplicate column: the layout
    sniffing cut the header at 256 kB (the last name cut short equalled another) and counted
    duplicates in quadratic time. The header is now read whole and every column found."""
    from hystctl.datafile import read_table

    n = 100_000
    path = tmp_path / "wide.csv"
    with path.open("w") as fh:
        fh.write(",".join(f"c{i}" for i in range(n)) + "\n")
        for k in range(3):
            fh.write(",".join(f"{k + i * 1e-6:.6f}" for i in range(n)) + "\n")
    assert len(path.read_bytes().split(b"\n")[0]) > 256 << 10
    df = read_table(path, columns={"u": "c0", "y": f"c{n - 1}"}, sample_rate=1.0)
    assert df["u"].tolist() == [0.0, 1.0, 2.0]
    assert df["y"].tolist() == [round(k + (n - 1) * 1e-6, 6) for k in range(3)]
