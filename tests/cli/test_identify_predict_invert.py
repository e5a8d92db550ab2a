"""The hystctl command end to end: identify / predict / invert on data/, and every bad input.

References are independent of the code under test: the published tables (DEA Table I, piezo
Table 2) typed in here, a plain-Python play operator, and inverse(forward) = identity.
"""

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hystctl.cli import app

# DEA paper, Table I (y -> V, normalized): r_i, a_i and g1, g2, g3
T1_R = [0.0, 0.1, 0.2, 0.4, 0.9]
T1_A = [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
T1_G = [-0.2657, 2.1901, 0.0012]
# piezo paper, Table 2, classical PI (u [V] -> z)
T2_R = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0]
T2_W = [0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367]


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def play_by_hand(u, r, w):
    """Weighted symmetric plays (piezo eqs. 4-5), zero initial state, one sample at a time."""
    p = [0.0] * len(r)
    out = []
    for x in u:
        acc = 0.0
        for i in range(len(r)):
            p[i] = max(x - r[i], min(x + r[i], p[i]))
            acc += w[i] * p[i]
        out.append(acc)
    return np.array(out)


@pytest.fixture(scope="module")
def pi_model_file(tmp_path_factory, data_dir):
    out = tmp_path_factory.mktemp("pi") / "pi.yaml"
    res = run("identify", "--data", data_dir / "piezo_multiloop.mat", "--input", "u",
              "--output", "z", "--model", "pi", "--thresholds", ",".join(map(str, T2_R)),
              "--input-unit", "V", "--output-unit", "um",
              "--validate", data_dir / "piezo_validation.csv", "--out", out)
    assert res.exit_code == 0, res.output
    return out


def test_identify_mpim_reproduces_table_i(tmp_path, data_dir):
    out = tmp_path / "dea.yaml"
    res = run("identify", "--data", data_dir / "dea_staircase.csv", "--input", "y", "--output",
              "V", "--model", "mpim", "--thresholds", "0,0.1,0.2,0.4,0.9", "--direction",
              "inverse", "--validate", data_dir / "dea_validation.csv", "--out", out)
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load(out.read_text())
    assert doc["kind"] == "mpim" and doc["direction"] == "inverse"
    assert doc["input"]["name"] == "y" and doc["output"]["name"] == "V"
    np.testing.assert_allclose(doc["thresholds"], T1_R, rtol=0, atol=0)
    g1, g2_a1, g3 = doc["poly"]
    # noise-free data from the exact inverse: the table comes back to ~1e-12
    assert g1 == pytest.approx(T1_G[0], abs=1e-9)
    assert g3 == pytest.approx(T1_G[2], abs=1e-9)
    assert g2_a1 == pytest.approx(T1_G[1] + T1_A[0], abs=1e-9)  # the identifiable sum 1.4658
    np.testing.assert_allclose(doc["weights"][1:], T1_A[1:], rtol=0, atol=1e-9)
    fit = doc["fit"]
    assert fit["data"] == {"file": str(data_dir / "dea_staircase.csv"), "input": "y",
                           "output": "V", "read_as": {"decimal": ".", "delimiter": ","}}
    assert fit["validation"]["file"] == str(data_dir / "dea_validation.csv")
    assert fit["rms_pct"] < 1e-9 and fit["validation"]["max_pct"] < 1e-9
    assert fit["n_samples"] == 5000
    # the printed table shows the fit and the held-out errors
    assert "identification" in res.output and "held out" in res.output
    assert "-0.2657" in res.output and "1.4658" in res.output


def test_identify_pi_from_mat_reproduces_table_2(pi_model_file):
    doc = yaml.safe_load(pi_model_file.read_text())
    np.testing.assert_allclose(doc["weights"], T2_W, rtol=0, atol=1e-9)
    assert doc["bias"] == pytest.approx(0.0, abs=1e-9)
    assert doc["input"] == {"name": "u", "unit": "V"}
    assert doc["output"] == {"name": "z", "unit": "um"}
    assert doc["fit"]["validation"]["rms_pct"] < 1e-9


