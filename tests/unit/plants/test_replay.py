"""Issue 10: a recorded run as a ``replay`` plant, identified, predicted and scored like a
simulated one; the identify stage's warm-up and initial state in specs; a ``recorded`` signal.

References: the twin's own samples (a recording made by driving the DEA twin, replayed), the
direct ``hystctl identify --data`` / ``hystctl predict`` on the same file (the replayed run must
give the same numbers), and the piezo paper's Table 2 PI model planted in a recording that
starts mid-history (recovered to 1e-9 only when the warm-up is honoured).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
import yaml
from support.measured import T2_R, T2_W, multi_loop
from support.reference import plain_pi
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.identify.result import errors

TWIN = """\
experiment: twin-recording
plant: {kind: dea_twin}
seed: 7
dt: 0.001
drive: {kind: staircase, frequency: 1.0}
"""

REPLAY = """\
experiment: replayed
plant:
  kind: replay
  params: {path: rec/000/data.csv, u: u, y: y, time: t, u_unit: kV, y_unit: mm}
dt: 0.001
"""

THR = [0.0, 0.2, 0.4, 0.6, 0.8]


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    """A 5 s staircase recording of the DEA twin (its own run folder, data.csv: t, u, y)."""
    d = tmp_path_factory.mktemp("replay")
    (d / "twin.yaml").write_text(TWIN)
    res = cli("track", d / "twin.yaml", "--out", d / "rec", "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    return d


def _spec(d, name, text):
    p = d / name
    p.write_text(text)
    return p


def test_replay_plays_the_twins_own_samples(rec):
    from hystctl.noise import derive_seed
    from hystctl.plants import DEATwin
    from hystctl.plants.replay import Replay
    from hystctl.spec.load import load_spec

    data = pd.read_csv(rec / "rec" / "000" / "data.csv")
    p = Replay(path=str(rec / "rec" / "000" / "data.csv"), u="u", y="y", time="t")
    y_rep, _ = p.respond(data["u"].to_numpy(), 0.001)  # compiled
    np.testing.assert_array_equal(y_rep, data["y"].to_numpy())
    from hystctl.loop import respond

    y_py, _ = respond(p, data["u"].to_numpy(), 0.001, reference=True)  # plain Python
    np.testing.assert_array_equal(y_py, y_rep)
    # the independent reference: the twin itself, driven again with the run's seed
    seed = load_spec(rec / "twin.yaml").runs[0].seed
    assert seed == derive_seed(7, 1, 0)
    y_twin, _ = DEATwin().respond(data["u"].to_numpy(), 0.001, seed=seed)
    np.testing.assert_allclose(y_rep, y_twin, rtol=0, atol=5e-9)  # data.csv: 9 decimals
    with pytest.raises(ValueError, match="open loop"):
        p.respond(data["u"].to_numpy() + 0.01, 0.001)


def test_identify_a_replayed_recording_as_identify_data_does(rec):
    spec = _spec(rec, "id.yaml", REPLAY + f"""\
model:
  kind: identify
  excitation: {{kind: recorded}}
  fit: {{kind: pi, direction: forward, thresholds: {THR}}}
  warmup: 1.0
  initial_state: estimate
""")
    res = cli("identify", spec, "--out", rec / "id")
    assert res.exit_code == 0, res.output
    fit = json.loads((rec / "id" / "fit.json").read_text())
    assert fit["first_scored"] == 1000 and fit["initial_state"] == "estimate"
    assert fit["region"]["scored"] == {"first": 1000, "last": 4999, "n": 4000,
                                       "t_first_s": 1.0, "t_last_s": 4.999, "warmup_s": 1.0,
                                       "initial_state": "estimate"}
    assert pd.read_csv(rec / "id" / "data.csv")["used"].sum() == 4000
    res = cli("identify", "--data", rec / "rec" / "000" / "data.csv", "--input", "u",
              "--output", "y", "--time", "t", "--model", "pi", "--thresholds",
              ",".join(map(str, THR)), "--warmup", "1", "--initial-state", "estimate",
              "--out", rec / "direct.yaml")
    assert res.exit_code == 0, res.output
    direct = yaml.safe_load((rec / "direct.yaml").read_text())
    replayed = yaml.safe_load((rec / "id" / "model.yaml").read_text())
    np.testing.assert_allclose(replayed["weights"], direct["weights"], rtol=0, atol=1e-12)
    assert replayed["input"] == {"name": "u", "unit": "kV"}
    assert replayed["fit"]["rms_pct"] == pytest.approx(direct["fit"]["rms_pct"], abs=1e-12)


def test_replayed_run_is_scored_as_predict_scores_it(rec):
    model = rec / "direct.yaml"
    if not model.exists():
        test_identify_a_replayed_recording_as_identify_data_does(rec)
    spec = _spec(rec, "pred.yaml", REPLAY + """\
