"""Rigs that play waveforms. ``track --export`` writes a feedforward run's
command (CSV, two columns, a Keysight 33500B .arb); ``hystctl import`` aligns a measured
response with it by cross-correlation and scores it as a run.

References: the run's own command (data.csv, and the loop recomputing it); the DEA twin
playing the exported file, recorded with a planted lag (7 samples) that must be recovered and
must leave the scores of the direct run unchanged; an .arb file decoded by its documented
layout, independently of the writer.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hystctl.cli import app

SPEC = """\
experiment: ff-export
plant: {kind: dea_twin}
seed: 5
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 3
"""
GAIN = 2.0  # kV per generator volt (the DEA's amplifier, as the generator sees it)
LAG = 7


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig")
    (d / "ff.yaml").write_text(SPEC)
    res = cli("track", d / "ff.yaml", "--out", d / "out", "--jobs", "1", "--quiet",
              "--export", "csv", "--export", "twocol", "--export", "arb",
              "--amplifier-gain", GAIN)
    assert res.exit_code == 0, res.output
    assert "exported" in res.output and "3000 points at 1000 Hz" in res.output
    return d


def _meta(folder):
    return json.loads((folder / "meta.json").read_text())


def _play(u, seed, *, state=None):
    """The twin playing a command: its measured output (the run's noise with its seed)."""
    from hystctl.plants import DEATwin

    return DEATwin().respond(u, 0.001, seed=seed, state=state)


def _record(path, u_gen, y, *, lag=LAG, tail=5, dt=0.001, rest_u=0.25, rest_y=0.0):
    """A scope record started ``lag`` samples before the trigger, stopped ``tail`` after."""
    um = np.concatenate([np.full(lag, rest_u), u_gen, np.full(tail, u_gen[-1])])
    ym = np.concatenate([np.full(lag, rest_y), y, np.full(tail, y[-1])])
    pd.DataFrame({"time": (np.arange(um.size) - lag) * dt, "Vgen": um, "disp": ym}).to_csv(
        path, index=False)


def test_exported_files_hold_the_runs_command(exported):
    run = exported / "out" / "000"
    data = pd.read_csv(run / "data.csv")
    csv = pd.read_csv(run / "waveform.csv")
    assert list(csv.columns) == ["t", "u"] and len(csv) == 3000
    np.testing.assert_allclose(csv["u"], data["u"], rtol=0, atol=5e-10)  # data.csv: 9 decimals
    np.testing.assert_allclose(csv["t"], np.arange(3000) * 1e-3, rtol=0, atol=1e-15)
    tv = np.loadtxt(run / "waveform_tv.csv", delimiter=",")
    assert tv.shape == (3000, 2)
    np.testing.assert_allclose(tv[:, 1], csv["u"] / GAIN, rtol=1e-15, atol=0)
    # the .arb file, read by its documented layout (not by hystctl's reader)
    lines = (run / "waveform.arb").read_text().splitlines()
    head = dict(line.split(":", 1) for line in lines[: lines.index("Data:")])
    assert head["File Format"] == "1.10" and head["Data Type"] == '"short"'
    assert float(head["Sample Rate"]) == 1000.0 and int(head["Data Points"]) == 3000
    codes = np.array(lines[lines.index("Data:") + 1:], dtype=int)
    assert codes.min() == -32767 and codes.max() == 32767 and codes.size == 3000
    lo, hi = float(head["Low Level"]), float(head["High Level"])
    volts = lo + (codes + 32767) * (hi - lo) / 65534
    step = (hi - lo) / 65534
    assert np.max(np.abs(volts - csv["u"] / GAIN)) <= 0.5 * step * (1 + 1e-9)
    from hystctl.playback.formats import read_arb

    rate, v = read_arb(run / "waveform.arb")
    assert rate == 1000.0
    np.testing.assert_allclose(v, volts, rtol=0, atol=1e-15)
    doc = json.loads((run / "waveform.json").read_text())
    assert doc["points"] == 3000 and doc["rate_hz"] == 1000.0 and doc["unit"] == "kV"
    assert doc["preroll_points"] == 0 and doc["amplifier_gain"] == GAIN
    assert doc["arb"]["quantization_v"] <= 0.5 * step * (1 + 1e-9)


@pytest.mark.parametrize("align", ["input", "output"])
def test_played_through_the_twin_with_a_7_sample_lag(exported, align):
    """The acceptance: the lag is reported and the scores are the direct run's."""
    run = exported / "out" / "000"
    meta = _meta(run)
    u = pd.read_csv(run / "waveform.csv")["u"].to_numpy()
    y, _ = _play(u, meta["seed"])
    rec = exported / f"scope-{align}.csv"
    _record(rec, u / GAIN, y)
    out = exported / f"imported-{align}"
    args = ["import", run, "--data", rec, "--output", "disp", "--time", "time", "--out", out]
    if align == "input":
        args += ["--input", "Vgen"]
    res = cli(*args)
    assert res.exit_code == 0, res.output
    assert f"lag {LAG} samples (0.007 s)" in res.output
    got = _meta(out / "000")
    a = got["imported"]["alignment"]
    assert a["lag_samples"] == LAG and a["lag_s"] == pytest.approx(0.007, abs=1e-15)
    assert got["imported"]["aligned_on"] == align and a["correlation"] > 0.999
    direct = meta["score"]
    for key in ("e_rms_pct", "e_m_pct", "max_abs", "mean_abs", "n_samples"):
        assert got["score"][key] == pytest.approx(direct[key], rel=1e-9, abs=1e-12), key
    a_sum = pd.read_csv(exported / "out" / "summary.csv")
    b_sum = pd.read_csv(out / "summary.csv")
    cols = ["experiment", "run", "controller", "frequency_hz", "e_rms_pct", "e_m_pct",
            "window", "n_scored", "n_samples", "status"]
    pd.testing.assert_frame_equal(a_sum[cols], b_sum[cols])
    d = pd.read_csv(out / "000" / "data.csv")
    np.testing.assert_allclose(d["y"], pd.read_csv(run / "data.csv")["y"], atol=1e-9, rtol=0)


def test_the_arb_file_as_the_generator_plays_it(exported):
    """The 16-bit .arb (decoded, times the gain) through the twin: lag 7, scores within the
    quantization's effect (a step of 1.9e-5 V at the generator, 3.7e-5 kV at the DEA)."""
    from hystctl.playback.formats import read_arb

    run = exported / "out" / "000"
    meta = _meta(run)
    _, volts = read_arb(run / "waveform.arb")
    y, _ = _play(volts * GAIN, meta["seed"])
    _record(exported / "scope-arb.csv", volts, y)
    res = cli("import", run, "--data", exported / "scope-arb.csv", "--input", "Vgen",
              "--output", "disp", "--time", "time", "--out", exported / "imported-arb")
    assert res.exit_code == 0, res.output
    got = _meta(exported / "imported-arb" / "000")
    assert got["imported"]["alignment"]["lag_samples"] == LAG
    assert got["score"]["e_rms_pct"] == pytest.approx(meta["score"]["e_rms_pct"], abs=2e-3)


def test_rig_rate_and_preroll(tmp_path):
    """4 kHz at the rig (each 1 ms sample held for 4 points) and a pre-roll in the waveform."""
    spec = SPEC.replace("cycles: 3", "cycles: 2\npreroll: {ramp: 0.2, hold: 0.1}")
    (tmp_path / "s.yaml").write_text(spec)
    res = cli("track", tmp_path / "s.yaml", "--out", tmp_path / "out", "--jobs", "1",
              "--quiet", "--export", "csv", "--export-rate", "4000")
    assert res.exit_code == 0, res.output
    run = tmp_path / "out" / "000"
    meta, doc = _meta(run), json.loads((run / "waveform.json").read_text())
    assert doc["points_per_sample"] == 4 and doc["preroll_samples"] == 300
    assert doc["points"] == 4 * (300 + 2000) and doc["rate_hz"] == 4000.0
    w = pd.read_csv(run / "waveform.csv")["u"].to_numpy()
    np.testing.assert_array_equal(w.reshape(-1, 4), np.repeat(w[::4, None], 4, axis=1))
    u = w[::4]
    np.testing.assert_allclose(u[300:], pd.read_csv(run / "data.csv")["u"], atol=5e-10, rtol=0)
    # the twin plays the pre-roll (its own noise seed), then the run (the run's seed)
    _, state = _play(u[:300], meta["preroll"]["seed"])
    y, _ = _play(u[300:], meta["seed"], state=state)
    y_pre = np.zeros(300)  # not recorded by the run; any values do for the output here
    yy = np.repeat(np.concatenate([y_pre, y]), 4)  # a 4 kHz scope sees each sample 4 times
    _record(tmp_path / "scope.csv", w / GAIN, yy, dt=0.00025)
    res = cli("import", run, "--data", tmp_path / "scope.csv", "--input", "Vgen", "--output",
              "disp", "--time", "time", "--out", tmp_path / "imp")
    assert res.exit_code == 0, res.output
    got = _meta(tmp_path / "imp" / "000")
    imp = got["imported"]
    assert imp["alignment"]["lag_samples"] == LAG and imp["points_per_sample"] == 4
    assert imp["alignment"]["lag_s"] == pytest.approx(LAG * 0.00025, abs=1e-15)
    assert imp["run_starts_at_point"] == LAG + 4 * 300
    assert got["score"]["e_rms_pct"] == pytest.approx(meta["score"]["e_rms_pct"], rel=1e-9)


USER = textwrap.dedent('''
    from dataclasses import dataclass

    from hystctl.controllers import Controller


    @dataclass
    class Scale(Controller):
        """u = gain * r: a feedforward written by a user."""
        gain: float = 3.0

        def step(self, r, y, state):
            return min(max(0.5 + self.gain * r, self.limits[0]), self.limits[1]), state


    @dataclass
    class P(Controller):
        """A proportional feedback."""
        kp: float = 2.0

        def step(self, r, y, state):
            return min(max(1.5 + self.kp * (r - y), self.limits[0]), self.limits[1]), state
''')

USER_SPEC = """\
experiment: user-export
plant: {kind: dea_twin}
dt: 0.001
controller: {kind: python, target: "my_ctl:CLASS"}
reference: {kind: sine, amplitude: 0.2, offset: 0.5, frequency: 2.0}
cycles: 1
"""


def test_a_users_controller_is_probed(tmp_path):
    (tmp_path / "my_ctl.py").write_text(USER)
    (tmp_path / "ok.yaml").write_text(USER_SPEC.replace("CLASS", "Scale"))
    res = cli("track", tmp_path / "ok.yaml", "--out", tmp_path / "ok", "--jobs", "1",
              "--quiet", "--export", "csv")
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "ok" / "000" / "waveform.json").read_text())
    assert "probed" in doc["command"]
    (tmp_path / "fb.yaml").write_text(USER_SPEC.replace("CLASS", "P"))
    res = cli("track", tmp_path / "fb.yaml", "--out", tmp_path / "fb", "--jobs", "1",
              "--quiet", "--export", "csv")
    assert res.exit_code == 2, res.output
    assert "its command changes with the measured output" in res.output
    assert not (tmp_path / "fb" / "000" / "waveform.csv").exists()


