"""Output guards: no output replaces an input or a user's file unless forced,
checked before any work, against the real file system (links, hard links, FIFOs, devices).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from collections import namedtuple
from pathlib import Path

import pytest
from support.faults import deadline

from hystctl.rundir.guards import (
    MARKER,
    FolderOwner,
    check_output_file,
    check_output_folder,
    claim_folder,
    clear_run_folder,
    hystctl_entries,
    read_folder_owner,
)
from hystctl.safeio import OutputError


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging (pytest-timeout is not installed): 20 s per test."""
    with deadline(20):
        yield


@pytest.fixture
def recording(tmp_path) -> Path:
    p = tmp_path / "a.csv"
    p.write_text("t,u,y\n0,0,0\n")
    return p


# -- files -------------------------------------------------------------------------------------
def test_output_equal_to_an_input_is_refused_even_forced(tmp_path, recording, monkeypatch):
    """``identify --data a.csv --out a.csv`` replaced the recording with a model, exit 0."""
    monkeypatch.chdir(tmp_path)
    link = tmp_path / "link.csv"
    link.symlink_to(recording)
    hard = tmp_path / "hard.csv"
    os.link(recording, hard)
    (tmp_path / "sub").mkdir()
    for out in (recording, Path("a.csv"), Path("sub/../a.csv"), link, hard):
        for force in (False, True):
            with pytest.raises(OutputError) as info:
                check_output_file(out, inputs={"--data": "a.csv", "--validate": None},
                                  force=force)
            assert str(info.value) == (
                f"--out {out}: is the input file (--data a.csv); write the result to another "
                "file (an input is never overwritten, even with --force)")
    v = tmp_path / "v.csv"
    v.write_text("t,u,y\n")
    with pytest.raises(OutputError, match=r"\(--validate .*v\.csv\)"):
        check_output_file(v, inputs={"--data": recording, "--validate": v}, force=True)
    assert recording.read_text() == "t,u,y\n0,0,0\n"


def test_existing_file_needs_force(tmp_path):
    p = tmp_path / "model.yaml"
    assert check_output_file(p) == p  # new: fine
    p.write_text("kind: pi\n")
    with pytest.raises(OutputError, match=r"exists; use --force to replace it"):
        check_output_file(p)
    assert check_output_file(p, force=True) == p


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write read-only files")
def test_existing_read_only_file_is_refused_even_forced(tmp_path):
    p = tmp_path / "model.yaml"
    p.write_text("kind: pi\n")
    p.chmod(0o444)
    with pytest.raises(OutputError, match=r"is read-only; make it writable"):
        check_output_file(p, force=True)


def test_symlink_output_resolves_to_its_target(tmp_path):
    target = tmp_path / "keep" / "model.yaml"
    target.parent.mkdir()
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    assert check_output_file(link) == target  # dangling: the target will be created
    target.write_text("kind: pi\n")
    with pytest.raises(OutputError, match=r"the target of the link .*exists; use --force"):
        check_output_file(link)
    assert check_output_file(link, force=True) == target


def test_devices_fifos_and_folders_are_refused_even_forced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    null_link = tmp_path / "null.yaml"
    null_link.symlink_to("/dev/null")
    for path, what in [(Path("/dev/null"), "character device"), (fifo, "FIFO"),
                       (null_link, "character device")]:
        with pytest.raises(OutputError, match=rf"is a {what}.*never writes into or replaces"):
            check_output_file(path, force=True)
    with pytest.raises(OutputError, match="is a folder; give a file name"):
        check_output_file(tmp_path, force=True)


def test_missing_or_non_folder_parent(tmp_path):
    with pytest.raises(OutputError, match=r"the folder .*nope does not exist"):
        check_output_file(tmp_path / "nope" / "m.yaml")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"m\.yaml: a part of the path is a file, not a "):
        check_output_file(tmp_path / "file" / "m.yaml")


def _fail_probe(monkeypatch, code):
    real = os.open

    def fake(path, *args, **kwargs):
        if ".probe." in os.fspath(path):
            raise OSError(code, os.strerror(code))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake)


@pytest.mark.parametrize(("code", "cause"), [(errno.EROFS, "read-only file system"),
                                             (errno.EACCES, "permission denied")])
def test_unwritable_folder_found_before_the_work(tmp_path, monkeypatch, code, cause):
    """``--out`` in a read-only folder failed with a traceback *after* the whole fit."""
    _fail_probe(monkeypatch, code)
    with pytest.raises(OutputError, match=rf"^--out .*m\.yaml: cannot write in .*: {cause}"):
        check_output_file(tmp_path / "m.yaml")
    with pytest.raises(OutputError, match=cause):
        check_output_folder(tmp_path / "new", owner=FolderOwner("track"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root bypasses file permissions")
def test_real_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="permission denied"):
            check_output_file(ro / "m.yaml")
    finally:
        ro.chmod(0o755)


def test_free_space_checked_with_the_callers_estimate(tmp_path, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 5 * 10**6, 5e6))
    check_output_file(tmp_path / "m.yaml", expected_bytes=1e6)
    with pytest.raises(OutputError, match=r"needs about 1.2 GB, only 5 MB free"):
        check_output_folder(tmp_path / "runs", owner=FolderOwner("track"),
                            expected_bytes=1.2e9)


