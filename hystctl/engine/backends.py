"""Where a study's tasks run: in this process, on joblib's loky workers, or on a Dask cluster.

A *task* is a batch of work (for :mod:`hystctl.engine.study`, many variations) given to a
function together with *shared* data sent to each worker once (the study's plan). Every
backend runs the same function on the same tasks and hands back each task's result by its
index, so the results never depend on the backend, the number of workers or the order in
which tasks finish; the caller puts them in order.

================  ==========================================================================
backend           what runs the tasks
================  ==========================================================================
:class:`Serial`   this process, one task after the other
:class:`Joblib`   ``--jobs N``: joblib's loky process pool on this machine (the one pool
                  of ``hystctl track`` and of a study); each worker is set up once (its
                  initializer warms it) and watches this process (it ends when this ends)
:class:`Dask`     ``--scheduler tcp://HOST:8786`` (a running ``dask.distributed`` scheduler
                  and its workers, on this or other machines) or ``--scheduler local[:N]``
                  (a ``LocalCluster`` of N one-thread worker processes started here)
================  ==========================================================================

At most a *window* of tasks (a few per worker) is submitted at a time, so that on a stop the
caller knows which tasks had started (:attr:`Backend.in_flight`) and which had not.

Where it can (:func:`~hystctl.engine.forking.may_fork`), a study's joblib pool and a local
Dask cluster fork their workers from this process instead of starting fresh interpreters: a
forked worker has hystctl imported (and, on joblib, the loop loaded and the shared data in
memory) and starts in milliseconds, a fresh one spends about 1 s importing and loading first.
The workers of ``track``'s reused pool are started by loky as before. Such a local cluster
is started by the first :meth:`Dask.run`, a process forked for it running the first tasks
meanwhile, until the cluster's workers are ready (:class:`~hystctl.engine.forking.HeadStart`).

Failures of the machinery, not of the work: a joblib worker process that dies breaks loky's
pool, so every task in flight then fails with the reason (``a worker process died
unexpectedly (exit code SIGKILL(-9))``) and the remaining tasks go on in a fresh pool; a Dask
worker that dies fails the task it ran (``KilledWorker``) while the cluster goes on (a local
cluster allows no retry, so that a task is never silently run twice; a remote scheduler
follows its own ``distributed.scheduler.allowed-failures``). Such a task's result is a
:class:`TaskFailed`.

On Dask the shared data is scattered to every worker once and warmed on that copy; a task
and its result travel as one pickle each (:func:`_pack`), and a local cluster's own upkeep
is slowed to what a study needs (:data:`_LOCAL_CONFIG`); its workers' environment is this
process's (they are its own), so it is not asked for.

A scheduler address that does not answer is refused within ``timeout`` seconds, before
anything has started (:class:`~hystctl.errors.InputError`, exit code 2), and so is a cluster
whose workers run another version of hystctl or of the numerical libraries (results would not
be identical). Nothing here prints.
"""

from __future__ import annotations

import hashlib
import os
import re
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hystctl.engine.forking import default_stop_signals as _default_stop_signals
from hystctl.engine.forking import frozen_heap as _frozen_heap
from hystctl.engine.forking import may_fork as _may_fork
from hystctl.engine.forking import spawned_signals as _spawned_signals
from hystctl.errors import InputError

__all__ = [
    "crash_text",
    "Backend",
    "Serial",
    "Joblib",
    "Dask",
    "TaskFailed",
    "backend_for",
    "parse_scheduler",
    "environment",
    "SCHEDULER_TIMEOUT_S",
    "LOCAL",
]

#: seconds to wait for a Dask scheduler to answer (``--scheduler-timeout``)
SCHEDULER_TIMEOUT_S = 10.0
#: the ``--scheduler`` value of a local cluster
LOCAL = "local"
#: schemes of a Dask scheduler address
_SCHEMES = ("tcp", "tls", "ws", "wss")
#: the package whose sources the fingerprint covers (all of hystctl, not only this folder)
_PACKAGE = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class TaskFailed:
    """A task that the machinery could not run (its worker died, the scheduler went away).

    Attributes
    ----------
    reason : str
        Why, for the FAILED rows of the task's work.
    """

    reason: str


