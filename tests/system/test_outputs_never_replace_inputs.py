"""Outputs never replace inputs: a command's output is never the file it reads, a user's file
or folder, a device or what a link points to (it writes through a link).

``identify``, ``predict``, ``invert``, ``identify SPEC``, ``track`` and ``report`` are given
their own inputs, a hard link or a symlink of them, ``/dev/null``, a user's files where their
results go, and an existing output without ``--force``: each is refused with one message
before any work, and the user's files are unchanged byte for byte; an earlier result is
replaced only with ``--force``, and a failed ``--force`` keeps it. Every test has a deadline.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest
from support.faults import IDENT, SLOW, cli, deadline, leftovers, write

import hystctl.engine.track as runner


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 60 s per test."""
    with deadline(60):
        yield


@pytest.fixture
def slow(tmp_path) -> Path:
    return write(tmp_path / "slow.yaml", SLOW)


def test_outputs_equal_to_inputs_refused_even_forced(tmp_path):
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


def test_identify_predict_invert_never_replace_an_input(tmp_path, data_dir):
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


def test_identify_spec_never_overwrites_a_users_files(tmp_path):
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


def test_identify_spec_writes_through_a_link_and_replaces_only_with_force(tmp_path):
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


def test_track_out_a_device_a_file_or_a_link(slow, tmp_path):
    """A device node or a symlink as ``--out`` was replaced by a regular file."""
    res = cli("track", slow, "--out", "/dev/null", "--quiet")
    assert res.exit_code == 2 and "/dev/null: is a character device, expected a folder" in \
        res.output
    f = write(tmp_path / "notes.txt", "mine\n")
    res = cli("track", slow, "--out", f, "--quiet")
    assert res.exit_code == 2 and "is a file, expected a folder" in res.output
    assert f.read_text() == "mine\n" and len(res.output.strip().splitlines()) == 1


def test_report_never_replaces_a_users_readme_or_folder(tmp_path, monkeypatch):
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

