"""Identification specs: recordings listed in a spec give the fit of the same flags.

``hystctl identify SPEC`` and ``hystctl compare SPEC`` on a spec that lists recordings
(each its own file, columns, time axis, warm-up) against ``--data``/``--validate``/
``--warmup`` typed for the same files: the same model and the same errors. One recording is
a dSPACE capture read by block name. A bad spec: one ``file:line: field: message`` per bad
field, exit code 2.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.io
import yaml
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.models.pi import PIModel

DT = 1e-3
TRUE = PIModel(thresholds=np.array([0.0, 0.1, 0.2, 0.3]), weights=np.array([1.0, 0.5, 0.3, 0.2]))
runner = CliRunner()


def _record(f, periods, seed):
    t = np.arange(int(round(periods / f / DT))) * DT
    u = 0.5 - 0.5 * np.cos(2 * np.pi * f * t)
    y, _ = TRUE.predict(u)
    return t, u, y + 1e-3 * np.random.default_rng(seed).standard_normal(t.size)


def _capture(t, u, y):
    """A ControlDesk-layout struct: X the time, Y(1), Y(2) named by block path."""
    sig = np.zeros((1, 2), dtype=[("Name", "O"), ("Data", "O"), ("Unit", "O")])
    sig[0, 0] = ('"Model Root"/"u"/"In1"', u[None, :], "V")
    sig[0, 1] = ('"Model Root"/"y"/"Out1"', y[None, :], "um")
    x = np.zeros((1, 1), dtype=[("Name", "O"), ("Data", "O"), ("Unit", "O")])
    x[0, 0] = ("Time", t[None, :], "s")
    return {"X": x, "Y": sig, "Capture": {"SamplingPeriod": DT}}


@pytest.fixture(scope="module")
def recs(tmp_path_factory):
    d = tmp_path_factory.mktemp("recs")
    t, u, y = _record(2.0, 2, 1)
    pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(d / "a.csv", index=False)
    t, u, y = _record(5.0, 4, 2)
    scipy.io.savemat(d / "b.mat", {"capture": _capture(t, u, y)})
    pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(d / "b.csv", index=False)  # the same
    t, u, y = _record(10.0, 6, 3)
    pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(d / "c.csv", index=False)
    return d


def _ok(args):
    res = runner.invoke(app, args, env={"COLUMNS": "200", "HYSTCTL_NO_FIGURES": "1"})
    assert res.exit_code == 0, res.output
    return res.output


def _spec(d, name, body):
    (d / name).write_text(body, encoding="utf-8")
    return str(d / name)


def _model(path):
    doc = yaml.safe_load(open(path, encoding="utf-8"))
    fit = doc.pop("fit")
    return doc, fit


def test_identify_spec_equals_the_flags(recs):
    spec = _spec(recs, "fit.yaml", (
        "recordings:\n"
        "  - {path: a.csv, u: u, y: y, time: t, warmup: 0.1}\n"
        "  - {path: b.mat, u: u, y: y, time: X, warmup: 0.05}   # dSPACE, by block name\n"
        "validate:\n"
        "  - {path: c.csv, time: t, warmup: 0.02}\n"
        "fit: {kind: rdpi, n_operators: 5}\n"))
    _ok(["identify", spec, "--out", str(recs / "spec.yaml"), "--force"])
    # the flags name one time column for every file: the capture's twin as CSV
    _ok(["identify", "--data", str(recs / "a.csv"), "--data", str(recs / "b.csv"),
         "--validate", str(recs / "c.csv"), "--input", "u", "--output", "y", "--time", "t",
         "--model", "rdpi", "--operators", "5", "--warmup", "0.1", "--warmup", "0.05",
         "--warmup", "0.02", "--out", str(recs / "flags.yaml"), "--force"])
    (m1, f1), (m2, f2) = _model(recs / "spec.yaml"), _model(recs / "flags.yaml")
    assert m1 == m2  # every parameter, bit for bit
    for key in ("rms_pct", "max_pct", "n_samples", "validation"):
        assert f1[key] == f2[key], key
    for a, b in zip(f1["recordings"], f2["recordings"], strict=True):  # b.mat, b.csv
        assert {**a, "name": ""} == {**b, "name": ""}
    # the planted PI has no rate terms; recovered, it predicts the 10 Hz record to noise level
    assert f1["validation"]["rms_pct"] < 0.5


def test_one_recording_with_its_own_state_equals_the_flags(recs):
    spec = _spec(recs, "one.yaml", (
        "recordings:\n"
        "  - {path: a.csv, time: t, warmup: 0.1, initial_state: estimate}\n"
        "validate:\n"
        "  - {path: c.csv, time: t, warmup: 0.02, initial_state: estimate}\n"
        "fit: {kind: pi, thresholds: [0, 0.1, 0.2, 0.3]}\n"))
    _ok(["identify", spec, "--out", str(recs / "one_spec.yaml"), "--force"])
    _ok(["identify", "--data", str(recs / "a.csv"), "--validate", str(recs / "c.csv"),
         "--input", "u", "--output", "y", "--time", "t", "--model", "pi", "--thresholds",
         "0,0.1,0.2,0.3", "--warmup", "0.1", "--warmup", "0.02", "--initial-state",
         "estimate", "--out", str(recs / "one_flags.yaml"), "--force"])
    (m1, f1), (m2, f2) = _model(recs / "one_spec.yaml"), _model(recs / "one_flags.yaml")
    assert m1 == m2
    assert f1["validation"] == f2["validation"] and f1["rms_pct"] == f2["rms_pct"]
    np.testing.assert_allclose(m1["weights"], TRUE.weights, rtol=0.02)  # planted, recovered


def test_compare_spec_equals_the_flags(recs):
    spec = _spec(recs, "cmp.yaml", (
        "recordings:\n"
        "  - {path: a.csv, time: t, warmup: 0.02}\n"
        "  - {path: b.mat, time: X, warmup: 0.02}\n"
        "validate:\n"
        "  - {path: c.csv, time: t, warmup: 0.02}\n"
        "compare: {models: [rdpi, mpim]}\n"))  # --warmup: every recording's, training too
    _ok(["compare", spec, "--out", str(recs / "cmp_spec")])
    _ok(["compare", "--data", str(recs / "a.csv"), "--data", str(recs / "b.csv"),
         "--validate", str(recs / "c.csv"), "--input", "u", "--output", "y", "--time", "t",
         "--warmup", "0.02", "--models", "rdpi,mpim", "--out", str(recs / "cmp_flags")])
    a = pd.read_csv(recs / "cmp_spec" / "compare.csv").drop(columns="fit_seconds")
    b = pd.read_csv(recs / "cmp_flags" / "compare.csv").drop(columns="fit_seconds")
    pd.testing.assert_frame_equal(a, b)
    assert "pi (reference)" in set(a["family"])  # the static PI scored beside them


def test_a_bad_spec_gets_one_line_per_bad_field(recs):
    spec = _spec(recs, "bad.yaml", (
        "recordings:\n"
        "  - {path: a.csv, time: t, warmup: -1}\n"
        "  - {path: a.csv, initial_state: rest, sample_rat: 3}\n"
        "validate:\n"
        "  - {path: c.csv, decimal: ';'}\n"
        "fit: {kind: pi}\n"))
    res = runner.invoke(app, ["identify", spec, "--out", str(recs / "x.yaml")])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.replace("error: ", "").splitlines() if ln.strip()]
    assert [ln.split(": ")[1] for ln in lines] == [
        "recordings.0.warmup", "recordings.1.initial_state", "recordings.1.sample_rat",
        "validate.0.decimal"]
    assert [ln.split(": ")[0].rsplit(":", 1)[1] for ln in lines] == ["2", "3", "3", "5"]
    assert "'zero', 'input' or 'estimate'" in lines[1] and "unknown key" in lines[2]


@pytest.mark.parametrize("body, where, words", [
    ("recordings:\n  - {path: nope.csv}\nfit: {kind: pi}\n", ":2: recordings.0.path",
     ["no such file", "spec's folder"]),
    ("recordings:\n  - path: b.mat\n    u: Pdrag\n    time: X\nfit: {kind: pi}\n",
     ":3: recordings.0.u", ["'Pdrag' not found", "Model Root/u/In1", "Y(2)"]),
    ("recordings:\n  - {path: a.csv}\nfit: {kind: rdpi}\n", ":2: recordings.0",
     ["sample time", "time: COLUMN"]),
    ("recordings:\n  - {path: a.csv, time: t, warmup: 5}\nfit: {kind: pi}\n",
     ":2: recordings.0.warmup", ["not shorter"]),
    ("recordings:\n  - {path: a.csv}\nfit:\n  kind: pix\n", ":4: fit.kind",
     ["valid: pi, mpim"]),
])
def test_a_bad_recording_is_named_where_it_is(recs, body, where, words):
    spec = _spec(recs, "bad1.yaml", body)
    res = runner.invoke(app, ["identify", spec, "--out", str(recs / "x.yaml")])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert where in res.output and all(w in res.output for w in words), res.output
    assert not (recs / "x.yaml").exists()


def test_rate_ridge_in_the_spec_equals_the_flag_and_a_bad_one_is_located(recs):
    body = ("recordings:\n"
            "  - {path: a.csv, u: u, y: y, time: t}\n"
            "  - {path: b.csv, u: u, y: y, time: t}\n"
            "fit: {kind: rdpi, n_operators: 5, rate_ridge: RIDGE}\n")
    spec = _spec(recs, "ridge.yaml", body.replace("RIDGE", "0.001"))
    _ok(["identify", spec, "--out", str(recs / "ridge_spec.yaml"), "--force"])
    _ok(["identify", "--data", str(recs / "a.csv"), "--data", str(recs / "b.csv"), "--input",
         "u", "--output", "y", "--time", "t", "--model", "rdpi", "--operators", "5",
         "--rate-ridge", "1e-3", "--out", str(recs / "ridge_flags.yaml"), "--force"])
    (m1, _), (m2, _) = _model(recs / "ridge_spec.yaml"), _model(recs / "ridge_flags.yaml")
    assert m1 == m2 and "given ridge" in m1["notes"]
    spec = _spec(recs, "ridge_bad.yaml", body.replace("RIDGE", "-1"))
    res = runner.invoke(app, ["identify", spec, "--out", str(recs / "x.yaml")],
                        env={"COLUMNS": "200"})
    assert res.exit_code == 2 and "ridge_bad.yaml:4: fit.rate_ridge: -1" in res.output, \
        res.output
