"""One writer per run folder: a lock file that names its holder, and stale locks taken over.

Two ``hystctl track`` commands into one ``--out`` used to race: their ``meta.json`` and
``summary.csv`` interleaved, and the later summary silently replaced the earlier. Now a
command that writes a run folder first takes ``FOLDER/.hystctl.lock``:

- the file is created with ``O_CREAT | O_EXCL`` (exactly one process can create it) and
  holds one line of JSON: the writer's pid, host, start time, command, and the process's
  start tick (``/proc/PID/stat``), which tells a dead writer from a new process that was
  given the same pid;
- while the writer lives it also holds an exclusive ``flock`` on the file, which the kernel
  drops when the process dies however it dies (SIGKILL included): a lock whose ``flock`` can
  be taken *and* whose pid is gone from this host is stale;
- a second writer is refused with a message naming the holder (pid, command, since when); a
  stale lock is taken over under its ``flock`` (so two newcomers cannot both take it) and the
  takeover is returned as a note for the CLI to print;
- :meth:`FolderLock.release` (and leaving the ``with`` block, and a normal interpreter
  exit) removes the file, if it is still ours; a lock object that is dropped without being
  released stays held until then, never released by the garbage collector mid-run.

A lock written on another host (a shared network folder) is never judged stale: its pid
cannot be checked from here, so the message says to remove the file if nothing runs there.
The parent holds the lock for its worker processes: they write inside the folder it owns.
"""

from __future__ import annotations

import atexit
import json
import os
import shlex
import socket
import sys
import time
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path

from hystctl.errors import HystctlError
from hystctl.safeio import describe_os_error, pid_alive

try:  # POSIX; elsewhere the pid alone decides
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

__all__ = ["LOCK_NAME", "LockError", "LockInfo", "FolderLock", "read_lock", "process_start"]

#: name of the lock file in a run folder
LOCK_NAME = ".hystctl.lock"
#: an empty or unreadable lock younger than this [s] is being written by its creator
_CREATING_S = 5.0


class LockError(HystctlError):
    """A run folder another process is writing (exit code 2).

    Attributes
    ----------
    holder : LockInfo or None
        Who holds the lock, when the lock file could be read.
    """

    def __init__(self, message: str, *, holder: LockInfo | None = None) -> None:
        super().__init__(message)
        self.holder = holder


def process_start(pid: int) -> int | None:
    """Start time of process ``pid`` in clock ticks since boot (Linux), or ``None``."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            text = fh.read().decode("ascii", "replace")
    except OSError:
        return None
    # the command name (field 2) may hold spaces and parentheses: count from the last ')'
    fields = text[text.rfind(")") + 2 :].split()
    try:
        return int(fields[19])  # field 22 of proc(5): starttime
    except (IndexError, ValueError):
        return None


@dataclass(frozen=True)
class LockInfo:
    """The holder of a lock, as recorded in the lock file.

    Attributes
    ----------
    pid : int
    host : str
    started : str
        When it took the lock (ISO 8601, local time with offset).
    command : str
        Its command line.
    proc_start : int or None
        :func:`process_start` of ``pid`` when it took the lock.
    """

    pid: int
    host: str
    started: str
    command: str
    proc_start: int | None = None

    @classmethod
    def current(cls, command: str) -> LockInfo:
        pid = os.getpid()
        return cls(pid, socket.gethostname(),
                   datetime.now().astimezone().isoformat(timespec="seconds"), command,
                   process_start(pid))

    def alive(self) -> bool:
        """Whether the holder still runs (always ``True`` for another host: unknowable)."""
        if self.host != socket.gethostname():
            return True
        if not pid_alive(self.pid):
            return False
        now = process_start(self.pid)
        # the same pid with another start tick is a new process, not the writer
        return self.proc_start is None or now is None or now == self.proc_start

    def describe(self) -> str:
        return f"pid {self.pid} on {self.host} ({self.command}), since {self.started}"


def _parse(raw: bytes) -> LockInfo | None:
    try:
        data = json.loads(raw.decode("utf-8"))
        return LockInfo(int(data["pid"]), str(data["host"]), str(data["started"]),
                        str(data["command"]), data.get("proc_start"))
    except (ValueError, KeyError, TypeError, AttributeError):
        return None


def read_lock(folder: str | os.PathLike) -> LockInfo | None:
    """The holder recorded in ``folder``'s lock file (``None``: no lock, or unreadable)."""
    try:
        return _parse((Path(folder) / LOCK_NAME).read_bytes())
    except OSError:
        return None


