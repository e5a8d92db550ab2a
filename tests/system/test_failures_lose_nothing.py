"""Fault injection: each failure a run can meet, reproduced, and nothing recorded lost.

Signals go to a real ``hystctl track`` process (and its process group, as a terminal's Ctrl-C
does); disks fill for real in a small tmpfs mounted in a private mount namespace (it vanishes
with the test's shell; skipped where mounting is not allowed) and, everywhere, by patching the
writer; two commands race for one folder; hostile files are loaded. After each fault the run
folder is checked against an undisturbed run of the same spec: every row on disk must be a
whole row equal to the reference's row, every ``meta.json`` terminal with its reason and
``samples`` equal to the rows on disk, no ``*.tmp`` and no lock left, no worker process alive.

The issue numbers its failures 1-6; the test names say which (``test_2_...``: rows cut in
half). Every test has a deadline and every wait a timeout.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

import hystctl.engine.track as runner
from hystctl.cli import app
from hystctl.rundir.folder import TERMINAL, read_data_csv

#: four runs of 12 s at 1 ms, written in chunks of 10 rows (1200 writes a run: slow enough to
#: be stopped in the middle, about 1 s a run); the model is Table I's, given inline
SLOW = """\
experiment: faults
plant: {kind: dea_twin}
seed: 7
dt: 0.001
chunk: 0.01
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 12
sweep:
  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]
"""
ROWS = 12_000
RUN_IDS = ("000-none", "001-feedforward", "002-pi", "003-combined")

#: an identification spec on the twin: a 1 Hz staircase (5 s), fitted in milliseconds
IDENT = """\
experiment: ident
plant: {kind: dea_twin}
seed: 3
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 1.0}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}
"""


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 60 s per test."""

    def boom(signum, frame):
        raise TimeoutError("test exceeded its 60 s deadline")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, bytes]:
    """data.csv of each run of SLOW, run undisturbed in this process, in chunks of 10 s
    instead of 10 ms (a run gives the same samples however it is chunked)."""
    folder = tmp_path_factory.mktemp("reference")
    spec = write(folder / "slow.yaml", SLOW.replace("chunk: 0.01", "chunk: 10"))
    df = runner.run_spec(spec, folder / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"] * 4
    return {rid: (folder / "out" / rid / "data.csv").read_bytes() for rid in RUN_IDS}


@pytest.fixture
def slow(tmp_path) -> Path:
    return write(tmp_path / "slow.yaml", SLOW)


# -- helpers: processes ------------------------------------------------------------------
def start(exe: Path, *args, cwd: Path) -> subprocess.Popen:
    """``hystctl ARGS`` in its own session (its own process group, as a shell job)."""
    return subprocess.Popen([str(exe), *map(str, args)], cwd=cwd, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen, timeout: float = 30) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"hystctl did not end within {timeout} s:\n{err}")
    return proc.returncode, out, err


def wait_for_rows(proc: subprocess.Popen, out: Path, nbytes: int = 250_000,
                  timeout: float = 40) -> None:
    """Until some run's data.csv holds ``nbytes`` (a run is in the middle of writing)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        sizes = [p.stat().st_size for p in out.glob("*/data.csv") if p.exists()]
        if sizes and max(sizes) >= nbytes:
            return
        if proc.poll() is not None:
            pytest.fail(f"hystctl ended before writing {nbytes} bytes: {proc.communicate()}")
        time.sleep(0.005)
    pytest.fail(f"no data.csv reached {nbytes} bytes in {timeout} s")


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                text = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(text[text.rfind(")") + 2:].split()[1]) == pid:
                kids.append(int(d))
    return kids


def alive(pid: int) -> bool:
    """Running (a zombie nobody reaped counts as dead)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rfind(")") + 2] not in "ZX"


