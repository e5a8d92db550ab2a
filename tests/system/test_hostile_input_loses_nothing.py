"""Hostile input loses nothing: what a hostile or careless user gives a command (pipes,
process substitution, a folder of theirs named like ours, user code that returns NaN or ends
the process, killed workers) neither loses data nor gives a silently wrong result.

Each case is reproduced as it was found (real pipes, real subprocesses, real file systems) and
checked against an independent reference: the same command on a regular file, the user's
files byte for byte, the rows an undisturbed run writes. ``test_loss_*``: data lost or
results silently wrong; ``test_fault_*``: a fault of the machine (a worker or joblib's
resource tracker killed, the umask) that must not cost a run or its files. Every test has a
deadline, every wait a timeout, and every temporary folder is its own (``pytest -n 2`` runs
them side by side).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from support.faults import children, cli, deadline, write
from support.hostile import SMALL, USER_CONTROLLER, USER_SPEC, single_threaded


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging: 60 s per test."""
    with deadline(60):
        yield


@pytest.fixture(autouse=True)
def _threads(monkeypatch):
    single_threaded(monkeypatch)


def bash(script: str, cwd: Path, timeout: float = 50) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", script], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def user_spec(tmp_path: Path, mode: str) -> Path:
    write(tmp_path / "userctl.py", USER_CONTROLLER)
    return write(tmp_path / f"{mode}.yaml", USER_SPEC.replace("MODE", mode))


# == data loss and silent wrong results ====================================================
def test_loss_a_pipe_is_read_whole_by_identify(tmp_path, hystctl_exe, data_dir):
    """``identify --data <(cat rec.csv)`` fitted on 438 of 5,000 samples (the layout was
    sniffed from the pipe's head, then the path reopened where the first read stopped). The
    fit from the pipe is now the fit from the file: the same model file."""
    rec = data_dir / "dea_staircase.csv"
    args = "--input V --output y --model mpim --operators 5"
    res = bash(f"{hystctl_exe} identify --data <(cat {rec}) {args} --out pipe.yaml && "
               f"{hystctl_exe} identify --data {rec} {args} --out file.yaml", tmp_path)
    assert res.returncode == 0, res.stderr
    import yaml

    pipe = yaml.safe_load((tmp_path / "pipe.yaml").read_text())
    file = yaml.safe_load((tmp_path / "file.yaml").read_text())
    assert pipe["fit"]["n_samples"] == 5000
    for key in ("thresholds", "weights", "poly"):
        assert pipe[key] == file[key], key


def test_loss_stdin_is_read_whole_by_predict(tmp_path, hystctl_exe, data_dir):
    """``cat rec.csv | predict m.yaml --data /dev/stdin`` predicted 438 samples: now all
    5,000, the same file as from the path."""
    rec = data_dir / "dea_staircase.csv"
    model = write(tmp_path / "pi.yaml", "kind: pi\nthresholds: [0, 0.2, 0.5]\n"
                                        "weights: [1.0, 0.3, 0.2]\n")
    res = bash(f"cat {rec} | {hystctl_exe} predict {model} --data /dev/stdin --input V "
               f"--out stdin.csv && {hystctl_exe} predict {model} --data {rec} --input V "
               "--out file.csv", tmp_path)
    assert res.returncode == 0, res.stderr
    stdin = (tmp_path / "stdin.csv").read_bytes()
    assert stdin.count(b"\n") == 5001
    assert stdin == (tmp_path / "file.csv").read_bytes()