model: {kind: file, path: direct.yaml}
drive: {kind: recorded}
score: {warmup: 0.5, initial_state: estimate}
""")
    res = cli("track", spec, "--out", rec / "pred", "--jobs", "1")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(rec / "pred" / "summary.csv")
    meta = json.loads((rec / "pred" / "000" / "meta.json").read_text())
    sc = meta["score"]
    assert sc["kind"] == "prediction" and sc["first_scored"] == 500 and sc["n_scored"] == 4500
    assert meta["plant"]["kind"] == "replay" and len(meta["plant"]["sha256"]) == 64
    # the direct prediction, and its errors computed here from its file
    res = cli("predict", model, "--data", rec / "rec" / "000" / "data.csv", "--input", "u",
              "--output", "y", "--time", "t", "--warmup", "0.5", "--initial-state", "estimate",
              "--out", rec / "p.csv")
    assert res.exit_code == 0, res.output
    direct = pd.read_csv(rec / "p.csv")
    y = pd.read_csv(rec / "rec" / "000" / "data.csv")["y"].to_numpy()
    e = errors(y[500:], direct["y_pred"].to_numpy()[500:])
    assert sc["rms_pct"] == pytest.approx(e["rms_pct"], rel=1e-12)
    assert sc["max_pct"] == pytest.approx(e["max_pct"], rel=1e-12)
    assert summary["e_rms_pct"][0] == pytest.approx(e["rms_pct"], abs=5e-5)  # %.4f
    assert summary["n_scored"][0] == 4500 and summary["window_start_s"][0] == 0.5
    printed = re.search(r"rms ([0-9.e+-]+) %, max ([0-9.e+-]+) %", res.output)
    assert printed.groups() == (f"{sc['rms_pct']:.4g}", f"{sc['max_pct']:.4g}")
    pred = pd.read_csv(rec / "pred" / "000" / "prediction.csv")
    np.testing.assert_allclose(pred["y_pred"], direct["y_pred"], rtol=0, atol=1e-9)


def test_recorded_drive_from_a_file_reproduces_the_twin_run(rec):
    spec = _spec(rec, "again.yaml", TWIN.replace(
        "drive: {kind: staircase, frequency: 1.0}",
        "drive: {kind: recorded, path: rec/000/data.csv, column: u, time: t}"))
    res = cli("track", spec, "--out", rec / "again", "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    a = pd.read_csv(rec / "rec" / "000" / "data.csv")
    b = pd.read_csv(rec / "again" / "000" / "data.csv")
    np.testing.assert_array_equal(a["u"], b["u"])  # the file's values, sample for sample
    np.testing.assert_allclose(a["y"], b["y"], rtol=0, atol=1e-8)  # same seed, same twin


def test_spec_warmup_recovers_a_model_planted_mid_history(tmp_path):
    n_before, n = 3_000, 20_000
    u_all = multi_loop(n_before + n)
    z_all = plain_pi(u_all, T2_R, T2_W)
    pd.DataFrame({"u": u_all[n_before:], "z": z_all[n_before:]}).to_csv(tmp_path / "mid.csv",
                                                                        index=False)
    base = f"""\
experiment: mid-history
plant: {{kind: replay, params: {{path: mid.csv, u: u, y: z, sample_rate: 5000}}}}
dt: 0.0002
model:
  kind: identify
  excitation: {{kind: recorded}}
  fit: {{kind: pi, direction: forward, thresholds: {T2_R}}}
"""
    cold = _spec(tmp_path, "cold.yaml", base)
    assert cli("identify", cold, "--out", tmp_path / "cold").exit_code == 0
    cold_doc = yaml.safe_load((tmp_path / "cold" / "model.yaml").read_text())
    assert abs(cold_doc["weights"][0] - T2_W[0]) > 1e-3  # an empty memory biases the fit
    warm = _spec(tmp_path, "warm.yaml", base + "  warmup: 1.5\n")
    res = cli("identify", warm, "--out", tmp_path / "warm")
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load((tmp_path / "warm" / "model.yaml").read_text())
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["fit"]["first_scored"] == 7_500 and doc["fit"]["n_samples"] == n - 7_500
    assert doc["fit"]["region"]["scored"]["t_first_s"] == 1.5
    est = _spec(tmp_path, "est.yaml", base + "  initial_state: estimate\n")
    assert cli("identify", est, "--out", tmp_path / "est").exit_code == 0
    f = json.loads((tmp_path / "est" / "fit.json").read_text())
    assert f["initial_state"] == "estimate" and len(f["state"]) == 7
    assert f["rms_pct"] < 1e-3 * cold_doc["fit"]["rms_pct"]


def test_spec_warmup_on_a_twin_identification(tmp_path):
    """The DEA twin's own stage: the stable region's internal warm-up and a longer one."""
    spec = _spec(tmp_path, "s.yaml", """\