def wait_dead(pids, timeout: float) -> list[int]:
    """The pids still alive after ``timeout`` seconds."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        left = [p for p in pids if alive(p)]
        if not left:
            return []
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def writers_of(pid: int) -> list[int]:
    """The worker processes of a ``track`` (its children that hold a data.csv open)."""
    found = []
    for k in children(pid):
        try:
            fds = [os.readlink(f"/proc/{k}/fd/{f}") for f in os.listdir(f"/proc/{k}/fd")]
        except OSError:
            continue
        if any(f.endswith("data.csv") for f in fds):
            found.append(k)
    return found


# -- helpers: what a run folder must hold after any fault ---------------------------------
def leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.endswith(".tmp") or p.name == ".hystctl.lock")


def rows_prefix(ref: bytes, rows: int) -> bytes:
    """The header and the first ``rows`` rows of a reference data.csv."""
    end = -1
    for _ in range(rows + 1):
        end = ref.index(b"\n", end + 1)
    return ref[: end + 1]


def check_folder(out: Path, reference: dict[str, bytes]) -> dict[str, dict]:
    """Nothing recorded lost or corrupted; returns each started run's meta.json."""
    assert leftovers(out) == []
    summary = read_summary(out)
    metas = {}
    for rid in RUN_IDS:
        folder = out / rid
        if not folder.exists():
            assert summary[rid]["status"] == "PENDING", summary[rid]
            continue
        meta = json.loads((folder / "meta.json").read_text())
        metas[rid] = meta
        assert meta["status"] in TERMINAL, (rid, meta["status"])
        if meta["status"] != "COMPLETED":
            assert meta["error"], rid
        if not (folder / "data.csv").exists():
            # interrupted before its first sample (building the parts): nothing was recorded
            assert meta["samples"] == 0 and int(summary[rid]["n_samples"]) == 0, rid
            assert summary[rid]["status"] == meta["status"], rid
            continue
        raw = (folder / "data.csv").read_bytes()
        data = read_data_csv(folder / "data.csv")
        assert data.dropped == 0 and raw.endswith(b"\n"), rid  # cut back to a row boundary
        assert meta["samples"] == data.rows, (rid, meta["samples"], data.rows)
        assert raw == rows_prefix(reference[rid], data.rows), rid  # every row right
        assert summary[rid]["status"] == meta["status"], rid
        assert int(summary[rid]["n_samples"]) == data.rows, rid
    return metas


def read_summary(out: Path) -> dict[str, dict]:
    import csv

    with (out / "summary.csv").open(newline="") as fh:
        return {row["run"]: row for row in csv.DictReader(fh)}


# == 1. measured data and users' files overwritten ===========================================
def test_1_outputs_equal_to_inputs_refused_even_forced(tmp_path):
    """``identify --data a.csv --out a.csv`` replaced the recording; ``--validate v.csv --out
    v.csv`` too; a symlink or a device as ``--out`` was replaced. These are the guards
    ``cli.app.guard_output`` gives the identify/predict/invert commands."""
    from hystctl.cli.app import guard_output
    from hystctl.safeio import OutputError

    a = write(tmp_path / "a.csv", "t,u,y\n0,1,2\n")
    v = write(tmp_path / "v.csv", "t,u,y\n0,1,2\n")
    os.link(a, tmp_path / "hard.csv")
    os.symlink(a, tmp_path / "soft.csv")
    inputs = {"--data": a, "--validate": v}
    for out, name in ((a, "--data"), (v, "--validate"), (tmp_path / "hard.csv", "--data"),
                      (tmp_path / "soft.csv", "--data"), (tmp_path / "." / "a.csv", "--data")):
        with pytest.raises(OutputError, match=rf"is the input file \({name} "):
            guard_output(out, inputs=inputs, force=True)
    with pytest.raises(OutputError, match="character device"):
        guard_output(Path("/dev/null"), inputs=inputs, force=True)
    os.symlink(tmp_path / "model.yaml", tmp_path / "link.yaml")
    assert guard_output(tmp_path / "link.yaml", inputs=inputs) == tmp_path / "model.yaml"
    write(tmp_path / "model.yaml", "kind: pi\n")
    with pytest.raises(OutputError, match="exists; use --force"):
        guard_output(tmp_path / "model.yaml", inputs=inputs)
    assert guard_output(tmp_path / "model.yaml", inputs=inputs, force=True)
    with pytest.raises(OutputError, match="is a folder; give a file name"):
        guard_output(tmp_path, inputs=inputs, force=True)
    assert a.read_text() == v.read_text() == "t,u,y\n0,1,2\n"


