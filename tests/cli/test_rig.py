"""Bad input on a rig, one message and exit code 2; stop requests; one run per port.

* a rig without its limits (range, slew rate, safe value, output range), limits the spec
  cannot have on a rig, a port that does not exist, a device that never answers, a hello with
  a bad checksum, a wrong sequence number or garbage: exit code 2 with one message, before any
  command is sent (the emulator's record holds no command);
* Ctrl-C once stops a ``hystctl track`` at the end of the current cycle, twice at once, SIGTERM
  like Ctrl-C: INTERRUPTED with the reason, every row on disk, the safe values sent last;
* a second run on a port another run holds is refused, naming the holder.

Every subprocess is waited for with a timeout; in-process commands run in a guarded thread.
"""

from __future__ import annotations

import json
import signal
import socket
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.rigtools import (
    ROOT,
    RUN_S,
    dea_spec,
    invoke,
    rig_plant,
    start_emulators,
    stop_all,
    track_subprocess,
)

from hystctl.rig.emulator import read_record
from hystctl.rundir.folder import count_data_rows

INPUT = "{name: u, unit: kV, range: [0.5, 3.5], slew: 1000.0, safe: 0.5}"
OUTPUT = "{name: y, unit: mm, range: [-1.0, 6.0]}"


def _rig(inputs=INPUT, outputs=OUTPUT, url="socket://127.0.0.1:9", more=""):
    return ("{kind: rig, params: {url: '" + url + "', inputs: [" + inputs + "], outputs: ["
            + outputs + "], normalization: {u_zero: 0.5, u_span: 3.0, y_zero: 0.0, "
            "y_range: 5.0}" + (", " + more if more else "") + "}}")


@pytest.mark.parametrize("inputs, outputs, words", [
    ("{name: u, unit: kV, range: [0.5, 3.5], safe: 0.5}", OUTPUT,
     "params.inputs[0].slew: required: a real rig's input 'u' needs its range"),
    ("{name: u, unit: kV, slew: 1000.0, safe: 0.5}", OUTPUT, "params.inputs[0].range: required"),
    ("{name: u, unit: kV, range: [0.5, 3.5], slew: 1000.0}", OUTPUT,
     "params.inputs[0].safe: required"),
    ("{name: u, unit: kV, range: [0.5, 3.5], slew: 1000.0, safe: 4.0}", OUTPUT,
     "params.inputs[0].safe: 4 kV is outside its range [0.5, 3.5] kV"),
    ("{name: u, unit: kV, range: [3.5, 0.5], slew: 1000.0, safe: 0.5}", OUTPUT,
     "params.inputs[0].range: Value error, [3.5, 0.5] must be [lo, hi]"),
    ("{name: u, unit: kV, range: [0.5, 3.5], slew: -1, safe: 0.5}", OUTPUT,
     "params.inputs[0].slew: Input should be greater than 0"),
    (INPUT, "{name: y, unit: mm}", "params.outputs[0].range: required"),
])
def test_limits_missing_for_a_real_rig(tmp_path, inputs, outputs, words):
    spec = dea_spec(tmp_path / "rig.yaml", _rig(inputs, outputs))
    for cmd in ("validate", "track"):
        args = [cmd, spec] + (["--out", tmp_path / "out"] if cmd == "track" else [])
        res = invoke(*args)
        assert res.exit_code == 2, res.output
        assert words in res.output and f"{spec}:2: plant: rig:" in res.output, res.output
        assert "Traceback" not in res.output
    assert not (tmp_path / "out" / "000").exists()


@pytest.mark.parametrize("extra, plant_more, words", [
    ("limits: [0.2, 3.0]\n", "", "limits: [0.2, 3] kV exceed the plant's amplifier range"),
    ("", "batch: 5", "plant.params.batch: 5 samples per frame need an open-loop drive"),
])
def test_what_a_rig_spec_cannot_ask(tmp_path, extra, plant_more, words):
    spec = dea_spec(tmp_path / "rig.yaml", _rig(more=plant_more), extra=extra)
    res = invoke("validate", spec)
    assert res.exit_code == 2 and words in res.output, res.output