# -- folders -----------------------------------------------------------------------------------
def owner(tmp_path, name="spec.yaml", experiment="small") -> FolderOwner:
    return FolderOwner.of("track", tmp_path / name, experiment)


def fake_run_folder(folder: Path, experiment="small", source="spec.yaml") -> None:
    (folder / "000-none").mkdir(parents=True)
    # as a run writes it: the run it is of, and hystctl's version (what proves it ours)
    (folder / "000-none" / "meta.json").write_text(json.dumps(
        {"experiment": experiment, "run": "000-none", "source": source, "status": "COMPLETED",
         "versions": {"hystctl": "0"}}))
    (folder / "000-none" / "data.csv").write_text("t\n0\n")
    (folder / "summary.csv").write_text("experiment\nsmall\n")


def test_new_and_empty_folders_are_fine(tmp_path):
    chk = check_output_folder(tmp_path / "a" / "b", owner=owner(tmp_path))
    assert not chk.exists and chk.stale == []
    (tmp_path / "empty").mkdir()
    chk = check_output_folder(tmp_path / "empty", owner=owner(tmp_path))
    assert chk.exists and chk.owner is None and chk.foreign == []


def test_a_file_is_never_replaced_by_a_folder(tmp_path):
    (tmp_path / "out").write_text("mine")
    for force in (False, True):
        with pytest.raises(OutputError, match=r"is a file, expected a folder"):
            check_output_folder(tmp_path / "out", owner=owner(tmp_path), force=force)


def test_folder_that_is_not_hystctls_needs_force(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    with pytest.raises(OutputError) as info:
        check_output_folder(out, owner=owner(tmp_path))
    assert "is not a hystctl run folder (notes.txt)" in str(info.value)
    assert "use --force" in str(info.value)
    chk = check_output_folder(out, owner=owner(tmp_path), force=True)
    assert chk.foreign == [out / "notes.txt"]


def test_identify_folder_with_users_data_is_refused(tmp_path):
    """``identify SPEC --out DIR`` silently overwrote the user's DIR/data.csv."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "data.csv").write_text("my recording")
    writes = ("model.yaml", "fit.json", "data.csv")
    own = FolderOwner.of("identify", tmp_path / "spec.yaml", "dea")
    with pytest.raises(OutputError, match=r"data\.csv already exist\(s\) there and are not "
                                          r"hystctl's results; use --force"):
        check_output_folder(out, owner=own, writes=writes)
    assert check_output_folder(out, owner=own, writes=writes, force=True).exists
    # once claimed, re-running the same spec into it is fine
    claim_folder(out, own)
    assert check_output_folder(out, owner=own, writes=writes).same_owner


def test_an_input_among_the_files_written_is_refused_even_forced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    data = out / "data.csv"
    data.write_text("t,u,y\n")
    with pytest.raises(OutputError, match=r"is the input file \(--data"):
        check_output_folder(out, owner=owner(tmp_path), inputs={"--data": data},
                            writes=("data.csv",), force=True)


def test_same_spec_may_rerun_other_spec_needs_force(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    fake_run_folder(out)  # written before markers: known by meta.json's experiment/source
    assert read_folder_owner(out) == owner(tmp_path)
    chk = check_output_folder(out, owner=owner(tmp_path))
    assert chk.same_owner and {p.name for p in chk.stale} == {"000-none", "summary.csv"}
    with pytest.raises(OutputError) as info:
        check_output_folder(out, owner=owner(tmp_path, "other.yaml", "other"))
    msg = str(info.value)
    assert "holds the results of another spec (experiment 'small' of " in msg
    assert "use --force to replace them" in msg
    assert check_output_folder(out, owner=owner(tmp_path, "other.yaml"), force=True).stale


def test_claim_and_clear_replace_only_hystctls_entries(tmp_path):
    out = tmp_path / "out"
    fake_run_folder(out)
    (out / "notes.txt").write_text("keep me")
    (out / "mine").mkdir()
    (out / "mine" / "meta.json").write_text("{}")
    (out / "mine" / "photo.jpg").write_text("keep me too")  # not only hystctl files
    own = owner(tmp_path)
    claim_folder(out, own)
    assert read_folder_owner(out) == own
    assert json.loads((out / MARKER).read_text())["experiment"] == "small"
    removed = clear_run_folder(out)
    assert sorted(p.name for p in removed) == ["000-none", "summary.csv"]
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "mine", "notes.txt"]
    own_entries, other = hystctl_entries(out)
    assert [p.name for p in own_entries] == [MARKER]
    assert sorted(p.name for p in other) == ["mine", "notes.txt"]


def test_input_inside_a_run_that_a_rerun_replaces(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    fake_run_folder(out)
    with pytest.raises(OutputError, match=r"holds the input --data .*000-none/data\.csv"):
        check_output_folder(out, owner=owner(tmp_path),
                            inputs={"--data": out / "000-none" / "data.csv"})
