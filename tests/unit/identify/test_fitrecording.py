"""fit_recording: the held-out errors against the model run by hand, one function for every caller.

References: the planted PI model and its plays transcribed in plain Python
(``support.reference.plain_pi``), the errors recomputed with numpy from their definition (% of
the measured output's peak-to-peak range), the split sample found by a loop over the times.
"""

import numpy as np
import pytest
import yaml
from support.reference import plain_pi, plain_rdpi, reversal_input
from typer.testing import CliRunner

import hystctl
from hystctl.cli import app
from hystctl.errors import InputError
from hystctl.identify import Recording, fit_recording
from hystctl.identify.fitrecording import split_index

R = [0.0, 0.25, 0.5, 0.9]
W = [0.8, 0.4, -0.15, 0.3]
DT = 0.01


def _recording(seed, n_reversals=40, noise=0.01, warmup=0, name=""):
    u = reversal_input(seed, -1.0, 1.0, n_reversals=n_reversals)
    y = plain_pi(u, R, W) + noise * np.random.default_rng(seed + 100).standard_normal(u.size)
    t = DT * np.arange(u.size)
    return Recording(u, y, DT, warmup, "zero", name, t=t)


def _errors(y, y_hat):
    e = np.abs(y - y_hat)
    span = y.max() - y.min()
    return {"rms_pct": 100 * np.sqrt(np.mean(e**2)) / span, "max_pct": 100 * e.max() / span}


def test_split_is_held_out_from_the_state_the_training_samples_leave():
    rec = _recording(1)
    fitted = fit_recording("pi", rec, split=0.6, thresholds=R)
    cut = fitted.cut
    # the first sample at or after 60 % of the record's duration
    t = rec.t
    assert cut == next(k for k in range(t.size) if t[k] >= t[0] + 0.6 * (t[-1] - t[0]))
    w = fitted.result.model_.weights
    assert np.allclose(w, W, atol=0.01)  # planted weights, under 1 % noise
    # the fitted model run by hand over the whole record from zero: the training samples are
    # the held-out part's history
    m = fitted.result.model_
    y_hat = plain_pi(rec.u, R, w, bias=m.bias, input_bias=m.input_bias)
    ref = _errors(rec.y[cut:], y_hat[cut:])
    split = fitted.block["split"]
    assert split["first"] == cut and split["n"] == rec.u.size - cut
    assert split["t_first"] == pytest.approx(t[cut], rel=1e-15)
    for k in ref:
        assert split[k] == pytest.approx(ref[k], rel=1e-9)
    assert [s.label for s in fitted.scored] == ["identification", "held out (split)"]
    assert (fitted.scored[0].first, fitted.scored[0].last) == (0, cut - 1)


def test_validation_recordings_run_from_their_own_state_after_their_warm_up():
    rec = _recording(2)
    held = [_recording(3, warmup=50, name="a.csv"), _recording(4, n_reversals=20, name="b.csv")]
    fitted = fit_recording("pi", rec, validate=held, thresholds=R, source={"file": "x.csv"})
    m = fitted.result.model_
    val = fitted.block["validation"]
    assert fitted.block["data"] == {"file": "x.csv"}
    ys, yhs = [], []
    for h, entry in zip(held, val["recordings"], strict=True):
        y_hat = plain_pi(h.u, R, m.weights, bias=m.bias, input_bias=m.input_bias)[h.warmup:]
        ref = _errors(h.y[h.warmup:], y_hat)
        assert entry["file"] == h.name and entry["first_scored"] == h.warmup
        for k in ref:
            assert entry[k] == pytest.approx(ref[k], rel=1e-9)
        ys.append(h.y[h.warmup:])
        yhs.append(y_hat)
    overall = _errors(np.concatenate(ys), np.concatenate(yhs))  # % of the joint range
    for k in overall:
        assert val[k] == pytest.approx(overall[k], rel=1e-9)
    assert [s.label for s in fitted.scored][1:] == ["held out (a.csv)", "held out (b.csv)",
                                                    "held out (all files)"]