experiment: twin-id
plant: {kind: dea_twin}
dt: 0.001
model:
  kind: identify
  excitation: {kind: staircase, frequency: 1.0, repeats: 3}
  fit: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}
  region: stable
  drift_tol: 0.05
  warmup: 12.0
""")
    res = cli("identify", spec, "--out", tmp_path / "id")
    assert res.exit_code == 0, res.output
    fit = json.loads((tmp_path / "id" / "fit.json").read_text())
    sc = fit["region"]["scored"]
    assert sc["first"] == 12_000 and sc["last"] == 14_999 and fit["first_scored"] == 12_000
    assert fit["n_samples"] == 3_000 and fit["region"]["samples_used"] == 3_000


BAD = [
    ("controller in front of a replay",
     "model: {kind: file, path: m.yaml}\ncontroller: {kind: feedforward}\n"
     "reference: {kind: sine, amplitude: 1, offset: 2, frequency: 1}\ncycles: 1\n",
     {}, ["bad.yaml:7: controller: plant replay cannot follow a controller", "open loop",
          "drive: {kind: recorded}"]),
    ("a drive that is not the recording", "drive: {kind: sine, amplitude: 1, offset: 2, "
     "frequency: 1}\ncycles: 1\n", {},
     ["bad.yaml:6: drive: plant replay is driven by its recorded input"]),
    ("dt not the recording's", "drive: {kind: recorded}\n", {"dt: 0.001": "dt: 0.002"},
     ["bad.yaml:5: dt: 0.002 s", "sampled every 0.001 s", "set dt: 0.001"]),
    ("a recorded drive on a twin without path", "drive: {kind: recorded}\n",
     {"kind: replay": "kind: dea_twin", "  params: {path: r.csv, u: u, y: y, time: t}\n": ""},
     ["bad.yaml:5: drive: a recorded signal without path: is the input of a replay plant"]),
    ("a column not in the file, at its own line", "drive: {kind: recorded}\n",
     {"  params: {path: r.csv, u: u, y: y, time: t}\n":
      "  params:\n    path: r.csv\n    u: nope\n    y: y\n    time: t\n"},
     ["bad.yaml:6: plant: ", "plant.params.u column 'nope' not found", "'t', 'u', 'y'"]),
    ("time column not increasing", "drive: {kind: recorded}\n", {"r.csv": "time.csv"},
     ["bad.yaml:2: plant:", "time.csv:4", "time column 't'", "does not increase"]),
    ("decimal commas read as points", "drive: {kind: recorded}\n",
     {"r.csv, u: u, y: y, time: t": "comma.csv, u: u, y: y, time: t, decimal: '.'"},
     ["bad.yaml:2: plant:", "comma.csv:2", "column", "is not a number", "decimal: ,"]),
    ("a 2-D .mat variable", "drive: {kind: recorded}\n",
     {"r.csv, u: u, y: y, time: t": "rec.mat, u: u, y: M, sample_rate: 1000"},
     ["bad.yaml:2: plant:", "rec.mat", "variable 'M' has shape (40, 3)", "vector"]),
    ("warm-up longer than the record",
     "model:\n  kind: identify\n  excitation: {kind: recorded}\n  fit: {kind: pi, "
     "direction: forward, n_operators: 3}\n  warmup: 5\n", {},
     ["bad.yaml:10: model.warmup: 5 s is not shorter than the excitation (0.04 s)"]),
    ("score warm-up without a model", "drive: {kind: recorded}\nscore: {warmup: 0.01}\n", {},
     ["bad.yaml:7: score.warmup: this open-loop run names no model:"]),
    ("score warm-up longer than the run", "model: {kind: file, path: m.yaml}\n"
     "drive: {kind: recorded}\nscore: {warmup: 1}\n", {},
     ["bad.yaml:8: score.warmup: 1 s is not shorter than the run (0.04 s)"]),
]


@pytest.mark.parametrize(("case", "tail", "subs", "needles"), BAD, ids=[b[0] for b in BAD])
def test_bad_replay_specs(tmp_path, monkeypatch, case, tail, subs, needles):
    monkeypatch.chdir(tmp_path)
    import scipy.io

    rows = "".join(f"{0.001 * k:.3f},{2 + np.sin(k / 5):.6f},{np.sin(k / 5 - 0.3):.6f}\n"
                   for k in range(40))
    (tmp_path / "r.csv").write_text("t,u,y\n" + rows)
    (tmp_path / "time.csv").write_text("t,u,y\n0,1,2\n0.002,2,3\n0.001,3,4\n" + rows)
    (tmp_path / "comma.csv").write_text("t;u;y\n" + rows.replace(",", ";").replace(".", ","))
    scipy.io.savemat(tmp_path / "rec.mat", {"u": np.sin(np.arange(40) / 5.0),
                                            "M": np.ones((40, 3))})
    (tmp_path / "m.yaml").write_text("kind: pi\nthresholds: [0.0, 0.5]\nweights: [1.0, 0.5]\n")
    text = ("experiment: bad\nplant:\n  kind: replay\n"
            "  params: {path: r.csv, u: u, y: y, time: t}\ndt: 0.001\n" + tail)
    for old, new in subs.items():
        assert old in text, old
        text = text.replace(old, new)
    (tmp_path / "bad.yaml").write_text(text)
    for cmd in (["validate", "bad.yaml"], ["track", "bad.yaml", "--out", "out", "--quiet"]):
        res = cli(*cmd)
        assert res.exit_code == 2, res.output
        assert "Traceback" not in res.output
        for needle in needles:
            assert needle in res.output, (needle, res.output)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("version", ["v5", "v7.3"])
def test_replay_of_a_mat_recording_identifies_table_2(tmp_path, version):
    """A recorded .mat file (MATLAB's own layouts) replayed and identified from a spec."""
    import scipy.io
    from support.measured import pi_recording, write_mat73

    t, u, z = pi_recording(12_000)
    if version == "v5":
        scipy.io.savemat(tmp_path / "rec.mat", {"t": t[:, None], "u": u[:, None],
                                                 "z": z[:, None]})
        names = "u: u, y: z, time: t"
    else:
        write_mat73(tmp_path / "rec.mat", {"rec": {"t": t, "u": u, "z": z}})
        names = "u: rec.u, y: rec.z, time: rec.t"
    spec = _spec(tmp_path, "s.yaml", f"""\
experiment: mat-replay
plant: {{kind: replay, params: {{path: rec.mat, {names}, u_unit: V, y_unit: um}}}}
dt: 0.0002
model:
  kind: identify
  excitation: {{kind: recorded}}
  fit: {{kind: pi, direction: forward, thresholds: {T2_R}}}
""")
    res = cli("identify", spec, "--out", tmp_path / "id")
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load((tmp_path / "id" / "model.yaml").read_text())
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["output"] == {"name": "y", "unit": "um"} and doc["fit"]["n_samples"] == 12_000


def test_a_recorded_reference_tracks_as_the_sine_it_holds(tmp_path):
    """A reference read from a file (with its period) gives the run of the analytic sine."""
    from hystctl.signals import sine

    t = np.arange(2000) * 1e-3
    r = sine(t, amplitude=0.4, offset=0.5, frequency=1.0, phase=-np.pi / 2)
    pd.DataFrame({"t": t, "r": r}).to_csv(tmp_path / "traj.csv", index=False)
    base = """\
experiment: ref
plant: {kind: dea_twin}
seed: 3
dt: 0.001
model: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9],
        weights: [-0.7243, -0.1067, -0.115, -0.0415, -0.0435], poly: [-0.2657, 2.1901, 0.0012]}
controller: {kind: feedforward}
"""
    _spec(tmp_path, "sine.yaml", base + "reference: {kind: sine, units: normalized, amplitude: "
          "0.4, offset: 0.5, frequency: 1.0}\ncycles: 2\n")
    _spec(tmp_path, "rec.yaml", base + "reference: {kind: recorded, path: traj.csv, column: r, "
          "time: t, units: normalized, period: 1.0}\n")
    _spec(tmp_path, "noperiod.yaml", base + "reference: {kind: recorded, path: traj.csv, "
          "column: r, time: t, units: normalized}\n")
    for name in ("sine", "rec"):
        res = cli("track", tmp_path / f"{name}.yaml", "--out", tmp_path / name, "--jobs", "1",
                  "--quiet")
        assert res.exit_code == 0, res.output
    a = pd.read_csv(tmp_path / "sine" / "summary.csv")
    b = pd.read_csv(tmp_path / "rec" / "summary.csv")
    for col in ("e_rms_pct", "e_m_pct", "max_abs", "n_scored", "frequency_hz"):
        assert a[col][0] == b[col][0], col
    res = cli("validate", tmp_path / "noperiod.yaml")
    assert res.exit_code == 2 and "noperiod.yaml:8: reference.period: a tracking run" in \
        res.output
