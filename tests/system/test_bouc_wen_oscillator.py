"""The Bouc–Wen oscillator: simulator, identification, twin, model files, CLI.

References, each independent of the code under test:

* scipy's ``solve_ivp`` (DOP853, rtol 1e-13), sample by sample over the same input, for the
  benchmark form (held and linear input) and the piezo form (linear input): 1e-9 of the
  output's peak;
* the plain-Python step (:func:`osc_simulate_py`) against the compiled one, to rounding;
* planted parameters recovered from noise-free data to 1e-6 relative (from the ARX start and
  the multistart, not from the truth);
* the twin's compiled loop against its plain-Python loop, and against the model.
"""

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import InputError
from hystctl.files.modelfile import load_model, save_model
from hystctl.identify import fit
from hystctl.models.bouc_wen_oscillator import (
    BENCHMARK,
    BoucWenOscillator,
    fine_input,
    osc_simulate,
    osc_simulate_py,
)
from hystctl.plants.oscillator_twin import OscillatorTwin
from hystctl.signals.multisine import random_phase_multisine

DT = 1.0 / 750.0


def _ivp(form, p, u, linear, dt):
    """``x(t_k)`` by solve_ivp, one sample interval at a time (the reference)."""
    m, c, k, alpha, beta, gamma, delta, nu, d = p
    s = np.zeros(3)
    out = []
    u_next = np.append(u[1:], u[-1])
    for uk, un in zip(u, u_next, strict=True):
        out.append(s[0])
        du = (un - uk) / dt if linear else 0.0

        def rhs(t, q, uk=uk, du=du):
            x, v, z = q
            ut = uk + du * t
            if form == 0:
                a = (ut - c * v - k * x - z) / m
                dz = alpha * v - beta * (gamma * abs(v) * abs(z) ** (nu - 1.0) * z
                                         + delta * v * abs(z) ** nu)
            else:
                a = (k * (d * ut - z) - c * v - k * x) / m
                dz = alpha * d * du - beta * abs(du) * z - gamma * du * abs(z)
            return [v, a, dz]

        s = solve_ivp(rhs, (0.0, dt), s, method="DOP853", rtol=1e-13, atol=1e-18).y[:, -1]
    return np.array(out)


@pytest.mark.parametrize("case", ["benchmark-hold", "benchmark-linear", "piezo-linear"])
def test_simulator_agrees_with_solve_ivp(case):
    rng = np.random.default_rng(3)
    n = 150
    if case.startswith("benchmark"):
        model = BoucWenOscillator(substeps=200, interpolation=case.split("-")[1])
        u = 50.0 * rng.standard_normal(n)
        form = 0
    else:
        model = BoucWenOscillator(form="piezo", m=1.0, c=300.0, k=(2 * np.pi * 150) ** 2,
                                  alpha=0.4, beta=0.03, gamma=0.01, d=0.15, substeps=200,
                                  interpolation="linear")
        u = np.cumsum(rng.standard_normal(n)) * 5.0
        form = 1
    y, _ = model.predict(u, dt=DT)
    ref = _ivp(form, model.params(), u, model.interpolation == "linear", DT)
    assert np.max(np.abs(y - ref)) < 1e-9 * np.max(np.abs(ref))


@pytest.mark.parametrize("form", ["benchmark", "piezo"])
def test_compiled_step_is_the_plain_python_step(form):
    rng = np.random.default_rng(4)
    u = 40.0 * rng.standard_normal(120)
    model = BoucWenOscillator(form=form, nu=1.7) if form == "benchmark" else \
        BoucWenOscillator(form="piezo", m=1.0, c=300.0, k=4e6, alpha=0.4, beta=0.03,
                          gamma=0.01, d=0.15)
    for interp in ("hold", "linear"):
        uf = fine_input(u, 7, interp)
        st0 = np.array([1e-4, 0.0, 0.5, 3.0])
        y, _, s = osc_simulate(0 if form == "benchmark" else 1, model.params(), uf,
                               interp == "linear", 7, DT, st0, False)
        y_py, s_py = osc_simulate_py(0 if form == "benchmark" else 1, model.params(), uf,
                                     interp == "linear", 7, DT, st0)
        np.testing.assert_allclose(y, y_py, rtol=0, atol=1e-14 * np.max(np.abs(y)))
        np.testing.assert_allclose(s, s_py, rtol=1e-12, atol=1e-18)


def test_model_checks_and_file_round_trip(tmp_path):
    with pytest.raises(InputError, match="m > 0"):
        BoucWenOscillator(m=-1.0)
    with pytest.raises(InputError, match="interpolation"):
        BoucWenOscillator(interpolation="cubic")
    m = BoucWenOscillator(nu=1.3, interpolation="bandlimited", substeps=8)
    save_model(m, tmp_path / "osc.yaml")
    back = load_model(tmp_path / "osc.yaml")
    u = 30.0 * np.sin(np.arange(300) * 0.2)
    np.testing.assert_array_equal(back.predict(u, dt=DT)[0], m.predict(u, dt=DT)[0])
    with pytest.raises(InputError, match="dt"):
        m.predict(u)


