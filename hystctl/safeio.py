"""Writing files whole or not at all, and every OS error as one message naming the path.

Every file hystctl writes in one piece (a model file, ``meta.json``, ``summary.csv``, a
prediction) goes through :func:`atomic_write` or :func:`atomic_open`:

1. the bytes go to a temporary file *in the destination's folder* (so the final rename never
   crosses file systems), named ``.NAME.PID.RANDOM.tmp``: unique, so two writers never share
   one (the old fixed ``meta.json.tmp`` let two processes interleave their bytes), and with
   the writer's pid, so :func:`remove_stale_temps` can tell an abandoned one;
2. the file is flushed and ``fsync``-ed, then :func:`os.replace`-d over the destination: a
   reader sees the old file or the new one, never half of either;
3. on any failure, Ctrl-C included, the temporary file is removed and an ``OSError`` becomes
   an :class:`OutputError` (exit code 2) saying which path and why, e.g.
   ``out/model.yaml: cannot write: no space left on the device (disk full); free some space
   or write elsewhere``.

A symbolic link is written *through*: its target is replaced and the link kept. A device,
FIFO or socket is never replaced (writing a model "to" ``/dev/null`` as root must not delete
``/dev/null``), nor a folder.

Nothing here prints, and nothing imports numpy: the CLI and the runner both use it.
"""

from __future__ import annotations

import errno
import os
import re
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from hystctl.errors import HystctlError

__all__ = [
    "OutputError",
    "describe_os_error",
    "os_error",
    "io_errors",
    "kind_of",
    "write_target",
    "temp_path",
    "atomic_open",
    "atomic_write",
    "fsync_folder",
    "remove_stale_temps",
    "pid_alive",
]


class OutputError(HystctlError):
    """An output path that must not or cannot be written (exit code 2)."""


#: errno -> (what happened, what would help), in the user's words
_CAUSES: dict[int, tuple[str, str]] = {
    errno.ENOSPC: ("no space left on the device (disk full)", "free some space or write elsewhere"),
    errno.EDQUOT: ("disk quota exceeded", "free some space or write elsewhere"),
    errno.EFBIG: ("file too large for this file system", "write to another file system"),
    errno.EROFS: ("read-only file system", "write to a folder on a writable file system"),
    errno.EACCES: ("permission denied", "check the permissions or write elsewhere"),
    errno.EPERM: ("operation not permitted", "check the permissions or write elsewhere"),
    errno.EISDIR: ("is a folder, expected a file", "give a file name"),
    errno.ENOTDIR: ("a part of the path is a file, not a folder", "fix the path"),
    errno.EEXIST: ("already exists", "choose another path, or use --force to replace it"),
    errno.ENOENT: ("no such file or folder", "create the folder first or fix the path"),
    errno.ENAMETOOLONG: ("name too long", "use a shorter path"),
    errno.ELOOP: ("too many levels of symbolic links", "fix the link"),
    errno.EIO: ("input/output error (a failing disk or a lost network mount?)",
                "check the device and try again"),
    errno.EBUSY: ("device or resource busy", "try again when it is free"),
    errno.ETXTBSY: ("file busy (in use as a program)", "write elsewhere"),
}


def describe_os_error(exc: OSError) -> str:
    """``"no space left on the device (disk full); free some space or write elsewhere"``."""
    cause, hint = _CAUSES.get(exc.errno or -1, (exc.strerror or str(exc), ""))
    return f"{cause}; {hint}" if hint else cause


def os_error(exc: OSError, path: str | os.PathLike, action: str = "write",
             *, error=None) -> HystctlError:
    """The :class:`OutputError` (or ``error``) for ``exc`` met while doing ``action`` on ``path``.

    The path is the one the user named when the OS reports another (a temporary file).
    """
    cls = error or OutputError
    return cls(f"{os.fspath(path)}: cannot {action}: {describe_os_error(exc)}")


@contextmanager
def io_errors(path: str | os.PathLike, action: str = "write", *, error=None) -> Iterator[None]:
    """Turn an ``OSError`` raised inside the block into one message about ``path``.

    Examples
    --------
    >>> with io_errors(out / "summary.csv"):          # doctest: +SKIP
    ...     out.mkdir(parents=True, exist_ok=True)
    """
    try:
        yield
    except OSError as exc:
        raise os_error(exc, path, action, error=error) from None


