"""LuGre / Dahl friction models: the compiled map against a plain-Python loop and against
scipy's solve_ivp of the ODE, planted parameters recovered from noise-free data, model files,
compare, and a friction damper fitted on harmonic tests and scored on an irregular record."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from support.reference import plain_lugre

from hystctl.errors import FitError, InputError, NotInvertibleError
from hystctl.identify import fit
from hystctl.models.lugre import LuGreModel

DT = 1e-3
#: a friction damper in mm and N: stiff bristles, Stribeck, viscous
PLANTED = dict(sigma0=2000.0, fc=40.0, fs=60.0, vs=5.0, sigma1=3.0, sigma2=1.5, bias=0.5)


def _harmonic(n=6000, f=(0.5, 1.3), amp=(2.0, 0.7)):
    t = np.arange(n) * DT
    return sum(a * np.sin(2 * np.pi * fk * t) for a, fk in zip(amp, f, strict=True))


def _quake(n=8000, seed=4):
    """An irregular, earthquake-like displacement: band-limited noise under an envelope."""
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    sos = butter(4, [0.3, 4.0], btype="band", fs=1 / DT, output="sos")
    x = sosfiltfilt(sos, rng.standard_normal(n))
    env = (t / 1.5) ** 2 * np.exp(-t / 1.5) / (4 * np.exp(-2))
    return 3.0 * x / np.abs(x).max() * env


@pytest.mark.parametrize("params", [PLANTED, {**PLANTED, "fs": PLANTED["fc"], "sigma1": 0.0}],
                         ids=["lugre", "dahl"])
def test_compiled_map_equals_plain_python_to_1e12(params):
    x = _harmonic(3000) + 0.01 * np.sin(2 * np.pi * 37 * np.arange(3000) * DT)
    m = LuGreModel(**params)
    for conv in ("zero", "input"):
        st = m.initial_state(x[0], conv)
        y, _ = m.predict(x, dt=DT, state=conv)
        ref = plain_lugre(x, params, st, DT)
        np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # a run continued from its returned state equals one run
    y1, s1 = m.predict(x[:1000], dt=DT)
    y2, _ = m.predict(x[1000:], dt=DT, state=s1)
    np.testing.assert_array_equal(np.concatenate([y1, y2]), m.predict(x, dt=DT)[0])


def test_the_exact_step_is_the_ode_solution_on_a_piecewise_linear_displacement():
    """solve_ivp of (L1) with the sample's constant velocity, sample by sample."""
    p = PLANTED
    x = _harmonic(800)
    m = LuGreModel(**p)
    y, _ = m.predict(x, dt=DT)
    z, xp, ref = 0.0, 0.0, []
    for xk in x:
        v = (xk - xp) / DT
        g = p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2))

        def rhs(_t, zz, v=v, g=g):
            return [v - p["sigma0"] * abs(v) * zz[0] / g]

        sol = solve_ivp(rhs, (0.0, DT), [z], method="LSODA", rtol=1e-12, atol=1e-15)
        z = float(sol.y[0, -1])
        ref.append(p["sigma0"] * z + p["sigma1"] * rhs(0, [z])[0] + p["sigma2"] * v + p["bias"])
        xp = xk
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-8 * np.ptp(ref))


@pytest.mark.parametrize("dahl", [False, True], ids=["lugre", "dahl"])
def test_planted_parameters_are_recovered_from_noise_free_data(dahl):
    p = {**PLANTED, **({"fs": PLANTED["fc"], "sigma1": 0.0} if dahl else {})}
    # several speeds: the Stribeck curve needs them
    x = np.concatenate([_harmonic(4000, (0.25, 0.9), (2.0, 0.5)),
                        _harmonic(4000, (1.5, 3.1), (1.5, 0.4))])
    y, _ = LuGreModel(**p).predict(x, dt=DT)
    res = fit("lugre", x, y, dt=DT, options={"dahl": dahl})
    m = res.model_
    for k, v in p.items():
        if not (dahl and k == "vs"):  # with fs = fc the Stribeck velocity has no effect
            assert getattr(m, k) == pytest.approx(v, rel=1e-5, abs=1e-6), k
    assert m.is_dahl == dahl
    assert res.rms_pct < 1e-5


