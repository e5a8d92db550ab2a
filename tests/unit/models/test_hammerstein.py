"""Hammerstein models: planted dynamics recovered, held-out errors against the static
model on the DEA twin, the inverse composed with the forward model, files, CLI, bad orders."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete, lfilter

from hystctl.errors import DataError, InputError
from hystctl.identify import fit, predict
from hystctl.identify.hammerstein import fit_hammerstein, parse_dynamics
from hystctl.inverse.dynamics import hammerstein_feedforward
from hystctl.models import MPIM, PIModel
from hystctl.models.hammerstein import HammersteinModel

DT = 1e-3
W0, ZETA, TAU = 2 * np.pi * 5.0, 0.1, 0.5  # planted: a 5 Hz mode and a 0.5 s lag
DEN = np.polymul([1, 2 * ZETA * W0, W0**2], [TAU, 1])
S_POLES = np.sort_complex(np.roots(DEN))


def _planted(static, n=30000):
    bd, ad, _ = cont2discrete(([W0**2], DEN), DT, method="zoh")
    t = np.arange(n) * DT
    u = 0.5 + 0.45 * np.sin(2 * np.pi * 0.2 * t) * np.sin(2 * np.pi * 1.3 * t) \
        + 0.1 * np.sin(2 * np.pi * 3.7 * t)
    w, _ = static.predict(u)
    return u, lfilter(bd.ravel(), ad, w), bd.ravel(), ad


@pytest.mark.parametrize("static", [
    PIModel(thresholds=np.array([0.0, 0.1, 0.2, 0.4]), weights=np.array([1.0, 0.3, 0.2, 0.1])),
    MPIM(thresholds=np.array([0.0, 0.1, 0.3]), weights=np.array([0.0, -0.2, -0.1]),
         poly=np.array([-0.2, 1.5, 0.01])),
], ids=["pi", "mpim"])
def test_planted_dynamics_and_hysteresis_are_recovered_from_noise_free_data(static):
    u, y, bd, ad = _planted(static)
    res = fit_hammerstein(static.kind, u, y, "arx:3,3", dt=DT, thresholds=static.thresholds)
    m = res.model_
    poles = np.sort_complex(m.poles())
    rel = np.abs(poles - S_POLES) / np.abs(S_POLES)
    assert rel.max() < 1e-6  # the acceptance asks for 1 %
    np.testing.assert_allclose(m.a, ad, rtol=1e-9)
    assert m.static_gain() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(m.static.weights, static.weights, rtol=1e-6, atol=1e-8)
    assert res.rms_pct < 1e-5


def test_hammerstein_beats_the_static_model_on_held_out_twin_data():
    from hystctl.plants import DEATwin
    from hystctl.signals import waveforms

    plant = DEATwin()
    nz = plant.normalization
    _, stair = waveforms.staircase(0.2, DT)
    _, sweep = waveforms.log_sweep(0.1, 8.0, 30.0, DT, amplitude=1.5, offset=2.0)
    u = np.concatenate([stair, sweep])
    y, _ = plant.respond(u, DT, seed=1)
    v, yn = nz.u_to_n(u), nz.y_to_n(y)
    thr = [0.0, 0.1, 0.2, 0.4, 0.9]
    static = fit("mpim", v, yn, thresholds=thr, direction="forward")
    ham = fit_hammerstein("mpim", v, yn, "arx:3,3", dt=DT, thresholds=thr)
    t = np.arange(20000) * DT
    uh = 2.0 - 1.5 * np.cos(2 * np.pi * 1.0 * t)  # held out: another record, 1 Hz, 0.5-3.5 kV
    yh, _ = plant.respond(uh, DT, seed=2)
    vh, yhn = nz.u_to_n(uh), nz.y_to_n(yh)
    es = predict(static.model_, vh, yhn, warmup=5000).errors["rms_pct"]
    eh = predict(ham.model_, vh, yhn, warmup=5000, dt=DT).errors["rms_pct"]
    assert eh < 0.5 * es
    # the mode is found within 1 % (the twin's creep pole is slow and weakly excited)
    twin = np.log(np.linalg.eigvals(plant.matrices(DT)[0]).astype(complex)) / DT
    mode = twin[np.abs(twin.imag) > 0]
    found = ham.model_.poles()
    assert min(abs(found - mode[0])) / abs(mode[0]) < 0.01


def test_feedforward_composed_with_the_model_gives_the_reference():
    static = MPIM(thresholds=np.array([0.0, 0.1, 0.3]), weights=np.array([0.0, -0.2, -0.1]),
                  poly=np.array([-0.2, 1.5, 0.01]))
    _, _, bd, ad = _planted(static, n=10)
    m = HammersteinModel(static=static, b=bd / (bd.sum() / ad.sum()), a=ad, dt=DT)
    n = 5000  # 0.2 Hz: the lag's inverse keeps w inside the range where the MPIM is monotone
    r = 0.5 - 0.4 * np.cos(2 * np.pi * np.arange(n) / n)
    u = hammerstein_feedforward(m, r, dt=DT)
    y, _ = m.predict(np.tile(u, 8), dt=DT)
    np.testing.assert_allclose(y[-n:], r, atol=1e-9)  # 40 s of a 0.5 s lag: transients gone


def test_model_file_round_trip(tmp_path):
    from hystctl.files.modelfile import load_model, save_model

    u, y, _, _ = _planted(PIModel(thresholds=np.array([0.0, 0.2]), weights=np.array([1.0, 0.3])),
                          n=5000)
    m = fit_hammerstein("pi", u, y, "arx:3,2", dt=DT, thresholds=[0.0, 0.2]).model_
    save_model(m, tmp_path / "h.yaml")
    back = load_model(tmp_path / "h.yaml")
    assert back.kind == "hammerstein"
    np.testing.assert_allclose(back.predict(u, dt=DT)[0], m.predict(u, dt=DT)[0], rtol=1e-12)


def test_orders_the_data_do_not_support_are_refused():
    u, y, _, _ = _planted(PIModel(thresholds=np.array([0.0, 0.2]), weights=np.array([1.0, 0.3])),
                          n=5000)
    with pytest.raises(DataError, match=r"do not support this order.*rank"):
        fit_hammerstein("pi", u, y, "arx:6,6", dt=DT, thresholds=[0.0, 0.2])
    with pytest.raises(InputError, match=r"need at least .* fitted samples"):
        fit_hammerstein("pi", u[:300], y[:300], "fir:40", dt=DT, thresholds=[0.0, 0.2])
    for bad in ("arx:3", "fir:0", "ss:2", "arx:a,b"):
        with pytest.raises(InputError, match="--dynamics"):
            parse_dynamics(bad)


def test_cli_identify_dynamics_prints_both_models_and_refuses_a_bad_order(tmp_path):
    import pandas as pd
    from typer.testing import CliRunner

    from hystctl.cli import app
    from hystctl.files.modelfile import load_model

    u, y, _, _ = _planted(PIModel(thresholds=np.array([0.0, 0.2]), weights=np.array([1.0, 0.3])),
                          n=8000)
    pd.DataFrame({"t": np.arange(u.size) * DT, "u": u, "y": y}).to_csv(tmp_path / "d.csv",
                                                                        index=False)
    base = ["identify", "--data", str(tmp_path / "d.csv"), "--input", "u", "--output", "y",
            "--time", "t", "--model", "pi", "--thresholds", "0,0.2", "--split", "0.6"]
    out = CliRunner().invoke(app, base + ["--out", str(tmp_path / "h.yaml"), "--dynamics",
                                          "arx:3,3"], env={"COLUMNS": "200"})
    assert out.exit_code == 0, out.output
    assert "static: held out (split)" in out.output and "held out (split)" in out.output
    assert "poles (rad/s)" in out.output
    m = load_model(tmp_path / "h.yaml")
    assert m.kind == "hammerstein"
    # the Hammerstein model wins on the held-out part, by far (the data have dynamics)
    import yaml

    fitblock = yaml.safe_load((tmp_path / "h.yaml").read_text())["fit"]
    assert fitblock["split"]["rms_pct"] < 1e-3 < fitblock["static"]["split"]["rms_pct"]
    other = ["--out", str(tmp_path / "other.yaml")]
    for bad, msg in (("arx:6,6", "do not support this order"), ("arx:x", "--dynamics")):
        res = CliRunner().invoke(app, base + other + ["--dynamics", bad])
        assert res.exit_code == 2, res.output
        assert msg in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(app, [a for a in base if a not in ("--time", "t")] + other
                             + ["--dynamics", "arx:3,3"])
    assert res.exit_code == 2 and "sample time" in res.output
    assert not (tmp_path / "other.yaml").exists()  # refused before anything was written
