"""Run folders: a summary, and per run the data (written as it is produced) and metadata.

Layout of ``hystctl track SPEC --out DIR``::

    DIR/summary.csv            one row per run (SUMMARY_COLUMNS), fixed order and formatting
    DIR/identify/model.yaml    the model identified by an ``identify`` stage (if any)
    DIR/identify/fit.json      its fit errors (FitResult.to_dict())
    DIR/identify/data.csv      its excitation: t, u, y, u_n, y_n, used
    DIR/<run-id>/data.csv      t, r, u, y (+ normalized columns), appended chunk by chunk
    DIR/<run-id>/meta.json     resolved spec, versions, seed, status, timing

``meta.json`` is rewritten atomically at each status change: RUNNING -> COMPLETED, FAILED
or INTERRUPTED (:data:`TERMINAL`; :func:`finish_meta` sets the status, the reason and the
sample count, which is the number of rows on disk). Numbers are written with a fixed format
(:data:`DATA_FORMAT`, :data:`SUMMARY_FORMATS`) so the same runs give byte-identical files.

Whole rows
----------
``data.csv`` is written by :class:`DataWriter` in whole rows: each chunk is formatted in
memory and handed to the OS in one ``pwrite`` at the end of the last whole chunk, so a run
that fails or is interrupted keeps every sample simulated before that, and a file on disk
ends at a row boundary, with two exceptions a writer cannot prevent and a reader must know:

- a SIGKILL (or power loss) *during* a large write may leave part of that chunk: Linux stops
  copying a write at a page when the process gets a fatal signal (measured: 16 of 20 kills
  of a process appending 14 MB chunks left a partial last row). Every line that ends with
  ``\n`` is a whole, correct row; only the last line can be cut. :func:`read_data_csv` and
  :func:`count_data_rows` ignore such a trailing partial row and say so, and
  ``DataWriter(path, columns, resume=True)`` cuts it off before appending;
- a write that fails part-way (disk full) is cut back to the last whole chunk
  (``ftruncate``) before the error is raised, so the file still ends at a row boundary and
  :attr:`DataWriter.rows` is the rows on disk.

A writer holds an exclusive ``flock`` on its data.csv while it is open (a second writer of the
same file is refused), which the kernel drops when the writer dies. A run whose writer was
killed (a worker process stopped with SIGKILL when ``track`` was interrupted) is ended by
:func:`finish_unfinished`: it waits for that ``flock`` to go, cuts a partial last row off
(:func:`repair_data_csv`), and records the whole rows as ``samples``. A stop request
(Ctrl-C, SIGTERM: :mod:`hystctl.interrupts`) never falls between a chunk written and its rows
counted, or into the writing of a terminal status.
"""

from __future__ import annotations

import io
import json
import math
import os
import platform
import stat
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hystctl.errors import DataError
from hystctl.interrupts import deferred, signal_reason
from hystctl.rundir.rowtext import DATA_DECIMALS, format_rows
from hystctl.safeio import (
    OutputError,
    atomic_write,
    os_error,
    remove_stale_temps,
    write_target,
)

__all__ = [
    "SUMMARY_COLUMNS",
    "DATA_FORMAT",
    "DATA_DECIMALS",
    "format_block",
    "STATUSES",
    "TERMINAL",
    "DataWriter",
    "DataCsv",
    "read_data_csv",
    "count_data_rows",
    "repair_data_csv",
    "json_text",
    "write_json_atomic",
    "META_ROOM",
    "write_meta",
    "read_meta",
    "finish_meta",
    "finish_unfinished",
    "signal_reason",
    "versions",
    "format_summary",
    "write_summary",
]

#: columns of summary.csv, in order
SUMMARY_COLUMNS = (
    "experiment",
    "run",
    "index",
    "plant",
    "controller",
    "reference",
    "frequency_hz",
    "seed",
    "dt_s",
    "e_rms_pct",
    "e_m_pct",
    "max_abs",
    "mean_abs",
    "window",
    "window_start_s",
    "window_end_s",
    "n_scored",
    "steady",
    "settled_cycle",
    "n_samples",
    "status",
    "error",
)

#: the notation of a piece of data.csv rows holding an infinity or a number of magnitude
#: FIXED_MAX or more (the others are fixed-point with DATA_DECIMALS: hystctl.rundir.rowtext)
DATA_FORMAT = "%.17g"

