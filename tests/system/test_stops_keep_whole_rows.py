"""Stops keep whole rows: a run stopped any way a run can be stopped keeps every row it
recorded, whole and equal to an undisturbed run's, and says how it ended.

Signals go to a real ``hystctl track`` process (and its process group, as a terminal's Ctrl-C
does): Ctrl-C, SIGTERM, SIGKILL of the main process (its workers notice and stop) or of one
worker (its runs run again), then ``--resume``; two commands race for one folder (one writer
per folder), and an earlier result is resumed or replaced, never mixed. After each stop the
run folder is checked against an undisturbed run of the same spec: every row on disk a whole
row equal to the reference's row, every ``meta.json`` terminal with its reason and
``samples`` equal to the rows on disk, no ``*.tmp`` and no lock left, no worker process alive.
Every test has a deadline and every wait a timeout.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from support.faults import (
    ROWS,
    RUN_IDS,
    SLOW,
    check_folder,
    children,
    cli,
    deadline,
    finish,
    leftovers,
    read_summary,
    reference_runs,
    rows_prefix,
    start,
    wait_dead,
    wait_for_rows,
    write,
    writers_of,
)

from hystctl.rundir.folder import read_data_csv


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 60 s per test."""
    with deadline(60):
        yield


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, bytes]:
    """data.csv of each run of SLOW, undisturbed (built once per module: its users share one
    pytest-xdist worker, tests/conftest.py)."""
    return reference_runs(tmp_path_factory)


@pytest.fixture
def slow(tmp_path) -> Path:
    return write(tmp_path / "slow.yaml", SLOW)


