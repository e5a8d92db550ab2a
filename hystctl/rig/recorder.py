"""Recording a paced run off the loop: a ring of preallocated rows and a writer thread.

The paced loop (:mod:`hystctl.rig.paced`) writes each sample's row into :attr:`Recorder.rec`,
a ring of ``n_blocks`` blocks of ``block_rows`` rows allocated before the run, and hands
every completed block to the writer thread with :meth:`Recorder.commit` (one queue put, no
copy, no formatting). A writer that falls a whole ring behind (a disk slower than the run)
is a fault of the run, never silently overwritten data; a write error (disk full) too.

The thread takes the interpreter lock as little as it can, because every time it holds the
lock when the loop wants it, the loop waits, and under normal scheduling a thread that waits
for the lock may lose its CPU for a scheduler's time slice (measured before: overruns of
1-4 ms in the first samples after a block boundary, ``benchmarks/bench_recorder.py``). Per
block it makes a handful of numpy calls (the rows in file order, the plant's derived columns),
then one call of the compiled formatter (:mod:`hystctl.rundir.rowtext`, ``nogil``: the text
of every row, in pieces of :data:`PIECE_ROWS` rows, into a preallocated buffer) and one
``pwrite`` (:meth:`hystctl.rundir.folder.DataWriter.append_text`, whole rows); if that write
fails (disk full), the pieces are written one by one, so the file keeps every whole piece that
fits, as before. The formatter is compiled or loaded when the recorder is made, not in the run.

:meth:`Recorder.close` hands the last, partial block, waits for the thread and closes the file
(``fsync``): everything recorded is on disk, in whole rows, and :attr:`Recorder.rows` says how
many.
"""

from __future__ import annotations

import queue
import threading
from pathlib import Path

import numpy as np

from hystctl.errors import HystctlError
from hystctl.rundir.rowtext import PIECE_ROWS, RowText

__all__ = ["Recorder", "PIECE_ROWS"]