def test_the_documented_example_validates():
    res = invoke("validate", ROOT / "docs" / "rig_example.yaml")
    assert res.exit_code == 0 and "OK: experiment dea-rig: 1 run(s)" in res.output, res.output
    assert "on the rig in real time" in res.output and "simulated" not in res.output, res.output


def test_no_identification_on_a_rig(tmp_path):
    spec = tmp_path / "rig.yaml"
    spec.write_text(f"""\
experiment: ident
plant: {_rig()}
dt: 0.001
model:
  kind: identify
  excitation: {{kind: staircase, frequency: 0.1}}
  fit: {{kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}}
controller: {{kind: feedforward}}
reference: {{kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 0.1}}
cycles: 1
""")
    res = invoke("validate", spec)
    assert res.exit_code == 2 and "model.kind: identify excites a simulated plant" in res.output


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("url, words", [
    (None, "cannot open socket://127.0.0.1:"),
    ("/dev/ttyHYSTCTL_NO_SUCH_PORT", "cannot open /dev/ttyHYSTCTL_NO_SUCH_PORT"),
])
def test_a_port_that_does_not_exist(tmp_path, url, words):
    url = url or f"socket://127.0.0.1:{_free_port()}"
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(url))
    res = invoke("track", spec, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 2, res.output
    assert words in res.output and "rig.yaml:" in res.output, res.output
    assert not (tmp_path / "out" / "000").exists()  # nothing ran


@pytest.fixture(scope="module")
def emulators(tmp_path_factory):
    procs = start_emulators(tmp_path_factory.mktemp("emulators"), {
        "silent": ["--silent"], "crc": ["--bad-hello", "crc"], "seq": ["--bad-hello", "seq"],
        "garbage": ["--bad-hello", "garbage"], "late1": ["--late", 300, "--late-ms", 1000],
        "late8": ["--late", 300, "--late-ms", 8000], "plain": [], "crc100": ["--bad-crc", 100],
        "fromspec": [ROOT / "experiments" / "dea" / "tracking.yaml", "--param", "noise_std=0"]})
    yield procs
    stop_all(procs)


@pytest.mark.parametrize("name, words", [
    ("silent", "the device never answered the hello within 0.5 s (connect_timeout)"),
    ("crc", "bad hello from the device: bad checksum"),
    ("seq", "answered the hello with a 'H' frame of sequence 1, expected 'H' 0"),
    ("garbage", "the device's answer is not a frame (garbage bytes"),
])
def test_a_broken_device_is_refused_before_any_command(emulators, tmp_path, name, words):
    emu = emulators[name]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, connect=0.5))
    res = invoke("track", spec, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 2, res.output
    assert words in res.output and "Traceback" not in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1  # one message
    time.sleep(0.2)
    rows = read_record(emu.record) if emu.record.exists() else []
    assert not [r for r in rows if r[2] == "C"]  # the actuator was never commanded


def _wait_rows(data: Path, n: int, proc) -> None:
    end = time.monotonic() + RUN_S
    while time.monotonic() < end:
        if data.exists() and count_data_rows(data)[0] >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"track ended early: {proc.communicate(timeout=10)}")
        time.sleep(0.02)
    raise AssertionError(f"{data} never reached {n} rows")


def _finish(proc):
    try:
        out, err = proc.communicate(timeout=RUN_S)
    except Exception:
        proc.kill()
        proc.communicate(timeout=30)
        raise
    return proc.returncode, out, err


def _sessions_ended(path: Path) -> int:
    return sum(1 for r in read_record(path) if r[2] == "D") if path.exists() else 0


def _last_session(path: Path, before: int):
    end = time.monotonic() + 30
    while _sessions_ended(path) < before + 2 and time.monotonic() < end:
        time.sleep(0.02)
    rows = read_record(path)
    last = max(r[0] for r in rows)
    return [r for r in rows if r[0] == last]


