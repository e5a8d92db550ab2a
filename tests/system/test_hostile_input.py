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

    import numpy as np
    from hystctl.controllers import Controller


    @dataclass
    class Bad(Controller):
        mode: str = "nan"
        at: int = 100

        def initial_state(self):
            return np.zeros(1)  # samples stepped

        def step(self, r, y, state):
            k = state[0] + 1
            if k > self.at:
                if self.mode == "nan":
                    return float("nan"), np.array([k])
                if self.mode == "inf":
                    return float("-inf"), np.array([k])
                if self.mode == "exit":
                    sys.exit(0)
            return 1.0, np.array([k])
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
    assert "Traceback" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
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
        assert f"u.yaml:5: controller.target: cannot import 'userctl' for target " \
            f"'userctl:Bad' (also looked in {tmp_path}): {raised.split('(')[0]}" in res.stderr, \
            res.stderr
    assert not (tmp_path / "out" / "000").exists()


# == resources without bounds ==============================================================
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


# == tracebacks instead of a message ========================================================
BIG = "9" * 5000


def test_message_a_5000_digit_integer(tmp_path, data_dir):
    """A 5000-digit integer in a model file, or as a spec's seed, was Python's int-string
    limit as a traceback. One message with the file and line, exit 2."""
    model = write(tmp_path / "m.yaml", f"kind: pi\nthresholds: [0, 0.5]\nweights: [{BIG}, 1]\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:3: YAML error: an integer of 5000 digits (999999999999...); "
                     "no value here takes more than 309 digits")
    spec = write(tmp_path / "s.yaml", SMALL.replace("seed: 7", f"seed: {BIG}"))
    one_message(cli("validate", spec), f"{spec}:3: YAML error: an integer of 5000 digits")


def test_message_a_list_where_a_kind_is_expected(tmp_path, data_dir):
    """``kind: [mpim]`` in a model file was ``TypeError: unhashable type: 'list'``."""
    model = write(tmp_path / "m.yaml", "kind: [mpim]\nthresholds: [0, 0.5]\nweights: [1, 1]\n"
                                       "poly: [0, 1, 0]\ndirection: inverse\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:1: kind: unknown kind ['mpim']; valid kinds: pi, mpim")
    spec = write(tmp_path / "s.yaml", SMALL.replace("kind: mpim", "kind: [mpim]"))
    one_message(cli("validate", spec), f"{spec}:6: model.kind: unknown kind ['mpim']")


def test_message_names_too_long_for_the_file_system(tmp_path, data_dir):
    """A 300-character ``--out`` file name was ENAMETOOLONG as a traceback (identify, track);
    a 300-character controller name made a run-folder name too long *after* the folder was
    claimed. The name is refused before any work; a run id is bounded (cut, with a digest of
    the whole so that a sweep's ids stay apart)."""
    long = "a" * 300
    res = cli("identify", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--model", "pi", "--out", tmp_path / f"{long}.yaml")
    one_message(res, f"--out: the name {'a' * 40}... is 305 bytes long; a file or folder name "
                     "may have at most 255 bytes")
    spec = write(tmp_path / "s.yaml", SMALL)
    one_message(cli("track", spec, "--out", tmp_path / long, "--quiet"),
                "--out: the name", "is 300 bytes long")
    assert not (tmp_path / long[:255]).exists()
    sweep = write(tmp_path / "sw.yaml", SMALL + "sweep:\n  controller: [{kind: feedforward, "
                                                f"name: {long}}}, {{kind: feedforward, name: "
                                                f"{long}b}}]\n")
    out = tmp_path / "out"
    res = cli("track", sweep, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 0, res.output
    ids = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert len(ids) == 2 and all(len(i.encode()) <= 120 for i in ids), ids
    assert ids[0].startswith("000-aaaa") and ids[1].startswith("001-aaaa")
    assert all(json.loads((out / i / "meta.json").read_text())["status"] == "COMPLETED"
               for i in ids)


def test_message_a_negative_multistart_seed(data_dir):
    """``--seed -1 --method multistart`` was numpy's "expected non-negative integer"."""
    res = cli("identify", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--model", "mpim", "--operators", "3", "--method", "multistart", "--seed",
              "-1", "--out", "/nonexistent-dir-never-written/m.yaml")
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output


def test_message_a_number_that_is_not_a_number_names_its_field(tmp_path):
    """``mode_hz: x`` in a spec and ``emulate --param mode_hz=abc`` were "TypeError: ufunc
    'isfinite' not supported" without the field's name."""
    spec = write(tmp_path / "s.yaml", SMALL.replace("plant: {kind: dea_twin}",
                                                    "plant: {kind: dea_twin, params: "
                                                    "{mode_hz: x}}"))
    one_message(cli("validate", spec),
                f"{spec}:2: plant.params.mode_hz: expected a number, got 'x'")
    res = cli("emulate", "--plant", "dea_twin", "--param", "mode_hz=abc", "--sessions", "1")
    one_message(res, "--plant: plant.params.mode_hz: expected a number, got 'abc'")


@pytest.fixture(scope="module")
def mounts(tmp_path_factory):
    """Whether a tmpfs can be mounted in a private mount namespace here (root and unshare)."""
    d = tmp_path_factory.mktemp("probe")
    probe = subprocess.run(["unshare", "--mount", "sh", "-c",
                            f"mount -t tmpfs -o size=64k tmpfs {d} && umount {d}"],
                           capture_output=True, timeout=10) if shutil.which("unshare") else None
    if probe is None or probe.returncode != 0:
        pytest.skip("cannot mount a small file system here (needs root and unshare)")
    return True


def test_message_emulate_record_into_a_read_only_place(tmp_path, mounts, hystctl_exe):
    """``emulate --record`` into a read-only file system was a traceback (the record opened
    after the plant was built): one message naming it, exit 2, before it listens."""
    ro = tmp_path / "ro"
    ro.mkdir()
    res = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c",
         f"mount -t tmpfs -o ro,size=64k tmpfs {ro} || exit 97; timeout 40 {hystctl_exe} "
         f"emulate --plant dea_twin --record {ro}/rec.csv --sessions 1"],
        capture_output=True, text=True, timeout=50)
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and "listening" not in res.stdout
    assert f"--record {ro}/rec.csv: cannot write in {ro}: read-only file system" in \
        res.stderr, res.stderr


