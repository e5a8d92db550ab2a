"""dSPACE ControlDesk captures (.mat struct with X / Y(i).Name / Y(i).Data) read as saved:
signals by block name, full path or position; the time axis from X or SamplingPeriod; every
reader (identify, predict, compare, specs' recordings) the same as the CSV of the same data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.io
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import DataError
from hystctl.files.datafile import read_table

DT = 1e-4
#: as ControlDesk writes them: quoted block paths, some with control characters inside
NAMES = ['"Model Root"/"Pdrag"/"In1"', '"Model Root"/"Sen\nsor"/"Out1"',
         '"Model Root"/"Fload\x01"/"In1"']


def _signals(n=3000):
    t = np.arange(n) * DT
    u = 0.5 + 0.45 * np.sin(2 * np.pi * 20 * t) * np.exp(-t)
    rng = np.random.default_rng(3)
    y = 2.0 * u + 0.3 * np.tanh(5 * (u - 0.5)) + 1e-3 * rng.standard_normal(n)
    return t, u, y, np.cos(2 * np.pi * 3 * t)


def _capture(t, columns, *, with_x=True, period=DT, names=NAMES):
    """The struct layout of a ControlDesk .mat: 1x1 struct, X 1x1 struct, Y 1xK struct array
    (Name a char array, Data a 1 x n row), Capture.SamplingPeriod."""
    y = np.zeros((1, len(columns)), dtype=[("Name", "O"), ("Type", "O"), ("Raster", "O"),
                                           ("Data", "O"), ("Unit", "O"), ("XIndex", "O")])
    for i, (name, data) in enumerate(zip(names, columns, strict=False)):
        y[0, i] = (name, "Signal", "Periodic Task 1", np.asarray(data)[None, :], "", 1.0)
    cap = {"Y": y, "Capture": {"SamplingPeriod": period, "Length": float(t.size)},
           "Description": {"General": {"DateTime": "2026-12-23 20:00:00"}}}
    if with_x:
        x = np.zeros((1, 1), dtype=[("Name", "O"), ("Type", "O"), ("Data", "O"), ("Unit", "O")])
        x[0, 0] = ("Time", "Time", t[None, :], "s")
        cap["X"] = x
    return cap


@pytest.fixture
def files(tmp_path):
    t, u, y, f = _signals()
    scipy.io.savemat(tmp_path / "cap.mat", {"exp1": _capture(t, [u, y, f])})
    pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(tmp_path / "same.csv", index=False)
    return tmp_path


@pytest.mark.parametrize("cols", [
    {"u": "Pdrag", "y": "Sensor"},  # block names, control characters dropped
    {"u": '"Model Root"/"Pdrag"/"In1"', "y": "Model Root/Sensor/Out1"},  # full paths
    {"u": "Y(1)", "y": "Y( 2 )"},  # positions, 1-based
    {"u": "exp1.Pdrag", "y": "exp1.Y(2)"},  # with the capture's variable name
], ids=["block", "path", "position", "prefixed"])
def test_a_capture_read_by_name_equals_the_same_data_as_csv(files, cols):
    cap = read_table(files / "cap.mat", columns=cols)
    csv = read_table(files / "same.csv", columns={"u": "u", "y": "y"}, time="t")
    for c in ("t", "u", "y"):
        np.testing.assert_array_equal(cap[c].to_numpy(), csv[c].to_numpy())
    assert cap.attrs["dt"] == csv.attrs["dt"]
    assert cap.attrs["names"]["u"] == "Pdrag" and cap.attrs["names"]["y"] == "Sensor"


def test_time_axis_from_x_or_the_sampling_period(tmp_path):
    t, u, y, f = _signals(500)
    scipy.io.savemat(tmp_path / "nox.mat", {"r": _capture(t, [u, y], with_x=False,
                                                          period=2.5e-4)})
    df = read_table(tmp_path / "nox.mat", columns={"u": "Pdrag"})
    np.testing.assert_allclose(df["t"].to_numpy(), np.arange(500) * 2.5e-4, rtol=0, atol=0)
    assert df.attrs["dt"] == pytest.approx(2.5e-4, rel=1e-12)
    # --sample-rate overrides; --time X names the time axis explicitly
    assert read_table(tmp_path / "nox.mat", columns={"u": "Pdrag"},
                      sample_rate=1000).attrs["dt"] == pytest.approx(1e-3)
    scipy.io.savemat(tmp_path / "x.mat", {"r": _capture(t, [u, y])})
    np.testing.assert_array_equal(
        read_table(tmp_path / "x.mat", columns={"u": "Pdrag"}, time="X")["t"].to_numpy(), t)


def test_names_as_char_matrices_and_several_captures(tmp_path):
    t, u, y, f = _signals(200)
    # a Name saved as a padded two-row char matrix, as some exports do
    two_rows = np.array(['"Model Root"/  ', '"Pdrag"/"In1"'])
    a = _capture(t, [u, y], names=[two_rows, NAMES[1]])
    b = _capture(t, [y, u])
    scipy.io.savemat(tmp_path / "two.mat", {"run1": a, "run2": b})
    with pytest.raises(DataError, match=r"2 dSPACE captures \(run1, run2\); prefix"):
        read_table(tmp_path / "two.mat", columns={"u": "Pdrag"})
    df = read_table(tmp_path / "two.mat", columns={"u": "run1.Pdrag", "y": "run2.Pdrag"})
    np.testing.assert_array_equal(df["u"].to_numpy(), u)
    np.testing.assert_array_equal(df["y"].to_numpy(), y)


@pytest.mark.parametrize("sel, pattern", [
    ("Nope", r"'Nope' not found in the dSPACE capture 'exp1'; its signals .*Y\(1\) Model "
             r"Root/Pdrag/In1; Y\(2\) Model Root/Sensor/Out1; Y\(3\) Model Root/Fload/In1"),
    ("In1", r"names 2 signals .*Y\(1\) Model Root/Pdrag/In1, Y\(3\) Model Root/Fload/In1"),
    ("Y(4)", r"has 3 signals, Y\(1\)..Y\(3\) \(1-based"),
    ("Y(0)", r"has 3 signals"),
    (2, r"chosen by block name, full path or position Y\(i\)"),
])
def test_a_wrong_choice_lists_the_signals(files, sel, pattern):
    with pytest.raises(DataError, match=pattern):
        read_table(files / "cap.mat", columns={"u": sel})


def test_cli_identify_predict_compare_read_the_capture_as_the_csv(files):
    run = CliRunner()
    outs = {}
    for name, data, cols in (("mat", "cap.mat", ["--input", "Pdrag", "--output", "Y(2)"]),
                             ("csv", "same.csv", ["--input", "u", "--output", "y", "--time",
                                                  "t"])):
        res = run.invoke(app, ["identify", "--data", str(files / data), *cols, "--model", "pi",
                               "--operators", "4", "--out", str(files / f"{name}.yaml")])
        assert res.exit_code == 0, res.output
        res = run.invoke(app, ["predict", str(files / f"{name}.yaml"), "--data",
                               str(files / data), *cols[:2], "--out",
                               str(files / f"{name}.csv")])
        assert res.exit_code == 0, res.output
        outs[name] = pd.read_csv(files / f"{name}.csv")
    np.testing.assert_allclose(outs["mat"].iloc[:, -1], outs["csv"].iloc[:, -1], rtol=0,
                               atol=1e-12)
    res = run.invoke(app, ["compare", "--data", str(files / "cap.mat"), "--input", "Pdrag",
                           "--output", "Sensor", "--split", "0.6", "--models", "pi,gpi"])
    assert res.exit_code == 0, res.output
    bad = run.invoke(app, ["identify", "--data", str(files / "cap.mat"), "--input", "Pdarg",
                           "--output", "Sensor", "--model", "pi", "--out",
                           str(files / "bad.yaml")])
    assert bad.exit_code == 2 and "Traceback" not in bad.output
    assert "Y(1) Model Root/Pdrag/In1" in " ".join(bad.output.split())


def test_a_specs_recording_reads_the_capture(files):
    from hystctl.files.recording import read_recording

    rec = read_recording(files / "cap.mat", {"u": "Pdrag", "y": "Y(2)"})
    csv = read_recording(files / "same.csv", {"u": "u", "y": "y"}, time="t")
    np.testing.assert_array_equal(rec.columns["u"], csv.columns["u"])
    assert rec.dt == csv.dt


def test_import_reads_a_capture_as_the_csv(tmp_path):
    """``hystctl import``: a response captured by ControlDesk scores as the same CSV (the
    slowest test here: ``import`` needs a tracked run to import into)."""
    import json

    from hystctl.plants import DEATwin

    spec = ("experiment: ff-export\nplant: {kind: dea_twin}\nseed: 5\ndt: 0.001\n"
            "model: {kind: mpim, direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], "
            "weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435], "
            "poly: [-0.2657, 2.1901, 0.0012]}\ncontroller: {kind: feedforward}\n"
            "reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, "
            "frequency: 1.0}\ncycles: 2\n")
    (tmp_path / "ff.yaml").write_text(spec)
    run = CliRunner()
    res = run.invoke(app, ["track", str(tmp_path / "ff.yaml"), "--out", str(tmp_path / "out"),
                           "--jobs", "1", "--quiet", "--export", "csv"])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "out" / "000"
    u = pd.read_csv(folder / "waveform.csv")["u"].to_numpy()
    y, _ = DEATwin().respond(u, 0.001, seed=json.loads((folder / "meta.json").read_text())
                             ["seed"])
    lag = 4
    t = (np.arange(u.size + lag) - lag) * 0.001
    ym = np.concatenate([np.zeros(lag), y])
    pd.DataFrame({"time": t, "disp": ym}).to_csv(tmp_path / "rec.csv", index=False)
    scipy.io.savemat(tmp_path / "rec.mat",
                     {"capture": _capture(t, [ym], names=['"Model Root"/"Sen\nsor"/"Out1"'])})
    scores = {}
    for name, extra in (("csv", ["--data", str(tmp_path / "rec.csv"), "--output", "disp",
                                 "--time", "time"]),
                        ("mat", ["--data", str(tmp_path / "rec.mat"), "--output", "Sensor"])):
        res = run.invoke(app, ["import", str(folder), *extra, "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
        scores[name] = json.loads((tmp_path / name / "000" / "meta.json").read_text())["score"]
    assert scores["mat"] == scores["csv"]