def test_planted_parameters_recovered_from_noise_free_data():
    """The benchmark's published system, data from the model itself (linear input, 10 RK4
    substeps, 1600 samples of a 5-150 Hz multisine): the fit starts from the ARX(2, 2) fit
    and the multistart, and returns every identifiable parameter to 1e-6 relative."""
    rng = np.random.default_rng(7)
    u = random_phase_multisine(1600, 750.0, 5.0, 150.0, 50.0, rng=rng)
    truth = BoucWenOscillator(substeps=10, interpolation="linear")
    y, _ = truth.predict(u, dt=DT)
    res = fit("bouc_wen_oscillator", u, y, dt=DT,
              options={"substeps": 10, "interpolation": "linear", "short": 800})
    got = res.model_
    for name in ("m", "c", "k", "alpha", "gamma", "delta", "nu"):
        assert abs(getattr(got, name) / BENCHMARK[name] - 1.0) < 1e-6, (name, getattr(got, name))
    assert got.beta == BENCHMARK["beta"] and res.rms < 1e-9 * np.std(y)


def test_piezo_form_recovered_with_d_projected():
    rng = np.random.default_rng(8)
    u = 60.0 + 50.0 * random_phase_multisine(1200, 750.0, 1.0, 150.0, 0.4, rng=rng)
    truth = BoucWenOscillator(form="piezo", m=1.0, c=120.0, k=(2 * np.pi * 90) ** 2,
                              alpha=0.35, beta=0.02, gamma=0.008, d=0.12, substeps=8,
                              interpolation="linear")
    y, _ = truth.predict(u, dt=DT)
    res = fit("bouc_wen_oscillator", u, y, dt=DT,
              options={"form": "piezo", "substeps": 8, "interpolation": "linear"})
    for name in ("c", "k", "alpha", "beta", "gamma", "d"):
        assert abs(getattr(res.model_, name) / getattr(truth, name) - 1.0) < 1e-6, name


def test_fit_refuses_bad_options():
    u = np.sin(np.arange(200) * 0.1)
    with pytest.raises(InputError, match="dt"):
        fit("bouc_wen_oscillator", u, u)
    with pytest.raises(InputError, match="n_operators"):
        fit("bouc_wen_oscillator", u, u, dt=DT, n_operators=4)
    with pytest.raises(InputError, match="interpolation"):
        fit("bouc_wen_oscillator", u, u, dt=DT, options={"interpolation": "spline"})


def test_twin_compiled_step_is_its_python_step():
    model = BoucWenOscillator(substeps=6)
    twin = OscillatorTwin(model=model, u_min=-200.0, u_max=200.0, noise_std=1e-6)
    u = 60.0 * np.random.default_rng(9).standard_normal(300)  # some beyond the limits
    st = twin.initial_state()
    y_py = []
    for uk in u:
        y_py.append(twin.output(st, np.zeros(1))[0])
        st = twin.update(np.array([uk]), st, DT)
    y_c, _ = OscillatorTwin(model=model, u_min=-200.0, u_max=200.0).respond(u, DT)
    np.testing.assert_allclose(y_c, y_py, rtol=0, atol=1e-15)


def test_twin_response_is_the_model_with_a_held_input():
    model = BoucWenOscillator(substeps=6, interpolation="bandlimited")
    twin = OscillatorTwin(model=model, u_min=-200.0, u_max=200.0)
    u = 40.0 * np.random.default_rng(2).standard_normal(500)
    y_twin, _ = twin.respond(u, DT)
    y_model, _ = model.copy(interpolation="hold").predict(u, dt=DT)
    np.testing.assert_allclose(y_twin, y_model, rtol=0, atol=1e-15)