#: printf formats of summary.csv's numeric columns
SUMMARY_FORMATS = {
    "frequency_hz": "%.6g",
    "dt_s": "%.6g",
    "e_rms_pct": "%.4f",
    "e_m_pct": "%.4f",
    "max_abs": "%.6g",
    "mean_abs": "%.6g",
    "window_start_s": "%.6g",
    "window_end_s": "%.6g",
}

STATUSES = ("PENDING", "RUNNING", "COMPLETED", "FAILED", "INTERRUPTED")
#: the statuses a run ends in; a run left RUNNING after its command ended is a bug
TERMINAL = ("COMPLETED", "FAILED", "INTERRUPTED")


def format_block(block: np.ndarray) -> bytes:
    """CSV rows of a 2-D float array, one piece (:mod:`hystctl.rundir.rowtext`).

    Fixed-point with :data:`DATA_DECIMALS` decimals, trailing zeros dropped (``0.5``, ``12``),
    ``-0`` as ``0``; the whole block in ``%.17g`` (:data:`DATA_FORMAT`) when it holds an
    infinity or a number of magnitude 1e9 or more. The same numbers always give the same bytes
    (exact integer arithmetic on the rounded value, compiled, without the interpreter lock).
    """
    return format_rows(block)


class DataWriter:
    """Append columns of samples to a CSV file in whole rows, one OS write per chunk.

    Parameters
    ----------
    path : Path
        The file: created (with a header line), or with ``resume`` continued.
    columns : sequence of str
        Column names, in order.
    resume : bool
        Continue an existing file: its header must be ``columns``; a trailing partial row
        (a SIGKILL during a write) is cut off first, and :attr:`note` says so.
    fsync : bool
        ``fsync`` the file when it is closed (a finished run survives a power cut).
    error : type of HystctlError, optional
        Raised for OS errors (default :class:`~hystctl.safeio.OutputError`, exit code 2).

    Attributes
    ----------
    rows : int
        Data rows on disk (the header not counted): what ``meta.json`` records as
        ``samples``.
    note : str or None
        With ``resume``: what was cut off, in words; else ``None``.

    Raises
    ------
    OutputError
        The file cannot be created or written: one message naming it and the cause (disk
        full, read-only, permission, ...). After a failed append the file ends at the last
        whole chunk.
    """

    def __init__(self, path: Path, columns: Sequence[str], *, resume: bool = False,
                 fsync: bool = True, error=None) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.rows = 0
        self.note: str | None = None
        self._error = error or OutputError
        self._fsync = fsync
        self._size = 0  # bytes on disk up to the end of the last whole chunk
        header = (",".join(self.columns) + "\n").encode()
        target = write_target(self.path, error=self._error)
        if resume and target.exists():
            self._fd: int | None = self._open(target, os.O_RDWR)
            self._resume(header)
        else:
            # not O_TRUNC: a file another live writer holds is refused before it is touched
            self._fd = self._open(target, os.O_WRONLY | os.O_CREAT)
            try:
                os.ftruncate(self._fd, 0)
            except OSError as exc:
                self.close()
                raise os_error(exc, self.path, "write", error=self._error) from None
            self._write(header)

    def _open(self, target: Path, flags: int) -> int:
        try:
            fd = os.open(target, flags | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as exc:
            raise os_error(exc, self.path, "write", error=self._error) from None
        if _try_flock(fd) is False:
            os.close(fd)
            raise self._error(f"{self.path}: another process is writing this file; wait for "
                              "it to end, or write elsewhere")
        return fd

    def _resume(self, header: bytes) -> None:
        rows, partial, got = _scan_rows(self._fd, self.path)
        if got != header:
            self.close()
            raise DataError(
                f"{self.path}:1: cannot resume: the header is {got.decode(errors='replace')!r}"
                f", expected {header.decode()!r}; start the run afresh"
            )
        size = os.fstat(self._fd).st_size - partial
        if partial:
            try:
                os.ftruncate(self._fd, size)
            except OSError as exc:
                raise os_error(exc, self.path, "repair", error=self._error) from None
            self.note = (f"{self.path}: cut off a partial last row ({partial} bytes, the write "
                         f"an interruption stopped); {rows} whole rows kept")
        self.rows = rows
        self._size = size

    def _write(self, buf: bytes) -> None:
        """Write ``buf`` at the end of the last whole chunk, or leave the file as it was."""
        if self._fd is None:
            raise ValueError(f"{self.path}: DataWriter is closed")
        view = memoryview(buf)
        done = 0
        try:
            while done < len(view):
                n = os.pwrite(self._fd, view[done:], self._size + done)
                if n == 0:  # pragma: no cover - no progress and no error: treat as full
                    raise OSError(28, os.strerror(28))
                done += n
        except OSError as exc:
            # keep the file ending at a row boundary: drop the part of this chunk written
            try:
                os.ftruncate(self._fd, self._size)
            except OSError:
                pass  # then a reader drops the partial row (read_data_csv)
            raise os_error(exc, self.path, "write", error=self._error) from None
        self._size += len(buf)

    def append(self, data: Mapping[str, np.ndarray]) -> None:
        """Write one chunk: ``data[name]`` for every column, all the same length.

        A stop request (:mod:`hystctl.interrupts`) arriving during the write is raised after
        it, when the chunk is on disk and counted in :attr:`rows`.
        """
        block = np.column_stack([np.asarray(data[c], dtype=float) for c in self.columns])
        if block.shape[0] == 0:
            return
        self.append_text(format_block(block), block.shape[0])

    def append_text(self, text, rows: int) -> None:
        """Write ``rows`` whole rows already formatted (``text``: bytes or a buffer of them,
        each row ending with a newline) as one chunk; as :meth:`append` otherwise."""
        with deferred():
            self._write(text)
            self.rows += rows

    def close(self) -> None:
        """Close the file (idempotent), ``fsync``-ing it first unless told not to."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if self._fsync:
                os.fsync(fd)
        except OSError as exc:
            raise os_error(exc, self.path, "write", error=self._error) from None
        finally:
            os.close(fd)

    def __enter__(self) -> DataWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _try_flock(fd: int) -> bool | None:
    """The writer's exclusive ``flock`` on a data file: True taken, False held by another
    open file (a live writer), None where the file system has no locks. The kernel drops it
    when the writer dies, however it dies."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    except OSError:
        return None


def repair_data_csv(path: str | os.PathLike, *, wait: float = 0.0) -> tuple[int, int] | None:
    """Cut a trailing partial row off a data.csv whose writer is gone.

    Parameters
    ----------
    path : path
        The file (a missing file is ``(0, 0)``).
    wait : float
        Seconds to wait for a live writer (one holding the file's ``flock``) to end.

    Returns
    -------
    (rows, cut) or None
        Whole data rows kept and bytes cut off; ``None`` when a writer still holds the file
        after ``wait`` seconds (the file is then left as it is).
    """
    try:
        fd = os.open(path, os.O_RDWR | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return 0, 0
    except OSError as exc:
        raise os_error(exc, path, "repair") from None
    try:
        deadline = time.monotonic() + wait
        while _try_flock(fd) is False:
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)
        rows, partial, _ = _scan_rows(fd, Path(path))
        if partial:
            try:
                os.ftruncate(fd, os.fstat(fd).st_size - partial)
            except OSError as exc:
                raise os_error(exc, path, "repair") from None
        return rows, partial
    finally:
        os.close(fd)


def _scan_rows(fd: int, path: Path) -> tuple[int, int, bytes]:
    """``(whole data rows, bytes after the last newline, header line)`` of an open file,
    read in 1 MB blocks (a run's data.csv can be gigabytes)."""
    header = b""
    newlines = 0
    tail = 0
    offset = 0
    while True:
        try:
            chunk = os.pread(fd, 1 << 20, offset)
        except OSError as exc:
            raise os_error(exc, path, "read") from None
        if not chunk:
            break
        if not header or not header.endswith(b"\n"):
            cut = chunk.find(b"\n")
            header += chunk if cut < 0 else chunk[: cut + 1]
        newlines += chunk.count(b"\n")
        last = chunk.rfind(b"\n")
        tail = tail + len(chunk) if last < 0 else len(chunk) - last - 1
        offset += len(chunk)
    if not header.endswith(b"\n"):
        return 0, tail, header
    return newlines - 1, tail, header


def count_data_rows(path: str | os.PathLike) -> tuple[int, int]:
    """Whole data rows of a data.csv on disk and the bytes of a partial last row.

    Returns
    -------
    rows : int
        Lines after the header that end with a newline (0 for a missing file).
    partial : int
        Bytes after the last newline (0 for a file that ends at a row boundary).
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return 0, 0
    except OSError as exc:
        raise os_error(exc, path, "read") from None
    try:
        rows, partial, _ = _scan_rows(fd, Path(path))
    finally:
        os.close(fd)
    return rows, partial


@dataclass(frozen=True)
class DataCsv:
    """A data.csv read back: whole rows only.

    Attributes
    ----------
    columns : tuple of str
    data : ndarray, shape (rows, len(columns))
        The numbers, in the file's units (t [s], u [kV], y [mm], normalized columns).
    rows : int
    dropped : int
        Bytes of a trailing partial row left out (0 when the file ends at a row boundary).
    note : str or None
        What was left out, in words.
    """

    columns: tuple[str, ...]
    data: np.ndarray
    rows: int
    dropped: int = 0
    note: str | None = None

    def column(self, name: str) -> np.ndarray:
        """One column by name."""
        return self.data[:, self.columns.index(name)]


def read_data_csv(path: str | os.PathLike) -> DataCsv:
    """Read a run's data.csv, leaving out a trailing partial row (and saying so).

    Raises
    ------
    DataError
        A missing file, a file without a whole header line, or a row that does not have
        one number per column (``file:line`` named).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except OSError as exc:
        raise os_error(exc, path, "read", error=DataError) from None
    cut = raw.find(b"\n")
    if cut < 0:
        raise DataError(f"{path}:1: no whole header line (the file was cut while it was "
                        "being created); it holds no data")
    columns = tuple(raw[:cut].decode("utf-8", "replace").split(","))
    end = raw.rfind(b"\n") + 1
    dropped = len(raw) - end
    body = raw[cut + 1 : end]
    if body:
        try:
            data = np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2, dtype=float)
        except ValueError as exc:
            raise DataError(f"{path}: not a hystctl data file: {exc}") from None
    else:
        data = np.empty((0, len(columns)))
    if data.shape[1] != len(columns):
        raise DataError(f"{path}:2: {data.shape[1]} values per row, but the header names "
                        f"{len(columns)} columns")
    note = None
    if dropped:
        note = (f"{path}: left out a partial last row ({dropped} bytes after row "
                f"{data.shape[0]}: the write was interrupted)")
    return DataCsv(columns, data, data.shape[0], dropped, note)