def environment() -> dict[str, str]:
    """What a worker must share with the client for identical results: the versions of
    hystctl, Python and the numerical libraries, and a fingerprint of hystctl's sources."""
    from hystctl.rundir.folder import versions

    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return {**versions(), "hystctl sources": h.hexdigest()[:16]}


class Backend(ABC):
    """Runs ``fn(shared, task)`` for every task and yields ``(index, result)``.

    Attributes
    ----------
    name : str
        ``"serial"``, ``"joblib"`` or ``"dask"``.
    workers : int
        Worker processes (1 for serial).
    in_flight : set of int
        Tasks submitted and not yet handed back (what a stop interrupts).
    """

    name = ""

    def __init__(self) -> None:
        self.workers = 1
        self.in_flight: set[int] = set()

    def start(self) -> None:  # noqa: B027 - a backend without workers has nothing to start
        """Connect or start the workers (before anything is written)."""

    @abstractmethod
    def run(self, fn: Callable, shared: Any, tasks: Sequence[Any], *,
            warm: Callable | None = None) -> Iterator[tuple[int, Any]]:
        """Yield ``(task index, fn(shared, task))`` as tasks finish (any order), or
        ``(index, TaskFailed)``; ``warm(shared)`` is run once per worker first."""

    def release(self) -> None:  # noqa: B027 - a backend without workers has none to let go
        """Every result is in: the workers may begin to stop (:meth:`close` still waits for
        them); no more :meth:`run`."""

    def close(self, *, kill: bool = False) -> None:  # noqa: B027 - nothing to release
        """Release the workers (``kill``: a stop, do not wait for work in progress)."""

    def describe(self) -> str:
        """``"dask (local cluster, 2 workers)"``: for study.json and the messages."""
        return f"{self.name} ({self.workers} worker{'s' if self.workers != 1 else ''})"

    def __enter__(self) -> Backend:
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(kill=exc_type is not None)


class Serial(Backend):
    """Every task in this process, in order."""

    name = "serial"

    def run(self, fn, shared, tasks, *, warm=None):
        if warm is not None:
            warm(shared)
        for k, task in enumerate(tasks):
            self.in_flight = {k}
            result = fn(shared, task)
            self.in_flight = set()
            yield k, result


# -- joblib (loky) ------------------------------------------------------------------------------
#: the shared data of the pools this worker process belongs to, by token
_SHARED: dict[str, Any] = {}


def _loky_init(parent: int, token: str, warm: Callable | None, shared: Any) -> None:
    """A loky worker's set-up: Ctrl-C belongs to the parent, the worker ends with it
    (:func:`hystctl.interrupts.watch_parent`), the shared data is kept (it travels once per
    worker, not once per task) and warmed."""
    import signal

    from hystctl import interrupts

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _default_stop_signals()
    interrupts.watch_parent(parent)
    _SHARED.clear()
    _SHARED[token] = shared
    if warm is not None:
        warm(shared)


def _loky_call(fn: Callable, token: str, task: Any) -> Any:
    return fn(_SHARED[token], task)


def crash_text(exc: BaseException) -> str:
    """``"exit code SIGKILL(-9)"`` from loky's TerminatedWorkerError, else its first line."""
    text = str(exc)
    m = re.search(r"exit codes? of the workers? (?:is|are) \{?([^}\n]+)\}?", text)
    if m:
        return f"exit code {m.group(1).strip()}"
    return text.strip().splitlines()[0] if text.strip() else type(exc).__name__