def test_1_identify_predict_invert_never_replace_an_input(tmp_path, data_dir):
    """The same through the commands: the recording, the held-out file, a hard link of the
    recording and the model file are never replaced (not even with ``--force``), an existing
    output only with ``--force``, a link is written through, a device never replaced."""
    rec = tmp_path / "rec.csv"
    shutil.copy(data_dir / "piezo_validation.csv", rec)
    held = tmp_path / "held.csv"
    shutil.copy(data_dir / "piezo_validation.csv", held)
    os.link(rec, tmp_path / "hard.csv")
    before = rec.read_bytes()
    ident = ["identify", "--data", rec, "--input", "u", "--output", "z", "--model", "pi",
             "--operators", "4", "--validate", held]
    for out in (rec, held, tmp_path / "hard.csv"):
        res = cli(*ident, "--out", out, "--force")
        assert res.exit_code == 2 and "Traceback" not in res.output, res.output
        assert "is the" in res.output and "file" in res.output
    model = tmp_path / "m.yaml"
    assert cli(*ident, "--out", model).exit_code == 0
    first = model.read_bytes()
    res = cli(*ident, "--out", model)
    assert res.exit_code == 2 and "exists; use --force to replace it" in res.output
    os.symlink(model, tmp_path / "link.yaml")
    assert cli(*ident, "--out", tmp_path / "link.yaml", "--force").exit_code == 0
    assert (tmp_path / "link.yaml").is_symlink() and not model.is_symlink()
    import yaml

    assert yaml.safe_load(model.read_text())["weights"] == yaml.safe_load(first)["weights"]
    res = cli(*ident, "--out", "/dev/null", "--force")
    assert res.exit_code == 2 and "character device" in res.output
    res = cli("invert", model, "--out", model, "--force")
    assert res.exit_code == 2 and "is the input file" in res.output
    pred = tmp_path / "pred.csv"
    os.symlink(pred, tmp_path / "plink.csv")
    pargs = ["predict", model, "--data", rec, "--input", "u"]
    assert cli(*pargs, "--out", tmp_path / "plink.csv").exit_code == 0
    assert (tmp_path / "plink.csv").is_symlink() and pred.stat().st_size > 0
    res = cli(*pargs, "--out", pred)
    assert res.exit_code == 2 and "exists; use --force" in res.output
    res = cli(*pargs, "--out", rec, "--force")
    assert res.exit_code == 2 and "is the" in res.output
    assert rec.read_bytes() == before == (tmp_path / "hard.csv").read_bytes()
    assert leftovers(tmp_path) == []


#: a user's plant (a real part, docs/parts.md): the DEA twin, except that exciting it fails
UNEXCITED = """\
from hystctl.plants import DEATwin


class Unexcited(DEATwin):
    def respond(self, *args, **kwargs):
        raise AssertionError("the plant was excited before the output was checked")
"""


def test_1_identify_spec_never_overwrites_a_users_files(tmp_path):
    """``identify SPEC --out DIR`` silently replaced the user's ``DIR/data.csv`` and
    ``DIR/model.yaml``; an existing file as ``--out`` failed after the fit (5)."""
    write(tmp_path / "unexcited.py", UNEXCITED)
    spec = write(tmp_path / "ident.yaml", IDENT.replace(
        "plant: {kind: dea_twin}", 'plant: {kind: python, target: "unexcited:Unexcited"}'))
    users = write(tmp_path / "mine" / "data.csv", "my,recording\n1,2\n")
    write(tmp_path / "mine" / "model.yaml", "kind: pi  # mine\n")
    res = cli("identify", spec, "--out", tmp_path / "mine")
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert "not hystctl's results; use --force" in res.output
    assert users.read_text() == "my,recording\n1,2\n"
    assert (tmp_path / "mine" / "model.yaml").read_text() == "kind: pi  # mine\n"
    # an existing regular file where the folder should be: refused before the fit
    f = write(tmp_path / "afile", "keep me\n")
    res = cli("identify", spec, "--out", f)
    assert res.exit_code == 2 and "is a file, expected a folder" in res.output
    assert f.read_text() == "keep me\n"
    assert leftovers(tmp_path) == []


def test_1_identify_spec_writes_through_a_link_and_replaces_only_with_force(tmp_path):
    spec = write(tmp_path / "ident.yaml", IDENT)
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    res = cli("identify", spec, "--out", tmp_path / "link")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "link").is_symlink()
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == \
        [".hystctl-folder.json", "data.csv", "fit.json", "model.yaml"]
    before = {p.name: p.read_bytes() for p in (tmp_path / "real").iterdir()}
    res = cli("identify", spec, "--out", tmp_path / "link")
    assert res.exit_code == 2 and "holds an earlier identification of this spec" in \
        res.output and "use --force" in res.output
    assert {p.name: p.read_bytes() for p in (tmp_path / "real").iterdir()} == before
    # a failed --force keeps the earlier result (the new files are renamed in only at the end)
    res = runner_identify_on_full_disk(spec, tmp_path / "link")
    assert "no space left on the device" in res
    assert {p.name: p.read_bytes() for p in (tmp_path / "real").iterdir()} == before
    assert leftovers(tmp_path) == []