def test_ctrl_c_in_a_parallel_track_keeps_whole_rows(slow, tmp_path, hystctl_exe, reference):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) in a parallel
    track left half lines in 5 of 7 trials, and ``samples: 0`` for runs with 280,000 rows."""
    out = tmp_path / "out"
    proc = start(hystctl_exe, "track", slow, "--out", out, "--jobs", "2", "--quiet",
                 cwd=tmp_path)
    wait_for_rows(proc, out)
    workers = children(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    rc, _, err = finish(proc)
    assert rc == 130, err
    assert "interrupted (Ctrl-C): unfinished runs are marked INTERRUPTED" in err
    assert "Traceback" not in err
    metas = check_folder(out, reference)
    assert any(m["status"] == "INTERRUPTED" and m["samples"] > 0 for m in metas.values())
    assert all(m["error"] == "interrupted (Ctrl-C)" for m in metas.values()
               if m["status"] != "COMPLETED")
    assert wait_dead(workers, 5) == []


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigterm_is_handled_like_ctrl_c(slow, tmp_path, hystctl_exe, reference, jobs):
    """SIGTERM was not handled: exit 143, no summary.csv, meta.json RUNNING forever."""
    out = tmp_path / "out"
    proc = start(hystctl_exe, "track", slow, "--out", out, "--jobs", jobs, "--quiet",
                 cwd=tmp_path)
    wait_for_rows(proc, out)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGTERM)  # the main process only, as `kill PID`
    rc, _, err = finish(proc)
    assert rc == 143, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err
    metas = check_folder(out, reference)
    stopped = [m for m in metas.values() if m["status"] == "INTERRUPTED"]
    assert stopped and all(m["error"] == "interrupted (SIGTERM)" for m in stopped)
    summary = read_summary(out)
    assert {r["status"] for r in summary.values()} <= {"COMPLETED", "INTERRUPTED", "PENDING"}
    assert wait_dead(workers, 5) == []


def test_workers_die_with_a_killed_parent(slow, tmp_path, hystctl_exe, reference):
    """After SIGKILL of the main process the workers lived on, starting and finishing runs
    for at least 20 s. Now each notices within a fraction of a second, records its run
    INTERRUPTED, takes no new run, and is gone within its grace time."""
    from hystctl.interrupts import ORPHAN_GRACE_S

    out = tmp_path / "out"
    proc = start(hystctl_exe, "track", slow, "--out", out, "--jobs", "2", "--quiet",
                 cwd=tmp_path)
    wait_for_rows(proc, out)
    workers = writers_of(proc.pid)
    assert workers, children(proc.pid)
    proc.kill()
    proc.wait(timeout=10)
    assert wait_dead(workers, ORPHAN_GRACE_S + 3) == []
    sizes = {p: p.stat().st_size for p in out.glob("*/data.csv")}
    time.sleep(0.5)
    assert {p: p.stat().st_size for p in out.glob("*/data.csv")} == sizes  # nobody writes
    started = sorted(p.parent.name for p in sizes)
    assert started == sorted(RUN_IDS[: len(started)]) and len(started) <= 2  # no new runs
    statuses = []
    for name in started:
        meta = json.loads((out / name / "meta.json").read_text())
        data = read_data_csv(out / name / "data.csv")
        statuses.append(meta["status"])
        assert meta["samples"] == data.rows and data.dropped == 0
        assert (out / name / "data.csv").read_bytes() == rows_prefix(reference[name], data.rows)
        if meta["status"] == "COMPLETED":  # it ended in the instant before the kill: whole
            assert data.rows == ROWS
            continue
        assert meta["status"] == "INTERRUPTED", meta["status"]
        assert meta["error"] == "interrupted (its parent process ended)"
    assert "INTERRUPTED" in statuses  # the run that was writing when the parent died


def test_sigkill_of_a_serial_track_then_resume(slow, tmp_path, hystctl_exe, reference):
    """SIGKILL with ``--jobs 1`` cut rows in half. Whatever SIGKILL leaves (the last row may
    be cut by the kernel mid-write) is read as whole rows, the next track takes the dead
    writer's lock over and says so, refuses to mix results, and ``--resume`` finishes the
    runs: the folder then equals an undisturbed run, byte for byte."""
    out = tmp_path / "out"
    proc = start(hystctl_exe, "track", slow, "--out", out, "--jobs", "1", "--quiet",
                 cwd=tmp_path)
    wait_for_rows(proc, out, nbytes=400_000)
    proc.kill()
    proc.wait(timeout=10)
    data = read_data_csv(out / "000-none" / "data.csv")  # a partial last row is left out
    assert 0 < data.rows < ROWS
    got = (out / "000-none" / "data.csv").read_bytes()
    assert got[: len(got) - data.dropped] == rows_prefix(reference["000-none"], data.rows)
    # the next track: the lock is stale, the run it left RUNNING is ended from disk
    res = subprocess.run([str(hystctl_exe), "track", str(slow), "--out", str(out), "--quiet"],
                         capture_output=True, text=True, timeout=30, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert "took over the lock of pid" in res.stderr and "which is no longer running" in \
        res.stderr
    assert "holds an earlier result of this spec (1 run folder: 1 INTERRUPTED); use --resume" \
        in res.stderr
    meta = json.loads((out / "000-none" / "meta.json").read_text())
    assert meta["status"] == "INTERRUPTED" and meta["samples"] == data.rows
    assert meta["error"] == "interrupted (the process writing it ended)"
    assert (out / "000-none" / "data.csv").read_bytes() == \
        rows_prefix(reference["000-none"], data.rows)  # the partial row cut off
    res = subprocess.run([str(hystctl_exe), "track", str(slow), "--out", str(out), "--quiet",
                          "--resume", "--jobs", "2"],
                         capture_output=True, text=True, timeout=40, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "resuming: kept 0 completed run(s), running 4" in res.stderr
    for rid in RUN_IDS:
        assert (out / rid / "data.csv").read_bytes() == reference[rid]
    assert {r["status"] for r in read_summary(out).values()} == {"COMPLETED"}
    assert leftovers(out) == []


def test_a_crashed_worker_s_runs_run_again(slow, tmp_path, hystctl_exe, reference):
    """A worker process killed (out of memory, a crash) took the pool with it: the runs it and
    the healthy worker were running, and those not started, were left FAILED and PENDING.
    They are now run again on fresh workers (said in a note): every run COMPLETED with the
    reference's rows, exit code 0, as ``track --help`` promises ("the others complete")."""
    out = tmp_path / "out"
    proc = start(hystctl_exe, "track", slow, "--out", out, "--jobs", "2", "--quiet",
                 cwd=tmp_path)
    wait_for_rows(proc, out)
    workers = writers_of(proc.pid)
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    rc, _, err = finish(proc, timeout=55)
    assert rc == 0, err
    assert "a worker process died unexpectedly (exit code SIGKILL(-9)); running its" in err
    assert "unfinished run(s) again on fresh workers" in err
    assert "Traceback" not in err
    metas = check_folder(out, reference)
    assert {m["status"] for m in metas.values()} == {"COMPLETED"}
    for rid in RUN_IDS:
        assert (out / rid / "data.csv").read_bytes() == reference[rid]
    assert {r["status"] for r in read_summary(out).values()} == {"COMPLETED"}


