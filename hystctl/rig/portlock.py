"""One run per rig: a lock per device port, held while a run talks to it.

Two ``hystctl track`` commands that would open the same port are refused: the second gets a
message naming the first (pid, command, since when). The lock is a
:class:`hystctl.rundir.locks.FolderLock` (``O_EXCL`` lock file with the holder's pid, an ``flock``
the
kernel drops when the holder dies, stale locks taken over) on a folder per port under
:func:`lock_root`. The folder's name is the port's canonical form: a device path resolved
through its links (``/dev/serial/by-id/...`` and ``/dev/ttyACM0`` are one port), a socket URL
as ``socket_HOST_PORT`` (``localhost`` written ``127.0.0.1``).

A serial port is also opened ``exclusive`` (:mod:`hystctl.rig.link`), which keeps out other
programs and other users; this lock gives hystctl's own runs a clear message before anything
is opened.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from hystctl.rundir.locks import FolderLock, LockError

__all__ = ["lock_root", "port_key", "port_lock"]


def lock_root() -> Path:
    """``$HYSTCTL_LOCK_DIR``, else ``$XDG_RUNTIME_DIR/hystctl/ports``, else
    ``~/.cache/hystctl/ports``."""
    env = os.environ.get("HYSTCTL_LOCK_DIR")
    if env:
        return Path(env)
    run = os.environ.get("XDG_RUNTIME_DIR")
    if run:
        return Path(run) / "hystctl" / "ports"
    return Path.home() / ".cache" / "hystctl" / "ports"


def port_key(url: str) -> str:
    """The canonical name of a port (module docstring), safe as a folder name."""
    url = url.strip()
    m = re.match(r"^socket://([^:/]+):(\d+)", url)
    if m:
        host = m.group(1).lower()
        host = "127.0.0.1" if host in ("localhost", "::1", "[::1]") else host
        key = f"socket_{host}_{int(m.group(2))}"
    elif "://" in url:
        key = url
    else:
        key = os.path.realpath(url)
    return re.sub(r"[^A-Za-z0-9_.-]", "_", key).strip("_") or "port"


def port_lock(url: str, command: str | None = None) -> FolderLock:
    """The (not yet acquired) lock of ``url``'s port; its folder is created.

    Raises
    ------
    LockError
        The lock folder cannot be created (the message names it).
    """
    folder = lock_root() / port_key(url)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LockError(f"{folder}: cannot create the port lock folder ({exc.strerror}); set "
                        "HYSTCTL_LOCK_DIR to a writable folder") from None
    return FolderLock(folder, command)
