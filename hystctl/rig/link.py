"""The byte stream to a device: a serial port or a TCP socket, opened by pyserial.

:func:`open_link` calls :func:`serial.serial_for_url`, so one driver talks to a real port
(``/dev/ttyACM0``, ``COM3``) and to an emulator (``socket://127.0.0.1:PORT``). The paced loop
then reads and writes through :class:`Link`, which waits with ``poll`` on the file descriptor
and reads into a preallocated buffer (``recv_into`` / ``readv``): no Python object is made per
byte, and a wait never exceeds its deadline. URLs without a file descriptor (``loop://``,
``rfc2217://``, ...) fall back to pyserial's own ``read`` with a timeout.

A serial port is opened ``exclusive`` (``TIOCEXCL`` + ``flock``: another program cannot open
it meanwhile) and with its input buffer flushed; a socket with ``TCP_NODELAY`` (a small frame
is sent at once, not held back by Nagle's algorithm).
"""

from __future__ import annotations

import errno
import os
import select
import socket
import time
from typing import Any

__all__ = ["Link", "LinkClosed", "LinkTimeout", "LinkIOError", "open_link"]


class LinkClosed(OSError):
    """The device closed the connection (end of stream)."""


class LinkTimeout(OSError):
    """Nothing (or not enough) arrived before the deadline."""


class LinkIOError(OSError):
    """The operating system refused a read or a write."""


def open_link(url: str, *, baudrate: int = 115200) -> Link:
    """Open ``url`` (a device path or a pyserial URL); raises ``OSError`` with the cause.

    Raises
    ------
    OSError
        The port does not exist, cannot be opened, or the connection is refused; the
        message is pyserial's.
    """
    import serial  # the only import of pyserial in hystctl

    kw: dict[str, Any] = {"baudrate": baudrate, "timeout": 0, "write_timeout": 1.0}
    if "://" not in url:
        kw["exclusive"] = True
    try:
        port = serial.serial_for_url(url, **kw)
    except (serial.SerialException, ValueError) as exc:
        raise OSError(str(exc) or type(exc).__name__) from None
    return Link(port, url)


class Link:
    """An open device connection (see :func:`open_link`).

    Attributes
    ----------
    url : str
    """

    def __init__(self, port, url: str) -> None:
        self.url = url
        self._port = port
        self._sock: socket.socket | None = getattr(port, "_socket", None)
        self._fd: int | None = None
        if self._sock is not None:
            try:
                self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            except OSError:
                pass
            self._fd = self._sock.fileno()
        elif isinstance(getattr(port, "fd", None), int):
            self._fd = port.fd
        self._poll = None
        if self._fd is not None:
            self._poll = select.poll()
            self._poll.register(self._fd, select.POLLIN | select.POLLPRI)
        try:
            port.reset_input_buffer()
        except Exception:  # noqa: BLE001 - a URL handler without one
            pass

    # -- writing --------------------------------------------------------------------------
    def send(self, data) -> None:
        """Write all of ``data`` (bytes or a memoryview); raises :class:`LinkIOError`."""
        try:
            if self._sock is not None:
                n = self._sock.send(data)
                if n != len(data):  # a full socket buffer: the device does not read
                    self._send_rest(memoryview(data)[n:])
            elif self._fd is not None:
                n = os.write(self._fd, data)
                if n != len(data):
                    self._send_rest(memoryview(data)[n:])
            else:
                self._port.write(bytes(data))
        except BlockingIOError:
            self._send_rest(memoryview(data))
        except (BrokenPipeError, ConnectionResetError) as exc:
            raise LinkClosed(f"the connection was closed ({exc.strerror or exc})") from None
        except OSError as exc:
            if isinstance(exc, LinkClosed | LinkTimeout | LinkIOError):
                raise
            raise LinkIOError(str(exc)) from None
        except Exception as exc:  # noqa: BLE001 - pyserial's SerialException
            raise LinkIOError(str(exc)) from None

    def _send_rest(self, view: memoryview, wait_s: float = 0.1) -> None:
        end = time.perf_counter() + wait_s
        while len(view):
            if time.perf_counter() > end:
                raise LinkTimeout("the device does not read: its input is full")
            try:
                n = self._sock.send(view) if self._sock is not None else os.write(self._fd, view)
            except BlockingIOError:
                time.sleep(0.0005)
                continue
            view = view[n:]

    # -- reading --------------------------------------------------------------------------
    def wait_readable(self, deadline: float) -> bool:
        """Whether bytes are there before ``deadline`` (``time.perf_counter`` [s])."""
        if self._poll is None:
            return True
        while True:
            ms = (deadline - time.perf_counter()) * 1e3
            if ms <= 0:
                ms = 0
            events = self._poll.poll(int(ms) + (1 if ms - int(ms) > 0 else 0))
            if events:
                return True
            if ms <= 0 or time.perf_counter() >= deadline:
                return False

    def read_into(self, view: memoryview, deadline: float) -> int:
        """Read exactly ``len(view)`` bytes by ``deadline``; the count read.

        Raises
        ------
        LinkTimeout
            Fewer bytes than asked by the deadline (the count so far in the message).
        LinkClosed
            The device closed the connection.
        """
        need = len(view)
        got = 0
        while got < need:
            if not self.wait_readable(deadline):
                raise LinkTimeout(f"{got} of {need} bytes by the deadline")
            try:
                if self._sock is not None:
                    n = self._sock.recv_into(view[got:], need - got)
                elif self._fd is not None:
                    n = os.readv(self._fd, [view[got:]])
                else:
                    self._port.timeout = max(0.0, deadline - time.perf_counter())
                    data = self._port.read(need - got)
                    n = len(data)
                    view[got:got + n] = data
                    if n == 0:
                        raise LinkTimeout(f"{got} of {need} bytes by the deadline")
            except BlockingIOError:
                continue
            except InterruptedError:
                continue
            except (ConnectionResetError, BrokenPipeError) as exc:
                raise LinkClosed(f"the connection was reset ({exc.strerror or exc})") from None
            except OSError as exc:
                if isinstance(exc, LinkClosed | LinkTimeout | LinkIOError):
                    raise
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    continue
                raise LinkIOError(str(exc)) from None
            except Exception as exc:  # noqa: BLE001 - pyserial's SerialException
                raise LinkIOError(str(exc)) from None
            if n == 0:
                raise LinkClosed("the device closed the connection")
            got += n
        return got

    def drain(self, wait_s: float = 0.0) -> int:
        """Discard what has arrived (and what arrives within ``wait_s``); the bytes dropped."""
        dropped = 0
        buf = bytearray(4096)
        end = time.perf_counter() + wait_s
        while True:
            try:
                if not self.wait_readable(end):
                    return dropped
                dropped += self.read_into(memoryview(buf)[:1], end)
            except OSError:
                return dropped

    def close(self) -> None:
        """Close the connection (idempotent)."""
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
