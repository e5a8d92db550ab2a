"""Device-side control end to end: ``hystctl track`` on a rig in ``mode: device``, served by
``hystctl emulate --controller`` (the generated C closing the loop on the emulator's clock).

* a 10 kHz run of 0.4 s completes with every sample recorded (0 lost), the device's own
  timing in ``data.csv`` and ``meta.json``, every recorded command inside the rig's range and
  slew band, and the recorded ``u`` equal to the generated step recomputed offline on the
  recorded ``r`` and ``y`` (the library called through ctypes: an independent reference of the
  whole chain of frames, emulator and recorder);
* lost reference frames make the device underrun: it goes to its safe value on its own, the
  run is FAILED with "underrun", every sample it ran recorded;
* a device that speaks only version 1 of the protocol, or runs another controller, is refused
  before anything moves (exit code 2, no run folder).

The plant is a hysteresis twin (its device loop compiles in about a second; the DEA twin's,
in ``benchmarks/bench_device.py``, in tens of seconds the first time).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.rigtools import EmulatorProcess, guarded, invoke

from hystctl import codegen

TWIN = """\
kind: hysteresis_twin
params:
  model: {kind: pi, thresholds: [0, 5, 10, 15, 20, 25, 45],
          weights: [0.4, 0.05, 0.04, 0.03, 0.02, 0.01, 0.01]}
  u_min: 0
  u_max: 100
  noise_std: 0.001
"""

SPEC = """\
experiment: device
plant: {{kind: rig, params: {{url: '{url}', mode: device, block: 200, lead: {lead},
  inputs: [{{name: u, unit: V, range: [0, 100], slew: 20000, safe: 0}}],
  outputs: [{{name: y, unit: um, range: [-5, 60]}}], timeout: 2.0, connect_timeout: 30}}}}
seed: 3
dt: 1.0e-4
model: {{kind: pi, direction: forward, thresholds: [0, 5, 10, 15, 20, 25, 45],
         weights: [0.42, 0.05, 0.04, 0.03, 0.02, 0.01, 0.01]}}
controller: {{kind: combined, kp: {kp}, ki: 50}}
reference: {{kind: sine, amplitude: 25, offset: 30, frequency: 20}}
duration: 0.4
"""
N = 4000
SLEW = 20000 * 1e-4  # V per sample


def _held_exactly(v: np.ndarray) -> np.ndarray:
    """Whether each 9-decimal value of data.csv is the image of exactly one float32 (its
    float32 neighbours print otherwise): then the float32 the device had is known."""
    def q(x):  # the 9-decimal grid point a value prints as (hystctl.rundir.folder's rule)
        x = np.asarray(x, dtype=float)
        return np.sign(x) * np.floor(np.abs(x) * 1e9 + 0.5)

    f = v.astype(np.float32)
    qv = np.rint(v * 1e9)
    return ((q(f) == qv) & (q(np.nextafter(f, np.float32(-np.inf))) != qv)
            & (q(np.nextafter(f, np.float32(np.inf))) != qv))


def _rounds_alike(v: np.ndarray) -> np.ndarray:
    """Whether every value within half a 9-decimal step of ``v`` (the host's float64 reference
    the CSV printed as ``v``) has the float32 of ``v``: then the device got ``float32(v)``."""
    f = v.astype(np.float32)
    lo = (f.astype(float) + np.nextafter(f, np.float32(-np.inf)).astype(float)) / 2
    hi = (f.astype(float) + np.nextafter(f, np.float32(np.inf)).astype(float)) / 2
    return (v - 5e-10 > lo) & (v + 5e-10 < hi)


def _spec(path: Path, url: str, *, lead: int = 8, kp: float = 0.3) -> Path:
    path.write_text(SPEC.format(url=url, lead=lead, kp=kp), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    """The spec's controller generated and compiled, and an emulator process serving it."""
    if codegen.find_compiler() is None:
        pytest.skip("no C compiler (cc, gcc, clang or $CC): device-side control needs the "
                    "generated controller built")
    root = tmp_path_factory.mktemp("device")
    (root / "twin.yaml").write_text(TWIN, encoding="utf-8")
    spec = _spec(root / "gen.yaml", "socket://127.0.0.1:1")
    made = codegen.generate(codegen.plan_from_spec(spec), root / "fw", name="ctl", n_test=16)
    lib = codegen.compile_library(root / "fw", "ctl")
    emu = EmulatorProcess(root / "twin.yaml", "--controller", made.manifest,
                          record=root / "record.csv")
    try:
        url = emu.wait_ready()
        yield {"root": root, "manifest": made.manifest, "lib": lib, "url": url, "emu": emu}
    finally:
        emu.stop()


def _in_process(firmware, **kw):
    """An emulator of the same twin and controller in this process (a thread)."""
    from hystctl.files.yamlio import load_yaml
    from hystctl.rig.emulator import Emulator, Faults
    from hystctl.spec import builders
    from hystctl.spec.schema import PlantSpec

    spec = PlantSpec(**load_yaml(firmware["root"] / "twin.yaml").data)
    plant = builders.build_plant(spec, where="twin.yaml", search=firmware["root"])
    lib = codegen.Library(firmware["lib"], firmware["manifest"])
    emu = Emulator(plant, library=lib, faults=Faults(**kw.pop("faults", {})), **kw)
    emu.warm_up()
    t = threading.Thread(target=emu.serve, kwargs={"sessions": 2}, daemon=True)
    t.start()
    return emu, t