def json_text(data: Any) -> str:
    """The JSON text hystctl writes (meta.json, fit.json): indented, numpy values as numbers."""
    return json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n"


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` whole or not at all (:func:`hystctl.safeio.atomic_write`: a
    temporary file of its own, fsync, rename; an OS error is one message)."""
    atomic_write(path, json_text(data))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)


def versions() -> dict[str, str]:
    """Versions of hystctl and the numerical libraries a result depends on."""
    from importlib.metadata import PackageNotFoundError, version

    import hystctl

    out = {"hystctl": hystctl.__version__, "python": platform.python_version()}
    # package metadata, not imports: a worker process should not import pandas to say this
    for name in ("numpy", "numba", "llvmlite", "scipy", "pandas"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover
            out[name] = "not installed"
    return out


#: spaces after the JSON of an unfinished run's meta.json: the room its terminal status needs
#: to be recorded in place when the disk is full (see :func:`write_meta`)
META_ROOM = 4096


def write_meta(folder: Path, meta: dict[str, Any]) -> None:
    """Write ``folder/meta.json`` atomically; on a full disk, a terminal status in place.

    An unfinished run's meta.json (RUNNING) is written with :data:`META_ROOM` spaces after its
    JSON. When the disk fills during the run, the atomic rewrite (a new file, then a rename)
    has no room, so a terminal status that fits in the old file's bytes is written into the
    old file instead: the run still ends FAILED with its reason. (Not atomic: this fallback is
    taken only when the alternative is a status left RUNNING.)

    Raises
    ------
    OutputError
        Neither way could write it (the message of the atomic write).
    """
    path = Path(folder) / "meta.json"
    text = json_text(meta)
    if meta.get("status") not in TERMINAL:
        text = text[:-1] + " " * META_ROOM + "\n"
    try:
        atomic_write(path, text)
    except OutputError:
        if meta.get("status") not in TERMINAL or not _overwrite_in_place(path, text.encode()):
            raise


def _overwrite_in_place(path: Path, data: bytes) -> bool:
    """Write ``data`` over an existing regular file at least as long (no new block is
    needed); True when done."""
    try:
        fd = os.open(path, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return False
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size < len(data):
            return False
        with deferred():
            os.pwrite(fd, data, 0)
            os.ftruncate(fd, len(data))
            os.fsync(fd)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def read_meta(folder: Path) -> dict[str, Any]:
    """Read ``folder/meta.json``.

    Raises
    ------
    DataError
        Missing, unreadable, or not a JSON object.
    """
    path = Path(folder) / "meta.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except OSError as exc:
        raise os_error(exc, path, "read", error=DataError) from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object")
    return data


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def finish_meta(
    folder: Path,
    meta: dict[str, Any],
    status: str,
    *,
    reason: str | None = None,
    writer: DataWriter | None = None,
    samples: int | None = None,
    duration_s: float | None = None,
) -> dict[str, Any]:
    """End a run: a terminal status, its reason, the samples on disk; write meta.json.

    Parameters
    ----------
    folder : Path
        The run's folder.
    meta : dict
        Its metadata (updated in place and returned).
    status : {"COMPLETED", "FAILED", "INTERRUPTED"}
    reason : str, optional
        Why it failed or stopped (``"interrupted (SIGTERM)"``, the error message); required
        for FAILED and INTERRUPTED, stored as ``error``.
    writer : DataWriter, optional
        Its data writer: ``samples`` is then :attr:`DataWriter.rows`.
    samples : int, optional
        Without a writer: the samples to record; without either, the whole rows of
        ``folder/data.csv`` on disk are counted (a run a killed worker had started).
    duration_s : float, optional
        Wall time of the run [s].

    Returns
    -------
    dict
        ``meta``.
    """
    if status not in TERMINAL:
        raise ValueError(f"status must be one of {TERMINAL}, got {status!r}")
    if status != "COMPLETED" and not reason:
        raise ValueError(f"a {status} run needs a reason")
    if writer is not None:
        samples = writer.rows
    elif samples is None:
        samples = count_data_rows(Path(folder) / "data.csv")[0]
    meta.update(status=status, ended=_now(), samples=int(samples),
                error=reason if status != "COMPLETED" else None)
    if duration_s is not None:
        meta["duration_s"] = round(duration_s, 6)
    with deferred():  # a stop request waits until the status is on disk
        write_meta(folder, meta)
    return meta


def finish_unfinished(folder: Path, reason: str, *, status: str = "INTERRUPTED",
                      wait: float = 5.0) -> dict[str, Any] | None:
    """End a run whose writer is gone: if meta.json says RUNNING or PENDING, mark it
    ``status`` with ``reason`` and the rows on disk; a terminal run is left as it is.

    Before counting, it waits up to ``wait`` seconds for the writer's ``flock`` on data.csv to
    go (a killed worker's, dropped by the kernel as it dies), cuts a partial last row off
    (:func:`repair_data_csv`), and removes the temporary files of dead writers
    (:func:`hystctl.safeio.remove_stale_temps`), so the folder holds whole rows and no
    ``*.tmp``.

    Returns
    -------
    dict or None
        Its metadata (``None`` when the folder has no readable meta.json).
    """
    try:
        meta = read_meta(folder)
    except DataError:
        remove_stale_temps(folder)
        return None
    if meta.get("status") in TERMINAL:
        return meta
    got = repair_data_csv(Path(folder) / "data.csv", wait=wait)
    remove_stale_temps(folder)
    samples = got[0] if got is not None else None  # None: counted as it is
    return finish_meta(folder, meta, status, reason=reason, samples=samples)


def _fmt(col: str, value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            return ""
        return SUMMARY_FORMATS.get(col, "%.6g") % value
    text = str(value)
    if any(c in text for c in ',"\n'):
        text = '"' + text.replace('"', '""').replace("\n", " ") + '"'
    return text


def format_summary(rows: Sequence[Mapping[str, Any]]) -> str:
    """summary.csv text: rows sorted by ``index``, :data:`SUMMARY_COLUMNS`, fixed formats."""
    lines = [",".join(SUMMARY_COLUMNS)]
    for row in sorted(rows, key=lambda r: r["index"]):
        lines.append(",".join(_fmt(c, row.get(c)) for c in SUMMARY_COLUMNS))
    return "\n".join(lines) + "\n"


def write_summary(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write summary.csv atomically (see :func:`format_summary`)."""
    atomic_write(path, format_summary(rows))