@pytest.mark.parametrize("name, presses", [("late1", 1), ("late8", 2)])
def test_ctrl_c_once_at_the_end_of_the_cycle_twice_at_once(emulators, tmp_path, name,
                                                           presses):
    # the reply to frame 300 is late (1 s, or 8 s): the run is waiting in that cycle when
    # Ctrl-C comes; once, it finishes the cycle (its reply arrives) and stops; twice, it stops
    # at once (the reply never read): the last row's round trip says which
    emu = emulators[name]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, timeout=10.0), cycles=5,
                    name="ctrlc")
    before = _sessions_ended(emu.record)
    proc = track_subprocess(spec, tmp_path / "out")
    data = tmp_path / "out" / "000" / "data.csv"
    _wait_rows(data, 300, proc)
    time.sleep(0.3)  # inside cycle 300's wait for its late reply
    for _ in range(presses):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.2)
    code, out, err = _finish(proc)
    assert code == 130, (out, err)
    meta = json.loads((tmp_path / "out" / "000" / "meta.json").read_text())
    assert meta["status"] == "INTERRUPTED" and meta["error"] == "interrupted (Ctrl-C)"
    rows, partial = count_data_rows(data)
    assert partial == 0 and rows == meta["samples"] == 301
    df = pd.read_csv(data)
    last_rtt = df["rtt"].iloc[-1]
    if presses == 1:
        assert last_rtt >= 1.0  # the late reply was waited for
    else:
        assert np.isnan(last_rtt)  # stopped inside the cycle
    assert meta["safe"]["sent"] is True
    rec = _last_session(emu.record, before)
    host = [r for r in rec if r[2] in ("C", "S")]
    assert host[-1][2] == "S" and host[-1][4] == [0.5]
    assert len([r for r in host if r[2] == "C"]) == 301
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(summary["status"]) == ["INTERRUPTED"]


def test_one_run_per_port_and_sigterm(emulators, tmp_path):
    emu = emulators["plain"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), cycles=30, name="long")
    before = _sessions_ended(emu.record)
    proc = track_subprocess(spec, tmp_path / "a")
    data = tmp_path / "a" / "000" / "data.csv"
    try:
        _wait_rows(data, 200, proc)
        other = dea_spec(tmp_path / "other.yaml", rig_plant(emu.url), name="other")
        res = invoke("track", other, "--out", tmp_path / "b", "--quiet")
        assert res.exit_code == 2, res.output
        assert "another run uses this rig" in res.output and f"pid {proc.pid}" in res.output
        assert not (tmp_path / "b" / "000").exists()
    finally:
        proc.send_signal(signal.SIGTERM)
    code, out, err = _finish(proc)
    assert code == 128 + signal.SIGTERM, err  # 143, as a shell expects of SIGTERM
    assert "Traceback" not in err
    meta = json.loads((tmp_path / "a" / "000" / "meta.json").read_text())
    assert meta["status"] == "INTERRUPTED" and meta["error"] == "interrupted (SIGTERM)"
    assert meta["samples"] == count_data_rows(data)[0] >= 200
    host = [r for r in _last_session(emu.record, before) if r[2] in ("C", "S")]
    assert host[-1][2] == "S"


def test_emulate_bad_input():
    res = invoke("emulate", timeout=60)
    assert res.exit_code == 2 and "give a spec" in res.output
    res = invoke("emulate", "--plant", "rig", timeout=60)
    assert res.exit_code == 2 and "params.url: required" in res.output, res.output
    res = invoke("emulate", "--plant", "dea_twin", "--param", "noise_std", timeout=60)
    assert res.exit_code == 2 and "expected NAME=VALUE" in res.output


def test_a_fault_during_a_run_fails_it_exit_1(emulators, tmp_path):
    # a fault after the run started is a failed run (exit 1, as any run that started and
    # failed); before it, bad input (exit 2, above)
    emu = emulators["crc100"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url))
    res = invoke("track", spec, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 1, res.output
    assert "1 run(s) failed" in res.output and "bad checksum in the reply" in res.output
    assert "at sample 100" in res.output and "Traceback" not in res.output


def test_emulate_serves_a_specs_plant(emulators, tmp_path):
    emu = emulators["fromspec"]
    assert "hystctl emulate: dea_twin (inputs u [kV]; outputs y [mm])" in emu.lines[0]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), cycles=1)
    res = invoke("track", spec, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 0, res.output
    df = pd.read_csv(tmp_path / "out" / "000" / "data.csv")
    assert len(df) == 1000 and df["y"].iloc[0] == 0.0  # noise_std=0: the twin at rest reads 0
