"""The paced run's recorder: every recorded row on disk, in whole rows, whatever happens.

The rows are values computed here (row ``k`` of column ``j`` is ``k / 1000 + j``, a derived
column ``(y - 1) / 4``), and the file is compared with their text written per value in plain
Python (the fixed-point rule of data.csv), not with what the recorder thinks it wrote.
"""

from __future__ import annotations

import errno
import math
import os
import threading
import time

import numpy as np
import pytest
from support.faults import deadline

from hystctl.rig.recorder import PIECE_ROWS, Recorder
from hystctl.rundir.folder import read_data_csv
from hystctl.safeio import OutputError

COLUMNS = ("t", "r", "u", "y", "rtt")
FILE = ("t", "r", "u", "y", "y_n", "rtt")
BLOCK = 500


@pytest.fixture(autouse=True)
def _deadline():
    with deadline(20):
        yield


class Normalized:
    """A plant's derived column, as a rig's normalization adds it."""

    def derived_columns(self, columns):
        return {"y_n": (columns["y"] - 1.0) / 4.0}


def values(k: int) -> list[float]:
    return [k / 1000 + j for j in range(len(COLUMNS))]


def fixed(x: float) -> str:
    q = math.floor(abs(x) * 10**9 + 0.5)
    ip, fp = divmod(q, 10**9)
    return ("-" if x < 0 and q else "") + (f"{ip}.{fp:09d}".rstrip("0") if fp else str(ip))


def text(first: int, stop: int) -> str:
    out = []
    for k in range(first, stop):
        t, r, u, y, rtt = values(k)
        out.append(",".join(fixed(v) for v in (t, r, u, y, (y - 1.0) / 4.0, rtt)))
    return "".join(line + "\n" for line in out)


def record(rec: Recorder, n: int, *, wait: bool = True) -> None:
    """Fill the ring as the paced loop does, a block at a time, and commit each block."""
    for k in range(n):
        rec.rec[rec.row(k)] = values(k)
        if (k + 1) % BLOCK == 0:
            while wait and k + 1 + BLOCK - rec.rows > rec.size:  # (the thread is slow here)
                time.sleep(0.001)
            assert rec.commit(k + 1)


def test_every_row_on_disk_through_the_ring(tmp_path):
    n = 2350  # the ring holds 1500: it wraps; the last block is partial (a stop request)
    rec = Recorder(tmp_path / "data.csv", COLUMNS, n, block_rows=BLOCK, n_blocks=3,
                   plant=Normalized(), tracked="y")
    record(rec, n)
    rec.close(n)
    assert rec.file_columns == FILE and rec.rows == n
    assert (tmp_path / "data.csv").read_text() == ",".join(FILE) + "\n" + text(0, n)
    np.testing.assert_array_equal(rec.tracked, [values(k)[3] for k in range(n)])


def test_a_full_disk_keeps_every_whole_piece_that_fits(tmp_path, monkeypatch):
    path = tmp_path / "data.csv"
    rec = Recorder(path, COLUMNS, 2000, block_rows=BLOCK, n_blocks=4, plant=Normalized())
    header = len(",".join(FILE)) + 1
    capacity = header + len(text(0, 760))  # the disk fills inside the second block
    real = os.pwrite

    def disk(fd, data, offset):
        room = capacity - offset
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, bytes(data[:room]), offset)

    monkeypatch.setattr(os, "pwrite", disk)
    record(rec, 2 * BLOCK, wait=False)
    while rec.error is None:
        time.sleep(0.001)
    assert not rec.commit(2 * BLOCK)  # the loop stops: a fault of the run
    with pytest.raises(OutputError, match="no space left on the device"):
        rec.close(2 * BLOCK)
    kept = BLOCK + (760 - BLOCK) // PIECE_ROWS * PIECE_ROWS  # whole pieces: 700 rows
    assert rec.rows == kept
    assert path.read_text() == ",".join(FILE) + "\n" + text(0, kept)
    assert read_data_csv(path).rows == kept


def test_a_writer_a_whole_ring_behind_stops_the_loop_and_loses_nothing(tmp_path):
    rec = Recorder(tmp_path / "data.csv", COLUMNS, 1500, block_rows=BLOCK, n_blocks=3,
                   plant=Normalized())
    gate = threading.Event()
    append = rec._writer.append_text

    def slow_disk(*a, **k):
        gate.wait()
        return append(*a, **k)

    rec._writer.append_text = slow_disk
    for k in range(1500):
        rec.rec[rec.row(k)] = values(k)
    assert rec.commit(BLOCK) and rec.commit(2 * BLOCK)
    assert not rec.commit(3 * BLOCK)  # one block more would overwrite unwritten rows
    gate.set()
    rec.close(3 * BLOCK)
    assert rec.rows == 1500
    assert (tmp_path / "data.csv").read_text() == ",".join(FILE) + "\n" + text(0, 1500)


def test_a_piece_holding_an_infinity_is_written_in_seventeen_digits(tmp_path):
    """Each piece of PIECE_ROWS rows from the start of a block handed to the writer chooses its
    notation, as a simulated run's chunk does: only the piece with the infinity is in Python's
    ``%.17g``."""
    n = 2 * BLOCK
    rec = Recorder(tmp_path / "data.csv", COLUMNS, n, block_rows=BLOCK, n_blocks=3,
                   plant=Normalized())
    for k in range(n):
        rec.rec[rec.row(k)] = values(k)
    rec.rec[650, 4] = np.inf  # the rtt of sample 650: the piece [500, 700) of the 2nd block
    assert rec.commit(BLOCK) and rec.commit(n)
    rec.close(n)
    wide = []
    for k in range(500, 500 + PIECE_ROWS):
        t, r, u, y, rtt = values(k)
        row = (t, r, u, y, (y - 1.0) / 4.0, np.inf if k == 650 else rtt)
        wide.append(",".join("%.17g" % v for v in row) + "\n")  # noqa: UP031 - printf on purpose
    want = text(0, 500) + "".join(wide) + text(500 + PIECE_ROWS, n)
    assert (tmp_path / "data.csv").read_text() == ",".join(FILE) + "\n" + want