def runner_identify_on_full_disk(spec: Path, out: Path) -> str:
    """``identify_spec(..., force=True)`` with a disk that is full for the result's files
    (their temporary files fail on fsync, as a full disk fails them)."""
    from hystctl.safeio import OutputError

    real = os.fsync

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    mp = pytest.MonkeyPatch()
    try:
        mp.setattr(os, "fsync", fsync)
        with pytest.raises(OutputError) as info:
            runner.identify_spec(spec, out, force=True)
    finally:
        mp.undo()
    return info.value.message


def test_1_track_out_a_device_a_file_or_a_link(slow, tmp_path):
    """A device node or a symlink as ``--out`` was replaced by a regular file."""
    res = cli("track", slow, "--out", "/dev/null", "--quiet")
    assert res.exit_code == 2 and "/dev/null: is a character device, expected a folder" in \
        res.output
    f = write(tmp_path / "notes.txt", "mine\n")
    res = cli("track", slow, "--out", f, "--quiet")
    assert res.exit_code == 2 and "is a file, expected a folder" in res.output
    assert f.read_text() == "mine\n" and len(res.output.strip().splitlines()) == 1


def test_1_report_never_replaces_a_users_readme_or_folder(tmp_path, monkeypatch):
    """``report --out DIR`` rewrites DIR/README.md and replaces DIR/dea/: a user's README or
    a folder of the user's named like a section is refused before anything runs."""
    import hystctl.report.build as build

    def no_build(*args, **kwargs):
        raise AssertionError("the report was built before its folder was checked")

    monkeypatch.setattr(build, "build", no_build)
    out = tmp_path / "docs"
    write(out / "README.md", "# my project\n")
    res = cli("report", "--out", out, "--quiet")
    assert res.exit_code == 2 and "is not a hystctl report's index" in res.output
    assert "use --force" in res.output
    os.remove(out / "README.md")
    write(out / "dea" / "notes.md", "mine\n")
    res = cli("report", "--out", out, "--quiet")
    assert res.exit_code == 2 and "is not a hystctl report section (no index.md)" in res.output
    assert (out / "dea" / "notes.md").read_text() == "mine\n"
    write(out / "dea.incomplete", "a file\n")
    res = cli("report", "--out", out, "--quiet", "--section", "dea", "--force")
    assert res.exit_code == 2 and "dea.incomplete is not a folder" in res.output


# == 2. rows cut in half; 3. writers nobody controls: real signals to a real track ===========
def test_2_ctrl_c_in_a_parallel_track_keeps_whole_rows(slow, tmp_path, hystctl_exe, reference):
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
def test_3_sigterm_is_handled_like_ctrl_c(slow, tmp_path, hystctl_exe, reference, jobs):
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


def test_3_workers_die_with_a_killed_parent(slow, tmp_path, hystctl_exe, reference):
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


def test_2_sigkill_of_a_serial_track_then_resume(slow, tmp_path, hystctl_exe, reference):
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


def test_3_a_crashed_worker_s_runs_run_again(slow, tmp_path, hystctl_exe, reference):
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


def test_3_one_writer_per_folder(slow, tmp_path, hystctl_exe, reference):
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


def test_3_an_earlier_result_is_resumed_or_replaced_never_mixed(tmp_path):
    """A track into a folder holding an older result left the stale run folders beside the
    new summary."""
    spec = write(tmp_path / "s.yaml", SLOW.replace("cycles: 12", "cycles: 2")
                 .replace("chunk: 0.01", "chunk: 1"))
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


# == 5./6. measured data files (hystctl.files.datafile, cli.models)
ROWS40 = "\n".join(f"{0.01 * k},{(k % 7) / 7},{(k % 5) / 5}" for k in range(40))
DATA_FAULTS = [
    ("a quoted field holding a newline (a traceback)",
     'time,"u\nvolts",y\n' + ROWS40 + "\n", ["--input", "u\nvolts", "--output", "y"], None),
    ("1e308 in the data (a LinAlgError)",
     "t,u,y\n" + "\n".join(f"{0.01 * k},{1e308 if k == 5 else (k % 7) / 7},{(k % 5) / 5}"
                            for k in range(40)) + "\n",
     ["--input", "u", "--output", "y", "--time", "t"], "is 1e+308"),
    ("--input u --output u (fitted the identity)",
     "t,u,y\n" + ROWS40 + "\n", ["--input", "u", "--output", "u"], "--input and --output"),
    ("a headerless semicolon/decimal-comma file (no hint)",
     "0,0;0,0\n0,1;1,5\n" * 20, ["--input", "0", "--output", "1", "--delimiter", ","],
     "--delimiter ';' --decimal ','"),
    ("--operators 100000 (not named)",
     "t,u,y\n" + ROWS40 + "\n", ["--input", "u", "--output", "y", "--operators", "100000"],
     "--operators"),
]