def test_loss_force_keeps_a_users_folder_named_like_ours(tmp_path):
    """``track --force`` removed ``OUT/session1/`` holding only ``data.csv`` and
    ``model.yaml`` as "the earlier result of this spec". A folder is ours only when our own
    record says so (a meta.json naming it as its run); the user's is kept byte for byte, and
    our own earlier run folder is still replaced."""
    spec = write(tmp_path / "s.yaml", SMALL + "sweep:\n  reference.amplitude: [0.4, 0.3]\n")
    out = tmp_path / "OUT"
    assert cli("track", spec, "--out", out, "--quiet", "--jobs", "1").exit_code == 0
    user = out / "session1"
    write(user / "data.csv", "t,u\n0,1\n")
    write(user / "model.yaml", "kind: pi\n")
    one = write(tmp_path / "one.yaml", SMALL)  # one run, 000: both earlier run folders removed
    res = cli("track", one, "--out", out, "--quiet", "--jobs", "1", "--force")
    assert res.exit_code == 0, res.output
    assert (user / "data.csv").read_text() == "t,u\n0,1\n"
    assert (user / "model.yaml").read_text() == "kind: pi\n"
    assert sorted(p.name for p in out.iterdir()) == [".hystctl-folder.json", "000",
                                                      "session1", "summary.csv"]


@pytest.mark.parametrize("mode", ["nan", "inf"])
def test_loss_a_non_finite_command_fails_the_run(tmp_path, mode):
    """A user controller returning NaN was mapped to the lower limit (0.5 kV): COMPLETED with
    e_rms 71.7 %, exit 0. The first non-finite command now FAILs the run naming the sample,
    the part and the value; the rows before it are recorded, none holds the bad command."""
    spec = user_spec(tmp_path, mode)
    out = tmp_path / "out"
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", cwd=tmp_path)
    assert res.exit_code == 1, res.output
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "FAILED"
    value = "nan" if mode == "nan" else "-inf"
    assert meta["error"] == (f"sample 100 (t = 0.1 s): controller Bad: step() returned "
                             f"{value} for u, not a finite command; the actuator is left at "
                             "its safe value 0.5")
    import pandas as pd

    data = pd.read_csv(out / "000" / "data.csv")
    assert len(data) == 100 == meta["samples"] and np.isfinite(data["u"]).all()
    assert (data["u"] == 1.0).all()  # the commands the controller gave, unclipped


