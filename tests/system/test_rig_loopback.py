"""``hystctl track`` on a rig served by ``hystctl emulate`` on loopback, end to end.

* a combined DIHC + PI run on the emulated DEA twin scores as the simulated run of the same
  spec (the emulator steps the same compiled plant with the same noise; only the float32
  frames differ), and a two-input piezo drive in batched frames records what the simulation
  computes;
* every injected fault ends the run at its safe values with the right status and reason, no
  hang (every call is bounded), every recorded row on disk (``meta.json``'s count = the rows of
  ``data.csv``), the safe frame the last thing the actuator was sent, and no command outside
  the declared range and slew band;
* randomized (wild) commands of a Python controller never leave the limits;
* a rig's runs are serial (no worker processes, ever).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.rigtools import dea_spec, guarded, invoke, rig_plant, start_emulators, stop_all

from hystctl.rig.emulator import read_record
from hystctl.rundir.folder import count_data_rows

SLEW = 1000.0  # kV/s of the test rig (1 kV per 1 ms sample)
F0 = 200  # the command frame a fault is injected at

#: fault -> (emulate options, rig parameters, expected status, words of the reason, rows)
FAULTS = {
    "drop": (["--drop", F0], {}, "FAILED", "timeout: no reply", F0 + 1),
    "late_beyond_timeout": (["--late", F0, "--late-ms", 3000], {"timeout": 0.5}, "FAILED",
                            "timeout: no reply", F0 + 1),
    "garbage": (["--garbage", F0], {}, "FAILED", "garbage bytes", F0 + 1),
    "bad_crc": (["--bad-crc", F0], {}, "FAILED", "bad checksum", F0 + 1),
    "bad_seq": (["--bad-seq", F0], {}, "FAILED", "wrong sequence number", F0 + 1),
    "stall": (["--stall", F0], {"timeout": 0.5}, "FAILED", "timeout: no reply", F0 + 1),
    "close": (["--close", F0], {}, "FAILED", "closed the connection", F0 + 1),
    "stuck": (["--stuck", F0], {"more": "stuck_s: 0.05"}, "FAILED", "stuck at", F0 + 50),
    "out_of_range": (["--out-of-range", F0], {}, "FAILED", "limit breach: y = 1e+06 mm",
                     F0 + 1),
}

WILD = '''
from dataclasses import dataclass

import numpy as np
from hystctl.controllers import Controller


@dataclass
class Wild(Controller):
    """Commands anything: huge, negative, jumping; raises or stalls at a given sample."""

    seed: int = 0
    raise_at: int = -1
    sleep_at: int = -1

    def initial_state(self):
        return np.zeros(2)  # the sample count, the current wild target

    def bind_plant(self, plant):  # the loops, the paced one too, call it before a run
        self._outputs = tuple(plant.output_names)

    def step(self, r, y, state):
        if getattr(self, "_outputs", None) != ("y",):
            raise RuntimeError("not bound to the plant")
        k, target = int(state[0]), float(state[1])
        if k == self.raise_at:
            raise RuntimeError("the wild controller gave up")
        if k == self.sleep_at:
            import time
            time.sleep(3.0)
        rng = np.random.default_rng([self.seed, k])
        if k % 150 == 0:  # a new wild target now and then, noise on top every sample
            target = float(rng.choice([-1e9, 1e9, 1e300, -5.0, 2.0, 3.49]))
        return target + float(rng.normal(0, 2)), np.array([k + 1.0, target])
'''


@pytest.fixture(scope="module")
def emulators(tmp_path_factory):
    """Every emulator of this module, started at once (each takes a few seconds)."""
    wanted = {"plain": [], "piezo": ["--plant", "piezo_twin"], "wild": [],
              "piezo_quiet": ["--plant", "piezo_twin", "--param", "noise_std=0", "--param",
                              "load_noise_std=0"]}
    wanted.update({name: opts for name, (opts, *_rest) in FAULTS.items()})
    procs = start_emulators(tmp_path_factory.mktemp("emulators"), wanted)
    yield procs
    stop_all(procs)


def _track(spec: Path, out: Path, *, jobs: int = 1):
    """``hystctl track`` through the library (:func:`hystctl.api.track`): a rig's spec is paced
    by :func:`hystctl.rig.session.run_rig_spec`, a twin's simulated; the summary."""
    from hystctl.api import track

    return guarded(track, spec, out, jobs=jobs).summary