def test_every_sample_recorded_and_the_step_recomputed(firmware, tmp_path):
    spec = _spec(tmp_path / "s.yaml", firmware["url"])
    res = invoke("track", spec, "--out", tmp_path / "runs", "--quiet", "--no-figures")
    folder = next((tmp_path / "runs").glob("000*"))
    meta = json.loads((folder / "meta.json").read_text())
    assert res.exit_code == 0, (res.output, meta.get("error"))
    assert meta["status"] == "COMPLETED"
    t = meta["timing"]
    assert t["mode"] == "device" and t["rate_hz"] == 10000.0
    assert t["samples_planned"] == t["samples_recorded"] == N and t["lost_samples"] == 0
    assert t["device_overruns"] == len(t["device_overrun_list"]) or t["device_overruns"] > 1000
    assert t["device_lateness_us"]["max"] is not None
    manifest = json.loads(Path(firmware["manifest"]).read_text())
    assert meta["device"]["controller_id"] == f"{manifest['id']:06x}"
    assert meta["safe"]["sent"] and meta["safe"]["acknowledged"]
    d = pd.read_csv(folder / "data.csv")
    assert list(d.columns) == ["t", "r", "u", "y", "dev_late", "dev_status"]
    assert len(d) == N
    # the device's clock: t = k Ts + its lateness, every overrun flagged
    k = np.arange(N)
    assert np.allclose(d.t, k * 1e-4 + d.dev_late, rtol=0, atol=1e-9)
    assert (d.dev_late >= 0).all()
    assert (((d.dev_status.astype(int) & 0x08) != 0) == (d.dev_late >= 1e-4 - 1e-9)).all()
    assert ((d.dev_status.astype(int) & ~0x08) == 0).all()
    # the limits: the range and the slew band of the rig
    u = d.u.to_numpy()
    assert u.min() >= 0.0 and u.max() <= 100.0
    assert np.max(np.abs(np.diff(np.concatenate([[0.0], u])))) <= SLEW * (1 + 1e-6)
    assert np.ptp(u) > 50  # the loop really moved the actuator
    # the generated step on the recorded r and y gives the recorded u, bit for bit in float32
    # (the premise: data.csv's 9 decimals name the float32 values the device had, one each)
    assert _held_exactly(d.y.to_numpy()).all() and _rounds_alike(d.r.to_numpy()).all()
    lib = codegen.Library(firmware["lib"], firmware["manifest"])
    again, status = lib.run(d.r.to_numpy().astype(np.float32), d.y.to_numpy())
    assert not status.any()
    assert np.array_equal(again[:, 0].astype(np.float32), u.astype(np.float32))
    # the emulator's record: the blocks, then the host's safe frame
    rows = (firmware["root"] / "record.csv").read_text().splitlines()
    kinds = [r.split(",")[2] for r in rows]
    last = len(kinds) - 1 - kinds[::-1].index("H")
    assert kinds[last + 1:].count("B") == N // 200 and "S" in kinds[last + 1:]


@pytest.mark.parametrize("fault, words, rows", [
    # the references of block 4 on are lost: the device stops at sample 800 on its own
    ({"starve": 4}, "underrun: the device at {url} had no reference for sample 800", 800),
    # the link is lost at the device's third data frame (its samples ran, unseen)
    ({"close": 2}, "the device at {url} closed the connection after sample 400", 400),
])
def test_an_underrun_or_a_lost_link_sends_the_device_to_its_safe_value(firmware, tmp_path,
                                                                       fault, words, rows):
    emu, thread = _in_process(firmware, faults=fault)
    try:
        spec = _spec(tmp_path / "s.yaml", emu.url, lead=2)
        res = invoke("track", spec, "--out", tmp_path / "runs", "--quiet", "--no-figures")
        folder = next((tmp_path / "runs").glob("000*"))
        meta = json.loads((folder / "meta.json").read_text())
        assert res.exit_code == 1, res.output
        assert meta["status"] == "FAILED"
        assert meta["error"].startswith(words.format(url=emu.url)), meta["error"]
        # every sample the host was told of is recorded: whole blocks, in order
        d = pd.read_csv(folder / "data.csv")
        assert len(d) == meta["timing"]["samples_recorded"] == rows
        assert meta["timing"]["lost_samples"] == N - rows
        # the device at its safe value (0 V), from a command that was moving
        assert emu.device_block(1e-4).u[0] == 0.0 and d.u.iloc[-1] > 1.0
        dev = emu.device_block(1e-4)
        assert dev.u[0] == 0.0 and 0 < d.u.iloc[-1]  # at its safe value, from a moving one
    finally:
        emu.stop()
        guarded(thread.join, 10, timeout=20)
        emu.close()


def test_an_old_device_or_another_controller_is_refused(firmware, tmp_path):
    emu, thread = _in_process(firmware, protocol=1)
    try:
        res = invoke("track", _spec(tmp_path / "old.yaml", emu.url), "--out", tmp_path / "a",
                     "--quiet", "--no-figures")
        assert res.exit_code == 2, res.output
        text = " ".join(res.output.split())
        assert "refused protocol version 2" in text and "speaks version 1 only" in text
        assert not (tmp_path / "a").exists() or not any((tmp_path / "a").glob("000*"))
    finally:
        emu.stop()
        guarded(thread.join, 10, timeout=20)
        emu.close()
    res = invoke("track", _spec(tmp_path / "other.yaml", firmware["url"], kp=0.35), "--out",
                 tmp_path / "b", "--quiet", "--no-figures")
    assert res.exit_code == 2, res.output
    assert "runs another controller" in " ".join(res.output.split())
