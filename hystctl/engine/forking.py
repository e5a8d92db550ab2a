"""Worker processes forked from this one: when a fork is safe, the heap frozen across it, a
forked worker's signals, and a study's first tasks run while a local Dask cluster starts.

A forked worker starts in milliseconds with everything this process has (hystctl imported,
the pair's loop loaded, the plan built); :func:`may_fork` says when forking is safe, and
:func:`frozen_heap` keeps a child's first garbage collection from walking (and so copying)
every object it inherited. The joblib pool and the local Dask cluster of
:mod:`hystctl.engine.backends` use them.

The head start (:class:`HeadStart`). Starting a local cluster (``Dask`` on ``local[:N]``,
:mod:`hystctl.engine.backends`) takes this process about 0.3 s of one core: importing
``dask`` and ``distributed``, starting the scheduler and the nannies, forking the workers. A
thread cannot use the other core meanwhile (the start and the variations both hold the GIL);
a process can. So a process forked just before the cluster starts (it has the plan, the loops
loaded and nothing of Dask) takes the tasks from the first, one after the other, and sends
each result back through a pipe, while this process starts the cluster; once the cluster's
workers are ready, the process is stopped (it finishes the task it is running) and the cluster
gets the tasks it had not taken. Each result is the one a worker would give (the same
function on the same task, on a copy of the same memory), so the summaries stay
byte-identical. Like a joblib worker, the process ignores Ctrl-C (its parent decides), takes
the default SIGTERM and SIGHUP, and ends when its parent ends
(:func:`hystctl.interrupts.watch_parent`); if it dies (a plant that kills its process), the
task it was running fails with the reason and the study goes on on the cluster.

Nothing here prints.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

__all__ = ["may_fork", "frozen_heap", "default_stop_signals", "spawned_signals", "HeadStart"]

#: seconds to wait for a killed head-start process to be reaped
_REAP_S = 5.0


def may_fork() -> bool:
    """Whether this process may start its workers by ``fork``: where there is one, and only
    from a process that runs no other thread (a thread holding a lock at the fork would
    leave the child a lock no one releases). stdout and stderr are flushed first, so that no
    child writes this process's pending output again.

    A forked worker starts in milliseconds with everything this process has: hystctl
    imported, the pair's loop loaded and the plan built. A spawned one imports
    hystctl and loads the cached loops first, about 1 s of CPU a worker: most of what a
    10,000-variation study lost on two workers (``benchmarks/bench_montecarlo.py``).
    """
    import multiprocessing as mp
    import sys
    import threading

    if "fork" not in mp.get_all_start_methods() or threading.active_count() != 1:
        return False
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):  # closed or replaced: nothing pending
            pass
    return True


@contextmanager
def frozen_heap(fork: bool) -> Iterator[None]:
    """While workers are forked from this process: its objects moved out of the garbage
    collector's generations (``gc.freeze``), back in afterwards.

    A forked child shares this process's memory page by page until it writes to a page.
    Its first full collection walks (and so writes to) the header of every object it
    inherited: about 160,000 of them after a study's imports, 0.1 s of a worker's CPU in
    its first task, every page of the heap copied. Frozen, the inherited objects stay out
    of the child's collections; this process gets them back (``gc.unfreeze``) once its
    children are started (what was garbage among them is collected afterwards as it would
    have been).
    """
    import gc

    if not fork:
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def default_stop_signals() -> None:
    """SIGTERM and SIGHUP back to their default (the process ends) in a worker: a forked
    worker inherits its parent's handlers (the CLI's, which stop the parent's study), a
    spawned one has the defaults already."""
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)


def spawned_signals() -> None:
    """A forked Dask worker's signal handlers as a spawned one has them: Python's own
    KeyboardInterrupt for SIGINT, the defaults for SIGTERM and SIGHUP."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    default_stop_signals()