def test_bad_exports_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fb.yaml").write_text(SPEC.replace("{kind: feedforward}",
                                                   "{kind: combined, kp: 0.4, ki: 4.0}"))
    (tmp_path / "ff.yaml").write_text(SPEC)
    cases = [
        (["fb.yaml", "--export", "csv"],
         ["fb.yaml:11: controller: --export: combined", "depends on the measured output",
          "PI feedback (kp 0.4, ki 4)"]),
        (["ff.yaml", "--export", "csv", "--export-rate", "1500"],
         ["--export-rate: 1500 Hz is not a whole multiple of the run's sample rate 1000 Hz"]),
        (["ff.yaml", "--export", "arb", "--amplifier-gain", "0.1"],
         ["arb: the generator voltage spans", "beyond the 33500B's +-10 V",
          "--amplifier-gain"]),
    ]
    for i, (args, needles) in enumerate(cases):
        out = tmp_path / f"out{i}"
        res = cli("track", *args, "--out", out, "--jobs", "1", "--quiet")
        assert res.exit_code == 2, res.output
        for needle in needles:
            assert needle in res.output, (needle, res.output)
        assert "Traceback" not in res.output
        if i < 2:
            assert not out.exists()  # refused before anything ran
        else:
            assert not list(out.glob("000/waveform*"))  # nothing of the export written