def test_predict_equals_model_maths(tmp_path, data_dir, pi_model_file):
    out = tmp_path / "pred.csv"
    res = run("predict", pi_model_file, "--data", data_dir / "piezo_validation.csv", "--input",
              "u", "--time", "t", "--output", "z", "--out", out)
    assert res.exit_code == 0, res.output
    pred = pd.read_csv(out)
    assert list(pred.columns) == ["t", "u", "z_pred"]
    src = pd.read_csv(data_dir / "piezo_validation.csv")
    np.testing.assert_array_equal(pred["t"], src["t"])
    np.testing.assert_array_equal(pred["u"], src["u"])
    np.testing.assert_allclose(pred["z_pred"], play_by_hand(src["u"], T2_R, T2_W),
                               rtol=0, atol=1e-9)
    assert "rms" in res.output


def test_predict_to_stdout_and_sample_rate(data_dir, pi_model_file):
    res = run("predict", pi_model_file, "--data", data_dir / "piezo_multiloop.csv", "--input",
              "1", "--sample-rate", "10000")
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0] == "t,u,z_pred" and len(lines) == 3002
    t, u, z = map(float, lines[1001].split(","))
    assert t == pytest.approx(0.1, abs=1e-12)
    assert u == pytest.approx(50 * math.sin(10 * math.pi * 0.1), abs=1e-9)


def test_invert_pi_composes_to_identity(tmp_path, pi_model_file):
    out = tmp_path / "inv.yaml"
    res = run("invert", pi_model_file, "--out", out)
    assert res.exit_code == 0, res.output
    from hystctl.files.modelfile import load_model

    fwd, inv = load_model(pi_model_file), load_model(out)
    assert inv.kind == "pi" and inv.direction == "inverse"
    assert inv.input.name == "z" and inv.output.name == "u"
    # forward(inverse(z)) on the piezo paper's triangle reference (10 -> 46 -> 10 um)
    t = np.arange(1501) * 1e-4
    z = np.where(t <= 0.075, 480 * t + 10, -480 * t + 82)
    u, _ = inv.predict(z)
    np.testing.assert_allclose(fwd.predict(u)[0], z, rtol=0, atol=1e-9)
    # and inverse(forward(u)) on the multi-loop voltage
    tt = np.arange(3001) * 1e-4
    uu = np.select([tt <= 0.1, tt <= 0.2], [50 * np.sin(10 * np.pi * tt),
                                            30 * np.sin(10 * np.pi * (tt - 0.1))],
                   20 * np.sin(10 * np.pi * (tt - 0.2)))
    np.testing.assert_allclose(inv.predict(fwd.predict(uu)[0])[0], uu, rtol=0, atol=1e-9)


def mpim_by_hand(y, r, a, g):
    """DEA eq. 4 with one-sided plays (eq. 3), zero initial state, one sample at a time."""
    f = [0.0] * len(r)
    out = []
    for x in y:
        acc = g[0] * x**3 + g[1] * x + g[2]
        for i in range(len(r)):
            f[i] = max(x - r[i], min(x, f[i]))
            acc += a[i] * f[i]
        out.append(acc)
    return np.array(out)