class Recorder:
    """The rows of one paced phase, written to a CSV file by a thread (module docstring).

    Parameters
    ----------
    path : Path
        The ``data.csv`` (or ``preroll.csv``) to create.
    columns : sequence of str
        The columns of :attr:`rec`, in order (``t, r..., inputs..., outputs..., rtt``).
    n_rows : int
        Rows the phase will record (sizes :attr:`tracked`).
    block_rows : int
        Rows per block handed to the thread (a multiple of the frame's samples).
    n_blocks : int
        Blocks in the ring.
    plant : Plant, optional
        Adds its :meth:`~hystctl.plants.Plant.derived_columns` to the file.
    tracked : str, optional
        A column kept in memory whole (:attr:`tracked`: the scored output).
    on_rows : callable, optional
        ``on_rows(rows_written)`` from the thread after each block (progress).
    trailing : tuple of str
        Columns written after the derived ones (the rig's own: ``rtt``).

    Attributes
    ----------
    rec : ndarray, shape (n_blocks * block_rows, n_columns)
    rows : int
        Rows on disk.
    error : HystctlError or None
        The writer thread's failure, if any.
    """

    def __init__(self, path: Path, columns, n_rows: int, *, block_rows: int, n_blocks: int = 8,
                 plant=None, tracked: str | None = None, on_rows=None,
                 trailing: tuple[str, ...] = ("rtt",)) -> None:
        from hystctl.rundir.folder import DataWriter

        self.columns = tuple(columns)
        self.block_rows = int(block_rows)
        self.n_blocks = int(n_blocks)
        self.size = self.block_rows * self.n_blocks
        self.rec = np.zeros((self.size, len(self.columns)))
        self._plant = plant
        empty = {c: np.zeros(0) for c in self.columns}
        derived = tuple(plant.derived_columns(empty)) if plant is not None else ()
        tail = tuple(c for c in self.columns if c in trailing)
        # the simulated runs' columns first (t, r, inputs, outputs, derived), then the rig's
        self.file_columns = tuple(c for c in self.columns if c not in tail) + derived + tail
        self._writer = DataWriter(Path(path), self.file_columns)
        # the rows of one write, in file order: the recorded columns, then the derived ones
        self._chunk = PIECE_ROWS * -(-self.block_rows // PIECE_ROWS)  # whole pieces
        self._block = np.zeros((self._chunk, len(self.file_columns)))
        self._to_file = np.array([self.file_columns.index(c) for c in self.columns])
        self._derived = [(c, self.file_columns.index(c)) for c in derived]
        self._text = RowText(self._chunk, len(self.file_columns), PIECE_ROWS)
        self._text.format(self._block[:1])  # compiled or loaded now, not in the run
        self.tracked = np.full(n_rows, np.nan) if tracked is not None else None
        self._tracked_col = self.columns.index(tracked) if tracked is not None else None
        self._on_rows = on_rows
        self.rows = 0
        self.done: int | None = None  # the phase's samples, set by the session at its end
        self.error: HystctlError | None = None
        self._committed = 0  # rows handed to the thread (loop side)
        self._written = 0  # rows the thread has taken care of (thread side)
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.native_id: int | None = None
        self._thread = threading.Thread(target=self._run, name="hystctl-recorder", daemon=True)
        self._thread.start()

    # -- the loop's side ----------------------------------------------------------------
    def row(self, k: int) -> int:
        """The ring row of sample ``k``."""
        return k % self.size

    def commit(self, upto: int) -> bool:
        """Rows ``[.., upto)`` are complete: hand them to the thread.

        Returns False when the ring is full (the thread is a whole ring behind) or the thread
        failed: the loop must stop, the data would otherwise be overwritten.
        """
        if upto > self._committed:
            self._q.put((self._committed, upto))
            self._committed = upto
        return self.error is None and upto + self.block_rows - self._written <= self.size

    # -- the thread -----------------------------------------------------------------------
    def _run(self) -> None:
        self.native_id = threading.get_native_id()  # the paced loop may raise its priority
        while True:
            item = self._q.get()
            if item is None:
                return
            if self.error is not None:
                continue  # the file is failed: keep draining, write nothing more
            start, stop = item
            try:
                for a in range(start, stop, self._chunk):
                    self._write(a, min(stop, a + self._chunk))
            except HystctlError as exc:
                self.error = exc
            except Exception as exc:  # noqa: BLE001 - reported by the loop as its fault
                self.error = HystctlError(f"{self._writer.path}: the writer failed: "
                                          f"{type(exc).__name__}: {exc}")
            self._written = stop
            if self._on_rows is not None and self.error is None:
                try:
                    self._on_rows(self.rows)
                except Exception:  # noqa: BLE001 - a progress bar never stops a rig
                    pass

    def _write(self, a: int, b: int) -> None:
        """Rows ``[a, b)`` (at most one chunk of whole pieces) to the file."""
        n = b - a
        ra, rb = a % self.size, (b - 1) % self.size + 1
        rows = self.rec[ra:rb] if ra < rb else np.concatenate([self.rec[ra:], self.rec[:rb]])
        block = self._block[:n]
        block[:, self._to_file] = rows
        if self._plant is not None:
            cols = {c: rows[:, j] for j, c in enumerate(self.columns)}
            derived = self._plant.derived_columns(cols)
            for c, j in self._derived:
                block[:, j] = derived[c]
        size = self._text.format(block)  # without the interpreter lock
        text = memoryview(self._text.out)
        try:
            self._writer.append_text(text[:size], n)
        except HystctlError:
            # the file ends where it did: keep every whole piece that still fits, then fail
            start = 0
            for p, a_p in enumerate(range(0, n, PIECE_ROWS)):
                end = int(self._text.ends[p])
                self._writer.append_text(text[start:end], min(n, a_p + PIECE_ROWS) - a_p)
                self.rows = self._writer.rows
                start = end
        self.rows = self._writer.rows
        if self.tracked is not None:
            self.tracked[a:b] = rows[:, self._tracked_col]

    # -- the end --------------------------------------------------------------------------
    def close(self, upto: int | None = None, *, timeout: float | None = None) -> None:
        """Hand the rows up to ``upto``, wait for the thread, close the file (``fsync``).

        Raises
        ------
        HystctlError
            The thread's write error, or the file's closing error (the rows written before it
            are on disk).
        """
        if upto is not None and upto > self._committed:
            self._q.put((self._committed, upto))
            self._committed = upto
        self._q.put(None)
        self._thread.join(timeout)
        try:
            self._writer.close()
        except HystctlError as exc:
            if self.error is None:
                self.error = exc
        if self.error is not None:
            raise self.error
