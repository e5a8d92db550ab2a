"""Play and one-sided play kernels against sequences worked out by hand and a plain loop."""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.operators import one_sided_play, one_sided_play_sum, play, play_sum

U = [2.0, 3.0, 1.0, -1.0, 0.5, 2.0]


def plain_ops(u, r, s, one_sided):
    """Piezo eq. (4) / DEA eq. (3), one sample and one operator at a time."""
    s = list(s)
    out = []
    for uk in u:
        row = []
        for i, ri in enumerate(r):
            up = uk if one_sided else uk + ri
            s[i] = max(uk - ri, min(up, s[i]))
            row.append(s[i])
        out.append(row)
    return np.array(out), np.array(s)


def test_play_by_hand_zero_state():
    # r = 1, s(-1) = 0: max(u-1, min(u+1, s)) step by step
    # 2 -> max(1, min(3, 0)) = 1;  3 -> max(2, min(4, 1)) = 2;  1 -> max(0, min(2, 2)) = 2
    # -1 -> max(-2, min(0, 2)) = 0;  0.5 -> max(-0.5, min(1.5, 0)) = 0;  2 -> max(1, 0) = 1
    p, s = play(U, [1.0])
    assert p[:, 0].tolist() == [1.0, 2.0, 2.0, 0.0, 0.0, 1.0]
    assert s.tolist() == [1.0]


def test_play_by_hand_input_state():
    # s(-1) = u(0) = 2: 2 -> max(1, min(3, 2)) = 2; then as above from s = 2
    p, _ = play(U, [1.0], state="input")
    assert p[:, 0].tolist() == [2.0, 2.0, 2.0, 0.0, 0.0, 1.0]


def test_one_sided_by_hand_zero_state():
    # r = 1, s(-1) = 0: max(u-1, min(u, s))
    # 2 -> max(1, min(2, 0)) = 1;  3 -> max(2, min(3, 1)) = 2;  1 -> max(0, min(1, 2)) = 1
    # -1 -> max(-2, min(-1, 1)) = -1;  0.5 -> max(-0.5, min(0.5, -1)) = -0.5;  2 -> 1
    F, s = one_sided_play(U, [1.0])
    assert F[:, 0].tolist() == [1.0, 2.0, 1.0, -1.0, -0.5, 1.0]
    assert s.tolist() == [1.0]


def test_one_sided_by_hand_input_state():
    # s(-1) = 2: 2 -> max(1, min(2, 2)) = 2;  3 -> max(2, min(3, 2)) = 2;  then as above
    F, _ = one_sided_play(U, [1.0], state="input")
    assert F[:, 0].tolist() == [2.0, 2.0, 1.0, -1.0, -0.5, 1.0]


def test_zero_threshold_one_sided_is_identity():
    F, _ = one_sided_play(U, [0.0])
    assert F[:, 0].tolist() == U


@pytest.mark.parametrize("kernel,one_sided", [(play, False), (one_sided_play, True)])
def test_many_thresholds_vs_plain_loop(kernel, one_sided):
    rng = np.random.default_rng(3)
    u = np.cumsum(rng.normal(0.0, 0.3, 800))
    r = np.array([0.0, 0.05, 0.3, 0.7, 1.1, 2.0, 3.5])
    s0 = rng.normal(0.0, 1.0, r.size)
    for state, s_plain in (("zero", np.zeros(r.size)), ("input", np.full(r.size, u[0])),
                           (s0, s0)):
        got, s_got = kernel(u, r, state)
        want, s_want = plain_ops(u, r, s_plain, one_sided)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(s_got, s_want)


@pytest.mark.parametrize("kernel", [play, one_sided_play])
def test_split_run_equals_whole_run(kernel):
    rng = np.random.default_rng(4)
    u = np.cumsum(rng.normal(0.0, 0.2, 1000))
    r = np.array([0.0, 0.2, 0.5, 1.5])
    whole, s_whole = kernel(u, r)
    a, s_a = kernel(u[:377], r)
    b, s_b = kernel(u[377:], r, s_a)
    np.testing.assert_array_equal(np.vstack([a, b]), whole)
    np.testing.assert_array_equal(s_b, s_whole)


@pytest.mark.parametrize("kernel,summed", [(play, play_sum), (one_sided_play, one_sided_play_sum)])
def test_weighted_sum_equals_matrix(kernel, summed):
    rng = np.random.default_rng(5)
    u = np.cumsum(rng.normal(0.0, 0.2, 500))
    r = np.array([0.0, 0.1, 0.4, 1.0])
    w = np.array([1.0, -0.3, 0.25, 0.7])
    P, s1 = kernel(u, r)
    z, s2 = summed(u, r, w)
    want = [sum(w[i] * P[k, i] for i in range(r.size)) for k in range(u.size)]
    np.testing.assert_allclose(z, want, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(s1, s2)


@pytest.mark.parametrize(
    "r,match",
    [([0.0, -1.0], ">= 0"), ([0.5, 0.2], "strictly increasing"), ([0.1, 0.1], "strictly"),
     ([], "non-empty"), ([0.0, np.nan], "finite")],
)
def test_bad_thresholds(r, match):
    with pytest.raises(InputError, match=match):
        play([0.0, 1.0], r)


def test_bad_state():
    with pytest.raises(InputError, match="expected 2 values"):
        play([0.0, 1.0], [0.0, 1.0], state=[0.0])
    with pytest.raises(InputError, match="valid: 'zero', 'input'"):
        one_sided_play([0.0, 1.0], [0.0], state="relaxed")
