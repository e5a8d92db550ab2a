"""Whole rows: data.csv is cut only at a row boundary, by SIGKILL or a full disk,
and meta.json's sample count is the rows on disk.

The rows are checked against values computed independently here (row i of column k is
``i * (k + 1) / 1000``), not against what the writer thinks it wrote.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from support.faults import deadline

from hystctl.errors import DataError
from hystctl.rundir.folder import (
    TERMINAL,
    DataWriter,
    count_data_rows,
    finish_meta,
    finish_unfinished,
    read_data_csv,
    signal_reason,
)
from hystctl.safeio import OutputError


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 20 s per test."""
    with deadline(20):
        yield


COLUMNS = ("t", "r", "u", "y", "r_n", "u_n", "y_n")


def block(i0: int, n: int) -> dict[str, np.ndarray]:
    i = np.arange(i0, i0 + n, dtype=float)
    return {c: i * (k + 1) / 1000 for k, c in enumerate(COLUMNS)}


def expected(rows: int) -> np.ndarray:
    i = np.arange(rows, dtype=float)[:, None]
    return i * np.arange(1, len(COLUMNS) + 1) / 1000


def test_rows_round_trip_and_count(tmp_path):
    p = tmp_path / "data.csv"
    with DataWriter(p, COLUMNS) as w:
        w.append(block(0, 300))
        w.append(block(300, 0))  # an empty chunk writes nothing
        w.append(block(300, 450))
        assert w.rows == 750
    got = read_data_csv(p)
    assert got.columns == COLUMNS and got.rows == 750 and got.dropped == 0 and got.note is None
    np.testing.assert_allclose(got.data, expected(750), rtol=0, atol=5e-10)
    np.testing.assert_allclose(got.column("y"), np.arange(750) * 4 / 1000, rtol=0, atol=5e-10)
    assert count_data_rows(p) == (750, 0)
    assert count_data_rows(tmp_path / "missing.csv") == (0, 0)


WRITER = """
import sys
import numpy as np
from hystctl.rundir.folder import DataWriter
cols = ("t", "r", "u", "y", "r_n", "u_n", "y_n")
w = DataWriter(sys.argv[1], cols, fsync=False)
n = int(sys.argv[2])
i0 = 0
print("ready", flush=True)
while True:
    i = np.arange(i0, i0 + n, dtype=float)
    w.append({c: i * (k + 1) / 1000 for k, c in enumerate(cols)})
    i0 += n
"""


@pytest.mark.parametrize(("chunk", "kill_at"), [(20_000, 3e6), (50_000, 7e6), (997, 1.5e6)])
def test_sigkill_cuts_only_at_a_row_boundary(tmp_path, chunk, kill_at):
    """A real SIGKILL of a process appending chunks in a loop (the issue: ``…\\n6.79,0.``)."""
    p = tmp_path / "data.csv"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(p), str(chunk)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        while not p.exists() or p.stat().st_size < kill_at:
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.002)
    finally:
        proc.kill()
        proc.wait(timeout=10)
    raw = p.read_bytes()
    got = read_data_csv(p)
    rows, partial = count_data_rows(p)
    assert (rows, partial) == (got.rows, got.dropped)
    assert got.rows > 0 and len(raw) == len(raw[: len(raw) - partial]) + partial
    # every row on disk is whole and right (the writer is not asked)
    np.testing.assert_allclose(got.data, expected(got.rows), rtol=0, atol=5e-10)
    if partial:  # the kernel stopped a write part-way: the reader said so
        assert "left out a partial last row" in got.note
    else:
        assert raw.endswith(b"\n") and got.note is None


def test_partial_last_row_dropped_on_read_and_cut_on_resume(tmp_path):
    p = tmp_path / "data.csv"
    with DataWriter(p, COLUMNS) as w:
        w.append(block(0, 3))
    with p.open("ab") as fh:
        fh.write(b"6.79,0.")  # the half line
    got = read_data_csv(p)
    assert got.rows == 3 and got.dropped == 7
    assert got.note == f"{p}: left out a partial last row (7 bytes after row 3: the write was " \
                       "interrupted)"
    assert count_data_rows(p) == (3, 7)
    w = DataWriter(p, COLUMNS, resume=True)
    assert w.rows == 3 and "cut off a partial last row (7 bytes" in w.note
    w.append(block(3, 2))
    w.close()
    got = read_data_csv(p)
    assert got.rows == 5 and got.dropped == 0
    np.testing.assert_allclose(got.data, expected(5), rtol=0, atol=5e-10)


def test_resume_refuses_another_header_and_creates_a_missing_file(tmp_path):
    p = tmp_path / "data.csv"
    p.write_text("t,u,y\n0,0,0\n")
    with pytest.raises(DataError, match=r"data\.csv:1: cannot resume: the header is 't,u,y\\n'"):
        DataWriter(p, COLUMNS, resume=True)
    q = tmp_path / "new.csv"
    with DataWriter(q, ("t",), resume=True) as w:
        w.append({"t": np.array([0.0, 0.5])})
    assert q.read_text() == "t\n0\n0.5\n"