@pytest.mark.parametrize(("case", "text", "args", "needle"), DATA_FAULTS,
                         ids=[c[0] for c in DATA_FAULTS])
def test_5_6_measured_data_faults_are_one_message(tmp_path, case, text, args, needle):
    """The data-file failures of the issue (fixed with the measured-data work), through
    ``identify``: a fit where the data are good, else one message, exit 2, nothing written."""
    data = write(tmp_path / "d.csv", text)
    out = tmp_path / "m.yaml"
    res = cli("identify", "--data", data, "--model", "pi", *args, "--out", out)
    assert "Traceback" not in res.output
    if needle is None:  # read correctly now
        assert res.exit_code == 0, res.output
        return
    assert res.exit_code == 2, res.output
    assert needle in res.output and len(res.output.strip().splitlines()) == 1, res.output
    assert not out.exists() and leftovers(tmp_path) == []


# == 4. unbounded memory and time =============================================================
def billion_laughs(first_line: str) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]")
    return first_line + "\n" + "\n".join(lines) + "\n"


def refused_fast(args, needles, seconds: float = 5.0):
    t0 = time.perf_counter()
    res = cli(*args)
    elapsed = time.perf_counter() - t0
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    for needle in needles:
        assert needle in res.output, res.output
    assert elapsed < seconds, elapsed
    return res


def test_4_yaml_bombs_and_huge_files_refused_before_they_cost(tmp_path):
    """An alias bomb in a model file passed 10 GiB, in a spec 2.4 GB by 20 s; a 50 MB model
    took 53 s; a recursive alias was a traceback (5); a duplicate key silently kept the last
    value (6)."""
    bomb = write(tmp_path / "bomb.yaml", billion_laughs("kind: pi"))
    refused_fast(["invert", bomb, "--out", tmp_path / "inv.yaml"],
                 [f"{bomb}:", "aliases expand", "HYSTCTL_MAX_YAML_ALIAS_NODES"])
    spec_bomb = write(tmp_path / "spec_bomb.yaml", billion_laughs("experiment: bomb"))
    for cmd in (["validate", spec_bomb], ["track", spec_bomb, "--out", tmp_path / "o"]):
        refused_fast(cmd, ["spec_bomb.yaml:", "aliases expand"])
    assert not (tmp_path / "o").exists()
    loop = write(tmp_path / "loop.yaml", "kind: pi\nthresholds: &t [0, *t]\n")
    refused_fast(["invert", loop, "--out", tmp_path / "inv.yaml"], ["loop.yaml:2:", "alias"])
    dup = write(tmp_path / "dup.yaml", "kind: pi\nthresholds: [0, 0.5]\nweights: [1, 1]\n"
                "weights: [2, 2]\n")
    refused_fast(["invert", dup, "--out", tmp_path / "inv.yaml"],
                 ["dup.yaml:4:", "weights", "line 3"])
    huge = tmp_path / "huge.yaml"
    with huge.open("wb") as fh:  # 11 MB on paper, no disk used: refused by its size alone
        fh.truncate(11_000_000)
    refused_fast(["invert", huge, "--out", tmp_path / "inv.yaml"],
                 ["huge.yaml:", "beyond the 10 MB limit", "HYSTCTL_MAX_YAML_MB"], 1.0)
    assert not (tmp_path / "inv.yaml").exists() and leftovers(tmp_path) == []


def test_4_models_with_too_many_operators_refused(tmp_path):
    """A model with 2 M operators took over 60 s and 1.7 GB: refused from its lists' lengths
    before the model is built (the YAML itself is bounded by its size limit)."""
    n = 50_000
    text = f"kind: pi\nthresholds: [{', '.join(['0'] * n)}]\nweights: [{', '.join(['1'] * n)}]\n"
    many = write(tmp_path / "many.yaml", text)
    refused_fast(["invert", many, "--out", tmp_path / "inv.yaml"],
                 ["many.yaml:2: thresholds: 50,000 operators are beyond the limit of 10,000",
                  "HYSTCTL_MAX_OPERATORS=50000"])
    inline = SLOW.replace("  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]",
                          f"  thresholds: [{', '.join(['0'] * 20_000)}]")
    spec = write(tmp_path / "inline.yaml", inline)
    refused_fast(["validate", spec], ["inline.yaml:", "20,000 operators are beyond"])
    fit = write(tmp_path / "fit.yaml", IDENT.replace(
        "thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]", "n_operators: 2000000"))
    for cmd in (["validate", fit], ["identify", fit, "--out", tmp_path / "id"]):
        refused_fast(cmd, ["fit.yaml:8: model.fit.n_operators: 2,000,000 operators are beyond"])
    assert not (tmp_path / "id").exists()