class Joblib(Backend):
    """joblib's loky process pool on this machine (``--jobs N``).

    Parameters
    ----------
    n_jobs : int
        Worker processes.
    window : int
        Tasks in flight per worker.
    reuse : bool
        Keep the workers for the next pool of this process (``track``'s runs, whose tasks
        carry all they need: ``shared`` is then None and nothing is warmed), as joblib's
        ``Parallel`` does; a stop or a crash still kills them.
    """

    name = "joblib"

    def __init__(self, n_jobs: int, *, window: int = 2, reuse: bool = False) -> None:
        super().__init__()
        self.workers = int(n_jobs)
        self.window = max(1, int(window))
        self.reuse = bool(reuse)
        self._executor = None
        self._token = ""

    def _pool(self, warm, shared):
        import secrets

        from joblib.externals.loky import get_reusable_executor

        _quiet_tracker_relaunch()
        if self.reuse:
            # the same initializer every time, so loky hands back the workers it has
            self._token = "reused"
            self._executor = get_reusable_executor(
                max_workers=self.workers, reuse=True, timeout=300,
                initializer=_loky_init, initargs=(os.getpid(), self._token, None, None))
            return self._executor
        self._token = secrets.token_hex(8)
        args = (os.getpid(), self._token, warm, shared)
        context = _fork_context()
        if context is None:
            self._executor = get_reusable_executor(
                max_workers=self.workers, reuse=False, timeout=30, initializer=_loky_init,
                initargs=args)
        else:
            # forked: the workers start with this process's imports, loops and plan (loky's
            # reusable executor refuses fork; its plain executor is the same pool)
            from joblib.externals.loky import ProcessPoolExecutor

            self._executor = ProcessPoolExecutor(
                max_workers=self.workers, context=context, initializer=_loky_init,
                initargs=args)
        return self._executor

    def run(self, fn, shared, tasks, *, warm=None):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        if self.reuse and (shared is not None or warm is not None):
            raise ValueError("a reused pool takes neither shared data nor a warm-up")
        pool = self._pool(warm, shared)
        todo = list(range(len(tasks)))[::-1]
        futures: dict[Any, int] = {}
        limit = self.workers * self.window
        while todo or futures:
            while todo and len(futures) < limit:
                k = todo.pop()
                futures[pool.submit(_loky_call, fn, self._token, tasks[k])] = k
                self.in_flight.add(k)
            done, _ = wait(list(futures), return_when=FIRST_COMPLETED)
            broken = None
            for fut in sorted(done, key=lambda f: futures[f]):
                k = futures.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool as exc:
                    broken = exc
                    result = TaskFailed(f"a worker process died unexpectedly "
                                        f"({crash_text(exc)})")
                self.in_flight.discard(k)
                yield k, result
            if broken is not None:
                # loky's pool is broken: what was in flight failed with it; go on afresh
                for k in sorted(futures.values()):
                    self.in_flight.discard(k)
                    yield k, TaskFailed(f"stopped: a worker process died unexpectedly "
                                        f"({crash_text(broken)})")
                futures.clear()
                pool = self._pool(warm, shared)

    def close(self, *, kill: bool = False) -> None:
        if self._executor is not None:
            if kill or not self.reuse:
                self._executor.shutdown(wait=True, kill_workers=kill)
            self._executor = None


def _fork_context():
    """loky's fork context (:func:`_may_fork`), else None (loky's own start method)."""
    import warnings

    if not _may_fork():
        return None
    from joblib.externals.loky.backend import get_context

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # loky's note that fork does not respect POSIX
        return get_context("fork")


def _quiet_tracker_relaunch() -> None:
    """When joblib's resource tracker process is killed, loky starts a new one, which is then
    told to forget the pool's semaphores and folders it never saw and prints a ``KeyError``
    traceback for each on hystctl's stderr (its runs are not affected). The new tracker is
    started with /dev/null as its stderr, and loky's warning about the relaunch is not shown:
    the pool releases its resources as it ends. Installed once, in the main process."""
    import warnings

    try:
        from joblib.externals.loky.backend import resource_tracker as rt
    except ImportError:  # pragma: no cover - another joblib layout: its own behaviour
        return
    tracker = getattr(rt, "_resource_tracker", None)
    if tracker is None or getattr(tracker, "_hystctl_quiet", False):
        return
    teardown, launch = tracker._teardown_dead_process, tracker._launch
    died = {"yes": False}

    def quiet_teardown():
        died["yes"] = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            teardown()

    def quiet_launch():
        if not died["yes"]:
            return launch()
        # the child inherits file descriptor 2 whatever it is passed: for the moment of the
        # spawn, 2 is /dev/null
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            return launch()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)

    tracker._teardown_dead_process, tracker._launch = quiet_teardown, quiet_launch
    tracker._hystctl_quiet = True