def test_loss_sys_exit_in_user_code_fails_the_run(tmp_path, hystctl_exe):
    """``sys.exit(0)`` in a controller left meta.json RUNNING, no summary.csv, exit 0. It is
    that part's failure: FAILED with the reason, the summary written, exit code 1."""
    spec = user_spec(tmp_path, "exit")
    out = tmp_path / "out"
    res = subprocess.run([str(hystctl_exe), "track", str(spec), "--out", str(out), "--quiet",
                          "--jobs", "1"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=50)
    assert res.returncode == 1, res.stderr
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "FAILED"
    assert meta["error"] == "sample 100 (t = 0.1 s): a part's code called sys.exit(0)"
    assert "FAILED" in (out / "summary.csv").read_text()


@pytest.mark.parametrize("raised", ["KeyboardInterrupt", "SystemExit(0)"])
def test_loss_user_code_ending_itself_at_import_is_a_message(tmp_path, hystctl_exe, raised):
    """A user module raising KeyboardInterrupt at import made ``validate`` exit 130 (and
    sys.exit(0) exit 0, as if valid). Both are now the module's failure: one message naming
    the target, exit 2, from ``validate --import-user-code`` and from ``track``."""
    write(tmp_path / "userctl.py", f"raise {raised}\n")
    spec = write(tmp_path / "u.yaml", USER_SPEC.replace("MODE", "nan"))
    for args in (["validate", spec, "--import-user-code"],
                 ["track", spec, "--out", tmp_path / "out", "--quiet"]):
        res = subprocess.run([str(hystctl_exe), *map(str, args)], cwd=tmp_path,
                             capture_output=True, text=True, timeout=50)
        assert res.returncode == 2, (args, res.returncode, res.stderr)
        assert "Traceback" not in res.stderr
        assert f"u.yaml:5: controller.target: cannot import 'userctl' for target " \
            f"'userctl:Bad' (also looked in {tmp_path}): {raised.split('(')[0]}" in res.stderr, \
            res.stderr
    assert not (tmp_path / "out" / "000").exists()


# == faults ===================================================================================
def test_fault_report_folders_keep_the_umask_mode(tmp_path):
    """``report`` published ``reports/dea/`` with mode 0700 under umask 022 (a section is built
    in a ``tempfile.mkdtemp`` folder, 0700, then renamed into place): the staging folder now
    has the mode a folder made under the umask has."""
    from hystctl.report.build import _staging

    old = os.umask(0o022)
    try:
        made = _staging(".dea-building-", tmp_path)
        plain = tmp_path / "plain"
        plain.mkdir()
    finally:
        os.umask(old)
    assert made.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777 == 0o755


#: four runs of 3 s at 1 ms written in chunks of 10 rows (slow enough to be hit mid-run)
FOUR = SMALL.replace("cycles: 2", "cycles: 3\nchunk: 0.01") + (
    "sweep:\n  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]\n")


@pytest.fixture(scope="module")
def four_reference(tmp_path_factory) -> dict[str, bytes]:
    """data.csv of each run of FOUR, undisturbed, in this process (chunks of 10 s)."""
    import hystctl.engine.track as runner

    folder = tmp_path_factory.mktemp("four")
    spec = write(folder / "four.yaml", FOUR.replace("chunk: 0.01", "chunk: 10"))
    df = runner.run_spec(spec, folder / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"] * 4
    return {p.name: (p / "data.csv").read_bytes() for p in (folder / "out").iterdir()
            if p.is_dir()}


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return b""


def _track_until_rows(exe: Path, spec: Path, out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([str(exe), "track", str(spec), "--out", str(out), "--jobs", "2",
                             "--quiet"], cwd=spec.parent, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 40:
        if any(p.stat().st_size > 20_000 for p in out.glob("*/data.csv") if p.exists()):
            return proc
        if proc.poll() is not None:
            pytest.fail(f"track ended before writing rows: {proc.communicate()}")
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    pytest.fail("no run wrote 20 kB in 40 s")


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=50)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        pytest.fail(f"track did not end within 50 s:\n{err}")
    return proc.returncode, err


def test_fault_sigkill_of_one_worker_runs_the_lost_runs_again(tmp_path, hystctl_exe,
                                                             four_reference):
    """SIGKILL of one worker of ``track --jobs 2`` failed its run and the healthy worker's
    too, and left the rest PENDING, while ``track --help`` says "the others complete". The
    lost runs are run again on fresh workers: every run COMPLETED with the undisturbed rows,
    exit 0, the death said in one note."""
    spec = write(tmp_path / "four.yaml", FOUR)
    out = tmp_path / "out"
    proc = _track_until_rows(hystctl_exe, spec, out)
    workers = [k for k in children(proc.pid) if b"popen_loky" in _cmdline(k)]
    assert workers, children(proc.pid)
    os.kill(workers[0], signal.SIGKILL)
    rc, err = _finish(proc)
    assert rc == 0, err
    assert "a worker process died unexpectedly (exit code SIGKILL(-9)); running its" in err
    assert "Traceback" not in err
    for rid, ref in four_reference.items():
        assert json.loads((out / rid / "meta.json").read_text())["status"] == "COMPLETED"
        assert (out / rid / "data.csv").read_bytes() == ref, rid
    assert (out / "summary.csv").read_text().count("COMPLETED") == 4


def test_fault_killing_the_resource_tracker_prints_no_traceback(tmp_path, hystctl_exe,
                                                               four_reference):
    """Killing joblib's resource tracker printed a KeyError traceback for every semaphore and
    folder of the pool (the relaunched tracker never saw them). The runs complete as before,
    with nothing on stderr."""
    spec = write(tmp_path / "four.yaml", FOUR)
    out = tmp_path / "out"
    proc = _track_until_rows(hystctl_exe, spec, out)
    trackers = [k for k in children(proc.pid)
                if b"loky.backend.resource_tracker" in _cmdline(k)]
    assert trackers, [_cmdline(k) for k in children(proc.pid)]
    os.kill(trackers[0], signal.SIGKILL)
    rc, err = _finish(proc)
    assert rc == 0, err
    assert err.strip() == "", err
    for rid, ref in four_reference.items():
        assert (out / rid / "data.csv").read_bytes() == ref, rid