def _flock(fd: int) -> bool | None:
    """Try the exclusive ``flock``: True taken, False held elsewhere, None not supported."""
    if fcntl is None:  # pragma: no cover
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    except OSError:  # e.g. ENOLCK on a file system without locks
        return None


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _default_command() -> str:
    argv = list(sys.argv) or ["python"]
    argv[0] = os.path.basename(argv[0])
    return shlex.join(argv)


class FolderLock:
    """The lock of one run folder (use as a context manager).

    Parameters
    ----------
    folder : str or PathLike
        The run folder (must exist when the lock is taken).
    command : str, optional
        What this process is, for the message another writer gets (default: its argv).
    error : type of HystctlError
        Raised when the folder is held (default :class:`LockError`).

    Attributes
    ----------
    path : Path
        The lock file.
    note : str or None
        After :meth:`acquire`: the takeover of a stale lock, in words, or ``None``.

    Examples
    --------
    >>> with FolderLock(out, "hystctl track a.yaml") as lock:   # doctest: +SKIP
    ...     if lock.note:
    ...         print(lock.note)
    ...     run_everything()
    """

    def __init__(self, folder: str | os.PathLike, command: str | None = None, *,
                 error=LockError) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command or _default_command()
        self.error = error
        self.note: str | None = None
        self._fd: int | None = None
        self._pid = 0  # the process that took it: a forked child's copy never releases it

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def _refuse(self, info: LockInfo | None) -> HystctlError:
        if info is None:
            msg = (f"{self.folder}: the lock file {self.path} is held by another process but "
                   "cannot be read; wait for that process, or delete the file if no hystctl "
                   "writes this folder")
        elif info.host != socket.gethostname():
            msg = (f"{self.folder}: another hystctl is writing here: {info.describe()}; wait "
                   f"for it to finish or choose another folder (if nothing runs on "
                   f"{info.host}, delete {self.path})")
        elif not pid_alive(info.pid):
            msg = (f"{self.folder}: locked by {info.describe()}: that process has ended, but "
                   "a process it started still holds the lock; wait for it to end or choose "
                   "another folder")
        else:
            msg = (f"{self.folder}: another hystctl is writing here: {info.describe()}; wait "
                   "for it to finish or choose another folder")
        err = self.error(msg)
        if isinstance(err, LockError):
            err.holder = info
        return err

    def _write_info(self, fd: int) -> None:
        line = json.dumps(asdict(LockInfo.current(self.command))) + "\n"
        os.ftruncate(fd, 0)
        os.pwrite(fd, line.encode("utf-8"), 0)
        os.fsync(fd)

    def check(self) -> None:
        """Refuse, as :meth:`acquire` would, when a live process holds the lock, without
        taking it or writing anything (a command checks its outputs before any work).

        Raises
        ------
        LockError
            The message names the holder.
        """
        try:
            fd = os.open(self.path, os.O_RDONLY)
        except OSError:
            return  # no lock (or an unreadable one: acquire says why)
        try:
            got = _flock(fd)
            info = _parse(os.pread(fd, 4096, 0))
            if got is False or (got is None and info is not None and info.alive()):
                raise self._refuse(info)
        finally:
            os.close(fd)

    def acquire(self) -> str | None:
        """Take the lock, or raise naming its holder.

        Returns
        -------
        str or None
            A note when a stale lock (of a dead process on this host) was taken over:
            ``"took over the lock of pid 123 (hystctl track a.yaml, since ...), which is no
            longer running"``; ``None`` otherwise.

        Raises
        ------
        LockError
            Another live process holds the lock (the message names it), or the lock file
            cannot be created (the message says why).
        """
        if self._fd is not None:
            return self.note
        # how long an unsettled lock (being created, or being taken over) is waited for
        settle = time.monotonic() + 1.0
        for _ in range(1000):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                fd = None
            except OSError as exc:
                raise self.error(f"{self.folder}: cannot create the lock file {self.path}: "
                                 f"{describe_os_error(exc)}") from None
            if fd is not None:
                # a newcomer that opened our fresh, still empty file may hold its flock for a
                # moment (it sees no content and lets go): wait for that
                for _ in range(100):
                    if _flock(fd) is not False:
                        break
                    time.sleep(0.005)
                try:
                    self._write_info(fd)
                except OSError as exc:
                    os.close(fd)
                    self._unlink_quietly()
                    raise self.error(f"{self.folder}: cannot write the lock file {self.path}: "
                                     f"{describe_os_error(exc)}") from None
                self._fd = fd
                self._pid = os.getpid()
                self.note = None
                _HELD.add(self)
                return None
            note = self._try_takeover(settled=time.monotonic() > settle)
            if note is not None:
                return note
            time.sleep(0.005)
        raise self.error(f"{self.folder}: could not take the lock {self.path} (it keeps "
                         "changing hands); try again")

    def _try_takeover(self, settled: bool) -> str | None:
        """The existing lock: raise if held, take it over if stale, None to retry.

        ``settled``: stop waiting for a lock in transition and judge it as it is.
        """
        try:
            fd = os.open(self.path, os.O_RDWR)
        except FileNotFoundError:
            return None  # released meanwhile: create it again
        except OSError as exc:
            raise self.error(f"{self.folder}: cannot open the lock file {self.path}: "
                             f"{describe_os_error(exc)}") from None
        keep = False
        try:
            got = _flock(fd)
            info = _parse(os.pread(fd, 4096, 0))
            young = time.time() - os.fstat(fd).st_mtime < _CREATING_S
            if info is None and young and not settled:
                return None  # its creator is between O_EXCL and writing its line
            if got is False:
                if (info is None or not info.alive()) and not settled:
                    return None  # taken over a moment ago: its new holder is writing its line
                raise self._refuse(info)
            if not _same_file(fd, self.path):
                return None  # released and re-created between our open and our flock
            if info is None:
                if got is None:  # no flock to prove the writer gone: do not guess
                    raise self._refuse(None)
                what = "a damaged lock file"
            elif info.alive():
                raise self._refuse(info)
            else:
                what = f"the lock of {info.describe()}, which is no longer running"
            self._write_info(fd)
            keep = True
            self._fd = fd
            self._pid = os.getpid()
            _HELD.add(self)
            self.note = f"{self.folder}: took over {what}"
            return self.note
        finally:
            if not keep:
                os.close(fd)

    def _unlink_quietly(self) -> None:
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def release(self) -> None:
        """Remove the lock file (if it is still ours) and drop the lock; idempotent."""
        fd, self._fd = self._fd, None
        _HELD.discard(self)
        if fd is None:
            return
        try:
            if self._pid == os.getpid() and _same_file(fd, self.path):
                self._unlink_quietly()  # before closing, so no one takes a dying lock
        finally:
            os.close(fd)

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()



#: the locks this process holds: referenced here so that a lock is released only on purpose
#: (or at exit), never because its object was garbage-collected mid-run
_HELD: set[FolderLock] = set()


def _forget_in_child() -> None:
    """In a forked child (a study's worker): let go of the parent's locks without releasing
    them. The child's copy of each descriptor is closed (the parent's ``flock`` stays: it is
    held while any descriptor of the open file is, and the parent keeps its own), so a child
    that outlives its parent never keeps the folder looking written to."""
    for lock in list(_HELD):
        fd, lock._fd = lock._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:  # pragma: no cover - closed already
                pass
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


@atexit.register
def _release_all() -> None:
    for lock in list(_HELD):
        try:
            lock.release()
        except OSError:  # pragma: no cover - exiting anyway
            pass