# -- Dask ---------------------------------------------------------------------------------------
def parse_scheduler(text: str) -> tuple[str, int | str]:
    """``("local", N)`` for ``local[:N]``, or ``("address", "tcp://host:port")``.

    A bare ``host:port`` is taken as ``tcp://host:port``.

    Raises
    ------
    InputError
        Neither form (``--scheduler: ...``).
    """
    text = str(text).strip()
    hint = ("give tcp://HOST:PORT (a running Dask scheduler, e.g. tcp://10.0.0.5:8786) or "
            "local[:N] (a local cluster of N workers)")
    if text == LOCAL or text.startswith(LOCAL + ":"):
        n = text[len(LOCAL) + 1:] if ":" in text else ""
        if not n:
            return LOCAL, os.cpu_count() or 1
        if not n.isdigit() or int(n) < 1:
            raise InputError(f"--scheduler {text}: {n!r} is not a number of workers >= 1; "
                             f"{hint}")
        return LOCAL, int(n)
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    if scheme not in _SCHEMES or not colon or not host or not port.isdigit() \
            or not 0 < int(port) < 65536:
        raise InputError(f"--scheduler {text}: not a scheduler address; {hint}")
    return "address", f"{scheme}://{host}:{port}"


#: a local cluster's settings. A task whose worker died is failed, not silently run again
#: elsewhere. The rest keeps the cluster's own upkeep off the two cores the tasks share with
#: it: every worker's event loop shares the GIL with its task thread, and the scheduler's and
#: the nannies' share this process with the client. Dask's defaults there are for the
#: dashboard: no statistical profiler sampling the task thread every 10 ms, no GIL
#: contention poll (every 1 ms, where ``gilknocker`` is installed), the event loops' health
#: tick every 1 s (not 20 ms), the system monitor (CPU, memory, disk and network counters,
#: shown on the dashboard) every 5 s (not 0.5 s) and without disk counters, and the memory
#: watch of each worker and its nanny (spill, pause, restart at 95 %) every 1 s, not
#: 0.1 s: a study's workers hold one batch at a time
_LOCAL_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.worker.memory.monitor-interval": "1s",
}
#: where a local cluster's scheduler serves its HTTP routes: any free port of the loopback
_LOOPBACK_ANY_PORT = "127.0.0.1:0"
#: the most a Dask handshake frame may say it holds (a real one is about 200 bytes)
_GREETING_MAX = 1 << 20


def _probe_scheduler(option: str, address: str, timeout: float) -> None:
    """Check within ``timeout`` seconds, over a socket of our own, that ``tcp://HOST:PORT`` is
    a Dask peer: it sends its handshake as soon as it accepts (``distributed.comm.core``:
    an 8-byte little-endian length, then msgpack frames naming its ``pickle-protocol``).

    The client's own handshake read has no deadline (a listener that accepts and never
    answers hangs it), and it trusts the length (an HTTP reply reads as a frame of 3 EiB), so
    neither reaches it.

    Raises
    ------
    InputError
        Nothing listening, no greeting in time, or a greeting that is not Dask's.
    """
    import socket
    import struct
    import time

    host, _, port = address.removeprefix("tcp://").rpartition(":")
    host = host.strip("[]")
    deadline = time.monotonic() + timeout
    hint = ("start one there (dask scheduler; dask worker tcp://HOST:8786 on each machine, "
            "docs/montecarlo.md), or use --scheduler local[:N]")

    def read(sock, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            sock.settimeout(left)
            chunk = sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionResetError("the peer closed the connection")
            buf += chunk
        return buf

    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout)
    except OSError as exc:
        raise InputError(f"--scheduler {option}: no Dask scheduler answered within "
                         f"{timeout:g} s ({_describe_os(exc)}); {hint}") from None
    with sock:
        try:
            head = read(sock, 8)
            (n,) = struct.unpack("<Q", head)
            if not 0 < n <= _GREETING_MAX:
                raise ValueError(f"it sent {head!r}")
            body = read(sock, n)
            if b"pickle-protocol" not in body:
                raise ValueError(f"it sent {(head + body)[:40]!r}")
        except TimeoutError:
            raise InputError(f"--scheduler {option}: the peer accepted the connection but "
                             f"sent no Dask handshake within {timeout:g} s; it is not a Dask "
                             f"scheduler (or it hangs); {hint}") from None
        except ValueError as exc:
            raise InputError(f"--scheduler {option}: the peer is not a Dask scheduler: it "
                             f"answered with something else ({exc}); {hint}") from None
        except OSError as exc:
            raise InputError(f"--scheduler {option}: the peer is not a Dask scheduler: "
                             f"{_describe_os(exc)}; {hint}") from None