def kind_of(mode: int) -> str:
    """``"folder"``, ``"FIFO"``, ``"socket"``, ``"character device"``, ... for ``st_mode``."""
    for test, name in ((stat.S_ISDIR, "folder"), (stat.S_ISFIFO, "FIFO (named pipe)"),
                       (stat.S_ISSOCK, "socket"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device"), (stat.S_ISREG, "file")):
        if test(mode):
            return name
    return "special file"  # pragma: no cover - every POSIX type is listed above


def write_target(path: str | os.PathLike, *, error=None) -> Path:
    """The regular file a write of ``path`` really replaces: a symlink's target, or ``path``.

    Raises
    ------
    OutputError
        ``path`` (or its target) exists and is not a regular file: a folder, a device, a FIFO
        or a socket is never replaced by a file.
    """
    cls = error or OutputError
    p = Path(path)
    target = Path(os.path.realpath(p)) if p.is_symlink() else p
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except OSError as exc:
        raise os_error(exc, path, "write", error=cls) from None
    if not stat.S_ISREG(st.st_mode):
        via = f" (the target of the link {p})" if target != p else ""
        what = kind_of(st.st_mode)
        if stat.S_ISDIR(st.st_mode):
            raise cls(f"{target}{via}: is a folder, expected a file; give a file name")
        raise cls(f"{target}{via}: is a {what}, not a regular file; hystctl writes only "
                  "regular files and never replaces a device, FIFO or socket: give a file name")
    return target


_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[0-9a-f]{8}\.tmp$")


def temp_path(target: Path) -> Path:
    """A fresh temporary name beside ``target``: ``.NAME.PID.RANDOM.tmp``."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def fsync_folder(folder: str | os.PathLike) -> None:
    """``fsync`` a folder so a rename in it survives a crash (best effort: not every file
    system lets a folder be opened or synced)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_open(
    path: str | os.PathLike, mode: str = "w", *, fsync: bool = True, error=None
) -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` when the block ends without an error.

    Parameters
    ----------
    path : str or PathLike
        The destination (a symlink is written through, see :func:`write_target`).
    mode : {"w", "wb"}
        Text (UTF-8, ``\\n`` line ends, as the project's files) or binary.
    fsync : bool
        Flush the data to the disk before the rename (and the folder after it).
    error : type of HystctlError, optional
        Raised instead of :class:`OutputError`.

    Yields
    ------
    file object
        Write to it; on an exception inside the block (or a failed flush/rename) the
        temporary file is removed, ``path`` is untouched, and an ``OSError`` becomes the
        error named above.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    cls = error or OutputError
    target = write_target(path, error=cls)
    tmp = None
    fd = -1
    try:
        try:
            existing = os.stat(target).st_mode
        except FileNotFoundError:
            existing = None
        for _ in range(100):  # a clash of 32 random bits is as good as impossible; be sure
            tmp = temp_path(target)
            try:
                # 0o666 and the umask, as a plain open() would create it (mkstemp makes 0o600)
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
                break
            except FileExistsError:
                continue
        if existing is not None:
            os.fchmod(fd, stat.S_IMODE(existing))  # replacing a file keeps its permissions
        fh = os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": "\n"} if mode == "w"
                                    else {}))
        fd = -1  # owned by fh now
        with fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, target)
        tmp = None
        if fsync:
            fsync_folder(target.parent)
    except OSError as exc:
        raise os_error(exc, path, "write", error=cls) from None
    finally:
        if fd >= 0:
            os.close(fd)
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def atomic_write(
    path: str | os.PathLike, data: str | bytes, *, fsync: bool = True, error=None
) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` whole or not at all.

    Returns
    -------
    Path
        The file written (a symlink's target when ``path`` is a link).

    Raises
    ------
    OutputError
        ``path`` is a folder, device, FIFO or socket, or the OS refused (disk full,
        read-only, permission, ...); no temporary file is left.
    """
    with atomic_open(path, "wb" if isinstance(data, bytes) else "w", fsync=fsync,
                     error=error) as fh:
        fh.write(data)
    return write_target(path, error=error)


def atomic_write_all(folder: str | os.PathLike, texts: dict[str, str | bytes], *,
                     error=None) -> None:
    """Write several files of ``folder`` all or none, renamed into place in ``texts``' order.

    Each goes to a temporary file of its own beside its destination (:func:`atomic_open`);
    only when all are written are they renamed, the first name first and the last one (a
    result's ``model.yaml``, which says the result is there) last. A full disk or a read-only
    folder is one :class:`OutputError` and leaves no temporary file and none of the files
    replaced.
    """
    from contextlib import ExitStack

    folder = Path(folder)
    # an ExitStack closes the last entered first: enter in reverse to rename in order
    with ExitStack() as stack:
        for name in reversed(list(texts)):
            text = texts[name]
            fh = stack.enter_context(atomic_open(folder / name, "wb" if isinstance(text, bytes)
                                                 else "w", error=error))
            fh.write(text)


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (one owned by another user counts)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover - e.g. a platform without signal 0
        return True
    return True


def remove_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of :func:`atomic_open` left in ``folder`` by dead processes.

    Only names of the exact form ``.NAME.PID.RANDOM.tmp`` whose PID is not alive on this host
    are removed (a SIGKILL between create and rename leaves one); nothing else is touched.

    Returns
    -------
    list of Path
        What was removed.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        if m is None or pid_alive(int(m["pid"])):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
    return removed