# == accepted when it should be refused =====================================================
def test_refuse_python_digit_grouping_in_a_csv_number(tmp_path, data_dir):
    """``0_1`` in a CSV was read as 1.0 (Python's float() takes digit grouping)."""
    rows = (data_dir / "dea_staircase.csv").read_text().splitlines()
    fields = rows[3].split(",")
    fields[1] = "0_1"
    rows[3] = ",".join(fields)
    path = write(tmp_path / "rec.csv", "\n".join(rows) + "\n")
    model = write(tmp_path / "pi.yaml", "kind: pi\nthresholds: [0, 0.5]\nweights: [1, 1]\n")
    res = cli("predict", model, "--data", path, "--input", "V_kV", "--out", tmp_path / "p.csv")
    one_message(res, f"{path}:4: column 'V_kV': '0_1' is not a number")
    assert not (tmp_path / "p.csv").exists()


def test_refuse_booleans_as_numbers(tmp_path, data_dir):
    """``weights: [true, false]`` was read as [1, 0]; ``seed: true`` as 1."""
    model = write(tmp_path / "m.yaml", "kind: pi\nthresholds: [0, 0.5]\n"
                                       "weights: [true, false]\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:3: weights.0: expected a number, got a boolean (true)")
    spec = write(tmp_path / "s.yaml", SMALL.replace("seed: 7", "seed: true"))
    one_message(cli("validate", spec), f"{spec}:3: seed: expected a number, got a boolean")


RIG = """\
experiment: rig
plant:
  kind: rig
  params:
    url: URL
    inputs: [{name: u, unit: kV, range: [0.5, 3.5], slew: 30.0, safe: 0.5}]
    outputs: [{name: y, unit: mm, range: [-0.5, 5.5]}]
    normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}
dt: 0.001
controller: {kind: pi, kp: 0.1, ki: 5}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 1
"""


def test_refuse_a_rig_url_validate_accepted_and_track_refused(tmp_path):
    """``validate`` accepted ``url: http://...``, which ``track`` then refused: the url is
    checked where the spec is read, so both refuse it alike; a socket URL still passes."""
    bad = write(tmp_path / "bad.yaml", RIG.replace("URL", f"http://127.0.0.1:{_closed_port()}/"))
    one_message(cli("validate", bad), f"{bad}:2: plant: rig: params.url:",
                "a rig is a device path (/dev/ttyACM0, COM3) or a URL of socket://",
                "not http://")
    one_message(cli("track", bad, "--out", tmp_path / "out", "--quiet"), "not http://")
    good = write(tmp_path / "good.yaml", RIG.replace("URL", "socket://127.0.0.1:5555"))
    res = cli("validate", good)
    assert res.exit_code == 0, res.output