def _describe_os(exc: BaseException) -> str:
    """An OS error's text (``Connection refused``), else the exception's first line."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return _first_line(exc)


class Dask(Backend):
    """A ``dask.distributed`` cluster: a scheduler's address, or a local cluster.

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` or ``local[:N]`` (:func:`parse_scheduler`).
    timeout : float
        Seconds to wait for the scheduler to answer.
    window : int
        Tasks in flight per worker.
    """

    name = "dask"

    def __init__(self, scheduler: str, *, timeout: float = SCHEDULER_TIMEOUT_S,
                 window: int = 2) -> None:
        super().__init__()
        self.kind, self.target = parse_scheduler(scheduler)
        self.scheduler = scheduler
        self.timeout = float(timeout)
        self.window = max(1, int(window))
        self.client = None
        self.cluster = None
        self.address = ""
        if self.kind == LOCAL:
            self.workers = int(self.target)
        #: a local cluster whose start waits for the first :meth:`run` (its first tasks are
        #: run meanwhile by a forked process: :class:`hystctl.engine.forking.HeadStart`)
        self._deferred = False
        self._head = None
        self._stopping = None  # the thread that stops a local cluster after its last result

    def start(self) -> None:
        """Connect to the scheduler (or start the local cluster) and check the workers.

        A local cluster that can fork its workers (:func:`_may_fork`) is started by the
        first :meth:`run` instead, with the first tasks running meanwhile in a forked process
        (:class:`hystctl.engine.forking.HeadStart`): the cluster's start (about 0.3 s of this
        process) then overlaps with work on the other core.
        """
        if self.kind == LOCAL and _may_fork():
            self._deferred = True
            return
        self._start()

    def _start(self) -> None:
        import logging

        import dask
        from distributed import Client, LocalCluster

        if self.kind == LOCAL:
            # the workers forked from this process when it may (_may_fork): hystctl imported
            # already, no second interpreter start a worker
            fork = _may_fork()
            with dask.config.set({**_LOCAL_CONFIG,
                                  **({"distributed.worker.multiprocessing-method": "fork"}
                                     if fork else {})}):
                # no dashboard; the scheduler still serves its HTTP routes (health,
                # metrics), by default on 8787: on a free port of the loopback instead, so
                # that a second cluster on the machine does not warn "Port 8787 is already
                # in use" (and none listens beyond this machine)
                with _frozen_heap(fork):
                    self.cluster = LocalCluster(
                        n_workers=int(self.target), threads_per_worker=1, processes=True,
                        dashboard_address=None,
                        scheduler_kwargs={"dashboard_address": _LOOPBACK_ANY_PORT},
                        silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster, timeout=self.timeout)
            if fork:
                self.client.run(_spawned_signals)
        else:
            if self.target.startswith("tcp://"):
                _probe_scheduler(self.scheduler, self.target, self.timeout)
            try:
                self.client = Client(self.target, timeout=self.timeout)
            except (OSError, TimeoutError) as exc:
                raise InputError(
                    f"--scheduler {self.scheduler}: no Dask scheduler answered within "
                    f"{self.timeout:g} s ({_first_line(exc)}); start one there (dask "
                    "scheduler; dask worker tcp://HOST:8786 on each machine, "
                    "docs/montecarlo.md), or use --scheduler local[:N]") from None
        self.address = self.client.scheduler.address
        try:
            self._check_workers(same_environment=self.kind == LOCAL)
        except BaseException:
            self.close(kill=True)
            raise

    def _check_workers(self, *, same_environment: bool = False) -> None:
        """At least one worker, each with the client's environment (identical results).

        ``same_environment``: the workers are this process's own (a local cluster: forked
        from it, or started by this interpreter from the same files), so their environment
        is this one and is not asked for (it hashes hystctl's sources on every worker).
        """
        import time

        deadline = time.monotonic() + self.timeout
        while not self.client.scheduler_info().get("workers"):
            if time.monotonic() > deadline:
                raise InputError(f"--scheduler {self.scheduler}: the scheduler at "
                                 f"{self.address} has no workers (waited {self.timeout:g} "
                                 "s); start dask worker processes for it (docs/montecarlo.md)")
            time.sleep(0.1)
        if same_environment:
            self.workers = len(self.client.scheduler_info()["workers"])
            return
        mine = environment()
        for worker, theirs in sorted(self.client.run(environment).items()):
            diff = [f"{k} {theirs.get(k)} (here {v})" for k, v in mine.items()
                    if theirs.get(k) != v]
            if diff:
                raise InputError(
                    f"--scheduler {self.scheduler}: worker {worker} runs another environment: "
                    f"{'; '.join(diff)}; install the same requirements.lock and hystctl "
                    "checkout on every machine (docs/montecarlo.md)")
        self.workers = len(self.client.scheduler_info()["workers"])

    def run(self, fn, shared, tasks, *, warm=None):
        head = None
        if self._deferred:
            self._deferred = False
            if tasks and _may_fork():
                from hystctl.engine.forking import HeadStart

                # the tasks from the first, in a forked process, until the cluster is ready
                head = self._head = HeadStart(fn, shared, tasks, warm)
            self._start()
        from distributed import as_completed

        client = self.client
        # the shared data travels once to each worker and stays there; the warm-up runs on
        # that copy (the one the tasks get), so what it builds is there for the first task
        [shared_f] = client.scatter([shared], broadcast=True, hash=False)
        if warm is not None:
            client.run(_warm_on_worker, warm, shared_f.key)
        # the workers are ready: the head start takes no more tasks, the cluster the rest
        first = head.stop() if head is not None else 0
        todo = list(range(first, len(tasks)))[::-1]
        futures: dict[str, int] = {}
        limit = max(1, self.workers) * self.window
        # results are gathered as each task finishes: a worker that dies later cannot lose
        # them (a finished task's result otherwise lives in its worker's memory)
        pending = as_completed(with_results=True, raise_errors=False)

        def submit() -> None:
            while todo and len(futures) < limit:
                k = todo.pop()
                fut = client.submit(_dask_call, fn, shared_f, _pack(tasks[k]), pure=False,
                                    retries=0, key=f"hystctl-task-{k}-{os.getpid()}-{id(self)}")
                futures[fut.key] = k
                self._flying.add(k)
                pending.add(fut)

        submit()
        if head is not None:  # what the head start finished while the cluster started
            yield from self._head_results(wait=False)
        for fut, result in pending:
            k = futures.pop(fut.key)
            if fut.status != "finished":  # an error comes as (type, exception, traceback)
                exc = result[1] if isinstance(result, tuple) and len(result) == 3 else result
                result = TaskFailed(_dask_failure(exc))
            else:
                result = _unpack(result)
            fut.release()
            self._flying.discard(k)
            yield k, result
            submit()
            if head is not None:
                yield from self._head_results(wait=False)
        if head is not None:  # the cluster is done first: wait for the head start's last
            yield from self._head_results(wait=True)
            self._head = None

    def _head_results(self, *, wait: bool) -> Iterator[tuple[int, Any]]:
        """The head start's results received (``wait``: all of them), a failure as a
        ``TaskFailed``."""
        for k, ok, result in self._head.results(wait=wait):
            yield k, result if ok else TaskFailed(result)

    @property
    def in_flight(self) -> set[int]:
        """Tasks on the cluster or taken by the head start, not yet handed back."""
        head = self._head
        return self._flying | (head.unfinished() if head is not None else set())

    @in_flight.setter
    def in_flight(self, value: set[int]) -> None:
        self._flying = set(value)

    def release(self) -> None:
        """A local cluster stops in a thread of its own, while the caller writes its files
        (:meth:`close` waits for it: no worker outlives the study); a remote one is left
        to :meth:`close`."""
        import threading

        if self.kind != LOCAL or self._stopping is not None or self.client is None:
            return
        objs, self.client, self.cluster = (self.client, self.cluster), None, None
        self._stopping = threading.Thread(target=_close_all, args=objs,
                                          name="hystctl-dask-stop")
        self._stopping.start()

    def close(self, *, kill: bool = False) -> None:
        if self._head is not None:  # a stop before its result was taken
            self._head.kill()
            self._head = None
        self._deferred = False
        if self._stopping is not None:
            self._stopping.join()
            self._stopping = None
        _close_all(self.client, self.cluster)
        self.client = self.cluster = None

    def describe(self) -> str:
        where = "local cluster" if self.kind == LOCAL else f"scheduler {self.address}"
        return f"dask ({where}, {self.workers} worker{'s' if self.workers != 1 else ''})"


def _close_all(*objs) -> None:
    """Close a client and its cluster (None: nothing), whatever each says."""
    for obj in objs:
        if obj is None:
            continue
        try:
            obj.close()
        except Exception:  # noqa: BLE001 - closing a cluster that is going away anyway
            pass


def _warm_on_worker(warm: Callable, key: str, dask_worker=None) -> None:
    """``warm`` on the worker's copy of the scattered shared data (``client.run`` passes the
    worker as ``dask_worker``)."""
    warm(dask_worker.data[key])


def _pack(obj: Any) -> bytes:
    """A task or a result as one pickle. Dask serializes a list element by element (one frame,
    one pickle and one read each: 250 of them for a batch of 250 variations, on the worker's
    and the client's event loops, beside the compiled loop); bytes travel as one frame."""
    import pickle

    return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


def _unpack(blob: bytes) -> Any:
    import pickle

    return pickle.loads(blob)  # noqa: S301 - our own workers' results, as Dask would unpickle


def _dask_call(fn: Callable, shared: Any, task: bytes) -> bytes:
    """A Dask task: ``fn(shared, task)``, the task and its result packed (:func:`_pack`)."""
    return _pack(fn(shared, _unpack(task)))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _dask_failure(exc) -> str:
    """Why a Dask task did not finish: its worker died, it was lost, or the function raised."""
    from distributed import KilledWorker

    if not isinstance(exc, BaseException):
        return "the Dask task was lost (no result)"
    if isinstance(exc, KilledWorker):
        m = re.search(r"last worker that attempt\w* to run the task was (\S+?)\.?\s", str(exc))
        who = f" {m.group(1)}" if m else ""
        return f"the Dask worker{who} running it died (KilledWorker)"
    return f"the Dask task failed ({type(exc).__name__}: {_first_line(exc)})"


def backend_for(jobs: int | None, scheduler: str | None, *, tasks: int,
                timeout: float = SCHEDULER_TIMEOUT_S) -> Backend:
    """The backend of ``--jobs`` / ``--scheduler`` (not started).

    Parameters
    ----------
    jobs : int or None
        Worker processes of joblib (default: all cores; 1: serial).
    scheduler : str or None
        A Dask scheduler address or ``local[:N]`` (then ``jobs`` must be None).
    tasks : int
        Number of tasks (no more joblib workers than tasks).
    timeout : float
        Seconds to wait for the scheduler.

    Raises
    ------
    InputError
        Both given, a bad ``--jobs`` or ``--scheduler``.
    """
    if scheduler is not None:
        if jobs is not None:
            raise InputError("--jobs and --scheduler: give one of them (--jobs N: processes "
                             "on this machine; --scheduler: a Dask cluster, local[:N] for N "
                             "local workers)")
        if not timeout > 0:
            raise InputError(f"--scheduler-timeout: expected seconds > 0, got {timeout!r}")
        return Dask(scheduler, timeout=timeout)
    if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
        raise InputError(f"--jobs: expected an integer >= 1, got {jobs!r}")
    n = (os.cpu_count() or 1) if jobs is None else jobs
    n = max(1, min(n, tasks))
    return Serial() if n <= 1 else Joblib(n)