def test_identify_and_predict_on_the_command_line(tmp_path):
    rng = np.random.default_rng(5)
    u = random_phase_multisine(1200, 750.0, 5.0, 150.0, 50.0, rng=rng)
    truth = BoucWenOscillator(substeps=10, interpolation="bandlimited")
    y, _ = truth.predict(u, dt=DT)
    t = np.arange(u.size) * DT
    pd.DataFrame({"t": t, "u": u, "y": y}).to_csv(tmp_path / "d.csv", index=False)
    runner = CliRunner()
    res = runner.invoke(app, ["identify", "--data", str(tmp_path / "d.csv"), "--input", "u",
                              "--output", "y", "--model", "bouc_wen_oscillator", "--time", "t",
                              "--out", str(tmp_path / "m.yaml")])
    assert res.exit_code == 0, res.output
    fitted = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert fitted["kind"] == "bouc_wen_oscillator" and fitted["fit"]["rms_pct"] < 1e-3
    res = runner.invoke(app, ["predict", str(tmp_path / "m.yaml"), "--data",
                              str(tmp_path / "d.csv"), "--input", "u", "--time", "t",
                              "--out", str(tmp_path / "p.csv")])
    assert res.exit_code == 0, res.output
    pred = pd.read_csv(tmp_path / "p.csv")
    assert np.sqrt(np.mean((pred["y_pred"] - y) ** 2)) < 1e-3 * np.std(y)
    res = runner.invoke(app, ["identify", "--data", str(tmp_path / "d.csv"), "--input", "u",
                              "--output", "y", "--model", "bouc_wen_oscillator", "--out",
                              str(tmp_path / "m2.yaml"), "--sample-rate", "750",
                              "--operators", "3"])
    assert res.exit_code == 2 and "operators" in res.output


def test_flat_feedforward_tracks_on_the_twin():
    """Eq. F1 on the benchmark system (the twin holds the command over each sample): a 1 mm
    sine from rest at 5 and 20 Hz is tracked to the error of holding the force over a sample
    (about (omega Ts)^2 / 12 of the amplitude), 700x and 150x below the static compensation
    u = (k + alpha) r."""
    from hystctl.inverse.bouc_wen_oscillator import flat_feedforward

    model = BoucWenOscillator(substeps=20)
    twin = OscillatorTwin(model=model, u_min=-1000.0, u_max=1000.0)
    t = np.arange(2250) * DT
    for f, bound in ((5.0, 3e-7), (20.0, 2e-6)):
        r = 1e-3 * np.sin(2 * np.pi * f * t) * (1 - np.exp(-t / 0.2)) ** 3
        y, _ = twin.respond(flat_feedforward(model, r, DT), DT)
        y_static, _ = twin.respond((model.k + model.alpha) * r, DT)
        e = np.sqrt(np.mean((y[1:] - r[1:]) ** 2))
        assert e < bound and e < np.sqrt(np.mean((y_static - r) ** 2)) / 100.0, (f, e)


def test_flat_feedforward_of_the_piezo_form_beats_the_static_inverse():
    """Piezo form (a 1.5 kHz mode, damping 0.1, sampled at 10 kHz): the per-sample exact
    solve of ``d u - h(u) = w`` inside the inversion of the mode tracks a 100 and a 200 Hz
    raised cosine of 10 units far better than the hysteresis inverse alone (which ignores the
    mode: its error is the lag)."""
    from hystctl.inverse.bouc_wen_oscillator import _piezo_inputs, flat_feedforward

    dt = 1e-4
    w = 2 * np.pi * 1500.0
    model = BoucWenOscillator(form="piezo", m=1.0, c=2 * 0.1 * w, k=w * w, alpha=0.35,
                              beta=0.02, gamma=0.008, d=0.2, substeps=4)
    twin = OscillatorTwin(model=model, u_min=-200.0, u_max=200.0)
    t = np.arange(1000) * dt
    for f, bound in ((100.0, 2e-3), (200.0, 8e-3)):
        r = 5.0 * (1 - np.cos(2 * np.pi * f * t)) * (1 - np.exp(-t / 0.01)) ** 3
        y, _ = twin.respond(flat_feedforward(model, r, dt), dt)
        y_static, _ = twin.respond(_piezo_inputs(r, model.params(), 0.0), dt)
        e = np.sqrt(np.mean((y[1:] - r[1:]) ** 2))
        assert e < bound and e < np.sqrt(np.mean((y_static - r) ** 2)) / 30.0, (f, e)


def test_compare_ranks_the_oscillator_first_on_its_own_data():
    from hystctl.identify import compare

    rng = np.random.default_rng(11)
    truth = BoucWenOscillator(substeps=10, interpolation="bandlimited")
    u = random_phase_multisine(1000, 750.0, 5.0, 150.0, 50.0, rng=rng)
    y, _ = truth.predict(u, dt=DT)
    y = y + 8e-6 * rng.standard_normal(y.size)
    cmp = compare(["pi", "gpi", "bouc_wen_oscillator"], u, y, dt=DT, split=0.6,
                  options={"bouc_wen_oscillator": {"substeps": 10, "short": 400}})
    assert cmp.best.kind == "bouc_wen_oscillator"
    # held out, it is at the noise (the static families are two orders above)
    held = {c.kind: c.held["rms"] for c in cmp.candidates}
    assert held["bouc_wen_oscillator"] < 1.5 * 8e-6 and held["pi"] > 20 * 8e-6, held
    assert cmp.best.n_parameters == 7