def _meta(out: Path, run: str = "000") -> dict:
    return json.loads((out / run / "meta.json").read_text())


def _records(path: Path, session: int | None = None):
    rows = read_record(path)
    if session is None:
        session = max(r[0] for r in rows)
    return [r for r in rows if r[0] == session]


def _sessions_ended(path: Path) -> int:
    return sum(1 for r in read_record(path) if r[2] == "D") if path.exists() else 0


def _wait_session_end(path: Path, before: int, timeout: float = 30.0):
    """The rows of the last session once the track's two (check, run) have ended."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if _sessions_ended(path) >= before + 2:
            return _records(path)
        time.sleep(0.02)
    raise AssertionError(f"the emulator's sessions did not end ({path})")


def _commands_within_limits(rows, lo=0.5, hi=3.5, slew=SLEW * 1e-3, start=0.5):
    cmds = [r[4][0] for r in rows if r[2] == "C"]
    assert cmds, "no command reached the device"
    u = np.array(cmds)
    assert u.min() >= lo and u.max() <= hi
    steps = np.abs(np.diff(np.concatenate([[start], u])))
    assert steps.max() <= slew * (1 + 1e-9)
    return u


def test_emulated_run_scores_as_the_simulated_run(emulators, tmp_path):
    emu = emulators["plain"]
    twin = dea_spec(tmp_path / "twin.yaml", "{kind: dea_twin}", name="cmp", cycles=3)
    rig = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), name="cmp", cycles=3)
    sim = _track(twin, tmp_path / "sim")
    before = _sessions_ended(emu.record)
    real = _track(rig, tmp_path / "rig")
    assert list(real["status"]) == ["COMPLETED"], real["error"].tolist()
    # the same compiled plant with the same noise: the errors agree far inside the noise
    # (the sensor noise alone is 0.11 % of the range; the frames' float32 rounding ~1e-7)
    for col in ("e_rms_pct", "e_m_pct"):
        assert abs(real[col][0] - sim[col][0]) < 0.01, (col, real[col][0], sim[col][0])
    a = pd.read_csv(tmp_path / "sim" / "000" / "data.csv")
    b = pd.read_csv(tmp_path / "rig" / "000" / "data.csv")
    assert list(b.columns) == [*a.columns, "rtt"]
    assert len(a) == len(b) == 3000
    noise_mm = 0.0011 * 5.0
    assert np.max(np.abs(a["y"] - b["y"])) < noise_mm / 10
    assert np.max(np.abs(a["u"] - b["u"])) < 1e-3
    # measured time stamps, close to but not exactly k Ts
    assert not np.array_equal(b["t"].to_numpy(), a["t"].to_numpy())
    assert np.all(np.diff(b["t"]) > 0)
    meta = _meta(tmp_path / "rig")
    assert meta["loop"] == "paced (compiled controller step)"
    t = meta["timing"]
    assert t["cycles"] == 3000 and t["lost_samples"] == 0 and t["samples_recorded"] == 3000
    assert {"median", "p99", "max"} <= set(t["lateness_us"]) and t["load_average"]
    assert meta["safe"] == {"values": [0.5], "sent": True, "acknowledged": True, "error": None}
    assert meta["samples"] == count_data_rows(tmp_path / "rig" / "000" / "data.csv")[0] == 3000
    rows = _wait_session_end(emu.record, before)
    _commands_within_limits(rows)
    assert [r[2] for r in rows][-2:] == ["S", "D"] and rows[-2][4] == [0.5]


def test_preroll_is_paced_and_kept_apart(emulators, tmp_path):
    emu = emulators["plain"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), name="pre",
                    extra="preroll: {ramp: 0.2, hold: 0.1}\n")
    before = _sessions_ended(emu.record)
    summary = _track(spec, tmp_path / "out")
    assert list(summary["status"]) == ["COMPLETED"], summary["error"].tolist()
    pre = pd.read_csv(tmp_path / "out" / "000" / "preroll.csv")
    data = pd.read_csv(tmp_path / "out" / "000" / "data.csv")
    assert len(pre) == 300 and len(data) == 1000
    # each phase has its own clock from t = 0: the run's first sample is not at the pre-roll's
    # end (0.3 s). t is the measured time of a paced loop, so the first sample may be late by
    # the machine's scheduling (25 ms seen under load); half the pre-roll tells the two apart
    assert pre["t"].iloc[0] < 0.15 and data["t"].iloc[0] < 0.15
    # the pre-roll's reference ramps from the measured y(0) to the run's r(0)
    assert pre["r"].iloc[0] == pytest.approx(pre["y"].iloc[0], abs=1e-9)
    assert pre["r"].iloc[-1] == pytest.approx(data["r"].iloc[0])
    meta = _meta(tmp_path / "out")
    assert meta["preroll"]["samples_done"] == 300 and meta["samples"] == 1000
    rows = _wait_session_end(emu.record, before)
    assert len(_commands_within_limits(rows)) == 1300  # one session: no gap, no reset


def test_a_slope_join_is_paced_from_the_measured_y0(emulators, tmp_path):
    # preroll.join: slope on a rig: the ramp from the measured y(0) arrives at r(0) with the
    # reference's first step (hystctl.signals.joins); a reference it cannot join from there
    # (the sine's minimum: flat) fails the run with the field named, the rig at its safe value
    from hystctl.signals.joins import ramp_to

    emu = emulators["plain"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), name="join",
                    extra="preroll: {ramp: 0.5, hold: 0, join: slope}\n")
    spec.write_text(spec.read_text().replace("phase: -1.5707963267948966", "phase: 0"))
    summary = _track(spec, tmp_path / "out")
    assert list(summary["status"]) == ["COMPLETED"], summary["error"].tolist()
    pre = pd.read_csv(tmp_path / "out" / "000" / "preroll.csv")
    data = pd.read_csv(tmp_path / "out" / "000" / "data.csv")
    r = data["r"].to_numpy()
    y0 = _meta(tmp_path / "out")["preroll"]["output_at_start"]
    want = ramp_to(r, 1e-3, ramp=0.5, hold=0.0, rest=y0, join="slope")
    # to the digits the CSV files keep (about 1e-8 of r's 2.5 mm, and of its first step)
    np.testing.assert_allclose(pre["r"].to_numpy(), want, rtol=0, atol=1e-7)
    assert r[0] - pre["r"].iloc[-1] == pytest.approx(r[1] - r[0], rel=1e-4)
    flat = dea_spec(tmp_path / "flat.yaml", rig_plant(emu.url), name="flat",
                    extra="preroll: {ramp: 0.5, hold: 0, join: slope}\n")
    before = _sessions_ended(emu.record)
    summary = _track(flat, tmp_path / "flat")
    assert list(summary["status"]) == ["FAILED"]
    error = str(summary["error"].iloc[0])
    assert error.startswith("preroll.ramp: ") and "measured y(0)" in error
    rows = _wait_session_end(emu.record, before)
    assert [r[2] for r in rows][-2:] == ["S", "D"] and rows[-2][4] == [0.5]


def test_piezo_drive_with_two_inputs_in_batched_frames(emulators, tmp_path):
    emu = emulators["piezo"]
    body = """\
