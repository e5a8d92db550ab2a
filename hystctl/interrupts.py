"""Stop requests: Ctrl-C, SIGTERM and SIGHUP as one exception, steps they never cut, and
worker processes that end with their parent.

A long command (``track``, ``identify SPEC``, ``report``) is stopped by Ctrl-C (SIGINT), by
``kill`` (SIGTERM: what a batch scheduler, ``timeout`` or a container runtime sends) or by a
terminal that closes (SIGHUP). Python's default turns only SIGINT into an exception; SIGTERM
killed hystctl outright (exit 143, no ``summary.csv``, ``meta.json`` left RUNNING forever).
Here all three are handled alike:

- :func:`stop_signals` (the CLI enters it around a command) makes each of them raise
  :class:`Interrupted`, a :class:`KeyboardInterrupt` that carries the signal number, in the
  main thread; so every ``except KeyboardInterrupt`` that marks runs INTERRUPTED and writes the
  summary runs for SIGTERM too, with the signal named in the reason, and the command exits with
  ``128 + signal`` (130, 143, 129) as a shell expects. A signal that was ignored when the
  command started (``nohup``, a background job) stays ignored.
- :func:`deferred` marks a few steps that must not be cut in two (a chunk written *and* the
  row count updated; a terminal status written): a stop request arriving inside is held and
  raised when the block ends.
- :func:`watch_parent` starts a thread in a worker process that polls ``os.getppid()``: when
  the parent is gone (SIGKILL, a crash; the worker is then re-parented), the worker stops its
  run as if it got SIGTERM (the run is marked INTERRUPTED, "its parent process ended"), takes
  no new run, and is killed :data:`ORPHAN_GRACE_S` seconds later whatever it is doing. No
  orphan keeps writing. (``prctl(PR_SET_PDEATHSIG)`` cannot do this: it fires when the *thread*
  that started the worker ends, and loky starts workers from a manager thread.)

Nothing here prints or exits: the watchdog ends its process with a signal, not ``os._exit``.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "STOP_SIGNALS",
    "ORPHAN_GRACE_S",
    "Interrupted",
    "signal_reason",
    "signum_of",
    "reason_of",
    "exit_code",
    "stop_signals",
    "deferred",
    "through_compiled",
    "check",
    "watch_parent",
    "orphaned",
]

#: the signals that stop a command cleanly
STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)
#: seconds an orphaned worker has to record its run as INTERRUPTED before it is killed
ORPHAN_GRACE_S = 3.0
#: how often a worker looks for its parent [s]
_POLL_S = 0.2
_ORPHAN_REASON = "interrupted (its parent process ended)"


def signal_reason(signum: int | None) -> str:
    """The INTERRUPTED reason for a signal: ``"interrupted (Ctrl-C)"``, ``"interrupted
    (SIGTERM)"``; ``signum=None`` (a process that ended without one) gives
    ``"interrupted (the process ended)"``."""
    if signum is None:
        return "interrupted (the process ended)"
    if signum == signal.SIGINT:
        return "interrupted (Ctrl-C)"
    try:
        name = signal.Signals(signum).name
    except ValueError:
        name = f"signal {signum}"
    return f"interrupted ({name})"


class Interrupted(KeyboardInterrupt):
    """A stop request: a signal of :data:`STOP_SIGNALS`, raised like Ctrl-C.

    Attributes
    ----------
    signum : int
        The signal (``signal.SIGTERM``, ...).
    reason : str
        What a run stopped by it records (``"interrupted (SIGTERM)"``).
    """

    def __init__(self, signum: int, reason: str | None = None) -> None:
        self.signum = int(signum)
        self.reason = reason or signal_reason(signum)
        super().__init__(self.reason)

    def __reduce__(self):
        # a worker's Interrupted crosses to the parent pickled; rebuild it from both fields
        return (type(self), (self.signum, self.reason))


class _State:
    depth = 0  # nesting of deferred() in the main thread
    pending: Interrupted | None = None
    last: int | None = None  # the last stop signal received
    orphaned = False
    watching: int | None = None  # the parent pid a watchdog thread polls


_state = _State()


def signum_of(exc: BaseException) -> int:
    """The signal behind a :class:`KeyboardInterrupt` (SIGINT for a plain one, or for one
    re-raised by code that does not keep it, when no other stop signal was received)."""
    signum = getattr(exc, "signum", None)
    if signum is None:
        signum = _state.last if _state.last is not None else signal.SIGINT
    return int(signum)


def reason_of(exc: BaseException) -> str:
    """The INTERRUPTED reason for ``exc`` (:func:`signal_reason` of :func:`signum_of`)."""
    return getattr(exc, "reason", None) or signal_reason(signum_of(exc))


def exit_code(exc: BaseException) -> int:
    """``128 + signal``: 130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + signum_of(exc)