def test_a_file_cut_inside_its_header_holds_no_data(tmp_path):
    p = tmp_path / "data.csv"
    p.write_bytes(b"t,r,u")
    with pytest.raises(DataError, match=r"data\.csv:1: no whole header line"):
        read_data_csv(p)
    assert count_data_rows(p) == (0, 5)


def test_disk_full_mid_chunk_truncates_back_to_the_last_whole_chunk(tmp_path, monkeypatch):
    """``write`` may write part of a chunk and then fail: the part is cut off again."""
    p = tmp_path / "data.csv"
    w = DataWriter(p, COLUMNS)
    w.append(block(0, 100))
    size = p.stat().st_size
    real = os.pwrite
    calls = {"n": 0}

    def full(fd, data, offset):
        calls["n"] += 1
        if calls["n"] == 1:  # half the chunk reaches the disk
            return real(fd, bytes(data[: len(data) // 2]), offset)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "pwrite", full)
    with pytest.raises(OutputError) as info:
        w.append(block(100, 100))
    assert str(info.value) == f"{p}: cannot write: no space left on the device (disk full); " \
                              "free some space or write elsewhere"
    assert info.value.exit_code == 2
    monkeypatch.setattr(os, "pwrite", real)
    assert p.stat().st_size == size and w.rows == 100
    w.close()
    got = read_data_csv(p)
    assert got.rows == 100 and got.dropped == 0


@pytest.mark.parametrize(("code", "cause"), [(errno.EROFS, "read-only file system"),
                                             (errno.EACCES, "permission denied")])
def test_cannot_create_is_a_message(tmp_path, monkeypatch, code, cause):
    real = os.open

    def refuse(path, flags, *args):
        if os.fspath(path).endswith("data.csv"):
            raise OSError(code, os.strerror(code))
        return real(path, flags, *args)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(OutputError, match=rf"data\.csv: cannot write: {cause}"):
        DataWriter(tmp_path / "data.csv", COLUMNS)


def test_writer_refuses_a_fifo_and_a_missing_folder(tmp_path):
    os.mkfifo(tmp_path / "data.csv")
    with pytest.raises(OutputError, match=r"is a FIFO"):
        DataWriter(tmp_path / "data.csv", COLUMNS)  # refused, not blocked on open
    with pytest.raises(OutputError, match=r"no such file or folder"):
        DataWriter(tmp_path / "gone" / "data.csv", COLUMNS)


def test_meta_samples_are_the_rows_on_disk(tmp_path):
    with DataWriter(tmp_path / "data.csv", COLUMNS) as w:
        w.append(block(0, 600))
    meta = {"status": "RUNNING", "samples": 0, "error": None}
    finish_meta(tmp_path, meta, "FAILED", reason="FloatingPointError: solver diverged",
                writer=w, duration_s=1.23456789)
    on_disk = json.loads((tmp_path / "meta.json").read_text())
    assert on_disk["status"] == "FAILED" and on_disk["samples"] == 600
    assert on_disk["error"] == "FloatingPointError: solver diverged"
    assert on_disk["duration_s"] == 1.234568 and on_disk["ended"]
    with pytest.raises(ValueError, match="needs a reason"):
        finish_meta(tmp_path, meta, "INTERRUPTED")
    with pytest.raises(ValueError, match="status must be one of"):
        finish_meta(tmp_path, meta, "RUNNING")
    assert TERMINAL == ("COMPLETED", "FAILED", "INTERRUPTED")


def test_unfinished_run_of_a_killed_worker_gets_its_rows(tmp_path):
    """The issue: meta.json said ``samples: 0`` for runs that recorded 280,000 rows."""
    run = tmp_path / "001-feedforward"
    run.mkdir()
    (run / "meta.json").write_text(json.dumps({"status": "RUNNING", "samples": 0}))
    with DataWriter(run / "data.csv", COLUMNS) as w:
        w.append(block(0, 2800))
    with (run / "data.csv").open("ab") as fh:
        fh.write(b"2.8,0.")  # the worker died in a write
    meta = finish_unfinished(run, signal_reason(signal.SIGTERM))
    assert meta["status"] == "INTERRUPTED" and meta["samples"] == 2800
    assert meta["error"] == "interrupted (SIGTERM)"
    assert json.loads((run / "meta.json").read_text()) == meta
    done = tmp_path / "000-none"
    done.mkdir()
    (done / "meta.json").write_text(json.dumps({"status": "COMPLETED", "samples": 5}))
    assert finish_unfinished(done, "x")["status"] == "COMPLETED"  # terminal: untouched
    assert finish_unfinished(tmp_path / "never-started", "x") is None
    assert signal_reason(signal.SIGINT) == "interrupted (Ctrl-C)"
    assert signal_reason(None) == "interrupted (the process ended)"
