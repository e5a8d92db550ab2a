"""Worker processes forked from this one: when a fork is safe, the heap frozen across it, a
forked worker's signals, and a study's first task run while a local Dask cluster starts.

A forked worker starts in milliseconds with everything this process has (hystctl imported,
the pair's loop loaded, the plan built); :func:`may_fork` says when forking is safe, and
:func:`frozen_heap` keeps a child's first garbage collection from walking (and so copying)
every object it inherited. The joblib pool and the local Dask cluster of
:mod:`hystctl.engine.backends` use them.

The head start (:class:`HeadStart`). Starting a local cluster (``Dask`` on ``local[:N]``,
:mod:`hystctl.engine.backends`) takes this process about 0.3 s of one core: importing
``dask`` and ``distributed``, starting the scheduler and the nannies, forking the workers. A
thread cannot use the other core meanwhile (the start and the variations both hold the GIL);
a process can. So the first task is given to a process forked just before the cluster starts
(it has the plan, the loops loaded and nothing of Dask), which runs it and sends its result
back through a pipe, while this process starts the cluster and sends it the other tasks. The
result is the one a worker would give (the same function on the same task, on a copy of the
same memory), so the summaries stay byte-identical. Like a joblib worker, the process ignores
Ctrl-C (its parent decides), takes the default SIGTERM and SIGHUP, and ends when its parent
ends (:func:`hystctl.interrupts.watch_parent`); if it dies (a plant that kills its process),
its task fails with the reason and the study goes on on the cluster.

Nothing here prints.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Callable, Iterator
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
    """``fn(shared, task)`` in a process forked now (call only where forking is safe:
    :func:`may_fork`).

    Parameters
    ----------
    fn : callable
        The task's function.
    shared : object
        The shared data (the study's plan), as this process has it.
    task : object
        The task.
    warm : callable, optional
        ``warm(shared)``, run first (as on every worker).
    """

    def __init__(self, fn: Callable, shared: Any, task: Any, warm: Callable | None) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_run, args=(os.getpid(), fn, shared, task, warm,
                                                      child),
                                   name="hystctl-head-start", daemon=True)
        with frozen_heap(True):
            self.process.start()
        child.close()

    def ready(self) -> bool:
        """Whether :meth:`result` would answer at once (the result sent, or the process
        gone)."""
        return self._conn.poll()

    def result(self) -> tuple[bool, Any]:
        """``(True, result)`` (waits for it), or ``(False, why)`` when the process died or
        the function raised."""
        try:
            kind, value = pickle.loads(self._conn.recv_bytes())  # noqa: S301 - our own child
        except (EOFError, OSError):
            self.process.join(_REAP_S)
            return False, (f"the process that ran it while the Dask cluster started died "
                           f"unexpectedly (exit code {_exit_text(self.process.exitcode)})")
        finally:
            self._conn.close()
        self.process.join(_REAP_S)
        return (True, value) if kind == "ok" else (False, f"the task failed ({value})")

    def kill(self) -> None:
        """End the process now (a stop, or its result no longer wanted) and reap it."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(_REAP_S)
        self._conn.close()


def _exit_text(code: int | None) -> str:
    """``SIGKILL(-9)`` for a signal, else the number (as loky reports a dead worker)."""
    if code is not None and code < 0:
        try:
            return f"{signal.Signals(-code).name}({code})"
        except ValueError:
            pass
    return str(code)


def _run(parent: int, fn: Callable, shared: Any, task: Any, warm: Callable | None,
         conn) -> None:
    """The forked process: a worker's signals, the watch on its parent, the task, its result
    sent as one pickle."""
    from hystctl import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    default_stop_signals()
    interrupts.watch_parent(parent)
    try:
        if warm is not None:
            warm(shared)
        out = ("ok", fn(shared, task))
    except Exception as exc:  # noqa: BLE001 - the task's failure is its result
        out = ("error", f"{type(exc).__name__}: {_first_line(exc)}")
    try:
        blob = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - a result that cannot travel fails its task
        blob = pickle.dumps(("error", f"its result cannot be sent ({type(exc).__name__}: "
                                      f"{_first_line(exc)})"))
    conn.send_bytes(blob)
    conn.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
