"""The discrete Preisach family: forward map, Everett function, NNLS fit, exact inverse, limits.

References: the plain-Python transcription of eqs. P1-P3 (tests/support/reference.py, ideal relays
written as relays), first-order reversal curves run through the model for the Everett function,
planted weights, and inverse(forward) = identity.
"""

import numpy as np
import pytest
from support.reference import plain_preisach, reversal_input

from hystctl.errors import InputError, ModelFileError, NotInvertibleError
from hystctl.files.modelfile import load_model, model_from_dict, save_model
from hystctl.identify import fit
from hystctl.identify.preisach import fit_preisach, grid_limit
from hystctl.inverse import check_invertible, invert, numerical_inverse
from hystctl.models import PreisachModel

K = 6
LO, HI = 0.0, 10.0


def planted(seed=3, K=K):
    rng = np.random.default_rng(seed)
    return [list(rng.uniform(0.1, 1.0, i + 1)) for i in range(K)]


@pytest.fixture(scope="module")
def model():
    return PreisachModel(weights=planted(), input_range=(LO, HI), bias=0.25)


@pytest.fixture(scope="module")
def walk():
    return reversal_input(7, LO, HI, n_reversals=120, per_unit=20.0)


@pytest.mark.parametrize("t", [1.0, 0.5, 0.0])
def test_forward_matches_the_equations(walk, t):
    rows = planted()
    m = PreisachModel(weights=rows, input_range=(LO, HI), bias=0.25, transition=t)
    u = walk[:3000]
    np.testing.assert_allclose(m.predict(u)[0], plain_preisach(u, LO, HI, rows, 0.25, t),
                               rtol=0, atol=1e-12)


def test_state_continues_a_run_exactly(model, walk):
    y, _ = model.predict(walk)
    y1, s = model.predict(walk[:1234])
    y2, _ = model.predict(walk[1234:], state=s)
    assert np.array_equal(np.concatenate([y1, y2]), y)


def test_demagnetized_state_is_a_fixed_point(model):
    # the "input" state is the demagnetized state about u0: holding u0 changes nothing
    for u0 in (2.3, 5.0, 8.9):
        s0 = model.initial_state(u0, "input")
        y, s = model.predict(np.full(5, u0), state=s0)
        np.testing.assert_array_equal(s, s0)
        assert np.ptp(y) == 0.0


def test_everett_function_is_the_forc_drop(model):
    # E(alpha_i, beta_j): rise until every hysteron with alpha <= L_i is on, fall until those
    # with beta >= L_j are off (from all off below the grid) -- measured on the model itself
    alpha, beta, E = model.everett()
    h = model.step
    for i in range(K):
        for j in range(i + 1):
            top = LO + (i + 1) * h
            bottom = LO + j * h
            u = np.array([LO, top, bottom])
            y, _ = model.predict(u)
            assert y[1] - y[2] == pytest.approx(E[i, j], abs=1e-12)
    assert np.isnan(E[0, 1]) and np.allclose(alpha, LO + (np.arange(K) + 0.5) * h)


def test_planted_weights_recovered_on_a_fixed_grid(model, walk):
    y, _ = model.predict(walk)
    res = fit_preisach(walk, y, n_levels=K, input_range=(LO, HI))
    assert np.max(np.abs(res.model_.weights - model.weights)) < 1e-6
    assert abs(res.model_.bias - model.bias) < 1e-6
    assert res.rms_pct < 1e-8 and np.isfinite(res.cond) and res.method == "nnls"
    # the same through identify.fit (n_operators = levels)
    again = fit("preisach", walk, y, n_operators=K, options={"input_range": (LO, HI)})
    np.testing.assert_allclose(again.model_.weights, res.model_.weights, atol=1e-12)


def test_weights_stay_non_negative_and_smoothness_smooths():
    # one major loop determines only 2K of the K(K+1)/2 directions: NNLS picks one minimizer,
    # the smoothness term the smoothest; both are densities and fit the loop alike
    m = PreisachModel(weights=planted(5, 8), input_range=(LO, HI))
    u = np.concatenate([np.linspace(LO, HI, 400), np.linspace(HI, LO, 400)])
    y, _ = m.predict(u)
    plain = fit_preisach(u, y, n_levels=8)
    smooth = fit_preisach(u, y, n_levels=8, smoothness=0.05)
    assert "rank" in plain.notes and np.all(plain.model_.weights >= 0)
    assert np.all(smooth.model_.weights >= 0)

    def roughness(w):
        W = np.nan_to_num(PreisachModel(weights=w, input_range=(LO, HI)).matrix())
        return float(np.sum(np.diff(W, axis=0) ** 2) + np.sum(np.diff(W, axis=1) ** 2))

    assert roughness(smooth.model_.weights) < 0.5 * roughness(plain.model_.weights)
    assert plain.rms_pct < 0.5 and smooth.rms_pct < 2.0


