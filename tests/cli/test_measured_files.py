"""Measured recordings identified end to end from the CLI: MATLAB v5 and v7.3 files, a
headerless TSV, a decimal-comma CSV and a 2M-row CSV, made from the piezo paper's Table 2 PI
model; warm-up, initial state and a train/test split."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.io
import yaml
from support.measured import T2_R, T2_W, multi_loop, pi_recording, write_mat73
from support.reference import plain_pi
from typer.testing import CliRunner

from hystctl.cli import app

THR = ",".join(map(str, T2_R))


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _identify(tmp_path, data, *opts):
    out = tmp_path / "m.yaml"
    # --force: each call replaces the model file of the one before (never silently)
    res = run("identify", "--data", data, "--model", "pi", "--thresholds", THR, "--out", out,
              "--force", *opts)
    assert res.exit_code == 0, res.output
    return yaml.safe_load(out.read_text()), res.output


@pytest.fixture(scope="module")
def rec():
    return pi_recording(12_000)  # t [s], u [V], z: Table 2 PI, zero initial state


def test_mat_v5_and_v73_recordings(tmp_path, rec):
    t, u, z = rec
    scipy.io.savemat(tmp_path / "v5.mat", {"t": t[:, None], "u": u[:, None], "z": z[:, None]})
    write_mat73(tmp_path / "v73.mat", {"rec": {"t": t, "u": u, "z": z}})
    doc, _ = _identify(tmp_path, tmp_path / "v5.mat", "--input", "u", "--output", "z",
                       "--time", "t")
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    doc, out = _identify(tmp_path, tmp_path / "v73.mat", "--input", "rec.u", "--output",
                         "rec.z", "--time", "rec.t")
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["fit"]["data"]["time"] == "rec.t" and doc["fit"]["n_samples"] == 12_000


def test_headerless_tsv_and_decimal_comma_csv(tmp_path, rec):
    t, u, z = rec
    tsv = tmp_path / "rec.tsv"
    tsv.write_text("".join(f"{a!r}\t{b!r}\n" for a, b in zip(u.tolist(), z.tolist(),
                                                               strict=True)))
    doc, _ = _identify(tmp_path, tsv, "--input", "0", "--output", "1", "--sample-rate", "5000")
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["fit"]["data"]["read_as"] == {"decimal": ".", "delimiter": "tab"}
    dc = tmp_path / "rec_dc.csv"  # a European export: ';' between fields, decimal commas
    dc.write_text("Zeit [s];Spannung [V];Weg [um]\n" + "".join(
        f"{a:.4f};{b!r};{c!r}\n".replace(".", ",")
        for a, b, c in zip(t.tolist(), u.tolist(), z.tolist(), strict=True)))
    doc, _ = _identify(tmp_path, dc, "--input", "Spannung [V]", "--output", "Weg [um]",
                       "--time", "Zeit [s]")
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["fit"]["data"]["read_as"] == {"decimal": ",", "delimiter": ";"}


def _big_csv(path, n, fs=5000.0):
    """``n`` rows ``t [us], u [V], z``: a periodic multi-loop drive, so the rows of one
    period are formatted once (the Table 2 output is periodic after the first period)."""
    period = 5_000
    u1 = np.tile(multi_loop(period, fs), 2)
    z1 = plain_pi(u1, T2_R, T2_W)  # plain-Python reference model, two periods
    rows = [f"{a!r},{b!r}" for a, b in zip(u1.tolist(), z1.tolist(), strict=True)]
    us = round(1e6 / fs)
    body = [f"{k * us},{rows[k if k < period else period + k % period]}" for k in range(n)]
    path.write_text("t_us,u,z\n" + "\n".join(body) + "\n")
    return u1, z1


def test_two_million_row_csv(tmp_path):
    big = tmp_path / "big.csv"
    _big_csv(big, 2_000_000)
    doc, out = _identify(tmp_path, big, "--input", "u", "--output", "z", "--time", "t_us",
                         "--time-unit", "us")
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["fit"]["n_samples"] == 2_000_000 and doc["fit"]["rms_pct"] < 1e-9
    assert "t = 0..399.9998 s" in out


def test_warmup_initial_state_and_split(tmp_path):
    n_before, n = 3_000, 20_000
    u_all = multi_loop(n_before + n)
    z_all = plain_pi(u_all, T2_R, T2_W)
    t = np.arange(n) / 5000.0
    rec = tmp_path / "mid.csv"  # the logger started while the actuator was being driven
    pd.DataFrame({"t": t, "u": u_all[n_before:], "z": z_all[n_before:]}).to_csv(rec,
                                                                               index=False)
    common = ("--input", "u", "--output", "z", "--time", "t")
    cold, _ = _identify(tmp_path, rec, *common)
    assert abs(cold["weights"][0] - T2_W[0]) > 1e-3  # an empty memory biases the fit
    warm, out = _identify(tmp_path, rec, *common, "--warmup", "1.5", "--split", "0.7")
    np.testing.assert_allclose(warm["weights"], T2_W, rtol=0, atol=1e-9)
    f = warm["fit"]
    assert f["first_scored"] == 7_500 and f["n_samples"] == 14_000 - 7_500
    assert f["data"]["warmup_s"] == 1.5 and f["initial_state"] == "zero"
    # held out: the rest of the record, the model continuing from the training part's state
    assert f["split"]["first"] == 14_000 and f["split"]["n"] == 6_000
    assert f["split"]["max_pct"] < 1e-9
    assert "scored: samples 7500..13999 (t = 1.5..2.7998 s); warm-up 7500 samples (1.5 s)" in out
    assert "held out" in out and "(split)" in out  # the table may wrap the label
    est, _ = _identify(tmp_path, rec, *common, "--initial-state", "estimate")
    assert est["fit"]["initial_state"] == "estimate" and len(est["fit"]["state"]) == 7
    assert est["fit"]["rms_pct"] < 1e-4 * cold["fit"]["rms_pct"]
    # predict: the same warm-up; errors on the scored samples only, said so
    pred = tmp_path / "p.csv"
    res = run("predict", tmp_path / "m.yaml", "--data", rec, "--input", "u", "--output", "z",
              "--time", "t", "--warmup", "1.5", "--out", pred)
    assert res.exit_code == 0, res.output
    assert "scored samples 7500..19999 (t = 1.5..3.9998 s), warm-up 7500 samples" in res.output
    assert len(pd.read_csv(pred)) == n  # every sample is written, the warm-up included
