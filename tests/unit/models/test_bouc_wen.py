"""The Bouc–Wen family: forward map, the classical form in time, the fit, the inverse, the checks.

References: the plain-Python RK4 of the normalized equation as Ikhouane and Rodellar write it
(tests/support/reference.py), the *classical* equation (B1) integrated in time by scipy's solve_ivp
(rate independence and the form conversion at once), planted parameters, inverse(forward).
"""

import numpy as np
import pytest
from support.reference import plain_bouc_wen, reversal_input
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import FitError, InputError, NotInvertibleError
from hystctl.files.modelfile import load_model, model_from_dict, save_model
from hystctl.identify import fit
from hystctl.identify.bouc_wen import fit_bouc_wen
from hystctl.inverse import check_invertible, invert
from hystctl.models import BoucWenModel
from hystctl.models.bouc_wen import from_classical

P = dict(kx=1.0, kw=-0.3, rho=0.8, sigma=0.7, n=1.5, bias=0.2)


@pytest.fixture(scope="module")
def walk():
    return reversal_input(5, 0.0, 10.0, n_reversals=40, per_unit=20.0)


def test_forward_matches_the_normalized_equation(walk):
    m = BoucWenModel(**P, substeps=3)
    np.testing.assert_allclose(m.predict(walk)[0], plain_bouc_wen(walk, **P, substeps=3),
                               rtol=0, atol=1e-12)


def test_classical_form_in_time_is_the_model():
    # classical Bouc-Wen (eq. B1) in *time*, u piecewise linear at two different speeds
    from scipy.integrate import solve_ivp

    d, alpha, beta, gamma, n = 1.0, 0.4, 0.9, 0.3, 1.5
    u = reversal_input(3, 0.0, 10.0, n_reversals=6, per_unit=20.0)
    m = model_from_dict({"kind": "bouc_wen", "form": "classical", "d": d, "alpha": alpha,
                         "beta": beta, "gamma": gamma, "n": n, "substeps": 8})
    y_model, _ = m.predict(u)
    for dt in (1e-3, 0.37):  # rate independence: the time step does not matter
        h = 0.0
        ys = []
        u_prev = 0.0
        for uk in u:
            ud = (uk - u_prev) / dt

            def f(_, x, ud=ud):
                return [alpha * d * ud - beta * abs(ud) * x[0] * abs(x[0]) ** (n - 1)
                        - gamma * ud * abs(x[0]) ** n]

            if ud != 0.0:
                h = solve_ivp(f, (0.0, dt), [h], rtol=1e-11, atol=1e-13).y[0, -1]
            ys.append(d * uk - h)
            u_prev = uk
        span = np.ptp(y_model)
        assert np.max(np.abs(np.array(ys) - y_model)) < 1e-6 * span
    # and back: the normalized model written in the classical form
    c = m.classical()
    assert (c["alpha"], c["beta"], c["gamma"]) == pytest.approx((alpha, beta, gamma), rel=1e-12)


def test_planted_parameters_recovered(walk):
    planted = BoucWenModel(**P, substeps=2)
    y, _ = planted.predict(walk)
    res = fit_bouc_wen(walk, y, substeps=2)
    for k, v in P.items():
        assert getattr(res.model_, k) == pytest.approx(v, rel=1e-3), k
    assert res.rms_pct < 1e-3 and res.method == "nls"


def test_fixed_exponent_and_the_fit_keywords(walk):
    planted = BoucWenModel(**{**P, "n": 1.0})
    y, _ = planted.predict(walk)
    res = fit("bouc_wen", walk, y, options={"n": 1.0, "substeps": 1})
    assert res.model_.n == 1.0 and res.model_.rho == pytest.approx(0.8, rel=1e-3)
    with pytest.raises(InputError, match="does not take n_operators"):
        fit("bouc_wen", walk, y, n_operators=5)