def test_model_file_round_trip_and_no_inverse(tmp_path):
    from hystctl.files.modelfile import load_model, save_model
    from hystctl.inverse import check_invertible

    m = LuGreModel(**PLANTED)
    save_model(m, tmp_path / "f.yaml")
    back = load_model(tmp_path / "f.yaml")
    x = _harmonic(500)
    np.testing.assert_array_equal(back.predict(x, dt=DT)[0], m.predict(x, dt=DT)[0])
    with pytest.raises(NotInvertibleError, match="friction"):
        check_invertible(m)
    with pytest.raises(InputError, match="sample time"):
        m.predict(x)
    with pytest.raises(InputError, match=r"lugre.fc: the Coulomb force must be > 0"):
        LuGreModel(**{**PLANTED, "fc": -1.0})


def test_fit_refuses_what_it_cannot_do():
    x = _harmonic(2000)
    with pytest.raises(InputError, match="needs the sample time"):
        fit("lugre", x, x)
    y, _ = LuGreModel(**PLANTED).predict(x, dt=DT)
    with pytest.raises(FitError, match="Coulomb force .* <= 0"):
        fit("lugre", x, -y, dt=DT)


def test_friction_damper_fitted_on_harmonic_tests_predicts_an_irregular_record():
    """Harmonic training (two amplitudes and frequencies), an earthquake-like record held out;
    the LuGre fit's held-out error is compared with the other families' on the same data."""
    from hystctl.identify.compare import compare

    truth = LuGreModel(**PLANTED)
    rng = np.random.default_rng(9)
    x_tr = np.concatenate([_harmonic(5000, (0.5,), (2.5,)), _harmonic(5000, (2.0,), (0.8,))])
    x_te = _quake()
    y_tr = truth.predict(x_tr, dt=DT)[0] + 0.2 * rng.standard_normal(x_tr.size)
    y_te = truth.predict(x_te, dt=DT)[0] + 0.2 * rng.standard_normal(x_te.size)
    cmp = compare(["lugre", "bouc_wen", "pi"], x_tr, y_tr, dt=DT, validate=(x_te, y_te))
    best = cmp.best
    assert best.kind == "lugre"
    others = [c.held["rms_pct"] for c in cmp.candidates if c.kind != "lugre"]
    assert best.held["rms_pct"] < 0.5 * min(others)


def test_cli_identify_predict_and_compare_a_friction_record(tmp_path):
    import pandas as pd
    from typer.testing import CliRunner

    from hystctl.cli import app
    from hystctl.files.modelfile import load_model

    x = np.concatenate([_harmonic(3000, (0.5,), (2.5,)), _harmonic(3000, (2.0,), (0.8,))])
    y, _ = LuGreModel(**PLANTED).predict(x, dt=DT)
    pd.DataFrame({"t": np.arange(x.size) * DT, "x": x, "F": y}).to_csv(tmp_path / "d.csv",
                                                                       index=False)
    base = ["--data", str(tmp_path / "d.csv"), "--input", "x", "--output", "F"]
    run = CliRunner()
    res = run.invoke(app, ["identify", *base, "--time", "t", "--model", "lugre", "--out",
                           str(tmp_path / "f.yaml")])
    assert res.exit_code == 0, res.output
    m = load_model(tmp_path / "f.yaml")
    assert m.kind == "lugre" and m.fc == pytest.approx(PLANTED["fc"], rel=1e-4)
    res = run.invoke(app, ["identify", *base, "--model", "lugre", "--out",
                           str(tmp_path / "g.yaml")])
    assert res.exit_code == 2 and "sample time" in res.output
    # held out: an irregular record (a split would train on the 0.5 Hz test alone, one speed
    # profile, on which the Stribeck and viscous terms are confounded: measured 2.5 % held
    # out for LuGre against 2.3 % for Bouc-Wen)
    xq = _quake(4000)
    pd.DataFrame({"t": np.arange(xq.size) * DT, "x": xq,
                  "F": LuGreModel(**PLANTED).predict(xq, dt=DT)[0]}).to_csv(
        tmp_path / "q.csv", index=False)
    res = run.invoke(app, ["compare", *base, "--time", "t", "--validate", str(tmp_path / "q.csv"),
                           "--models", "lugre,bouc_wen,pi"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "best by held-out rms error: lugre" in res.output
    assert "no inverse: lugre: a friction model" in " ".join(res.output.split())
