"""One writer per run folder: real processes contending for the lock.

Each helper process is a plain ``python -c`` (no hystctl start-up cost beyond the import of
:mod:`hystctl.rundir.locks`), and every wait has a timeout.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support.faults import deadline

from hystctl.rundir.locks import LOCK_NAME, FolderLock, LockError, process_start, read_lock


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 20 s per test."""
    with deadline(20):
        yield


HOLDER = """
import sys
from hystctl.rundir.locks import FolderLock
lock = FolderLock(sys.argv[1], "hystctl track spec.yaml --out " + sys.argv[1])
note = lock.acquire()
print("locked", note, flush=True)
sys.stdin.read()  # hold until the test closes stdin (or kills us)
lock.release()
print("released", flush=True)
"""


def start_holder(folder: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()  # the deadline fixture bounds this wait
    assert line.startswith("locked"), (line, proc.stderr.read() if proc.poll() else "")
    return proc


def dead_pid() -> int:
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, timeout=10, check=True)
    return int(done.stdout)


def test_second_writer_is_refused_naming_the_first(tmp_path):
    proc = start_holder(tmp_path)
    try:
        with pytest.raises(LockError) as info:
            FolderLock(tmp_path, "hystctl track other.yaml").acquire()
        msg = str(info.value)
        assert msg.startswith(f"{tmp_path}: another hystctl is writing here: pid {proc.pid} "
                              f"on {socket.gethostname()} (hystctl track spec.yaml --out ")
        assert ", since 20" in msg and "wait for it to finish" in msg
        assert info.value.holder.pid == proc.pid and info.value.exit_code == 2
    finally:
        proc.stdin.close()
        assert proc.stdout.readline().strip() == "released"
        proc.wait(timeout=10)
    assert not (tmp_path / LOCK_NAME).exists()  # released on exit
    with FolderLock(tmp_path, "hystctl track b.yaml") as lock:  # free again
        assert lock.held and lock.note is None
    assert not (tmp_path / LOCK_NAME).exists()


def test_lock_of_a_killed_writer_is_taken_over_and_said_so(tmp_path):
    proc = start_holder(tmp_path)
    proc.kill()  # SIGKILL: no chance to remove its lock file
    proc.wait(timeout=10)
    proc.stdin.close()
    stale = read_lock(tmp_path)
    assert stale is not None and stale.pid == proc.pid
    lock = FolderLock(tmp_path, "hystctl track spec.yaml")
    note = lock.acquire()
    try:
        assert note == (f"{tmp_path}: took over the lock of {stale.describe()}, which is no "
                        "longer running")
        assert read_lock(tmp_path).pid == os.getpid()
    finally:
        lock.release()


STALE_TAKER = """
import sys, time
from hystctl.rundir.locks import FolderLock, LockError
go = float(sys.argv[2])
while time.time() < go:
    pass
try:
    print("took", FolderLock(sys.argv[1], "taker").acquire(), flush=True)
    time.sleep(0.5)  # hold it while the other tries (the dropped object keeps it held)
except LockError as exc:
    print("refused", exc, flush=True)
"""


def test_two_newcomers_cannot_both_take_one_stale_lock(tmp_path):
    info = {"pid": dead_pid(), "host": socket.gethostname(), "started": "then",
            "command": "hystctl track old.yaml", "proc_start": None}
    (tmp_path / LOCK_NAME).write_text(json.dumps(info) + "\n")
    go = time.time() + 0.8  # both spin until the same instant, then race
    procs = [subprocess.Popen([sys.executable, "-c", STALE_TAKER, str(tmp_path), str(go)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=15) for p in procs]
    results = sorted(out.split()[0] for out, _ in outs)
    assert results == ["refused", "took"], outs
    took = next(out for out, _ in outs if out.startswith("took"))
    assert f"pid {info['pid']}" in took and "no longer running" in took
    refused = next(out for out, _ in outs if out.startswith("refused"))
    assert "another hystctl is writing here" in refused and "(taker)" in refused
    assert not (tmp_path / LOCK_NAME).exists()  # the winner's normal exit released it


def test_reused_pid_is_not_mistaken_for_the_writer(tmp_path):
    # our own (live) pid, but another process start: the writer died and the pid was reused
    info = {"pid": os.getpid(), "host": socket.gethostname(), "started": "then",
            "command": "old", "proc_start": (process_start(os.getpid()) or 0) + 12345}
    (tmp_path / LOCK_NAME).write_text(json.dumps(info) + "\n")
    with FolderLock(tmp_path, "new") as lock:
        assert "no longer running" in lock.note


def test_lock_from_another_host_is_never_judged_stale(tmp_path):
    info = {"pid": dead_pid(), "host": "some-other-host", "started": "then",
            "command": "hystctl track x.yaml", "proc_start": None}
    (tmp_path / LOCK_NAME).write_text(json.dumps(info) + "\n")
    with pytest.raises(LockError, match=r"on some-other-host .*if nothing runs on "
                                        r"some-other-host, delete .*\.hystctl\.lock"):
        FolderLock(tmp_path, "new").acquire()


def test_damaged_old_lock_file_is_taken_over(tmp_path):
    p = tmp_path / LOCK_NAME
    p.write_text("")  # a writer killed between creating and filling it
    os.utime(p, (time.time() - 60, time.time() - 60))
    with FolderLock(tmp_path, "new") as lock:
        assert lock.note == f"{tmp_path}: took over a damaged lock file"


def test_forked_child_does_not_release_the_parents_lock(tmp_path):
    with FolderLock(tmp_path, "parent") as lock:
        pid = os.fork()
        if pid == 0:  # the child: a copy of the lock object, which must not remove the file
            lock.release()
            os._exit(0)
        _, status = os.waitpid(pid, 0)
        assert os.WEXITSTATUS(status) == 0
        assert read_lock(tmp_path).pid == os.getpid()
        with pytest.raises(LockError):
            FolderLock(tmp_path, "third").acquire()


def test_forked_child_lets_go_of_the_lock_and_the_parent_keeps_it(tmp_path):
    """A forked child (a study's worker) closes its copy of the lock's descriptor: a child
    that outlives its parent does not keep the folder looking written to, and closing the
    copy leaves the parent's flock in place."""
    import fcntl

    with FolderLock(tmp_path, "parent") as lock:
        fd = lock._fd
        pid = os.fork()
        if pid == 0:
            try:
                os.fstat(fd)
                os._exit(1)  # the descriptor is still open in the child
            except OSError:
                os._exit(0 if lock._fd is None else 2)
        _, status = os.waitpid(pid, 0)
        assert os.WEXITSTATUS(status) == 0
        other = os.open(tmp_path / LOCK_NAME, os.O_RDONLY)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(other)
        assert read_lock(tmp_path).pid == os.getpid()


def test_lock_in_a_missing_folder_is_a_message(tmp_path):
    with pytest.raises(LockError, match=r"cannot create the lock file .*: no such file"):
        FolderLock(tmp_path / "missing", "x").acquire()