def test_bad_imports_are_refused(exported):
    run = exported / "out" / "000"
    u = pd.read_csv(run / "waveform.csv")["u"].to_numpy()
    rng = np.random.default_rng(3)
    _record(exported / "noise.csv", rng.normal(size=u.size), rng.normal(size=u.size))
    _record(exported / "short.csv", u[:2000] / GAIN, u[:2000])
    pd.DataFrame({"time": np.arange(4000) * 0.0007, "Vgen": np.resize(u, 4000),
                  "disp": np.resize(u, 4000)}).to_csv(exported / "rate.csv", index=False)
    (exported / "full").mkdir()
    (exported / "full" / "x").write_text("")
    common = ["--output", "disp", "--time", "time"]
    cases = [
        ("noise.csv", ["--input", "Vgen"], "new1",
         ["noise.csv: --input column 'Vgen' against the command played: no lag found",
          "below 0.9"]),
        ("noise.csv", [], "new2",
         ["noise.csv: --output column 'disp' against the twin's simulated y of run 000",
          "no lag found"]),
        ("short.csv", ["--input", "Vgen"], "new3",
         ["short.csv: --input column 'Vgen'", "2012 samples, fewer than the 3000",
          "record from before the trigger"]),
        ("rate.csv", ["--input", "Vgen"], "new4",
         ["--time: ", "rate.csv is sampled every 0.0007 s",
          "must be a whole multiple of it"]),
        ("noise.csv", ["--input", "Vgen"], "full", ["--out:", "is not empty"]),
        ("noise.csv", ["--input", "Vgen", "--min-correlation", "2"], "new5",
         ["--min-correlation: must be in (0, 1]"]),
    ]
    for data, extra, out, needles in cases:
        res = cli("import", run, "--data", exported / data, *common, *extra, "--out",
                  exported / out)
        assert res.exit_code == 2, res.output
        for needle in needles:
            assert needle in res.output, (needle, res.output)
        if out != "full":
            assert not (exported / out).exists()