def _is_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _handler(signum: int, frame) -> None:
    _state.last = signum
    exc = Interrupted(signum, _ORPHAN_REASON if _state.orphaned else None)
    if _state.depth > 0:
        if _state.pending is None:
            _state.pending = exc
        return
    _state.pending = None
    raise exc


@contextmanager
def stop_signals(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """Make ``signals`` raise :class:`Interrupted` in the main thread inside the block.

    The previous handlers are restored at the end; a signal ignored on entry (``SIG_IGN``)
    stays ignored. Outside the main thread (where Python cannot set handlers) this does
    nothing.
    """
    if not _is_main_thread():
        yield
        return
    _state.last = None
    old = {}
    for s in signals:
        prev = signal.getsignal(s)
        if prev is signal.SIG_IGN:
            continue
        old[s] = prev
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, prev in old.items():
            signal.signal(s, prev if prev is not None else signal.SIG_DFL)
        _state.last = None


@contextmanager
def deferred() -> Iterator[None]:
    """Hold stop requests (of :func:`stop_signals`' handler) until the block ends.

    A request that arrived inside is raised when the block ends normally; when the block
    raises, it stays pending and is raised by the next :func:`check` or :func:`deferred`.
    Only the main thread defers (signal handlers run there).
    """
    if not _is_main_thread():
        yield
        return
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
    if _state.depth == 0 and _state.pending is not None:
        exc, _state.pending = _state.pending, None
        raise exc


@contextmanager
def through_compiled() -> Iterator[None]:
    """Let a stop request that lands inside a call of compiled code stop the run as itself.

    A signal handler runs between Python bytecodes; when it raises while numba's dispatcher is
    matching a call's arguments (C code that runs Python), the compiled function still runs and
    returns, and Python reports ``SystemError: ... returned a result with an exception set``,
    with the :class:`Interrupted` in its chain of causes (directly, or behind an error the
    dispatcher's own Python code raised on the way). Inside this block that error is the stop
    request again, so the run is INTERRUPTED (not FAILED) and the command exits ``128 +
    signal``. Stop requests are not held here: a long compilation stays interruptible.
    """
    try:
        yield
    except SystemError as exc:
        stop = _stop_in_chain(exc)
        if stop is not None:
            raise stop from None
        raise


def _stop_in_chain(exc: BaseException) -> KeyboardInterrupt | None:
    """The first :class:`KeyboardInterrupt` among ``exc``'s causes and contexts, or None."""
    seen: set[int] = set()
    todo = [exc.__cause__, exc.__context__]
    while todo:
        e = todo.pop(0)
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, KeyboardInterrupt):
            return e
        todo += [e.__cause__, e.__context__]
    return None


def check() -> None:
    """Raise a held stop request, or :class:`Interrupted` when this worker's parent is gone."""
    if _state.depth == 0 and _state.pending is not None:
        exc, _state.pending = _state.pending, None
        raise exc
    if _state.orphaned:
        raise Interrupted(signal.SIGTERM, _ORPHAN_REASON)


def orphaned() -> bool:
    """Whether :func:`watch_parent` found this process's parent gone."""
    return _state.orphaned


def _watch(parent: int, poll: float, grace: float) -> None:
    while os.getppid() == parent:
        time.sleep(poll)
    _state.orphaned = True
    me = os.getpid()
    os.kill(me, signal.SIGTERM)  # the run in progress stops and records itself
    time.sleep(grace)
    os.kill(me, signal.SIGKILL)  # whatever it is doing now: no orphan keeps writing


def watch_parent(parent: int, *, poll: float = _POLL_S, grace: float = ORPHAN_GRACE_S) -> None:
    """In a worker process: end this process when ``parent`` (its parent's pid) is gone.

    A daemon thread polls ``os.getppid()`` every ``poll`` seconds; when it is no longer
    ``parent``, it sets :func:`orphaned`, sends SIGTERM to this process (handled by
    :func:`stop_signals`' handler: the run stops as interrupted), and SIGKILL ``grace``
    seconds later. Calling it again with the same parent does nothing.
    """
    if _state.watching == parent:
        return
    if os.getppid() != parent:
        _state.orphaned = True  # started after its parent died
    _state.watching = parent
    threading.Thread(target=_watch, args=(parent, poll, grace), name="hystctl-parent-watch",
                     daemon=True).start()