HUGE = [
    ("cycles: 12", "duration: 1e6", "duration: a run of 1,000,000,000 samples"),
    ("dt: 0.001", "dt: 1.0e-9", "cycles: a run of 12,000,000,000 samples"),
    ("cycles: 12", "duration: 1e9", "duration: a run of 1,000,000,000,000 samples"),
    ("frequency: 1.0", "frequency: 1.0e-300", "cycles: a run of 1.2e+304 samples"),
    ("sweep:", "sweep:\n  reference.frequency: [" + ", ".join(["1.0"] * 100) + "]\n"
     "  reference.amplitude: [" + ", ".join(["0.1"] * 100) + "]\n"
     "  reference.offset: [" + ", ".join(["0.5"] * 100) + "]",
     "sweep: expands to 4,000,000 runs (reference.frequency: 100 x reference.amplitude: 100 "
     "x reference.offset: 100 x controller: 4)"),
]


@pytest.mark.parametrize(("old", "new", "needle"), HUGE)
def test_4_specs_sized_before_anything_is_allocated(tmp_path, old, new, needle):
    """``duration: 1e6`` or ``dt: 1e-9`` allocated past 10 GiB in 29 s, ``duration: 1e9``
    was a MemoryError traceback, a sweep of 1e6 runs was still expanding at 30 s."""
    spec = write(tmp_path / "huge.yaml", SLOW.replace(old, new, 1))
    res = refused_fast(["validate", spec], ["huge.yaml:", needle, "HYSTCTL_MAX_"], 2.0)
    assert len(res.output.strip().splitlines()) == 1
    refused_fast(["track", spec, "--out", tmp_path / "out", "--quiet"], [needle], 2.0)
    assert not (tmp_path / "out").exists()


def test_4_the_piezo_identification_is_sized_too(tmp_path):
    """The piezo paper's ``identify_crpi`` stage samples every signal over its duration."""
    root = Path(__file__).resolve().parents[2]
    text = (root / "experiments" / "piezo" / "fig7.yaml").read_text(encoding="utf-8")
    lines = text.splitlines()
    i = next(k for k, t in enumerate(lines) if t.startswith("  duration:"))
    lines[i] = "  duration: 1e9"
    spec = write(tmp_path / "crpi.yaml", "\n".join(lines) + "\n")
    refused_fast(["validate", spec], [f"crpi.yaml:{i + 1}: model.duration: a run of",
                                      "HYSTCTL_MAX_SAMPLES"], 3.0)
    refused_fast(["identify", spec, "--out", tmp_path / "id"], ["model.duration"], 3.0)
    assert not (tmp_path / "id").exists()


def test_6_an_infinite_frequency_is_not_blamed_on_dt(tmp_path):
    spec = write(tmp_path / "inf.yaml", SLOW.replace("frequency: 1.0", "frequency: .inf"))
    res = refused_fast(["validate", spec],
                       ["inf.yaml:13: reference.frequency: inf is not a finite number"])
    assert "dt:" not in res.output and "samples per period" not in res.output