def test_refuse_ranking_on_a_tiny_held_out_part(data_dir):
    """``compare --split 0.999`` ranked on 5 held-out samples ("best: pi, 8088 %"). A
    held-out part needs 100 samples and one loop of its input."""
    res = cli("compare", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--split", "0.999")
    one_message(res, "--split: 0.999 of 5000 samples leaves 5 held-out sample(s) to score; at "
                     "least 100 are needed to rank the families")


def test_refuse_an_unknown_user_controller_parameter_before_the_run(tmp_path):
    """An unknown ``params:`` key of a user's controller passed ``validate`` and failed the
    run; docs/parts.md says it is refused before anything runs: so it is, by ``validate
    --import-user-code`` and by ``track`` (no run folder)."""
    write(tmp_path / "userctl.py", USER_CONTROLLER)
    spec = write(tmp_path / "u.yaml", USER_SPEC.replace("{mode: MODE}",
                                                        "{mode: nan, bogus: 3}"))
    want = (f"{spec}:5: controller.params: unknown parameter(s) bogus of userctl:Bad; valid: "
            "dt, limits, mode, at")
    one_message(cli("validate", spec, "--import-user-code", cwd=tmp_path), want)
    one_message(cli("track", spec, "--out", tmp_path / "out", "--quiet", cwd=tmp_path), want)
    assert not (tmp_path / "out" / "000").exists()


def test_refuse_emulate_record_onto_an_existing_file(tmp_path):
    """``emulate --record FILE`` appended to an existing file, its own plant file included,
    without ``--force``. An existing record needs ``--force``; the served file never."""
    rec = write(tmp_path / "rec.csv", "a user's notes\n")
    res = cli("emulate", "--plant", "dea_twin", "--record", rec, "--sessions", "1")
    one_message(res, f"--record {rec}: {rec} exists; use --force")
    assert rec.read_text() == "a user's notes\n"
    plant = write(tmp_path / "plant.yaml", "kind: dea_twin\nparams: {}\n")
    before = plant.read_bytes()
    res = cli("emulate", plant, "--record", plant, "--force", "--sessions", "1")
    one_message(res, f"--record {plant}: is the input file")
    assert plant.read_bytes() == before


# == faults ===================================================================================
def test_fault_report_folders_keep_the_umask_mode(tmp_path):
    """``report`` published ``reports/dea/`` with mode 0700 under umask 022 (a section is built
    in a ``tempfile.mkdtemp`` folder, 0700, then renamed into place): the staging folder now
    has the mode a folder made under the umask has."""
    from hystctl.report.build import _staging

    old = os.umask(0o022)
    try:
        made = _staging(".dea-building-", tmp_path)
        plain = tmp_path / "plain"
        plain.mkdir()
    finally:
        os.umask(old)
    assert made.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777 == 0o755


# == security ===============================================================================
SENT = """\
experiment: sent
plant: {kind: dea_twin}
seed: 7
dt: 0.001
controller: {kind: python, target: "sender:PI", params: {kp: 0.3}}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""

#: a module that says when it is imported (as a hostile one would do anything else)
SENDER = textwrap.dedent('''
    from pathlib import Path
    Path(__file__).with_name("IMPORTED").write_text("ran")

    from dataclasses import dataclass
    from hystctl.controllers import Controller


    @dataclass
    class PI(Controller):
        kp: float = 0.5

        def step(self, r, y, state):
            return min(max(self.kp * (r - y) + 1.0, self.limits[0]), self.limits[1]), state
''')


def test_security_validate_imports_no_user_code_unless_asked(tmp_path, hystctl_exe):
    """``validate`` of a spec someone sent imported the module next to it (a ``kind: python``
    target) and so ran its code. It now only finds the module (says where, and that the
    checks needing the class were skipped); ``--import-user-code`` imports and checks it; a
    target that is not found is refused."""
    write(tmp_path / "sender.py", SENDER)
    spec = write(tmp_path / "sent.yaml", SENT)
    run = [str(hystctl_exe), "validate", str(spec)]
    res = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, timeout=50)
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / "IMPORTED").exists()
    assert f"{spec}:5: controller: user code {tmp_path / 'sender.py'} found, not imported" in \
        res.stdout
    res = subprocess.run([*run, "--import-user-code"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=50)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "IMPORTED").read_text() == "ran"
    (tmp_path / "IMPORTED").unlink()
    missing = write(tmp_path / "missing.yaml", SENT.replace("sender:PI", "nowhere.deep:PI"))
    res = subprocess.run([str(hystctl_exe), "validate", str(missing)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=50)
    assert res.returncode == 2, res.stderr
    assert f"{missing}:5: controller.target: cannot find module 'nowhere.deep' for target " \
        "'nowhere.deep:PI'" in res.stderr
    assert not (tmp_path / "IMPORTED").exists()


def test_security_finding_a_package_target_runs_none_of_its_code(tmp_path):
    """A dotted target's packages are found level by level without running their
    ``__init__`` (``importlib.util.find_spec`` of ``a.b`` imports ``a``)."""
    from hystctl.registry import locate_target
    pkg = tmp_path / "sentpkg"
    write(pkg / "__init__.py", "from pathlib import Path\n"
                               "Path(__file__).with_name('IMPORTED').write_text('ran')\n")
    write(pkg / "parts.py", SENDER)
    origin = locate_target("sentpkg.parts:PI", what="controller.target", search=tmp_path)
    assert origin == str(pkg / "parts.py")
    assert not (pkg / "IMPORTED").exists() and "sentpkg" not in sys.modules


#: four runs of 3 s at 1 ms written in chunks of 10 rows (slow enough to be hit mid-run)
FOUR = SMALL.replace("cycles: 2", "cycles: 3\nchunk: 0.01") + (
    "sweep:\n  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]\n")


@pytest.fixture(scope="module")
def four_reference(tmp_path_factory) -> dict[str, bytes]:
    """data.csv of each run of FOUR, undisturbed, in this process (chunks of 10 s)."""
    import hystctl.engine.track as runner

    folder = tmp_path_factory.mktemp("four")
    spec = write(folder / "four.yaml", FOUR.replace("chunk: 0.01", "chunk: 10"))
    df = runner.run_spec(spec, folder / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"] * 4
    return {p.name: (p / "data.csv").read_bytes() for p in (folder / "out").iterdir()
            if p.is_dir()}


def _children(pid: int) -> list[int]:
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


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return b""


def _track_until_rows(exe: Path, spec: Path, out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([str(exe), "track", str(spec), "--out", str(out), "--jobs", "2",
                             "--quiet"], cwd=spec.parent, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 40:
        if any(p.stat().st_size > 20_000 for p in out.glob("*/data.csv") if p.exists()):
            return proc
        if proc.poll() is not None:
            pytest.fail(f"track ended before writing rows: {proc.communicate()}")
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail("no run wrote 20 kB in 40 s")


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=50)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        pytest.fail(f"track did not end within 50 s:\n{err}")
    return proc.returncode, err


def test_fault_sigkill_of_one_worker_runs_the_lost_runs_again(tmp_path, hystctl_exe,
                                                             four_reference):
    """SIGKILL of one worker of ``track --jobs 2`` failed its run and the healthy worker's
    too, and left the rest PENDING, while ``track --help`` says "the others complete". The
    lost runs are run again on fresh workers: every run COMPLETED with the undisturbed rows,
    exit 0, the death said in one note."""
    spec = write(tmp_path / "four.yaml", FOUR)
    out = tmp_path / "out"
    proc = _track_until_rows(hystctl_exe, spec, out)
    workers = [k for k in _children(proc.pid) if b"popen_loky" in _cmdline(k)]
    assert workers, _children(proc.pid)
    os.kill(workers[0], signal.SIGKILL)
    rc, err = _finish(proc)
    assert rc == 0, err
    assert "a worker process died unexpectedly (exit code SIGKILL(-9)); running its" in err
    assert "Traceback" not in err
    for rid, ref in four_reference.items():
        assert json.loads((out / rid / "meta.json").read_text())["status"] == "COMPLETED"
        assert (out / rid / "data.csv").read_bytes() == ref, rid
    assert (out / "summary.csv").read_text().count("COMPLETED") == 4


def test_fault_killing_the_resource_tracker_prints_no_traceback(tmp_path, hystctl_exe,
                                                               four_reference):
    """Killing joblib's resource tracker printed a KeyError traceback for every semaphore and
    folder of the pool (the relaunched tracker never saw them). The runs complete as before,
    with nothing on stderr."""
    spec = write(tmp_path / "four.yaml", FOUR)
    out = tmp_path / "out"
    proc = _track_until_rows(hystctl_exe, spec, out)
    trackers = [k for k in _children(proc.pid)
                if b"loky.backend.resource_tracker" in _cmdline(k)]
    assert trackers, [_cmdline(k) for k in _children(proc.pid)]
    os.kill(trackers[0], signal.SIGKILL)
    rc, err = _finish(proc)
    assert rc == 0, err
    assert err.strip() == "", err
    for rid, ref in four_reference.items():
        assert (out / rid / "data.csv").read_bytes() == ref, rid