class HeadStart:
    """``fn(shared, task)`` for the tasks in order, from the first, in a process forked now,
    until :meth:`stop` (call only where forking is safe: :func:`may_fork`).

    The process claims one task at a time (a counter shared with this process, under a lock)
    and sends each result as it is done; :meth:`stop` ends the claims and says how many tasks
    it took (it finishes the one it is running). A thread of the process sends the results,
    so that a pipe this process is too busy to read does not stall the tasks.

    Parameters
    ----------
    fn : callable
        The task's function.
    shared : object
        The shared data (the study's plan), as this process has it.
    tasks : sequence
        The tasks, as this process has them (the process has a copy: nothing is sent).
    warm : callable, optional
        ``warm(shared)``, run first (as on every worker).
    """

    def __init__(self, fn: Callable, shared: Any, tasks: Sequence[Any],
                 warm: Callable | None) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._lock = ctx.Lock()
        # the next task to claim, or -(c + 1) once stopped after c tasks (one number: the
        # claim and the stop are each one step under the lock)
        self._next = ctx.RawValue("q", 0)
        self._conn, child = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_run, args=(os.getpid(), fn, shared, tasks, warm,
                                                      child, self._lock, self._next),
                                   name="hystctl-head-start", daemon=True)
        self._taken: int | None = None  # tasks the process took, once stopped
        self._done: set[int] = set()  # those whose result (or failure) was handed out
        self._ended = False
        with frozen_heap(True):
            self.process.start()
        child.close()

    def stop(self) -> int:
        """No more claims; returns ``c``: the process's tasks are ``0 .. c - 1`` (its results
        come by :meth:`results`), the caller runs the others."""
        if self._taken is not None:
            return self._taken
        if self._lock.acquire(timeout=_REAP_S):
            try:
                c = _claimed(self._next.value)
                self._next.value = -(c + 1)
            finally:
                self._lock.release()
        else:  # held and never let go: the process died holding it, or hangs
            self.process.kill()
            self.process.join(_REAP_S)
            c = _claimed(self._next.value)
        self._taken = c
        return c

    def unfinished(self) -> set[int]:
        """The tasks the process has taken whose result has not been handed out yet (its
        claims so far, before :meth:`stop`)."""
        taken = self._taken if self._taken is not None else _claimed(self._next.value)
        return set(range(taken)) - self._done

    def results(self, *, wait: bool) -> Iterator[tuple[int, bool, Any]]:
        """After :meth:`stop`: ``(k, True, result)`` or ``(k, False, why)`` per task of the
        process, those received (``wait``: every one, waiting for them). A task whose
        result never came (the process died) fails with the reason."""
        if self._taken is None:
            raise RuntimeError("HeadStart.results before stop")
        while not self._ended and (wait or self._conn.poll()):
            try:
                k, kind, value = pickle.loads(self._conn.recv_bytes())  # noqa: S301 - our child
            except (EOFError, OSError):
                self._ended = True
                break
            self._done.add(k)
            yield (k, True, value) if kind == "ok" else (k, False, f"the task failed ({value})")
        if self._ended:
            self._conn.close()
            self.process.join(_REAP_S)
            why = (f"the process that ran it while the Dask cluster started died "
                   f"unexpectedly (exit code {_exit_text(self.process.exitcode)})")
            for k in sorted(self.unfinished()):
                self._done.add(k)
                yield k, False, why

    def kill(self) -> None:
        """End the process now (a stop, or its results no longer wanted) and reap it."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(_REAP_S)
        self._conn.close()


def _claimed(value: int) -> int:
    """Tasks claimed, from the shared counter (``-(c + 1)`` once stopped)."""
    return value if value >= 0 else -value - 1


def _exit_text(code: int | None) -> str:
    """``SIGKILL(-9)`` for a signal, else the number (as loky reports a dead worker)."""
    if code is not None and code < 0:
        try:
            return f"{signal.Signals(-code).name}({code})"
        except ValueError:
            pass
    return str(code)


def _run(parent: int, fn: Callable, shared: Any, tasks: Sequence[Any], warm: Callable | None,
         conn, lock, counter) -> None:
    """The forked process: a worker's signals, the watch on its parent, then task after task
    while the parent lets it claim them, each result sent as one pickle ``(k, kind, value)``
    by a thread (a full pipe does not stop the tasks)."""
    import queue
    import threading

    from hystctl import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    default_stop_signals()
    interrupts.watch_parent(parent)
    outbox: queue.SimpleQueue = queue.SimpleQueue()

    def send() -> None:
        while (blob := outbox.get()) is not None:
            conn.send_bytes(blob)

    sender = threading.Thread(target=send, name="hystctl-head-start-send", daemon=True)
    sender.start()
    warmed = warm is None
    while True:
        with lock:
            k = counter.value
            if not 0 <= k < len(tasks):
                break
            counter.value = k + 1
        try:
            if not warmed:
                warm(shared)
                warmed = True
            out = (k, "ok", fn(shared, tasks[k]))
        except Exception as exc:  # noqa: BLE001 - the task's failure is its result
            out = (k, "error", f"{type(exc).__name__}: {_first_line(exc)}")
        try:
            blob = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # noqa: BLE001 - a result that cannot travel fails its task
            blob = pickle.dumps((k, "error", f"its result cannot be sent ({type(exc).__name__}: "
                                             f"{_first_line(exc)})"))
        outbox.put(blob)
    outbox.put(None)
    sender.join()
    conn.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