def test_one_writer_per_folder(slow, tmp_path, hystctl_exe, reference):
    """Two tracks into one ``--out`` raced (a FAILED meta.json beside a COMPLETED summary; with
    two specs both said "wrote summary.csv" and only the later survived). The second is now
    refused naming the first, which completes untouched; afterwards another spec is refused
    from the folder the first one owns."""
    out = tmp_path / "out"
    first = start(hystctl_exe, "track", slow, "--out", out, "--jobs", "2", "--quiet",
                  cwd=tmp_path)
    wait_for_rows(first, out, nbytes=1)
    other = write(tmp_path / "other.yaml", SLOW.replace("experiment: faults",
                                                        "experiment: other"))
    for spec in (slow, other):
        res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1")
        assert res.exit_code == 2, res.output
        assert f"another hystctl is writing here: pid {first.pid}" in res.output
    assert first.poll() is None  # still running: the refusals were not after the fact
    rc, stdout, err = finish(first, timeout=50)
    assert rc == 0, err
    check_folder(out, reference)
    assert {r["status"] for r in read_summary(out).values()} == {"COMPLETED"}
    res = cli("track", other, "--out", out, "--quiet")
    assert res.exit_code == 2 and "holds the results of another spec (experiment 'faults'" in \
        res.output
    check_folder(out, reference)


def test_an_earlier_result_is_resumed_or_replaced_never_mixed(tmp_path):
    """A track into a folder holding an older result left the stale run folders beside the
    new summary."""
    spec = write(tmp_path / "s.yaml", SLOW.replace("cycles: 12", "cycles: 2")
                 .replace("chunk: 0.002", "chunk: 1"))
    out = tmp_path / "out"
    assert cli("track", spec, "--out", out, "--quiet", "--jobs", "1").exit_code == 0
    write(out / "notes.txt", "my notes\n")  # a user's file beside the runs
    # the spec loses two of its runs
    spec.write_text(spec.read_text().replace(", {kind: pi}, {kind: combined}", ""))
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 2 and "holds an earlier result of this spec (summary.csv, 4 run " \
        "folders: 4 COMPLETED); use --resume" in res.output
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--force", "--resume")
    assert res.exit_code == 2 and "give one of them" in res.output
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--resume")
    assert res.exit_code == 2 and "run folders this spec no longer makes (002-pi, " \
        "003-combined)" in res.output
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--force")
    assert res.exit_code == 0, res.output
    assert "replacing the earlier result of this spec" in res.output
    assert sorted(p.name for p in out.iterdir()) == [
        ".hystctl-folder.json", "000-none", "001-feedforward", "notes.txt", "summary.csv"]
    assert (out / "notes.txt").read_text() == "my notes\n"  # a user's file is kept
    before = (out / "001-feedforward" / "data.csv").read_bytes()
    # --resume keeps the completed runs (not re-run: their files stay as they are)
    meta = out / "000-none" / "meta.json"
    mtime = meta.stat().st_mtime_ns
    (out / "001-feedforward" / "data.csv").write_bytes(before[: before.index(b"\n") + 1])
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--resume", "--force")
    assert res.exit_code == 2
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--resume")
    assert res.exit_code == 0, res.output
    assert "resuming: kept 1 completed run(s), running 1" in res.output
    assert meta.stat().st_mtime_ns == mtime
    assert (out / "001-feedforward" / "data.csv").read_bytes() == before  # run again, whole