# == 5. every I/O fault a message =============================================================
def test_5_disk_full_in_a_track_is_one_message_and_a_failed_run(slow, tmp_path, monkeypatch,
                                                                 reference):
    """A full disk in the middle of a run was a traceback leaving RUNNING and *.tmp: now the
    chunk that did not fit is cut back, the run is FAILED with the reason, the runs not yet
    started are PENDING, the summary is written, exit 2 with one line."""
    real = os.pwrite
    calls = {"n": 0}

    def pwrite(fd, data, offset):
        calls["n"] += 1
        # in the second run (10 rows a chunk): half the chunk, then the disk is full
        if calls["n"] == ROWS // 10 + 500:
            real(fd, bytes(data[: len(data) // 2]), offset)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data, offset)

    monkeypatch.setattr(os, "pwrite", pwrite)
    out = tmp_path / "out"
    res = cli("track", slow, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output
    assert lines[0].startswith(f"error: {out / '001-feedforward' / 'data.csv'}: cannot write: "
                               "no space left on the device (disk full)")
    metas = check_folder(out, reference)
    assert metas["000-none"]["status"] == "COMPLETED"
    assert metas["001-feedforward"]["status"] == "FAILED"
    assert "no space left on the device" in metas["001-feedforward"]["error"]
    assert [r["status"] for r in read_summary(out).values()] == [
        "COMPLETED", "FAILED", "PENDING", "PENDING"]


@pytest.fixture(scope="module")
def mounts(tmp_path_factory):
    """Whether a tmpfs can be mounted in a private mount namespace here (root and unshare)."""
    d = tmp_path_factory.mktemp("probe")
    probe = subprocess.run(["unshare", "--mount", "sh", "-c",
                            f"mount -t tmpfs -o size=64k tmpfs {d} && umount {d}"],
                           capture_output=True, timeout=10) if shutil.which("unshare") else None
    if probe is None or probe.returncode != 0:
        pytest.skip("cannot mount a small file system here (needs root and unshare)")
    return True


def in_namespace(script: str, timeout: float = 50) -> subprocess.CompletedProcess:
    """``sh -c script`` in a private mount namespace: its mounts vanish with it."""
    return subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c", script],
                          capture_output=True, text=True, timeout=timeout)


CHECK = """
import json, sys
from pathlib import Path
root = Path(sys.argv[1])
report = {"tmp": sorted(str(p) for p in root.rglob("*") if p.name.endswith(".tmp")),
          "lock": sorted(str(p) for p in root.rglob(".hystctl.lock")), "runs": {}}
for m in sorted(root.glob("*/*/meta.json")) + sorted(root.glob("*/meta.json")):
    raw = (m.parent / "data.csv").read_bytes() if (m.parent / "data.csv").exists() else b""
    report["runs"][m.parent.name] = {"meta": json.loads(m.read_text()), "data": raw.decode()}
Path(sys.argv[2]).write_text(json.dumps(report))
"""


def test_5_real_full_and_read_only_disks(tmp_path, mounts, hystctl_exe, reference, data_dir):
    """On a real full file system (a tmpfs of 6 MB filled while the track runs): the run is
    FAILED with the reason (recorded in place: there is no room for a new file), one line,
    exit 2, no *.tmp. ``identify --data`` and ``invert`` on a full disk, and ``track``,
    ``identify SPEC`` and ``identify --data`` into a read-only one (that was found after the
    whole fit): one message each, exit 2, the read-only folder found before any work; a
    64 kB file system is too small for ``identify SPEC``'s output: refused up front."""
    spec = write(tmp_path / "spec.yaml", SLOW.replace(", {kind: pi}, {kind: combined}", ""))
    ident = write(tmp_path / "ident.yaml", IDENT)
    check = write(tmp_path / "check.py", CHECK)
    small = tmp_path / "small"
    small.mkdir()
    ro = tmp_path / "ro"
    ro.mkdir()
    tiny = tmp_path / "tiny"
    tiny.mkdir()
    H, P = str(hystctl_exe), sys.executable
    logs = tmp_path / "logs"  # outside the small file system: a message must find room
    logs.mkdir()
    script = f"""
set -u
mount -t tmpfs -o size=6m tmpfs {small} || exit 97
mount -t tmpfs -o ro,size=1m tmpfs {ro} || exit 97
cd {small}
{H} track {spec} --out {small}/out --jobs 1 --quiet > {logs}/track.out 2> {logs}/track.err &
pid=$!
i=0
while [ $i -lt 3000 ] && ! [ -s out/000-none/data.csv -a \\
        $(stat -c %s out/000-none/data.csv 2>/dev/null || echo 0) -gt 300000 ]; do
  i=$((i+1)); sleep 0.01
done
head -c 50000000 /dev/zero > filler 2>/dev/null
wait $pid; echo "track=$?"
echo "track_err=$(cat {logs}/track.err | tr '\\n' '|')"
head -c 50000000 /dev/zero >> filler 2>/dev/null
{H} identify --data {data_dir / 'dea_staircase.csv'} --input V --output y --model pi \
    --out {small}/m.yaml > /dev/null 2> {logs}/id.err; echo "identify=$?"
echo "identify_err=$(cat {logs}/id.err | tr '\\n' '|')"
printf 'kind: pi\\nthresholds: [0, 0.5]\\nweights: [1, 0.5]\\n' > /tmp/hystctl-pi-$$.yaml
{H} invert /tmp/hystctl-pi-$$.yaml --out {small}/inv.yaml > /dev/null 2> {logs}/inv.err
echo "invert=$?"; rm -f /tmp/hystctl-pi-$$.yaml
echo "invert_err=$(cat {logs}/inv.err | tr '\\n' '|')"
{H} identify --data {data_dir / 'dea_staircase.csv'} --input V --output y --model pi \
    --out {ro}/m.yaml > /dev/null 2> {logs}/roidd.err; echo "ro_identify_data=$?"
echo "ro_identify_data_err=$(cat {logs}/roidd.err | tr '\\n' '|')"
mount -t tmpfs -o size=64k tmpfs {tiny} || exit 97
{H} identify {ident} --out {tiny}/id > /dev/null 2> {logs}/tiny.err; echo "tiny=$?"
echo "tiny_err=$(cat {logs}/tiny.err | tr '\\n' '|')"
{H} track {spec} --out {ro}/out --quiet > /dev/null 2> {logs}/ro.err; echo "ro_track=$?"
echo "ro_track_err=$(cat {logs}/ro.err | tr '\\n' '|')"
{H} identify {ident} --out {ro}/id > /dev/null 2> {logs}/roid.err; echo "ro_identify=$?"
echo "ro_identify_err=$(cat {logs}/roid.err | tr '\\n' '|')"
rm -f filler
{P} {check} {small} {tmp_path / "report.json"}
"""
    res = in_namespace(script)
    assert res.returncode != 97, res.stderr
    got = dict(line.split("=", 1) for line in res.stdout.splitlines() if "=" in line)
    assert got["track"] == "2", (res.stdout, res.stderr)
    err = got["track_err"].strip("|")
    assert "|" not in err and "Traceback" not in err, err  # one line
    assert "out/000-none/data.csv: cannot write: no space left on the device (disk full)" in err
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["tmp"] == [] and report["lock"] == []
    run = report["runs"]["000-none"]
    meta, data = run["meta"], run["data"].encode()
    assert meta["status"] == "FAILED" and "no space left" in meta["error"]
    assert data.endswith(b"\n") and meta["samples"] == data.count(b"\n") - 1 > 0
    assert data == rows_prefix(reference["000-none"], meta["samples"])
    for name in ("identify", "invert"):
        assert got[name] == "2", (name, got)
        assert f"{small}/" in got[f"{name}_err"] and "no space left" in got[f"{name}_err"]
        assert "Traceback" not in got[f"{name}_err"]
    for name in ("ro_track", "ro_identify", "ro_identify_data"):
        assert got[name] == "2", (name, got)
        assert "read-only file system" in got[f"{name}_err"], got[f"{name}_err"]
    # too little room for what identify SPEC will write: refused before the plant is excited
    assert got["tiny"] == "2" and "MB free on its file system" in got["tiny_err"], got


def test_5_permission_denied_as_an_ordinary_user():
    """As root every permission passes; as ``nobody`` a folder or file it may not write is
    refused before any work, with one message naming it (the guards the commands call)."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.skip("needs root (to become nobody) and setpriv")
    import tempfile

    with tempfile.TemporaryDirectory(dir="/tmp", prefix="hystctl-perm-") as d:
        box = Path(d)
        box.chmod(0o755)  # root's: nobody may read it, not write in it
        write(box / "model.yaml", "kind: pi\n").chmod(0o644)
        lines = _as_nobody(box)
    assert lines[0] == f"--out {box / 'model.yaml'}: {box / 'model.yaml'} is read-only; make " \
        "it writable (chmod u+w) to replace it, or choose another file"
    assert lines[1].startswith(f"--out {box / 'new.yaml'}: cannot write in {box}: permission "
                               "denied")
    assert lines[2].startswith(f"--out {box / 'out'}: cannot write in {box}: permission denied")


def _as_nobody(box: Path) -> list[str]:
    """The guards' answers for ``box`` (root's 0755 folder), asked as ``nobody``."""
    snippet = (
        "import sys\n"
        "from pathlib import Path\n"
        "from hystctl.cli.app import guard_output\n"
        "from hystctl.rundir.guards import FolderOwner, check_output_folder\n"
        "from hystctl.safeio import OutputError\n"
        "box = Path(sys.argv[1])\n"
        "for f in (lambda: guard_output(box / 'model.yaml', force=True),\n"
        "          lambda: guard_output(box / 'new.yaml'),\n"
        "          lambda: check_output_folder(box / 'out', owner=FolderOwner('track'))):\n"
        "    try:\n"
        "        f()\n"
        "        print('accepted')\n"
        "    except OutputError as exc:\n"
        "        print(exc.message)\n"
    )
    res = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups",
                          sys.executable, "-c", snippet, str(box)],
                         capture_output=True, text=True, timeout=30, cwd="/")
    assert res.returncode == 0, res.stderr
    return res.stdout.splitlines()