experiment: piezo-drive
plant: {plant}
seed: 3
dt: 0.0001
chunk: 0.05
drive: {{kind: sine, offset: 60, amplitude: 40, frequency: 10}}
inputs: {{F: {{kind: sine, amplitude: 30, frequency: 5}}}}
duration: 0.2
"""
    rig = ("{kind: rig, params: {url: '" + emu.url + "', batch: 10, timeout: 2.0, "
           "connect_timeout: 5.0, inputs: [{name: u, unit: V, range: [-30, 150], "
           "slew: 1.0e6, safe: 0}, {name: F, unit: N, range: [-100, 100], slew: 1.0e6, "
           "safe: 0}], outputs: [{name: y, unit: um, range: [-100, 200]}, "
           "{name: F_m, unit: N, range: [-150, 150]}]}}")
    (tmp_path / "twin.yaml").write_text(body.format(plant="{kind: piezo_twin}"))
    (tmp_path / "rig.yaml").write_text(body.format(plant=rig))
    sim = _track(tmp_path / "twin.yaml", tmp_path / "sim")
    real = _track(tmp_path / "rig.yaml", tmp_path / "rig")
    assert list(real["status"]) == ["COMPLETED"], real["error"].tolist()
    assert list(sim["status"]) == ["COMPLETED"]
    a = pd.read_csv(tmp_path / "sim" / "000" / "data.csv")
    b = pd.read_csv(tmp_path / "rig" / "000" / "data.csv")
    assert len(a) == len(b) == 2000
    for col in ("u", "F"):
        np.testing.assert_allclose(b[col], a[col], atol=2e-5)
    for col in ("y", "F_m"):
        np.testing.assert_allclose(b[col], a[col], atol=1e-3)
    meta = _meta(tmp_path / "rig")
    assert meta["timing"]["samples_per_frame"] == 10 and meta["timing"]["cycles"] == 200
    assert meta["loop"].startswith("paced (open-loop drive, 10 samples per frame")


def test_a_previewing_compensator_on_the_piezo_rig_is_the_simulated_one(emulators, tmp_path):
    """The CRPI compensator knows the reference one sample ahead (``preview = 1``): the paced
    loop must hand it r(k + 1) as the simulations do (at the pre-roll's end that is r(0), the
    value the pre-roll holds: a preview of one sample cannot tell it from holding). On the
    emulated piezo twin without noise its voltages agree with the simulated run to the
    frames' float32 rounding; handed r(k) instead, they would lag by one sample of the
    480 um/s triangle (checked below to be far beyond the tolerance). (The rig's noise
    runs on through the pre-roll where the simulation restarts it: hence no noise here.)"""
    from hystctl.engine.track import identify_spec

    emu = emulators["piezo_quiet"]
    ident = guarded(identify_spec, Path(__file__).resolve().parents[2] / "experiments" /
                    "piezo" / "identify.yaml", out=tmp_path / "ident")
    assert ident.model_.kind == "crpi"
    body = """\