def test_inverse_of_model_is_identity(model):
    u = reversal_input(11, LO, HI, n_reversals=200, per_unit=37.0)
    y, _ = model.predict(u)
    inv = invert(model)
    u_back, _ = inv.predict(y)
    assert np.max(np.abs(u_back - u)) < 1e-9
    z = model.predict(u)[0]
    assert np.max(np.abs(model.predict(numerical_inverse(model, z)[0])[0] - z)) < 1e-12


def test_inverse_clamps_an_unreachable_target_to_the_grid(model):
    top = model.bias + model.weights.sum()
    u, _ = numerical_inverse(model, np.array([model.bias - 1.0, top + 1.0]))
    assert u.tolist() == [LO, HI]


def test_not_invertible_names_the_reason():
    rows = planted()
    ideal = PreisachModel(weights=rows, input_range=(LO, HI), transition=0.0)
    with pytest.raises(NotInvertibleError, match="ideal relays.*piecewise constant"):
        check_invertible(ideal)
    rows[3][3] = 0.0
    flat = PreisachModel(weights=rows, input_range=(LO, HI))
    with pytest.raises(NotInvertibleError, match=r"level 4 of 6 .*diagonal weight"):
        invert(flat)


def test_constraint_invertible_gives_an_invertible_model():
    rows = planted()
    for i in range(K):
        rows[i][i] = 0.0  # no reversible part: the plain fit has zero diagonal weights
    m = PreisachModel(weights=rows, input_range=(LO, HI))
    u = reversal_input(2, LO, HI, n_reversals=80)
    y, _ = m.predict(u)
    with pytest.raises(NotInvertibleError):
        check_invertible(fit_preisach(u, y, n_levels=K).model_)
    res = fit_preisach(u, y, n_levels=K, constraint="invertible")
    check_invertible(res.model_)
    assert "diagonal weights >=" in res.notes


@pytest.mark.parametrize(("kw", "needles"), [
    (dict(n_levels=1), ["too coarse", "at least 2 levels"]),
    (dict(n_levels=200), ["too fine", "2 <= n_levels <= "]),
    (dict(n_levels=4, input_range=(1.0, 9.0)), ["does not cover", "[0, 10]"]),
    (dict(n_levels=4, input_range=(0.0, 100.0)), ["too fine", "narrow input_range"]),
    (dict(smoothness=-1.0), ["smoothness"]),
    (dict(constraint="magic"), ["constraint"]),
    (dict(thresholds=[0, 1]), ["does not take thresholds"]),
])
def test_grid_and_options_refused_with_the_limits(walk, kw, needles):
    y = plain_preisach(walk[:2000], LO, HI, planted())
    with pytest.raises(InputError) as exc:
        fit_preisach(walk[:2000], y, **kw)
    for needle in needles:
        assert needle in exc.value.message, exc.value.message


def test_grid_limit_is_the_finest_accepted(walk):
    u = walk[:2000]
    K_max = grid_limit(u, LO, HI)
    y = plain_preisach(u, LO, HI, planted())
    fit_preisach(u, y, n_levels=K_max)
    with pytest.raises(InputError, match="too fine"):
        fit_preisach(u, y, n_levels=K_max + 1)


def test_model_file_round_trip_and_errors(tmp_path, model, walk):
    p = tmp_path / "p.yaml"
    save_model(model, p)
    back = load_model(p)
    assert np.array_equal(back.predict(walk)[0], model.predict(walk)[0])
    assert "weights:\n- [" in p.read_text()
    with pytest.raises(ModelFileError, match="row 2 of the triangle has 3"):
        model_from_dict({"kind": "preisach", "input_range": [0, 1], "weights": [[1], [1, 2, 3]]})
    with pytest.raises(ModelFileError, match="input_range"):
        model_from_dict({"kind": "preisach", "input_range": [1, 0], "weights": [[1]]})