def test_python_api_and_command_line_fit_the_same_model(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rec = _recording(5)
    np.savetxt("rec.csv", np.column_stack([rec.t, rec.u, rec.y]), delimiter=",",
               header="t,u,y", comments="", fmt="%.17g")
    res = CliRunner().invoke(app, ["identify", "--data", "rec.csv", "--input", "u", "--output",
                                   "y", "--time", "t", "--model", "pi", "--thresholds",
                                   ",".join(map(str, R)), "--split", "0.7", "--out", "m.yaml",
                                   "--no-figures"])
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load(open("m.yaml"))
    m = hystctl.fit(rec.u, rec.y, model="pi", thresholds=R, dt=DT)
    cut = doc["fit"]["split"]["first"]
    m_train = hystctl.fit(rec.u[:cut], rec.y[:cut], model="pi", thresholds=R, dt=DT)
    assert np.array_equal(doc["weights"], m_train.model.weights)  # the same function
    assert not np.array_equal(doc["weights"], m.model.weights)  # held-out samples not fitted
    ref = _errors(rec.y[cut:], plain_pi(rec.u, R, doc["weights"], bias=doc["bias"],
                                          input_bias=doc.get("input_bias", 0.0))[cut:])
    assert doc["fit"]["split"]["rms_pct"] == pytest.approx(ref["rms_pct"], rel=1e-9)


def test_operator_limit_holds_for_every_family_and_names_the_callers_option():
    rec = _recording(6, n_reversals=5)
    for kind in ("pi", "gpi", "preisach"):
        with pytest.raises(InputError, match=r"^n_operators: 100000 operators is above the "
                                             r"fit's limit of 1000"):
            fit_recording(kind, rec, n_operators=100000)
    with pytest.raises(InputError, match=r"^--operators: 100000 operators is above"):
        fit_recording("gpi", rec, n_operators=100000, labels={"n_operators": "--operators:"})
    with pytest.raises(InputError, match=r"^thresholds: 1001 operators is above"):
        fit_recording("pi", [rec, rec], thresholds=np.linspace(0, 1, 1001))


def test_split_index_by_time_and_by_samples():
    t = np.array([0.0, 0.1, 0.15, 0.2, 0.7, 1.0])  # uneven: the split is by time
    assert split_index(t.size, 0.5, t=t) == 4  # first t >= 0.5
    assert split_index(10, 0.34) == 3  # no time axis: round(0.34 * 10)
    with pytest.raises(InputError, match=r"^--split: 0.05 of rec.csv leaves no training"):
        split_index(t.size, 0.05, t=t, warmup=1, name="rec.csv", label="--split")
    with pytest.raises(InputError, match=r"^split: must be a fraction between 0 and 1"):
        split_index(t.size, 1.0, t=t)


# -- never worse than the simplest model, silently ---------------------------------------
K = [0.004, 0.002, 0.0, -0.001]  # planted rate slopes of an RDPI (eq. 6), s per input unit


def _rdpi_recording(seed, per_unit, name, noise=0.002):
    u = reversal_input(seed, -1.0, 1.0, n_reversals=40, per_unit=per_unit)
    y = plain_rdpi(u, R, K, W, 0.0, DT) + noise * np.random.default_rng(seed).standard_normal(
        u.size)
    return Recording(u, y, DT, 0, "zero", name, t=DT * np.arange(u.size))


def _pi_by_hand(train, held):
    """The static PI on the same samples, fitted by least squares on plain-Python plays and
    scored on ``held`` with numpy (independent of fit_recording)."""
    def plays(u):
        return np.column_stack([plain_pi(u, R, np.eye(len(R))[i]) for i in range(len(R))])
    X = np.vstack([np.column_stack([plays(r.u), np.ones(r.u.size)]) for r in train])
    y = np.concatenate([r.y for r in train])
    theta = np.linalg.lstsq(X, y, rcond=None)[0]
    y_hat = plays(held.u) @ theta[:-1] + theta[-1]
    return _errors(held.y, y_hat)["rms_pct"]


def test_rate_terms_that_generalize_are_not_warned_and_the_pi_is_beside_them():
    a, b, held = (_rdpi_recording(1, 40.0, "a"), _rdpi_recording(3, 20.0, "b"),
                  _rdpi_recording(2, 8.0, "held"))
    fitted = fit_recording("rdpi", [a, b], validate=[held], thresholds=R)
    v = fitted.block["validation"]
    assert v["pi_rms_pct"] == pytest.approx(_pi_by_hand([a, b], held), rel=1e-6)
    assert v["rms_pct"] < 0.1 * v["pi_rms_pct"]  # the planted rate terms predict 5x the rate
    assert fitted.warnings == []


def test_a_fit_that_generalizes_worse_than_the_pi_says_so():
    # the identification record carries a rate-correlated artifact the held-out one lacks:
    # the RDPI fits it as rate terms, which then predict the held-out record worse than a PI
    u = reversal_input(1, -1.0, 1.0, n_reversals=40, per_unit=40.0)
    y = plain_pi(u, R, W) + 0.02 * np.abs(np.gradient(u, DT)) * np.sign(u)
    train = Recording(u, y, DT, 0, "zero", "train", t=DT * np.arange(u.size))
    u2 = reversal_input(2, -1.0, 1.0, n_reversals=40, per_unit=8.0)
    held = Recording(u2, plain_pi(u2, R, W), DT, 0, "zero", "held", t=DT * np.arange(u2.size))
    fitted = fit_recording("rdpi", train, validate=[held], thresholds=R)
    v = fitted.block["validation"]
    pi = _pi_by_hand([train], held)
    assert v["pi_rms_pct"] == pytest.approx(pi, rel=1e-6) and v["rms_pct"] > pi
    (w,) = fitted.warnings
    assert w.startswith("held out (held): the rdpi model's rms error") and "static PI's" in w
    assert fitted.block["warnings"] == [w]
    # a PI fit has no PI beside it
    assert "pi_rms_pct" not in fit_recording("pi", train, validate=[held],
                                             thresholds=R).block["validation"]


def test_identify_prints_the_warning_and_writes_the_model(tmp_path):
    u = reversal_input(1, -1.0, 1.0, n_reversals=40, per_unit=40.0)
    y = plain_pi(u, R, W) + 0.02 * np.abs(np.gradient(u, DT)) * np.sign(u)
    u2 = reversal_input(2, -1.0, 1.0, n_reversals=40, per_unit=8.0)
    for name, (uu, yy) in {"train": (u, y), "held": (u2, plain_pi(u2, R, W))}.items():
        t = DT * np.arange(uu.size)
        (tmp_path / f"{name}.csv").write_text("t,u,y\n" + "\n".join(
            f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), uu.tolist(), yy.tolist(),
                                                   strict=True)) + "\n")
    res = CliRunner().invoke(app, [
        "identify", "--data", str(tmp_path / "train.csv"), "--validate",
        str(tmp_path / "held.csv"), "--input", "u", "--output", "y", "--time", "t",
        "--model", "rdpi", "--thresholds", ",".join(map(str, R)), "--no-figures",
        "--out", str(tmp_path / "m.yaml")])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "warning: held out (" in text and "above the static PI's" in text
    block = yaml.safe_load((tmp_path / "m.yaml").read_text())["fit"]
    assert block["validation"]["pi_rms_pct"] < block["validation"]["rms_pct"]
    assert any("static PI's" in w for w in block["warnings"])
