"""Models against plain-Python transcriptions of the papers' equations; model files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.reference import plain_mpim, plain_pi, plain_rdpi

from hystctl.errors import InputError, ModelFileError
from hystctl.files.modelfile import load_model, save_model
from hystctl.models import MPIM, TABLE_I, PIModel, RDPIModel


@pytest.fixture
def wiggly():
    t = np.arange(0.0, 2.0, 1e-3)
    return 0.5 + 0.3 * np.sin(2 * math.pi * 1.3 * t) + 0.15 * np.sin(2 * math.pi * 7.1 * t)


def test_pi_matches_plain(wiggly):
    r = [0.0, 0.05, 0.1, 0.3]
    w = [0.9, 0.2, -0.1, 0.3]
    m = PIModel(thresholds=r, weights=w, bias=0.25, input_bias=0.1)
    np.testing.assert_allclose(m(wiggly), plain_pi(wiggly, r, w, 0.25, 0.1), rtol=0, atol=1e-13)


def test_mpim_table_i_matches_plain(wiggly):
    expected = plain_mpim(wiggly, TABLE_I.thresholds, TABLE_I.weights, TABLE_I.poly)
    np.testing.assert_allclose(TABLE_I(wiggly), expected, rtol=0, atol=1e-13)


def test_rdpi_matches_plain(wiggly):
    r = [0.0, 0.1, 0.2]
    k = [0.01, -0.002, 0.004]
    a = [1.0, 0.3, 0.2]
    m = RDPIModel(thresholds=r, weights=a, slopes=k, bias=-0.5)
    got = m(wiggly, dt=1e-3)
    np.testing.assert_allclose(got, plain_rdpi(wiggly, r, k, a, -0.5, 1e-3), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "model",
    [
        PIModel(thresholds=[0, 0.1], weights=[1.0, 0.5], bias=0.2),
        TABLE_I,
        RDPIModel(thresholds=[0, 0.1], weights=[1.0, 0.5], slopes=[0.01, 0.0], rate_tau=0.002),
    ],
    ids=["pi", "mpim", "rdpi"],
)
def test_split_run_equals_whole_run(model, wiggly):
    whole, s_end = model.predict(wiggly, dt=1e-3)
    first, s = model.predict(wiggly[:777], dt=1e-3)
    second, s2 = model.predict(wiggly[777:], dt=1e-3, state=s)
    np.testing.assert_array_equal(np.concatenate([first, second]), whole)
    np.testing.assert_array_equal(s2, s_end)


def test_mpim_linear_gain_and_min_slope():
    assert TABLE_I.linear_gain() == pytest.approx(2.1901 - 0.7243, abs=1e-12)
    # worst case on [0, 1]: g2 + a1 + (a2..a5) + 3 g1 * 1^2
    expected = 2.1901 - 0.7243 - (0.1067 + 0.1150 + 0.0415 + 0.0435) + 3 * -0.2657
    assert TABLE_I.min_slope(0.0, 1.0) == pytest.approx(expected, abs=1e-12)


def test_mpim_increasing_on_unit_range_for_random_histories():
    rng = np.random.default_rng(1)
    y = np.clip(np.cumsum(rng.normal(0, 0.02, 20000)) % 1.0, 0, 1)
    v = TABLE_I(y)
    # strictly increasing in y for a fixed history: compare step signs
    dy = np.diff(y)
    dv = np.diff(v)
    moving = np.abs(dy) > 1e-9
    assert np.all(np.sign(dv[moving]) == np.sign(dy[moving]))


@pytest.mark.parametrize(
    "model",
    [
        PIModel(thresholds=[0, 0.1], weights=[1.0, 0.5], bias=0.2, input_bias=-0.1),
        TABLE_I,
        RDPIModel(
            thresholds=[0, 5], weights=[1.0, 0.5], slopes=[0.01, -0.02], bias=3, rate_tau=0.01
        ),
    ],
    ids=["pi", "mpim", "rdpi"],
)
def test_model_file_round_trip(model, tmp_path):
    path = tmp_path / "m.yaml"
    save_model(model, path)
    back = load_model(path)
    assert type(back) is type(model)
    assert back.to_dict() == model.to_dict()


def _write(tmp_path, text):
    p = tmp_path / "model.yaml"
    p.write_text(text)
    return p


def test_model_file_extra_key_names_line(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [0, 1]\nweights: [1, 2]\ncolour: red\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:4: colour: unknown key"):
        load_model(p)


def test_model_file_missing_key(tmp_path):
    p = _write(tmp_path, "kind: mpim\nthresholds: [0, 1]\nweights: [1, 2]\n")
    with pytest.raises(ModelFileError, match=r"poly: required key is missing"):
        load_model(p)


def test_model_file_unknown_kind_lists_valid(tmp_path):
    p = _write(tmp_path, "kind: magic\nthresholds: [0]\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:1: kind: unknown kind 'magic'.*pi"):
        load_model(p)


def test_model_file_unsorted_thresholds(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [0, 2, 1]\nweights: [1, 2, 3]\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:2: .*strictly increasing"):
        load_model(p)


def test_model_file_negative_threshold(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [-1, 2]\nweights: [1, 2]\n")
    with pytest.raises(ModelFileError, match=r">= 0"):
        load_model(p)


def test_model_file_weight_count_mismatch(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [0, 1, 2]\nweights: [1, 2]\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:3: .*weights: expected 3 values"):
        load_model(p)


def test_model_file_python_tag_refused(tmp_path):
    p = _write(tmp_path, "kind: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:1: YAML error: .*refused"):
        load_model(p)


def test_model_file_syntax_error_has_line(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [0, 1\nweights: [1]\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:\d+: YAML error"):
        load_model(p)


def test_model_file_missing(tmp_path):
    with pytest.raises(ModelFileError, match="no such file"):
        load_model(tmp_path / "nope.yaml")


def test_model_file_wrong_type(tmp_path):
    p = _write(tmp_path, "kind: pi\nthresholds: [0, 1]\nweights: [1, abc]\n")
    with pytest.raises(ModelFileError, match=r"model\.yaml:3: weights\.1: "):
        load_model(p)


def test_predict_rejects_nan_and_missing_dt():
    with pytest.raises(InputError, match="NaN"):
        TABLE_I(np.array([0.1, np.nan]))
    m = RDPIModel(thresholds=[0], weights=[1.0], slopes=[0.0])
    with pytest.raises(InputError, match="dt > 0"):
        m(np.array([0.1, 0.2]))


def test_bad_poly():
    with pytest.raises(InputError, match="three finite numbers"):
        MPIM(thresholds=[0], weights=[1.0], poly=[1.0, 2.0])