def test_non_convergent_fit_reports_the_residual(walk):
    y, _ = BoucWenModel(**P).predict(walk)
    with pytest.raises(FitError, match=r"did not converge .*max_iter = 3.*rms residual "
                                       r"[0-9.e-]+ % of the output's range"):
        fit_bouc_wen(walk, y, max_iter=3)


def test_non_convergent_fit_from_the_cli_writes_nothing(tmp_path, walk):
    import pandas as pd

    y, _ = BoucWenModel(**P).predict(walk)
    pd.DataFrame({"u": walk, "y": y}).to_csv(tmp_path / "d.csv", index=False)
    out = tmp_path / "cmp"
    res = CliRunner().invoke(app, ["compare", "--data", str(tmp_path / "d.csv"), "--input", "u",
                                   "--output", "y", "--models", "pi,bouc_wen", "--split", "0.5",
                                   "--max-iter", "2", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "bouc_wen" in res.output and "rms residual" in res.output
    assert not out.exists() and "Traceback" not in res.output


def test_inverse_of_model_is_identity():
    m = BoucWenModel(**P, substeps=2)
    check_invertible(m)
    u = reversal_input(8, 0.0, 10.0, n_reversals=200, per_unit=29.0)
    y, _ = m.predict(u)
    u_back, _ = invert(m).predict(y)
    assert np.max(np.abs(u_back - u)) < 1e-9


def test_not_invertible_names_the_bound():
    with pytest.raises(NotInvertibleError, match="right after a reversal .* <= 0"):
        check_invertible(BoucWenModel(kx=0.1, kw=-1.0, rho=0.8, sigma=0.7))
    with pytest.raises(NotInvertibleError, match="kx = -1 <= 0"):
        invert(BoucWenModel(kx=-1.0, kw=0.2, rho=0.8, sigma=0.7))


def test_model_file_forms(tmp_path, walk):
    m = BoucWenModel(**P, substeps=2, form="classical")
    p = tmp_path / "bw.yaml"
    save_model(m, p)
    text = p.read_text()
    assert "form: classical" in text and "alpha:" in text and "rho:" not in text
    np.testing.assert_allclose(load_model(p).predict(walk)[0], m.predict(walk)[0], atol=1e-12)
    with pytest.raises(InputError, match="kw < 0"):
        BoucWenModel(kx=1.0, kw=0.3, form="classical")
    with pytest.raises(InputError, match="alpha d > 0"):
        from_classical(1.0, -0.4, 0.9, 0.3, 1.5)
    for bad, msg in [({"kx": 1.0, "kw": -0.3, "rho": 0.8}, "sigma: required"),
                     ({"kx": 1, "kw": 1, "rho": 1, "sigma": 0.5, "d": 2}, "d: not a parameter"),
                     ({"kx": 1, "kw": 1, "rho": -1, "sigma": 0.5}, "rho: must be > 0")]:
        with pytest.raises(Exception, match=msg):
            model_from_dict({"kind": "bouc_wen", **bad})


def test_n1_agrees_with_the_piezo_twins_exact_step():
    # the piezo twin's closed-form Bouc-Wen step (n = 1, exact along a monotone path) is an
    # independent reference of the classical form: x = d v - h
    from hystctl.plants.bouc_wen import bw_step_py

    d, alpha, beta, gamma = 0.9, 0.35, 0.04, 0.01
    m = model_from_dict({"kind": "bouc_wen", "form": "classical", "d": d, "alpha": alpha,
                         "beta": beta, "gamma": gamma, "n": 1.0, "substeps": 16})
    u = reversal_input(12, 0.0, 60.0, n_reversals=30, per_unit=2.0)
    h, prev, ref = 0.0, 0.0, []
    for v in u:
        h = bw_step_py(h, v - prev, alpha * d, beta, gamma)
        prev = v
        ref.append(d * v - h)
    y, _ = m.predict(u)
    assert np.max(np.abs(y - np.array(ref))) < 1e-8 * np.ptp(ref)
