"""Getting at a data file's bytes: the message when it cannot be opened, a pipe spooled to disk.

The format readers (:mod:`hystctl.files.text`, :mod:`hystctl.files.binary`) open files by
path, more than once (a text table's layout is sniffed from its head before the rows are
parsed), so a stream that can be read only once is first copied whole into a temporary file.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hystctl.errors import DataError
from hystctl.resources import limit

__all__ = ["open_error", "is_stream", "spooled", "STREAM_BYTES_PER_SAMPLE"]

#: bytes per sample limit allowed for a table read from a pipe (it is saved to a temporary
#: file first): ``HYSTCTL_MAX_SAMPLES`` rows of about ten columns
STREAM_BYTES_PER_SAMPLE = 128


def open_error(exc: OSError, src: str, what: str) -> DataError:
    """The message for a file that cannot be opened: missing, a folder, or unreadable.

    Parameters
    ----------
    exc : OSError
        What ``open`` raised.
    src : str
        How the message names the file.
    what : str
        What the file was expected to be (``"a .mat file"``), for a folder given instead.
    """
    if isinstance(exc, FileNotFoundError):
        return DataError(f"{src}: no such file")
    if isinstance(exc, IsADirectoryError):
        return DataError(f"{src}: is a directory, expected {what}")
    return DataError(f"{src}: cannot read: {exc.strerror or exc}")


def is_stream(path: Path) -> bool:
    """A pipe, FIFO, socket or character device (``/dev/stdin``): readable once only."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False  # missing or unreadable: the reader's own message
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


@contextmanager
def spooled(path: Path, src: str) -> Iterator[Path]:
    """``path`` (a stream) copied once into a temporary file of the same suffix, removed
    after; refused beyond the sample limit's bytes (a stream may never end)."""
    cap = int(limit("samples", error=DataError) * STREAM_BYTES_PER_SAMPLE)
    folder = tempfile.mkdtemp(prefix="hystctl-stream-")
    copy = Path(folder) / f"stream{path.suffix}"
    try:
        try:
            with open(path, "rb") as src_fh, open(copy, "wb") as out:
                while chunk := src_fh.read(1 << 20):
                    out.write(chunk)
                    if out.tell() > cap:
                        raise DataError(
                            f"{src}: a stream of more than {cap >> 20} MiB; a table read from "
                            "a pipe may hold at most HYSTCTL_MAX_SAMPLES x "
                            f"{STREAM_BYTES_PER_SAMPLE} bytes: save it to a file, or raise "
                            "HYSTCTL_MAX_SAMPLES")
        except OSError as exc:
            raise DataError(f"{src}: cannot read the stream: {exc.strerror or exc}") from None
        yield copy
    finally:
        shutil.rmtree(folder, ignore_errors=True)
