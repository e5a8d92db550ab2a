"""Atomic writes and OS errors as messages, against the real OS.

Faults the test machine cannot produce on demand (disk full; read-only or permission
errors when the tests run as root, who bypasses permissions) are injected by patching the
one OS call that would fail, with the errno the kernel uses.
"""

from __future__ import annotations

import errno
import json
import multiprocessing as mp
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from support.faults import deadline

from hystctl.safeio import (
    OutputError,
    atomic_open,
    atomic_write,
    os_error,
    remove_stale_temps,
    write_target,
)


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 20 s per test."""
    with deadline(20):
        yield


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_atomic_write_replaces_whole_and_keeps_permissions(tmp_path):
    p = tmp_path / "model.yaml"
    atomic_write(p, "kind: pi\n")
    assert p.read_text() == "kind: pi\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask  # as open() would create it
    p.chmod(0o640)
    atomic_write(p, b"kind: mpim\n")
    assert p.read_bytes() == b"kind: mpim\n"
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("code", "cause"),
    [(errno.ENOSPC, "no space left on the device (disk full)"),
     (errno.EROFS, "read-only file system"),
     (errno.EACCES, "permission denied"),
     (errno.EDQUOT, "disk quota exceeded")],
)
@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_os_errors_become_one_message_and_leave_nothing(tmp_path, monkeypatch, code, cause,
                                                        where):
    p = tmp_path / "meta.json"
    p.write_text("old\n")

    def fail(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    if where == "fsync":
        monkeypatch.setattr(os, "fsync", fail)
    elif where == "replace":
        monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OutputError) as info:
        with atomic_open(p, "w") as fh:
            fh.write("new\n")
            if where == "write":  # what a full disk does to a buffered write
                fail()
    assert str(info.value).startswith(f"{p}: cannot write: {cause}; ")
    assert info.value.exit_code == 2
    assert p.read_text() == "old\n"  # untouched
    assert leftovers(tmp_path) == []  # never a *.tmp


def test_ctrl_c_inside_the_block_leaves_the_old_file(tmp_path):
    p = tmp_path / "summary.csv"
    p.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with atomic_open(p, "w") as fh:
            fh.write("half")
            raise KeyboardInterrupt
    assert p.read_text() == "old\n" and leftovers(tmp_path) == []


def test_symlink_is_written_through_not_replaced(tmp_path):
    target = tmp_path / "real.yaml"
    target.write_text("old\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    assert atomic_write(link, "new\n") == target
    assert link.is_symlink() and target.read_text() == "new\n"
    dangling = tmp_path / "to-be.yaml"
    (tmp_path / "dangling").symlink_to(dangling)
    atomic_write(tmp_path / "dangling", "x\n")
    assert (tmp_path / "dangling").is_symlink() and dangling.read_text() == "x\n"


def test_device_fifo_socket_and_folder_are_never_replaced(tmp_path):
    import socket

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    sock = tmp_path / "sock"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    link = tmp_path / "null-link"
    link.symlink_to("/dev/null")
    try:
        for path, what in [(Path("/dev/null"), "character device"), (fifo, "FIFO"),
                           (sock, "socket"), (link, "character device")]:
            with pytest.raises(OutputError, match=f"is a {what}"):
                atomic_write(path, "kind: pi\n")  # never blocks on the FIFO: it is not opened
        with pytest.raises(OutputError, match="is a folder, expected a file"):
            write_target(tmp_path)
    finally:
        s.close()
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)  # as root this is the real test
    assert stat.S_ISFIFO(fifo.stat().st_mode) and stat.S_ISSOCK(sock.stat().st_mode)
    assert leftovers(tmp_path) == [] and leftovers(Path("/dev")) == []


@pytest.mark.parametrize(
    ("code", "text"),
    [(errno.EISDIR, "is a folder, expected a file"),
     (errno.ENOTDIR, "a part of the path is a file, not a folder"),
     (errno.EEXIST, "already exists; choose another path, or use --force"),
     (errno.ENOENT, "no such file or folder")],
)
def test_every_errno_reads_as_words(code, text):
    err = os_error(OSError(code, os.strerror(code)), "out/x.csv")
    assert str(err).startswith(f"out/x.csv: cannot write: {text}")


def test_real_enotdir_and_eisdir(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"file/model\.yaml: cannot write: a part of the "
                                          r"path is a file"):
        atomic_write(tmp_path / "file" / "model.yaml", "x")
    (tmp_path / "dir").mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        atomic_write(tmp_path / "dir", "x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root bypasses file permissions")
def test_real_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="permission denied"):
            atomic_write(ro / "model.yaml", "x")
    finally:
        ro.chmod(0o755)


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, timeout=10, check=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".meta.json.{pid}.0123abcd.tmp"
    mine = tmp_path / f".meta.json.{os.getpid()}.0123abcd.tmp"
    other = tmp_path / "notes.tmp"
    for p in (stale, mine, other):
        p.write_text("x")
    assert remove_stale_temps(tmp_path) == [stale]
    assert mine.exists() and other.exists() and not stale.exists()


def _hammer(path: str, tag: int, n: int, barrier) -> None:
    from hystctl.rundir.folder import write_meta

    barrier.wait(10)  # start together, or the first is done before the second begins
    for i in range(n):
        write_meta(Path(path), {"writer": tag, "i": i, "pad": "x" * 4000})


def test_two_processes_writing_one_meta_json_never_mix(tmp_path):
    """Issue 13: two writers shared ``meta.json.tmp`` and once left a FAILED meta.json
    beside a COMPLETED summary; with unique temporaries every read sees one whole file.
    (The old fixed-name code fails this test: one writer's rename finds no temporary.)"""
    ctx = mp.get_context("spawn")
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_hammer, args=(str(tmp_path), k, 150, barrier))
             for k in (1, 2)]
    for p in procs:
        p.start()
    seen = set()
    while any(p.is_alive() for p in procs):
        try:
            text = (tmp_path / "meta.json").read_text()
        except FileNotFoundError:
            continue
        data = json.loads(text)  # never half of one and half of the other
        assert data["pad"] == "x" * 4000
        seen.add(data["writer"])
    for p in procs:
        p.join(timeout=15)
        assert p.exitcode == 0
    assert seen  # the reader saw the file while both wrote
    assert json.loads((tmp_path / "meta.json").read_text())["i"] == 149
    assert leftovers(tmp_path) == []


def test_save_model_is_atomic_and_a_full_disk_is_a_message(tmp_path, monkeypatch):
    from hystctl.files.modelfile import load_model, save_model
    from hystctl.models import TABLE_I

    p = tmp_path / "model.yaml"
    save_model(TABLE_I, p)
    before = p.read_bytes()
    assert load_model(p).to_dict() == TABLE_I.to_dict()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OutputError, match=rf"^{p}: cannot write: no space left"):
        save_model(TABLE_I, p, fit={"e_rms_pct": 1.0})
    assert p.read_bytes() == before and leftovers(tmp_path) == []
    monkeypatch.undo()
    with pytest.raises(OutputError, match="is a character device"):
        save_model(TABLE_I, "/dev/null")
