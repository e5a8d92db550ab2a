"""Hostile input is refused with one message: what a hostile or careless user writes in a
spec, a model file, a data file or an option is refused with one ``error:`` line naming the
file, the line and what is wrong, exit code 2, before any work; user code a spec names runs
only when asked.

``test_message_*``: what was a traceback (a 5000-digit integer, a list where a kind goes, a
name too long for the file system, a read-only place); ``test_refuse_*``: what was accepted
and should not be (digit grouping in a CSV number, booleans as numbers, a URL ``track``
refuses, an unknown parameter); ``test_security_*``: ``validate`` of a spec someone sent runs
none of its code unless ``--import-user-code``. Every test has a deadline, every wait a
timeout, and every temporary folder and port is its own (``pytest -n 2`` runs them side by
side).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from support.faults import can_mount, cli, deadline, write
from support.hostile import (
    SMALL,
    USER_CONTROLLER,
    USER_SPEC,
    one_message,
    single_threaded,
)
from support.hostile import closed_port as _closed_port


@pytest.fixture(autouse=True)
def _deadline():
    """Fail instead of hanging: 60 s per test."""
    with deadline(60):
        yield


@pytest.fixture(autouse=True)
def _threads(monkeypatch):
    single_threaded(monkeypatch)


@pytest.fixture(scope="module")
def mounts(tmp_path_factory):
    """Whether a tmpfs can be mounted in a private mount namespace here (root and unshare)."""
    return can_mount(tmp_path_factory)


# == tracebacks instead of a message ========================================================
BIG = "9" * 5000


def test_message_a_5000_digit_integer(tmp_path, data_dir):
    """A 5000-digit integer in a model file, or as a spec's seed, was Python's int-string
    limit as a traceback. One message with the file and line, exit 2."""
    model = write(tmp_path / "m.yaml", f"kind: pi\nthresholds: [0, 0.5]\nweights: [{BIG}, 1]\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:3: YAML error: an integer of 5000 digits (999999999999...); "
                     "no value here takes more than 309 digits")
    spec = write(tmp_path / "s.yaml", SMALL.replace("seed: 7", f"seed: {BIG}"))
    one_message(cli("validate", spec), f"{spec}:3: YAML error: an integer of 5000 digits")


def test_message_a_list_where_a_kind_is_expected(tmp_path, data_dir):
    """``kind: [mpim]`` in a model file was ``TypeError: unhashable type: 'list'``."""
    model = write(tmp_path / "m.yaml", "kind: [mpim]\nthresholds: [0, 0.5]\nweights: [1, 1]\n"
                                       "poly: [0, 1, 0]\ndirection: inverse\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:1: kind: unknown kind ['mpim']; valid kinds: pi, mpim")
    spec = write(tmp_path / "s.yaml", SMALL.replace("kind: mpim", "kind: [mpim]"))
    one_message(cli("validate", spec), f"{spec}:6: model.kind: unknown kind ['mpim']")


def test_message_names_too_long_for_the_file_system(tmp_path, data_dir):
    """A 300-character ``--out`` file name was ENAMETOOLONG as a traceback (identify, track);
    a 300-character controller name made a run-folder name too long *after* the folder was
    claimed. The name is refused before any work; a run id is bounded (cut, with a digest of
    the whole so that a sweep's ids stay apart)."""
    long = "a" * 300
    res = cli("identify", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--model", "pi", "--out", tmp_path / f"{long}.yaml")
    one_message(res, f"--out: the name {'a' * 40}... is 305 bytes long; a file or folder name "
                     "may have at most 255 bytes")
    spec = write(tmp_path / "s.yaml", SMALL)
    one_message(cli("track", spec, "--out", tmp_path / long, "--quiet"),
                "--out: the name", "is 300 bytes long")
    assert not (tmp_path / long[:255]).exists()
    sweep = write(tmp_path / "sw.yaml", SMALL + "sweep:\n  controller: [{kind: feedforward, "
                                                f"name: {long}}}, {{kind: feedforward, name: "
                                                f"{long}b}}]\n")
    out = tmp_path / "out"
    res = cli("track", sweep, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 0, res.output
    ids = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert len(ids) == 2 and all(len(i.encode()) <= 120 for i in ids), ids
    assert ids[0].startswith("000-aaaa") and ids[1].startswith("001-aaaa")
    assert all(json.loads((out / i / "meta.json").read_text())["status"] == "COMPLETED"
               for i in ids)


def test_message_a_negative_multistart_seed(data_dir):
    """``--seed -1 --method multistart`` was numpy's "expected non-negative integer"."""
    res = cli("identify", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--model", "mpim", "--operators", "3", "--method", "multistart", "--seed",
              "-1", "--out", "/nonexistent-dir-never-written/m.yaml")
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output


def test_message_a_number_that_is_not_a_number_names_its_field(tmp_path):
    """``mode_hz: x`` in a spec and ``emulate --param mode_hz=abc`` were "TypeError: ufunc
    'isfinite' not supported" without the field's name."""
    spec = write(tmp_path / "s.yaml", SMALL.replace("plant: {kind: dea_twin}",
                                                    "plant: {kind: dea_twin, params: "
                                                    "{mode_hz: x}}"))
    one_message(cli("validate", spec),
                f"{spec}:2: plant.params.mode_hz: expected a number, got 'x'")
    res = cli("emulate", "--plant", "dea_twin", "--param", "mode_hz=abc", "--sessions", "1")
    one_message(res, "--plant: plant.params.mode_hz: expected a number, got 'abc'")


def test_message_emulate_record_into_a_read_only_place(tmp_path, mounts, hystctl_exe):
    """``emulate --record`` into a read-only file system was a traceback (the record opened
    after the plant was built): one message naming it, exit 2, before it listens."""
    ro = tmp_path / "ro"
    ro.mkdir()
    res = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c",
         f"mount -t tmpfs -o ro,size=64k tmpfs {ro} || exit 97; timeout 40 {hystctl_exe} "
         f"emulate --plant dea_twin --record {ro}/rec.csv --sessions 1"],
        capture_output=True, text=True, timeout=50)
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and "listening" not in res.stdout
    assert f"--record {ro}/rec.csv: cannot write in {ro}: read-only file system" in \
        res.stderr, res.stderr


# == accepted when it should be refused =====================================================
def test_refuse_python_digit_grouping_in_a_csv_number(tmp_path, data_dir):
    """``0_1`` in a CSV was read as 1.0 (Python's float() takes digit grouping)."""
    rows = (data_dir / "dea_staircase.csv").read_text().splitlines()
    fields = rows[3].split(",")
    fields[1] = "0_1"
    rows[3] = ",".join(fields)
    path = write(tmp_path / "rec.csv", "\n".join(rows) + "\n")
    model = write(tmp_path / "pi.yaml", "kind: pi\nthresholds: [0, 0.5]\nweights: [1, 1]\n")
    res = cli("predict", model, "--data", path, "--input", "V_kV", "--out", tmp_path / "p.csv")
    one_message(res, f"{path}:4: column 'V_kV': '0_1' is not a number")
    assert not (tmp_path / "p.csv").exists()


def test_refuse_booleans_as_numbers(tmp_path, data_dir):
    """``weights: [true, false]`` was read as [1, 0]; ``seed: true`` as 1."""
    model = write(tmp_path / "m.yaml", "kind: pi\nthresholds: [0, 0.5]\n"
                                       "weights: [true, false]\n")
    res = cli("predict", model, "--data", data_dir / "dea_staircase.csv", "--input", "V")
    one_message(res, f"{model}:3: weights.0: expected a number, got a boolean (true)")
    spec = write(tmp_path / "s.yaml", SMALL.replace("seed: 7", "seed: true"))
    one_message(cli("validate", spec), f"{spec}:3: seed: expected a number, got a boolean")


RIG = """\
experiment: rig
plant:
  kind: rig
  params:
    url: URL
    inputs: [{name: u, unit: kV, range: [0.5, 3.5], slew: 30.0, safe: 0.5}]
    outputs: [{name: y, unit: mm, range: [-0.5, 5.5]}]
    normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, y_range: 5.0}
dt: 0.001
controller: {kind: pi, kp: 0.1, ki: 5}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 1
"""


def test_refuse_a_rig_url_validate_accepted_and_track_refused(tmp_path):
    """``validate`` accepted ``url: http://...``, which ``track`` then refused: the url is
    checked where the spec is read, so both refuse it alike; a socket URL still passes."""
    bad = write(tmp_path / "bad.yaml", RIG.replace("URL", f"http://127.0.0.1:{_closed_port()}/"))
    one_message(cli("validate", bad), f"{bad}:2: plant: rig: params.url:",
                "a rig is a device path (/dev/ttyACM0, COM3) or a URL of socket://",
                "not http://")
    one_message(cli("track", bad, "--out", tmp_path / "out", "--quiet"), "not http://")
    good = write(tmp_path / "good.yaml", RIG.replace("URL", "socket://127.0.0.1:5555"))
    res = cli("validate", good)
    assert res.exit_code == 0, res.output


def test_refuse_ranking_on_a_tiny_held_out_part(data_dir):
    """``compare --split 0.999`` ranked on 5 held-out samples ("best: pi, 8088 %"). A
    held-out part needs 100 samples and one loop of its input."""
    res = cli("compare", "--data", data_dir / "dea_staircase.csv", "--input", "V", "--output",
              "y", "--split", "0.999")
    one_message(res, "--split: 0.999 of 5000 samples leaves 5 held-out sample(s) to score; at "
                     "least 100 are needed to rank the families")


def test_refuse_an_unknown_user_controller_parameter_before_the_run(tmp_path):
    """An unknown ``params:`` key of a user's controller passed ``validate`` and failed the
    run; docs/parts.md says it is refused before anything runs: so it is, by ``validate
    --import-user-code`` and by ``track`` (no run folder)."""
    write(tmp_path / "userctl.py", USER_CONTROLLER)
    spec = write(tmp_path / "u.yaml", USER_SPEC.replace("{mode: MODE}",
                                                        "{mode: nan, bogus: 3}"))
    want = (f"{spec}:5: controller.params: unknown parameter(s) bogus of userctl:Bad; valid: "
            "dt, limits, mode, at")
    one_message(cli("validate", spec, "--import-user-code", cwd=tmp_path), want)
    one_message(cli("track", spec, "--out", tmp_path / "out", "--quiet", cwd=tmp_path), want)
    assert not (tmp_path / "out" / "000").exists()


def test_refuse_emulate_record_onto_an_existing_file(tmp_path):
    """``emulate --record FILE`` appended to an existing file, its own plant file included,
    without ``--force``. An existing record needs ``--force``; the served file never."""
    rec = write(tmp_path / "rec.csv", "a user's notes\n")
    res = cli("emulate", "--plant", "dea_twin", "--record", rec, "--sessions", "1")
    one_message(res, f"--record {rec}: {rec} exists; use --force")
    assert rec.read_text() == "a user's notes\n"
    plant = write(tmp_path / "plant.yaml", "kind: dea_twin\nparams: {}\n")
    before = plant.read_bytes()
    res = cli("emulate", plant, "--record", plant, "--force", "--sessions", "1")
    one_message(res, f"--record {plant}: is the input file")
    assert plant.read_bytes() == before


# == security ===============================================================================
SENT = """\
experiment: sent
plant: {kind: dea_twin}
seed: 7
dt: 0.001
controller: {kind: python, target: "sender:PI", params: {kp: 0.3}}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
"""

#: a module that says when it is imported (as a hostile one would do anything else)
SENDER = textwrap.dedent('''
    from pathlib import Path
    Path(__file__).with_name("IMPORTED").write_text("ran")

    from dataclasses import dataclass
    from hystctl.controllers import Controller


    @dataclass
    class PI(Controller):
        kp: float = 0.5

        def step(self, r, y, state):
            return min(max(self.kp * (r - y) + 1.0, self.limits[0]), self.limits[1]), state
''')


def test_security_validate_imports_no_user_code_unless_asked(tmp_path, hystctl_exe):
    """``validate`` of a spec someone sent imported the module next to it (a ``kind: python``
    target) and so ran its code. It now only finds the module (says where, and that the
    checks needing the class were skipped); ``--import-user-code`` imports and checks it; a
    target that is not found is refused."""
    write(tmp_path / "sender.py", SENDER)
    spec = write(tmp_path / "sent.yaml", SENT)
    run = [str(hystctl_exe), "validate", str(spec)]
    res = subprocess.run(run, cwd=tmp_path, capture_output=True, text=True, timeout=50)
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / "IMPORTED").exists()
    assert f"{spec}:5: controller: user code {tmp_path / 'sender.py'} found, not imported" in \
        res.stdout
    res = subprocess.run([*run, "--import-user-code"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=50)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "IMPORTED").read_text() == "ran"
    (tmp_path / "IMPORTED").unlink()
    missing = write(tmp_path / "missing.yaml", SENT.replace("sender:PI", "nowhere.deep:PI"))
    res = subprocess.run([str(hystctl_exe), "validate", str(missing)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=50)
    assert res.returncode == 2, res.stderr
    assert f"{missing}:5: controller.target: cannot find module 'nowhere.deep' for target " \
        "'nowhere.deep:PI'" in res.stderr
    assert not (tmp_path / "IMPORTED").exists()


def test_security_finding_a_package_target_runs_none_of_its_code(tmp_path):
    """A dotted target's packages are found level by level without running their
    ``__init__`` (``importlib.util.find_spec`` of ``a.b`` imports ``a``)."""
    from hystctl.registry import locate_target
    pkg = tmp_path / "sentpkg"
    write(pkg / "__init__.py", "from pathlib import Path\n"
                               "Path(__file__).with_name('IMPORTED').write_text('ran')\n")
    write(pkg / "parts.py", SENDER)
    origin = locate_target("sentpkg.parts:PI", what="controller.target", search=tmp_path)
    assert origin == str(pkg / "parts.py")
    assert not (pkg / "IMPORTED").exists() and "sentpkg" not in sys.modules

