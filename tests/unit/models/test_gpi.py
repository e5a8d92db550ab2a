"""The generalized (asymmetric) PI family: forward map, linear fit, invertibility, exact inverse.

References: the plain-Python eq. G1 (tests/support/reference.py), the classical PI fit (degree 1 is
the PI model with an offset), planted parameters, and inverse(forward) = identity.
"""

import numpy as np
import pytest
from support.reference import plain_gpi, reversal_input

from hystctl.errors import InputError, NotInvertibleError
from hystctl.files.modelfile import load_model, save_model
from hystctl.identify import fit
from hystctl.identify.gpi import fit_gpi
from hystctl.inverse import check_invertible, invert
from hystctl.models import GPIModel

R = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
W = np.array([0.5, 0.2, 0.15, 0.1, 0.05, 0.05])
C = np.array([0.0, 0.01, -0.001])  # c1 (merged into w_1 by the fit), c2, c3


@pytest.fixture(scope="module")
def model():
    return GPIModel(thresholds=R, weights=W, poly=C, bias=1.0, input_range=(0.0, 10.0))


@pytest.fixture(scope="module")
def walk():
    return reversal_input(4, 0.0, 10.0, n_reversals=100)


def test_forward_matches_the_equation_and_is_asymmetric(model, walk):
    np.testing.assert_allclose(model.predict(walk)[0], plain_gpi(walk, R, W, C, 1.0), rtol=0,
                               atol=1e-12)
    # the centrally symmetric PI loop is bent by the input term: the two halves of the major
    # loop differ
    u = np.concatenate([np.linspace(0, 10, 201), np.linspace(10, 0, 201)])
    y, _ = model.predict(u)
    rise, fall = y[:201], y[201:][::-1]
    width = fall - rise
    assert abs(width[50] - width[150]) > 1e-3


def test_planted_parameters_recovered(model, walk):
    y, _ = model.predict(walk)
    res = fit_gpi(walk, y, thresholds=R, degree=3)
    m = res.model_
    np.testing.assert_allclose(m.weights, W, atol=1e-9)
    np.testing.assert_allclose(m.poly, C, atol=1e-12)
    assert m.bias == pytest.approx(1.0, abs=1e-9) and m.input_range == (0.0, 10.0)
    assert "merged" in res.notes and m.n_parameters == 6 + 2 + 1


def test_degree_one_is_the_pi_fit(walk):
    y = plain_gpi(walk, R, W, [0.0], 0.3) + 0.02 * np.sin(walk)
    g = fit_gpi(walk, y, thresholds=R, degree=1)
    p = fit("pi", walk, y, thresholds=R)
    np.testing.assert_allclose(g.model_.predict(walk)[0], p.model_.predict(walk)[0], atol=1e-9)


def test_inverse_of_model_is_identity(model):
    u = reversal_input(9, 0.0, 10.0, n_reversals=200, per_unit=31.0)
    y, _ = model.predict(u)
    u_back, _ = invert(model).predict(y)
    assert np.max(np.abs(u_back - u)) < 1e-9


def test_not_invertible_names_operator_and_input():
    folding = GPIModel(thresholds=R, weights=W, poly=[0.0, 0.0, -0.01], input_range=(0.0, 10.0))
    with pytest.raises(NotInvertibleError, match=r"P'\(u\) = .* at u = 10 .*operators 1\.\.1"):
        check_invertible(folding)
    check_invertible(folding, input_range=(0.0, 3.0))  # increasing on a narrower range
    no_range = GPIModel(thresholds=R, weights=W, poly=[0.0, 0.01])
    with pytest.raises(InputError, match="--input-range"):
        invert(no_range)


def test_constraints(walk):
    y = plain_gpi(walk, R, W, [0.0, 0.0, -0.004], 0.0)  # folds near u = 10
    free = fit_gpi(walk, y, thresholds=R)
    with pytest.raises(NotInvertibleError):
        check_invertible(free.model_)
    inv = fit_gpi(walk, y, thresholds=R, constraint="invertible")
    check_invertible(inv.model_)
    assert inv.model_.min_slope(0.0, 10.0) > 0
    yn = plain_gpi(walk, R, [0.5, -0.1, 0.2, 0.1, 0.05, 0.05], C, 0.0)
    nn = fit_gpi(walk, yn, thresholds=R, constraint="nonneg")
    assert np.all(nn.model_.weights >= 0)


def test_model_file_round_trip(tmp_path, model, walk):
    p = tmp_path / "g.yaml"
    save_model(model, p)
    assert np.array_equal(load_model(p).predict(walk)[0], model.predict(walk)[0])


def test_bad_options():
    u = np.linspace(0, 1, 50)
    with pytest.raises(InputError, match="degree: at most 9"):
        fit_gpi(u, u, degree=12)
    with pytest.raises(InputError, match="does not take smoothness"):
        fit("gpi", u, u, options={"smoothness": 1.0})