def test_invert_mpim_then_predict_with_the_inverse(tmp_path, data_dir):
    dea = tmp_path / "dea.yaml"
    res = run("identify", "--data", data_dir / "dea_staircase.csv", "--input", "y", "--output",
              "V", "--model", "mpim", "--thresholds", "0,0.1,0.2,0.4,0.9", "--out", dea)
    assert res.exit_code == 0, res.output
    inv = tmp_path / "inv.yaml"
    res = run("invert", dea, "--out", inv, "--input-range", "0,1.1")
    assert res.exit_code == 0, res.output
    assert yaml.safe_load(inv.read_text())["kind"] == "inverse"
    pred = tmp_path / "y.csv"
    res = run("predict", inv, "--data", data_dir / "dea_validation.csv", "--input", "V",
              "--time", "t", "--out", pred)
    assert res.exit_code == 0, res.output
    p = pd.read_csv(pred)
    src = pd.read_csv(data_dir / "dea_validation.csv")
    # the inverse's displacement, put through Table I by hand, gives back the voltage
    np.testing.assert_allclose(mpim_by_hand(p["y_pred"], T1_R, T1_A, T1_G), src["V"],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(p["y_pred"], src["y"], rtol=0, atol=1e-9)


def test_subprocess_identify_and_version(tmp_path, data_dir, hystctl_exe):
    v = subprocess.run([hystctl_exe, "--version"], capture_output=True, text=True, timeout=60)
    assert v.returncode == 0 and v.stdout.strip().startswith("hystctl ")
    out = tmp_path / "pi.yaml"
    p = subprocess.run(
        [hystctl_exe, "identify", "--data", data_dir / "piezo_multiloop.csv", "--input", "u",
         "--output", "z", "--model", "pi", "--thresholds", "0,5,10,15,20,25,45", "--out", out],
        capture_output=True, text=True, timeout=120,
    )
    assert p.returncode == 0, p.stderr
    np.testing.assert_allclose(yaml.safe_load(out.read_text())["weights"], T2_W, atol=1e-9)
    bad = subprocess.run(
        [hystctl_exe, "predict", out, "--data", data_dir / "piezo_multiloop.csv", "--input",
         "volts", "--out", tmp_path / "p.csv"],
        capture_output=True, text=True, timeout=120,
    )
    assert bad.returncode == 2
    assert "column 'volts' not found" in bad.stderr and "Traceback" not in bad.stderr + bad.stdout
    assert bad.stderr.count("\n") == 1  # one line
    assert not (tmp_path / "p.csv").exists()


def test_help_does_not_import_the_heavy_stack():
    code = ("import sys, hystctl.cli; heavy = [m for m in ('numpy', 'numba', 'scipy', 'pandas', "
            "'matplotlib') if m in sys.modules]; print(heavy)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "[]"


# -- every bad input: exit code 2, one message naming what is wrong, no traceback, no --out --
GOOD_MODEL = "kind: pi\nthresholds: [0.0, 1.0]\nweights: [1.0, 0.5]\n"


@pytest.fixture
def bad_dir(tmp_path, monkeypatch):
    """A folder with bad inputs; relative names keep the messages short (no wrapping)."""
    monkeypatch.chdir(tmp_path)
    rows = "\n".join(f"{0.01 * k},{math.sin(k / 5)},{math.sin(k / 5 - 0.3)}" for k in range(40))
    (tmp_path / "ok.csv").write_text("t,u,y\n" + rows + "\n")
    (tmp_path / "text.csv").write_text("t,u,y\n0,1,2\n0.01,abc,3\n" + rows + "\n")
    (tmp_path / "nan.csv").write_text("t,u,y\n0,1,2\n0.01,2,nan\n" + rows + "\n")
    (tmp_path / "few.csv").write_text("t,u,y\n0,1,2\n0.01,2,3\n")
    (tmp_path / "time.csv").write_text("t,u,y\n0,1,2\n0.02,2,3\n0.01,3,4\n" + rows + "\n")
    (tmp_path / "bin.csv").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "folder.csv").mkdir()
    jit = "\n".join(f"{0.01 * k + 0.004 * (k % 2)},{math.sin(k / 5)},{k}" for k in range(40))
    (tmp_path / "jitter.csv").write_text("t,u,y\n" + jit + "\n")
    (tmp_path / "tablei.yaml").write_text(
        f"kind: mpim\nthresholds: {T1_R}\nweights: {T1_A}\npoly: {T1_G}\n"
    )
    (tmp_path / "comma.csv").write_text(  # decimal commas, ';' between fields
        "t;u;y\n" + "".join(f"{0.01 * k:.2f};{math.sin(k / 5):.4f};{k}\n".replace(".", ",")
                            for k in range(40)))
    (tmp_path / "semi.csv").write_text("0,0;0,0\n0,1;1,5\n" * 20)  # headerless
    huge = "\n".join(f"{0.01 * k},{1e308 if k == 5 else math.sin(k / 5)},{math.cos(k / 5)}"
                     for k in range(40))  # once a LinAlgError traceback
    (tmp_path / "huge.csv").write_text("t,u,y\n" + huge + "\n")
    import scipy.io

    scipy.io.savemat(tmp_path / "rec.mat", {"u": np.sin(np.arange(40) / 5.0),
                                            "M": np.ones((40, 3))})
    (tmp_path / "ok.yaml").write_text(GOOD_MODEL)
    (tmp_path / "missing.yaml").write_text("kind: pi\nthresholds: [0.0, 1.0]\n")
    (tmp_path / "extra.yaml").write_text(GOOD_MODEL + "gain: 3\n")
    (tmp_path / "noninv.yaml").write_text(
        "kind: pi\nthresholds: [0.0, 1.0]\nweights: [1.0, -2.0]\n"
    )
    return tmp_path


IDENT = ["identify", "--input", "u", "--output", "y", "--model", "pi", "--operators", "3"]
BAD = [
    ("missing data file", [*IDENT, "--data", "nope.csv"], ["--data", "nope.csv"]),
    ("data is a folder", [*IDENT, "--data", "folder.csv"], ["--data", "folder.csv"]),
    ("binary data", [*IDENT, "--data", "bin.csv"], ["bin.csv", "cannot read"]),
    ("unknown column", ["identify", "--data", "ok.csv", "--input", "volt", "--output", "y",
                        "--model", "pi"], ["ok.csv", "--input column 'volt' not found",
                                           "'t', 'u', 'y'"]),
    ("column index out of range", [*IDENT[:4], "7", *IDENT[5:], "--data", "ok.csv"],
     ["ok.csv", "--output column index 7"]),
    ("rdpi with jittery time", ["identify", "--data", "jitter.csv", "--input", "u", "--output",
                                "y", "--model", "rdpi", "--time", "t"],
     ["--time", "jitter.csv", "uniform"]),
    ("mpim folds on the range", ["invert", "tablei.yaml", "--input-range", "0,1.5"],
     ["tablei.yaml: cannot invert", "1.5"]),
    ("non-numeric", [*IDENT, "--data", "text.csv"], ["text.csv:3", "'u'", "'abc'"]),
    ("NaN", [*IDENT, "--data", "nan.csv"], ["nan.csv:3", "'y'", "NaN"]),
    ("too few samples", [*IDENT, "--data", "few.csv"], ["few.csv", "at least 10"]),
    ("non-monotone time", [*IDENT, "--data", "time.csv", "--time", "t"],
     ["time.csv:4", "'t'", "increase"]),
    ("thresholds unsorted", [*IDENT[:-2], "--data", "ok.csv", "--thresholds", "0,0.5,0.2"],
     ["--thresholds", "increasing"]),
    ("thresholds negative", [*IDENT[:-2], "--data", "ok.csv", "--thresholds", "-0.1,0.5"],
     ["--thresholds", ">= 0"]),
    ("thresholds not numbers", [*IDENT[:-2], "--data", "ok.csv", "--thresholds", "0,a"],
     ["--thresholds", "'a'"]),
    ("operators and thresholds", [*IDENT, "--data", "ok.csv", "--thresholds", "0,1"],
     ["--operators and --thresholds"]),
    ("operators zero", [*IDENT[:-1], "0", "--data", "ok.csv"], ["--operators"]),
    ("unknown --model", ["identify", "--data", "ok.csv", "--input", "u", "--output", "y",
                         "--model", "hammerstein"], ["--model", "hammerstein"]),
    ("unknown --method", [*IDENT, "--data", "ok.csv", "--method", "magic"], ["--method"]),
    ("rdpi without sample time", ["identify", "--data", "ok.csv", "--input", "u", "--output",
                                  "y", "--model", "rdpi"], ["--sample-rate", "ok.csv"]),
    ("missing required options", ["identify", "--data", "ok.csv", "--model", "pi"],
     ["--input", "--output", "required"]),
    ("missing validate file", [*IDENT, "--data", "ok.csv", "--validate", "held.csv"],
     ["--validate", "held.csv"]),
    ("bad --sample-rate", [*IDENT, "--data", "ok.csv", "--sample-rate", "-5"],
     ["--sample-rate"]),
    ("model file missing key", ["predict", "missing.yaml", "--data", "ok.csv", "--input", "u"],
     ["missing.yaml", "weights", "missing"]),
    ("model file extra key", ["predict", "extra.yaml", "--data", "ok.csv", "--input", "u"],
     ["extra.yaml:4", "gain", "unknown key"]),
    ("model file absent", ["predict", "none.yaml", "--data", "ok.csv", "--input", "u"],
     ["none.yaml"]),
    ("predict unknown column", ["predict", "ok.yaml", "--data", "ok.csv", "--input", "q"],
     ["ok.csv", "'q' not found"]),
    ("invert extra key", ["invert", "extra.yaml"], ["extra.yaml:4", "gain"]),
    ("not invertible", ["invert", "noninv.yaml"], ["noninv.yaml", "invert"]),
    ("bad --input-range", ["invert", "ok.yaml", "--input-range", "3,1"], ["--input-range"]),
    ("out folder missing", [*IDENT, "--data", "ok.csv", "--out-override", "no/such/m.yaml"],
     ["--out", "no"]),
    # measured data, bad input
    ("decimal commas read as points", [*IDENT, "--data", "comma.csv", "--decimal", "."],
     ["comma.csv:2", "column 'u'", "'0,0000' is not a number", "(--decimal .)",
      "give --decimal ,"]),
    ("warm-up longer than the record", [*IDENT, "--data", "ok.csv", "--time", "t",
                                        "--warmup", "5"],
     ["--warmup", "5 s", "ok.csv", "nothing would be scored"]),
    ("warm-up without a time axis", [*IDENT, "--data", "ok.csv", "--warmup", "0.1"],
     ["--warmup", "--time", "--sample-rate"]),
    ("2-D .mat variable", ["identify", "--data", "rec.mat", "--input", "u", "--output", "M",
                           "--model", "pi", "--operators", "3"],
     ["rec.mat", "variable 'M' has shape (40, 3)", "vector"]),
    ("split out of range", [*IDENT, "--data", "ok.csv", "--split", "1.5"], ["--split", "1.5"]),
    ("window outside the record", [*IDENT, "--data", "ok.csv", "--time", "t", "--start", "9"],
     ["--start/--stop", "ok.csv", "holds 0 sample(s)"]),
    ("estimate without output", ["predict", "ok.yaml", "--data", "ok.csv", "--input", "u",
                                 "--initial-state", "estimate"],
     ["--initial-state estimate", "--output"]),
    ("bad --time-unit", [*IDENT, "--data", "ok.csv", "--time", "t", "--time-unit", "hours"],
     ["--time-unit"]),
    # columns and numbers that once gave tracebacks or silent nonsense
    ("input and output the same column", ["identify", "--data", "ok.csv", "--input", "u",
                                          "--output", "u", "--model", "pi"],
     ["--input and --output", "column 'u'", "ok.csv"]),
    ("input and output the same column by index", ["identify", "--data", "ok.csv", "--input",
                                                   "u", "--output", "1", "--model", "pi"],
     ["--input and --output", "column 'u'"]),
    ("operators above the limit", [*IDENT[:-1], "100000", "--data", "ok.csv"],
     ["--operators", "100000", "limit of 1000"]),
    ("1e308 in the data", [*IDENT, "--data", "huge.csv", "--time", "t"],
     ["huge.csv", "--input column 'u'", "sample 5 (data row 5, t = 0.05 s) is 1e+308",
      "too large"]),
    ("headerless semicolon file read with commas", [*IDENT, "--data", "semi.csv",
                                                     "--delimiter", ","],
     ["semi.csv:1", "duplicate column name", "--delimiter ';' --decimal ','"]),
    ("out is the data file", [*IDENT, "--data", "ok.csv", "--out-override", "ok.csv"],
     ["--out", "ok.csv is the --data file"]),
]


@pytest.mark.parametrize(("case", "args", "needles"), BAD, ids=[b[0] for b in BAD])
def test_bad_input(bad_dir, case, args, needles):
    out = "out.yaml" if args[0] != "predict" else "out.csv"
    if "--out-override" in args:
        i = args.index("--out-override")
        out = args[i + 1]
        args = args[:i] + args[i + 2:]
    res = run(*args, "--out", out)
    assert res.exit_code == 2, (case, res.output)
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    for needle in needles:
        assert needle in res.output, (case, needle, res.output)
    if case == "out is the data file":  # refused before any work: the recording is intact
        assert (bad_dir / "ok.csv").read_text().startswith("t,u,y\n0.0,0.0,")
    else:
        assert not (bad_dir / out).exists()
    assert not list(bad_dir.glob("*.tmp")) and not list(bad_dir.glob(".*.tmp"))
    if "error:" in res.output:  # our own messages: one line on stderr, nothing on stdout
        assert res.stderr.strip().count("\n") == 0 and res.stdout == ""


def test_noninvertible_message_names_the_operator(bad_dir):
    res = run("invert", "noninv.yaml", "--out", "inv.yaml")
    assert res.exit_code == 2
    # cumulative weights 1, -1: the second operator (r = 1) is at fault
    assert "noninv.yaml: cannot invert" in res.output and "operator 2" in res.output
    assert not (bad_dir / "inv.yaml").exists()


def test_identify_spec_mode_without_data_options(bad_dir, monkeypatch):
    (bad_dir / "spec.yaml").write_text("experiments: []\n")
    res = run("identify", "spec.yaml", "--data", "ok.csv")
    assert res.exit_code == 2 and "SPEC and --data" in res.output
    # an installation without hystctl.engine.track: a clear message, not an ImportError traceback
    monkeypatch.setitem(sys.modules, "hystctl.engine.track", None)
    res = run("identify", "spec.yaml")
    assert res.exit_code == 1 and "hystctl.engine.track" in res.output
    assert "Traceback" not in res.output


def test_identify_spec_calls_the_runner(bad_dir, monkeypatch):
    import types
    from pathlib import Path

    from hystctl.identify import fit

    (bad_dir / "spec.yaml").write_text("experiments: []\n")
    calls = []

    def identify_spec(spec, out, **options):  # options: force, on_note
        calls.append((spec, out))
        u = np.sin(np.linspace(0.0, 12.0, 400))
        return fit("pi", u, play_by_hand(u, [0.0, 0.3], [1.0, 0.5]), thresholds=[0.0, 0.3])

    fake = types.ModuleType("hystctl.engine.track")
    fake.identify_spec = identify_spec
    monkeypatch.setitem(sys.modules, "hystctl.engine.track", fake)
    res = run("identify", "spec.yaml", "--out", "runs_here")
    assert res.exit_code == 0, res.output
    assert calls == [(Path("spec.yaml"), Path("runs_here"))]
    assert "identification" in res.output and "0.5" in res.output
