"""I/O faults are one message: a file or a disk a command meets that it cannot use is one
message naming the path and the cause, exit code 2, and nothing recorded is lost.

Disks fill for real in a small tmpfs mounted in a private mount namespace (it vanishes with
the test's shell; skipped where mounting is not allowed) and, everywhere, by patching the
writer: the run that cannot write is FAILED with the reason, its rows whole and equal to an
undisturbed run's, the runs not yet started PENDING, no ``*.tmp`` left. Read-only file
systems, too little room for a result and permissions denied to an ordinary user are refused
before any work; measured data files a command cannot use, and a spec value that is not a
finite number, are one message naming the cause. Every test has a deadline and every wait a
timeout.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from support.faults import (
    IDENT,
    ROWS,
    ROWS_PER_CHUNK,
    SLOW,
    can_mount,
    check_folder,
    cli,
    deadline,
    leftovers,
    read_summary,
    reference_runs,
    refused_fast,
    rows_prefix,
    write,
)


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


@pytest.fixture(scope="module")
def mounts(tmp_path_factory):
    """Whether a tmpfs can be mounted in a private mount namespace here (root and unshare)."""
    return can_mount(tmp_path_factory)


# -- measured data files (hystctl.files.datafile, cli.models) and spec values ---------------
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
def test_measured_data_faults_are_one_message(tmp_path, case, text, args, needle):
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


def test_an_infinite_frequency_is_not_blamed_on_dt(tmp_path):
    spec = write(tmp_path / "inf.yaml", SLOW.replace("frequency: 1.0", "frequency: .inf"))
    res = refused_fast(["validate", spec],
                       ["inf.yaml:13: reference.frequency: inf is not a finite number"])
    assert "dt:" not in res.output and "samples per period" not in res.output


# -- disks full, read-only, and permissions ------------------------------------------------
def test_disk_full_in_a_track_is_one_message_and_a_failed_run(slow, tmp_path, monkeypatch,
                                                               reference):
    """A full disk in the middle of a run was a traceback leaving RUNNING and *.tmp: now the
    chunk that did not fit is cut back, the run is FAILED with the reason, the runs not yet
    started are PENDING, the summary is written, exit 2 with one line."""
    real = os.pwrite
    calls = {"n": 0}

    def pwrite(fd, data, offset):
        calls["n"] += 1
        # in the second run: half the chunk, then the disk is full
        if calls["n"] == ROWS // ROWS_PER_CHUNK + 500:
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


def test_real_full_and_read_only_disks(tmp_path, mounts, hystctl_exe, reference, data_dir):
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


def test_permission_denied_as_an_ordinary_user():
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
