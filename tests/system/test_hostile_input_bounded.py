"""Hostile input is bounded: a file, an option or a peer that would take unbounded memory or
time is refused from what it declares, before it is read, or within its timeout.

Each case is reproduced as it was found (a MATLAB v7.3 file declaring 2e8 samples, an .npz
hiding a 400 MB array, export rates of 1e12 points, loopback listeners on 127.0.0.1 that
never answer or answer HTTP, a 100,000-column header) and checked against an independent
reference: the reader's own peak memory in a child process, the file read whole, a message
naming what is wrong with exit code 2. Every test has a deadline, every wait a timeout, and
every temporary folder and port is its own (``pytest -n 2`` runs them side by side).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from support.faults import cli, deadline, write
from support.hostile import SMALL, one_message, single_threaded
from support.hostile import closed_port as _closed_port


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging: 60 s per test."""
    with deadline(60):
        yield


@pytest.fixture(autouse=True)
def _threads(monkeypatch):
    single_threaded(monkeypatch)


#: peak memory of a child that only reads a small selection [MB]: python, numpy, pandas, h5py
#: and hystctl take about 100 MB; the unbounded reads took 1.7 GB and more than 4 GB
READ_RSS_MB = 400

READER = """
import sys
from hystctl.files.datafile import read_table
from hystctl.errors import HystctlError
try:
    df = read_table(sys.argv[1], columns={"u": sys.argv[2], "y": "y"}, sample_rate=1.0)
    print("rows", len(df), float(df["u"].sum()))
except HystctlError as exc:
    print("error", exc.message)
# the peak of this process's own memory (ru_maxrss would keep the forking parent's peak)
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM:")][0].split()[1]
print("rss_mb", int(hwm) / 1024)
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
    import asyncio

    from hystctl.engine.backends import _probe_scheduler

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
    from hystctl.files.datafile import read_table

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