experiment: piezo-preview
plant: {plant}
seed: 5
dt: 0.0001
model: {{kind: file, path: {model}}}
controller: {{kind: crpi_ff, inverse: analytic}}
reference: {{kind: triangle, units: um, low: 10, high: 46, period: 0.15}}
preroll: {{ramp: 0.02, hold: 0.005}}
score: {{cycles: last}}
"""
    rig = ("{kind: rig, params: {url: '" + emu.url + "', timeout: 2.0, connect_timeout: 5.0, "
           "inputs: [{name: u, unit: V, range: [-30, 150], slew: 1.0e6, safe: 0}, "
           "{name: F, unit: N, range: [-100, 100], slew: 1.0e6, safe: 0}], "
           "outputs: [{name: y, unit: um, range: [-100, 200]}, "
           "{name: F_m, unit: N, range: [-150, 150]}]}}")
    model = tmp_path / "ident" / "model.yaml"
    quiet = "{kind: piezo_twin, params: {noise_std: 0, load_noise_std: 0}}"
    (tmp_path / "twin.yaml").write_text(body.format(plant=quiet, model=model))
    (tmp_path / "rig.yaml").write_text(body.format(plant=rig, model=model))
    sim = _track(tmp_path / "twin.yaml", tmp_path / "sim")
    real = _track(tmp_path / "rig.yaml", tmp_path / "rig")
    assert list(sim["status"]) == ["COMPLETED"], sim["error"].tolist()
    assert list(real["status"]) == ["COMPLETED"], real["error"].tolist()
    # the recorded run (the simulated one keeps no preroll.csv; the pre-roll's end shows in
    # the run's first samples: the controller saw r(0) at the pre-roll's last sample)
    a = pd.read_csv(tmp_path / "sim" / "000" / "data.csv")
    b = pd.read_csv(tmp_path / "rig" / "000" / "data.csv")
    assert len(a) == len(b) == 1500
    np.testing.assert_allclose(b["r"], a["r"], atol=1e-9)
    tol = 1e-3  # V and um: float32 frames of values up to ~50
    np.testing.assert_allclose(b["u"], a["u"], atol=tol)
    np.testing.assert_allclose(b["y"], a["y"], atol=tol)
    assert np.max(np.abs(np.diff(a["u"]))) > 20 * tol  # one sample of lag would show
    assert abs(real["e_rms_pct"][0] - sim["e_rms_pct"][0]) < 0.01


def test_a_table_learned_on_the_twin_is_replayed_on_the_rig(emulators, tmp_path):
    """ILC learns by iterating on a simulated plant: on a rig ``iterations > 0`` is refused
    with the way to do it; a table learned on the twin (``table:``, ``iterations: 0``) is
    replayed on the rig exactly as on the twin (it ran without its table before)."""
    emu = emulators["plain"]
    ilc = "{{kind: ilc, base: {{kind: combined, kp: 0.4, ki: 4.0}}, iterations: {n}{table}}}"
    learn = dea_spec(tmp_path / "learn.yaml", "{kind: dea_twin}", name="ilc",
                     controller=ilc.format(n=3, table=""), cycles=2)
    learned = _track(learn, tmp_path / "learned")
    assert list(learned["status"]) == ["COMPLETED"], learned["error"].tolist()
    table = tmp_path / "learned" / "000" / "ilc_table.csv"
    u_table = pd.read_csv(table)["u_ilc"].to_numpy()
    assert np.max(np.abs(u_table)) > 0.01  # something was learned (kV)

    refused = dea_spec(tmp_path / "refused.yaml", rig_plant(emu.url), name="ilc",
                       controller=ilc.format(n=3, table=""), cycles=2)
    res = invoke("validate", refused)
    assert res.exit_code == 2, res.output
    assert "controller.iterations: 3" in res.output and "ilc_table.csv" in res.output

    replay = ilc.format(n=0, table=f", table: '{table}'")
    rig = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), name="rep", controller=replay,
                   cycles=2)
    real = _track(rig, tmp_path / "rig")
    assert list(real["status"]) == ["COMPLETED"], real["error"].tolist()
    b = pd.read_csv(tmp_path / "rig" / "000" / "data.csv")
    # the reference: the same controller with the table read from the file, simulated from
    # rest on the twin with the run's seed (the runner's replay on a twin first plays the
    # table for a few periods, so its recorded run starts elsewhere)
    from hystctl.engine.learn import read_table
    from hystctl.loop import simulate
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec

    twin = dea_spec(tmp_path / "twin.yaml", "{kind: dea_twin}", name="rep", controller=replay,
                    cycles=2)
    loaded = load_spec(twin)
    run = loaded.runs[0]
    s = run.spec
    plant = builders.build_plant(s.plant, limits=s.limits, search=run.folder)
    ctrl = builders.build_controller(
        s.controller, model=builders.build_model(s.model, loaded.path, loaded.doc),
        plant=plant, dt=s.dt, limits=builders.plant_limits(plant), search=run.folder)
    ctrl.set_table(read_table(table))
    _, v = builders.build_signal(s.signal, s.run_duration, s.dt)
    res, _ = simulate(plant, ctrl, builders.to_plant_units(plant, v, "normalized"), s.dt,
                      seed=run.seed)
    u_sim = res.inputs["u"]
    assert len(b) == u_sim.size == 2000
    # equal to the float32 frames; the table alone moves u by up to max|u_table|, far beyond
    assert np.max(np.abs(b["u"].to_numpy() - u_sim)) < 1e-3 < np.max(np.abs(u_table)) / 10
    np.testing.assert_allclose(b["r"], next(iter(res.references.values())), atol=1e-9)


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_each_fault_ends_safely(emulators, tmp_path, fault):
    opts, rig, status, words, rows_expected = FAULTS[fault]
    emu = emulators[fault]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, **rig), name=fault)
    before = _sessions_ended(emu.record)
    summary = _track(spec, tmp_path / "out")
    assert list(summary["status"]) == [status]
    meta = _meta(tmp_path / "out")
    assert meta["status"] == status and words in meta["error"], meta["error"]
    assert summary["error"][0] == meta["error"]
    # nothing recorded lost: every row of the commands sent, whole, counted
    data = tmp_path / "out" / "000" / "data.csv"
    rows, partial = count_data_rows(data)
    assert partial == 0 and rows == meta["samples"] == rows_expected
    df = pd.read_csv(data)
    assert np.all(np.isfinite(df["u"])) and df["u"].between(0.5, 3.5).all()
    # the actuator: inside its limits throughout, the safe values last
    rec = _wait_session_end(emu.record, before)
    u = _commands_within_limits(rec)
    assert len(u) == rows_expected
    np.testing.assert_allclose(u, df["u"], rtol=0, atol=1e-8)  # both files print 9 digits
    host_frames = [r for r in rec if r[2] in ("C", "S")]
    if fault == "close":  # the device hung up: it applies its safe values itself
        assert rec[-1][2] == "D" and rec[-1][4] == [0.5]
    else:
        assert host_frames[-1][2] == "S" and host_frames[-1][4] == [0.5]
        assert meta["safe"]["sent"] is True


def test_late_replies_within_the_timeout_are_overruns(emulators, tmp_path):
    # a reply 3 s late with a 10 s timeout: the run completes, the overrun is recorded
    emu = emulators["late_beyond_timeout"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, timeout=10.0), name="late")
    summary = _track(spec, tmp_path / "out")
    assert list(summary["status"]) == ["COMPLETED"], summary["error"].tolist()
    t = _meta(tmp_path / "out")["timing"]
    assert t["overruns"] >= 1 and F0 in [o[0] for o in t["overrun_list"]]
    assert t["rtt_us"]["max"] >= 3e6 and t["lost_samples"] == 0


def _wild(tmp_path: Path, **params) -> str:
    (tmp_path / "wild.py").write_text(WILD)
    items = ", ".join(f"{k}: {v}" for k, v in params.items())
    return "{kind: python, target: 'wild:Wild', params: {" + items + "}}"


def test_wild_commands_never_leave_the_limits(emulators, tmp_path):
    emu = emulators["wild"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, slew=50.0, yrange="[-20, 25]"),
                    controller=_wild(tmp_path, seed=7), name="wild")
    before = _sessions_ended(emu.record)
    summary = _track(spec, tmp_path / "out")
    assert list(summary["status"]) == ["COMPLETED"], summary["error"].tolist()
    assert _meta(tmp_path / "out")["loop"].startswith("paced (Python controller step")
    u = _commands_within_limits(_wait_session_end(emu.record, before), slew=50.0 * 1e-3)
    assert u.max() > 3.0 and u.min() < 1.0  # it did push against both limits


@pytest.mark.parametrize("how, words", [
    ("raise_at: 300", "the controller raised at sample 300: RuntimeError: the wild controller "
                      "gave up"),
    ("sleep_at: 300", "watchdog: no cycle finished"),
])
def test_controller_faults_end_safely(emulators, tmp_path, how, words):
    emu = emulators["wild"]
    key, value = how.split(": ")
    more = "watchdog_s: 0.3" if key == "sleep_at" else ""
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url, more=more, yrange="[-20, 25]"),
                    controller=_wild(tmp_path, seed=1, **{key: value}), name="ctl")
    before = _sessions_ended(emu.record)
    summary = _track(spec, tmp_path / "out")
    meta = _meta(tmp_path / "out")
    assert list(summary["status"]) == ["FAILED"] and words in meta["error"], meta["error"]
    assert meta["samples"] == count_data_rows(tmp_path / "out" / "000" / "data.csv")[0]
    rec = _wait_session_end(emu.record, before)
    _commands_within_limits(rec)
    assert [r for r in rec if r[2] in ("C", "S")][-1][2] == "S"


def test_runs_on_a_rig_are_serial(emulators, tmp_path, monkeypatch):
    import joblib

    def refuse(*a, **k):
        raise AssertionError("worker processes were started for a rig")

    monkeypatch.setattr(joblib, "Parallel", refuse)
    monkeypatch.setattr("hystctl.engine.track.Joblib", refuse)  # track's pool
    emu = emulators["plain"]
    spec = dea_spec(tmp_path / "rig.yaml", rig_plant(emu.url), name="serial",
                    extra="sweep: {reference.frequency: [1.0, 2.0]}\n")
    summary = _track(spec, tmp_path / "out")  # jobs=1 is not what keeps it serial: see below
    assert list(summary["status"]) == ["COMPLETED", "COMPLETED"]
    summary = _track(spec, tmp_path / "out2", jobs=2)
    assert list(summary["status"]) == ["COMPLETED", "COMPLETED"]
