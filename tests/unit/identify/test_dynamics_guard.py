"""Hammerstein dynamics that never make things worse, on a 10 kHz piezo-twin recording
(amplifier lag, mode, sensor noise, a noisy voltage monitor, a capture that starts
mid-stroke): stable and smooth fits, a dynamic model worse than its static part refused,
--dynamics auto choosing on held-out data, compare ranking hammerstein and rdpi beside the
static families."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import DataError
from hystctl.identify.hammerstein import check_not_worse, polystab, ridge_gcv

DT = 1e-4


def _recording(f, seconds, seed, cut=0.1):
    """The twin at 10 kHz driven 5..95 V at ``f`` Hz; the capture starts ``cut`` s into it.

    A stage whose static hysteresis a PI model can represent (the twin's ``table2_pi`` mode:
    Table 2's PI) behind an amplifier rolling off at 150 Hz (1.1 ms of lag), with the twin's
    mode and sensor noise: its error is the dynamics a Hammerstein model must capture. (The
    default twin's Preisach density and 406 Hz amplifier leave a static PI a 3 % error that
    no linear dynamics removes.)
    """
    from hystctl.plants.piezo_twin import PiezoTwin

    t = np.arange(int(round((seconds + cut) / DT))) * DT
    u = 50 + 45 * np.sin(2 * np.pi * f * t)
    y, _ = PiezoTwin(hysteresis="table2_pi", amp_hz=150.0).respond(u, DT, seed=seed)
    k = int(round(cut / DT))
    monitor = u + 0.05 * np.random.default_rng(100 + seed).standard_normal(u.size)
    return pd.DataFrame({"t": t[k:] - t[k], "u": monitor[k:], "y": y[k:, 0]})


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    d = tmp_path_factory.mktemp("piezo10k")
    for f, s, seed in ((20, 0.5, 1), (40, 0.25, 2), (100, 0.15, 3)):
        _recording(f, s, seed).to_csv(d / f"p{f}.csv", index=False)
    return d


def _identify(rec, out, *extra):
    args = ["identify", "--data", str(rec / "p20.csv"), "--input", "u", "--output", "y",
            "--time", "t", "--model", "pi", "--operators", "7", "--out", str(out), *extra]
    return CliRunner().invoke(app, args, env={"COLUMNS": "200"})


def test_a_dynamic_model_worse_than_its_static_part_is_refused(rec, tmp_path):
    """Before: fir:10 from the zero state on a mid-stroke capture fitted 3.5 % against the
    static 1.2 % (max 139 %) and was written with exit code 0."""
    res = _identify(rec, tmp_path / "h.yaml", "--dynamics", "fir:10")
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "worse than the static model" in text and "it was not written" in text
    assert "--initial-state input" in text and "Traceback" not in text
    assert not (tmp_path / "h.yaml").exists()


def test_fir_from_the_capture_state_is_smooth_stable_and_better(rec, tmp_path):
    res = _identify(rec, tmp_path / "h.yaml", "--dynamics", "fir:10", "--initial-state",
                    "input")
    assert res.exit_code == 0, res.output
    fitb = yaml.safe_load((tmp_path / "h.yaml").read_text())
    b = np.array(fitb["dynamics"]["b"])
    assert fitb["fit"]["rms_pct"] < 0.6 * fitb["fit"]["static"]["rms_pct"]
    assert np.abs(b).max() < 1.5  # the taps of a unit-gain response, no +-60 alternation
    assert b.sum() == pytest.approx(1.0, abs=1e-12)


def test_auto_chooses_on_the_validation_recording_and_extrapolates(rec, tmp_path):
    """Fit at 20 Hz, the order chosen on 40 Hz, predicted at 100 Hz (never seen)."""
    res = _identify(rec, tmp_path / "h.yaml", "--dynamics", "auto", "--initial-state",
                    "input", "--validate", str(rec / "p40.csv"))
    assert res.exit_code == 0, res.output
    assert "auto: none" in res.output and "(chosen)" in res.output
    doc = yaml.safe_load((tmp_path / "h.yaml").read_text())
    sel = doc["fit"]["dynamics_selection"]
    assert sel["chosen"] != "none" and "validation recording" in sel["criterion"]
    assert doc["fit"]["validation"]["chose_the_order"] is True
    runs = {}
    for name in ("h", "s"):
        if name == "s":
            r = _identify(rec, tmp_path / "s.yaml", "--initial-state", "input")
            assert r.exit_code == 0, r.output
        r = CliRunner().invoke(app, ["predict", str(tmp_path / f"{name}.yaml"), "--data",
                                     str(rec / "p100.csv"), "--input", "u", "--output", "y",
                                     "--time", "t", "--initial-state", "input"],
                               env={"COLUMNS": "200"})
        assert r.exit_code == 0, r.output
        runs[name] = r.output
    from hystctl.files.modelfile import load_model
    from hystctl.identify import predict

    d = pd.read_csv(rec / "p100.csv")
    err = {n: predict(load_model(tmp_path / f"{n}.yaml"), d["u"].to_numpy(),
                      d["y"].to_numpy(), dt=DT, initial_state="input").errors["rms_pct"]
           for n in ("h", "s")}
    assert err["h"] < 0.5 * err["s"]  # measured: 4.3 % against 24 %


def test_check_not_worse_names_both_models():
    class R:
        rms_pct, max_pct = 3.5, 139.0

    with pytest.raises(DataError, match=r"rms 3.5 % against 1.2 %, max 139 % against 16.9 %"):
        check_not_worse(R(), 1.2, 16.9)
    R.rms_pct = 1.0
    check_not_worse(R(), 1.2, 16.9)


def test_polystab_reflects_unstable_poles_and_keeps_stable_ones():
    a = np.poly([0.5, 2.0])  # a pole at z = 2
    s = polystab(a)
    np.testing.assert_allclose(np.sort(np.roots(s)), [0.5, 0.5], rtol=1e-12)
    stable = np.poly([0.9, -0.3])
    np.testing.assert_array_equal(polystab(stable), stable)


def test_ridge_gcv_smooths_taps_of_nearly_collinear_columns():
    """Shifted copies of a slow signal: plain least squares fits the noise with large
    alternating taps; the GCV-chosen smoothness penalty is far closer to the true response."""
    rng = np.random.default_rng(0)
    n, p = 4000, 10
    # a slow input with a little broadband content (a noisy monitor), a noisy output
    w = np.sin(2 * np.pi * np.arange(n + p) / 800.0) + 1e-3 * rng.standard_normal(n + p)
    m = np.column_stack([w[p - j:n + p - j] for j in range(p)])
    truth = np.hanning(p + 2)[1:-1]
    truth /= truth.sum()
    t = m @ truth + 3e-2 * rng.standard_normal(n)
    plain = np.linalg.lstsq(m, t, rcond=None)[0]
    smooth, lam = ridge_gcv(m, t)
    assert lam > 0
    assert np.abs(plain - truth).max() > 0.5  # measured 0.85: taps as large as the response
    assert np.abs(smooth - truth).max() < 0.15 * np.abs(plain - truth).max()  # measured 0.1


def test_compare_ranks_hammerstein_and_rdpi_beside_the_static_families(rec):
    from hystctl.identify.compare import compare, default_kinds
    from hystctl.plants.piezo_twin import PiezoTwin

    assert default_kinds(DT)[-2:] == ["rdpi", "hammerstein"]
    assert "hammerstein" not in default_kinds(None)
    # recordings from rest (the compare convention: every model runs from its zero state)
    t = np.arange(5000) * DT
    parts = []
    for f, seed in ((20, 1), (40, 2)):
        u = 50 - 45 * np.cos(2 * np.pi * f * t)
        parts.append((u, PiezoTwin().respond(u, DT, seed=seed)[0][:, 0]))
    cmp = compare(["pi", "hammerstein", "rdpi"], *parts[0], dt=DT, validate=parts[1])
    kinds = [c.kind for c in cmp.candidates]
    assert set(kinds) == {"pi", "hammerstein", "rdpi"}
    held = {c.kind: c.held["rms_pct"] for c in cmp.candidates if c.status == "ok"}
    assert held["hammerstein"] < held["pi"]
    ham = next(c for c in cmp.candidates if c.kind == "hammerstein")
    assert "auto" in ham.note and ham.n_parameters > 8


@pytest.mark.parametrize("kind", ["pi", "mpim", "rdpi"])
@pytest.mark.parametrize("init", ["zero", "input"])
def test_the_fit_scores_what_the_model_file_predicts(kind, init):
    """The fit's errors are those of the model run from its initial state convention."""
    from hystctl.identify.hammerstein import fit_hammerstein
    from hystctl.identify.result import errors

    d = _recording(20, 0.2, 1)
    u, y = d["u"].to_numpy() / (100.0 if kind == "mpim" else 1.0), d["y"].to_numpy()
    res = fit_hammerstein(kind, u, y, "arx:1,1", dt=DT, initial_state=init, warmup=10)
    y_hat, _ = res.model_.predict(u, dt=DT, state=init)
    assert errors(y[10:], y_hat[10:])["rms_pct"] == pytest.approx(res.rms_pct, rel=1e-12)
    assert np.all(np.abs(np.roots(res.model_.a)) < 1.0)
