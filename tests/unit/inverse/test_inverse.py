"""Inverses against independent references: inverse∘forward = identity, plain transcriptions.

References used here and not taken from the code under test: a plain-Python transcription of
piezo eqs. 16–18, a plain-Python play-model forward pass, a plain bisection solve of the
per-sample equation, and the original input that produced a target (the identity).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from support.reference import plain_pi

from hystctl.errors import InputError, ModelFileError, NotInvertibleError
from hystctl.files.modelfile import load_model, save_model
from hystctl.inverse import (
    InverseModel,
    check_invertible,
    invert,
    numerical_inverse,
    pi_inverse,
    pi_inverse_state,
    rdpi_inverse,
)
from hystctl.inverse.kernels import _series, _series_root, solve_step, solve_step_near
from hystctl.models import MPIM, TABLE_I, PIModel, RDPIModel, Signal

# piezo paper, Table 2, classical PI
R2 = np.array([0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0])
W2 = np.array([0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367])
DT = 1e-4


def plain_inverse_params(r, w):
    """Piezo eqs. (16)-(18) transcribed literally."""
    n = len(r)
    rp = [sum(w[j] * (r[i] - r[j]) for j in range(i + 1)) for i in range(n)]
    wp = [1.0 / w[0]]
    for i in range(1, n):
        wp.append(-w[i] / (sum(w[: i + 1]) * sum(w[:i])))
    return np.array(rp), np.array(wp)




@pytest.fixture
def pi_model():
    return PIModel(
        thresholds=R2, weights=W2, bias=1.5, input_bias=-2.0,
        input=Signal("u", "V"), output=Signal("z", "um"), notes="Table 2",
    )


@pytest.fixture
def minor_loops():
    # sine with minor loops: a 23 Hz modulation on a 5 Hz carrier, 1 s at 10 kHz
    t = np.arange(0.0, 1.0, DT)
    return 50.0 * np.sin(2 * math.pi * 5 * t) * (1 + 0.3 * np.sin(2 * math.pi * 23 * t))


def random_walk(n, seed, step=3.0):
    return np.cumsum(np.random.default_rng(seed).normal(0.0, step, n))


# -- PI analytic (eqs. 16-18) -------------------------------------------------------------
def test_pi_inverse_matches_transcription(pi_model):
    inv = pi_inverse(pi_model)
    rp, wp = plain_inverse_params(list(R2), list(W2))
    np.testing.assert_allclose(inv.thresholds, rp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(inv.weights, wp, rtol=1e-13, atol=0)
    assert inv.bias == pi_model.input_bias and inv.input_bias == pi_model.bias
    assert inv.direction == "inverse"
    assert inv.input == Signal("z", "um") and inv.output == Signal("u", "V")


def test_pi_inverse_identity_on_minor_loops(pi_model, minor_loops):
    u = minor_loops
    z = plain_pi(u, R2, W2, 1.5, -2.0)
    inv = pi_inverse(pi_model)
    u_hat, _ = inv.predict(z)
    np.testing.assert_allclose(u_hat, u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plain_pi(u_hat, R2, W2, 1.5, -2.0), z, rtol=0, atol=1e-9)
    # and the other way round: inverse first, forward second, for an arbitrary target
    target = 30.0 * np.sin(np.linspace(0, 12 * math.pi, 4000)) + 5 * np.cos(np.arange(4000) / 7)
    np.testing.assert_allclose(pi_model(inv(target)), target, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pi_inverse_identity_random_walk_any_history(pi_model, seed):
    u = random_walk(6000, seed)
    inv = pi_inverse(pi_model)
    # "input" convention on both sides
    z, _ = pi_model.predict(u, state="input")
    np.testing.assert_allclose(inv.predict(z, state="input")[0], u, rtol=0, atol=1e-9)
    # an arbitrary history: the forward state after one walk, mapped to the inverse state
    _, p = pi_model.predict(random_walk(3000, seed + 10))
    z2, _ = pi_model.predict(u, state=p)
    u2, q = inv.predict(z2, state=pi_inverse_state(pi_model, p))
    np.testing.assert_allclose(u2, u, rtol=0, atol=1e-9)


def test_pi_inverse_is_an_involution(pi_model):
    back = pi_inverse(pi_inverse(pi_model))
    np.testing.assert_allclose(back.thresholds, R2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.weights, W2, rtol=1e-12, atol=1e-15)
    assert (back.bias, back.input_bias) == (1.5, -2.0)
    assert back.direction == "forward" and back.input == pi_model.input


# -- numerical inverses --------------------------------------------------------------------
def test_numerical_pi_equals_analytic(pi_model, minor_loops):
    z = pi_model(minor_loops)
    u_num, _ = numerical_inverse(pi_model, z)
    u_ana, _ = pi_inverse(pi_model).predict(z)
    np.testing.assert_allclose(u_num, u_ana, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u_num, minor_loops, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [5, 6])
def test_numerical_pi_any_history(pi_model, seed):
    _, p = pi_model.predict(random_walk(2000, seed + 20))
    u = random_walk(8000, seed)
    z, _ = pi_model.predict(u, state=p)
    u_hat, _ = numerical_inverse(pi_model, z, state=p)
    np.testing.assert_allclose(plain_pi(u_hat, R2, W2, 1.5, -2.0, state=p), z, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u_hat, u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [3, 4])
def test_numerical_mpim_table_i_any_history(seed):
    rng = np.random.default_rng(seed)
    # a history in [0, 1], then a target produced from a continuation
    hist = np.clip(0.5 + np.cumsum(rng.normal(0, 0.02, 3000)), 0.0, 1.0)
    y = np.clip(hist[-1] + np.cumsum(rng.normal(0, 0.02, 20000)), 0.0, 1.0)
    _, s0 = TABLE_I.predict(hist)
    V, _ = TABLE_I.predict(y, state=s0)
    y_hat, st = numerical_inverse(TABLE_I, V, state=s0)
    np.testing.assert_allclose(TABLE_I.predict(y_hat, state=s0)[0], V, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y_hat, y, rtol=0, atol=1e-9)
    # split run == one run, exactly
    a, sa = numerical_inverse(TABLE_I, V[:7000], state=s0)
    b, sb = numerical_inverse(TABLE_I, V[7000:], state=sa)
    np.testing.assert_array_equal(np.concatenate([a, b]), y_hat)
    np.testing.assert_array_equal(sb, st)


def _plain_solve(target, r, a, g, s, one_sided):
    # plain bisection on f(v) = g1 v^3 + g2 v + g3 + sum a_i P_i(v; s_i)
    def f(v):
        acc = g[0] * v**3 + g[1] * v + g[2]
        for ri, ai, si in zip(r, a, s, strict=True):
            p = max(v - ri, min(v, si)) if one_sided else max(v - ri, min(v + ri, si))
            acc += ai * p
        return acc

    lo, hi = -100.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < target else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("one_sided", [True, False])
def test_solve_step_matches_plain_bisection(one_sided):
    rng = np.random.default_rng(7)
    r = np.array([0.0, 0.1, 0.2, 0.4, 0.9])
    a = np.array([1.0, -0.1, 0.2, -0.05, 0.3])
    g = (0.05, 0.5, 0.1) if one_sided else (0.0, 0.0, 0.1)
    for _ in range(300):
        s = rng.uniform(-1, 1, 5)
        target = rng.uniform(-3, 3)
        v0 = rng.uniform(-2, 2)
        ref = _plain_solve(target, r, a, g, s, one_sided)
        s_new = s.copy()
        v = solve_step(target, v0, r, a, *g, s_new, one_sided, 1.0)
        assert abs(v - ref) <= 1e-12
        op = (lambda x, ri, si: max(x - ri, min(x, si))) if one_sided else (
            lambda x, ri, si: max(x - ri, min(x + ri, si)))
        np.testing.assert_array_equal(s_new, [op(v, ri, si) for ri, si in zip(r, s, strict=True)])


@pytest.mark.parametrize("one_sided", [True, False])
def test_solve_step_near_continues_to_the_root(one_sided):
    # a slow walk with reversals (the continuation's case) and jumps (beyond the series'
    # bound or the piece: the piece walk's case), against plain bisection and the piece walk
    rng = np.random.default_rng(11)
    r = np.array([0.0, 0.1, 0.2, 0.4, 0.9])
    a = np.array([1.0, -0.1, 0.2, -0.05, 0.3])
    g = (0.05, 0.5, 0.1) if one_sided else (0.0, 0.0, 0.1)
    steps = rng.normal(0.0, 3e-3, 400)
    steps[::50] = rng.uniform(-1.0, 1.0, 8)
    op = (lambda x, ri, si: max(x - ri, min(x, si))) if one_sided else (
        lambda x, ri, si: max(x - ri, min(x + ri, si)))
    s = np.zeros(5)
    v = 0.0
    for target in 0.3 + np.cumsum(steps):
        before = s.copy()
        ref = _plain_solve(target, r, a, g, before, one_sided)
        walk = solve_step(target, v, r, a, *g, before.copy(), one_sided, 1.0)
        v = solve_step_near(target, v, r, a, *g, s, one_sided, 1.0)
        assert abs(v - ref) <= 1e-12
        assert abs(v - walk) <= 8 * 2.2e-16 * max(1.0, abs(v))  # the same root
        np.testing.assert_array_equal(s, [op(v, ri, si) for ri, si in zip(r, before, strict=True)])


def _exact_root(p1, b, g1, delta, d):
    # Newton's steps in exact rational arithmetic from d (quadratic convergence: three steps
    # take an error of 1e-16 far below the double's resolution)
    from fractions import Fraction

    p1, b, g1, delta, d = (Fraction(x) for x in (p1, b, g1, delta, d))
    for _ in range(3):
        d -= (p1 * d + b * d * d + g1 * d**3 - delta) / (p1 + 2 * b * d + 3 * g1 * d * d)
    return d


def test_the_inverse_series_finds_the_piece_root_to_rounding():
    # the series of solve_step_near alone: where its bound accepts it, the root of
    # p1 d + b d^2 + g1 d^3 = delta to within eps * max(1, |x|), against exact arithmetic
    from fractions import Fraction

    rng = np.random.default_rng(5)
    taken = 0
    for _ in range(300):
        p1, b, g1, v = (rng.uniform(0.2, 3.0), rng.uniform(-2, 2), rng.uniform(-1, 1),
                        rng.uniform(-1, 1))
        delta = p1 * rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-7, -1)
        x, ok = _series_root(delta, _series(p1, b, g1), v)
        if abs(delta / p1) < 1e-3 * p1 / (p1 + abs(b) + abs(g1)):
            assert ok  # small steps are the series' own
        if ok:
            taken += 1
            exact = Fraction(v) + _exact_root(p1, b, g1, delta, x - v)
            assert abs(float(Fraction(x) - exact)) <= 2.2e-16 * max(1.0, abs(x))
    assert taken > 100
    # a step beyond the bound is refused (the piece walk takes it)
    assert not _series_root(0.3, _series(1.0, 1.0, 0.5), 0.0)[1]


# -- rate-dependent PI ---------------------------------------------------------------------
def _rdpi(kscale, rate_tau=0.0):
    a = np.array([0.644080, 0.124298, 0.121281, 0.089255, 0.080102, 0.05, 0.1])
    k = kscale * np.array([1.0, -0.5, 2.0, 1.0, 0.5, -1.0, 1.5])
    return RDPIModel(thresholds=R2, weights=a, slopes=k, bias=0.3, rate_tau=rate_tau)


def test_rdpi_inverse_reduces_to_pi_inverse_at_zero_slopes(minor_loops):
    rd = _rdpi(0.0)
    pi = PIModel(thresholds=rd.thresholds, weights=rd.weights, bias=rd.bias)
    z = pi(minor_loops)
    u_rd, _ = rdpi_inverse(rd).predict(z, dt=DT)
    u_pi, _ = pi_inverse(pi).predict(z)
    np.testing.assert_allclose(u_rd, u_pi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u_rd, minor_loops, rtol=0, atol=1e-9)


@pytest.mark.parametrize("rate_tau", [0.0, 5e-4])
def test_rdpi_numerical_inverse_is_exact(minor_loops, rate_tau):
    rd = _rdpi(1e-7, rate_tau)
    z, _ = rd.predict(minor_loops, dt=DT)
    u, _ = numerical_inverse(rd, z, dt=DT)
    np.testing.assert_allclose(rd.predict(u, dt=DT)[0], z, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u, minor_loops, rtol=0, atol=1e-9)
    # split run == one run
    a, sa = numerical_inverse(rd, z[:3333], dt=DT)
    b, _ = numerical_inverse(rd, z[3333:], dt=DT, state=sa)
    np.testing.assert_allclose(np.concatenate([a, b]), u, rtol=0, atol=0)


def test_rdpi_analytic_inverse_measured_against_exact(minor_loops):
    """Measured: the causal analytic inverse leaves (d - d_hat) * sum k_i p_i.

    For slopes 1e-7 (rate term up to ~2% of the weights here) its error is below 1e-4 of the
    output range (measured 2.0e-5), and about 18 times below the error of ignoring the rate
    (the zero-rate inverse, measured 3.8e-4).
    """
    rd = _rdpi(1e-7)
    z, _ = rd.predict(minor_loops, dt=DT)
    u_exact, _ = numerical_inverse(rd, z, dt=DT)
    u_ana, _ = rdpi_inverse(rd).predict(z, dt=DT)
    u_static, _ = pi_inverse(PIModel(thresholds=R2, weights=rd.weights, bias=rd.bias)).predict(z)
    span = np.ptp(z)
    err_ana = np.max(np.abs(rd.predict(u_ana, dt=DT)[0] - z)) / span
    err_static = np.max(np.abs(rd.predict(u_static, dt=DT)[0] - z)) / span
    assert err_ana < 1e-4
    assert err_ana < 0.1 * err_static
    assert np.max(np.abs(u_ana - u_exact)) < 1e-4 * np.ptp(u_exact)


def test_rdpi_analytic_split_run_equals_whole(minor_loops):
    rd = _rdpi(1e-7)
    inv = rdpi_inverse(rd)
    z, _ = rd.predict(minor_loops, dt=DT)
    u, st = inv.predict(z, dt=DT)
    a, sa = inv.predict(z[:4321], dt=DT)
    b, sb = inv.predict(z[4321:], dt=DT, state=sa)
    np.testing.assert_array_equal(np.concatenate([a, b]), u)
    np.testing.assert_array_equal(sb, st)


# -- invertibility checks ------------------------------------------------------------------
def test_table2_pi_passes_the_cumulative_sum_check():
    # cumulative sums by hand: 0.644, 0.768, 0.890, 0.979, 1.059, 0.805, 1.348 -> all > 0
    assert min(sum(W2[: i + 1]) for i in range(7)) > 0.6
    check_invertible(PIModel(thresholds=R2, weights=W2))


def test_negative_cumulative_sum_names_the_operator():
    w = W2.copy()
    w[5] = -1.08  # cumulative sum at r = 25 becomes 1.059016 - 1.08 = -0.020984
    m = PIModel(thresholds=R2, weights=w)
    with pytest.raises(NotInvertibleError, match=r"operator 6 \(r = 25\).*-0\.020984 <= 0"):
        check_invertible(m)
    with pytest.raises(NotInvertibleError, match="operator 6"):
        invert(m)
    with pytest.raises(NotInvertibleError, match="operator 6"):
        pi_inverse(m)


def test_pi_with_positive_first_threshold_is_not_invertible():
    with pytest.raises(NotInvertibleError, match=r"operator 1 .*r = 5"):
        check_invertible(PIModel(thresholds=R2 + 5.0, weights=np.abs(W2)))


def test_mpim_fold_names_the_range():
    check_invertible(TABLE_I)
    # worst slope 1.1591 + 3 g1 y^2 with g1 = -0.5 vanishes at y = sqrt(1.1591 / 1.5) = 0.879
    folded = TABLE_I.copy(poly=np.array([-0.5, 2.1901, 0.0012]))
    y_fold = math.sqrt((2.1901 - 0.7243 - 0.1067 - 0.1150 - 0.0415 - 0.0435) / 1.5)
    with pytest.raises(NotInvertibleError, match=r"\[0, 1\].*\[0\.879") as exc:
        check_invertible(folded)
    assert f"{y_fold:.3f}" == "0.879" and "fold" in str(exc.value)
    check_invertible(folded, input_range=(0.0, 0.85))
    with pytest.raises(NotInvertibleError):
        invert(folded)


def test_rdpi_check_at_rates():
    rd = RDPIModel(  # piezo Table 2, rate-dependent PI
        thresholds=R2,
        weights=[0.001178, 3.218373, 6.441789, 9.661166, 12.88137, 16.10247, 19.32157],
        slopes=[-0.001260, 0.006158, 0.012658, 0.019138, 0.025697, 0.032294, 0.037195],
    )
    check_invertible(rd)  # zero rate: all a_i > 0
    # 50 sin(5 pi t) reaches du/dt = +-250 pi: w_1 = -0.00126 * 785.4 + 0.001178 < 0, and at
    # -785.4: w_1 + w_2 = 0.99077 + (-0.006158 * 785.4 + 3.218373) = -0.62733 < 0
    with pytest.raises(NotInvertibleError, match=r"du/dt = 785.*operator 1 \(r = 0\)"):
        check_invertible(rd, rates=(0.0, 250 * math.pi))
    with pytest.raises(NotInvertibleError, match=r"du/dt = -785.*operator 2 \(r = 5\).*-0\.6273"):
        check_invertible(rd, rates=(-250 * math.pi, 0.0))


# -- invert() and the InverseModel ---------------------------------------------------------
def test_invert_dispatch(pi_model):
    assert isinstance(invert(pi_model), PIModel)
    inv_m = invert(TABLE_I)
    assert isinstance(inv_m, InverseModel) and inv_m.method == "numerical"
    assert inv_m.direction == "forward" and inv_m.input == TABLE_I.output
    assert invert(inv_m) is TABLE_I
    assert invert(_rdpi(1e-7)).method == "analytic"
    with pytest.raises(InputError, match="analytic"):
        invert(TABLE_I, method="analytic")


@pytest.mark.parametrize(
    "model",
    [
        InverseModel(of=TABLE_I, method="numerical"),
        InverseModel(of=PIModel(thresholds=R2, weights=W2, bias=1.0), method="analytic"),
        InverseModel(of=PIModel(thresholds=R2, weights=W2, input_bias=2.0), method="numerical"),
        InverseModel(of=_rdpi(1e-7), method="analytic"),
        InverseModel(of=_rdpi(1e-7, 1e-3), method="numerical"),
    ],
    ids=["mpim-num", "pi-ana", "pi-num", "rdpi-ana", "rdpi-num"],
)
def test_inverse_model_file_round_trip(model, tmp_path):
    path = tmp_path / "inv.yaml"
    save_model(model, path)
    text = path.read_text()
    assert "kind: inverse" in text and f"method: {model.method}" in text
    back = load_model(path)
    assert isinstance(back, InverseModel) and back.to_dict() == model.to_dict()
    # the wrapped model's output is the inverse's input: inverse∘forward = identity
    t = np.arange(0, 0.3, DT)
    if model.of.kind == "mpim":
        u = 0.5 + 0.4 * np.sin(2 * math.pi * 3 * t)
    else:
        u = 40 * np.sin(2 * math.pi * 5 * t) * (1 + 0.3 * np.sin(2 * math.pi * 23 * t))
    z, _ = model.of.predict(u, dt=DT)
    u_hat, _ = back.predict(z, dt=DT)
    tol = 1e-4 * np.ptp(u) if model.method == "analytic" and model.of.kind == "rdpi" else 1e-9
    np.testing.assert_allclose(u_hat, u, rtol=0, atol=tol)


def test_inverse_model_file_errors(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("kind: inverse\nmethod: analytic\nmodel:\n  kind: mpim\n"
                    "  thresholds: [0.0]\n  weights: [1.0]\n  poly: [0.0, 1.0, 0.0]\n")
    with pytest.raises(ModelFileError, match=r"bad\.yaml.*method.*numerical"):
        load_model(path)
    path.write_text("kind: inverse\nmethod: sideways\nmodel: {kind: pi, thresholds: [0.0], "
                    "weights: [1.0]}\n")
    with pytest.raises(ModelFileError, match=r"bad\.yaml:2"):
        load_model(path)


def test_mpim_numerical_inverse_model_input_convention():
    inv = InverseModel(of=MPIM(thresholds=TABLE_I.thresholds, weights=TABLE_I.weights,
                               poly=TABLE_I.poly))
    y = 0.3 + 0.2 * np.sin(np.linspace(0, 6 * math.pi, 3000))
    V, _ = inv.of.predict(y, state="input")
    np.testing.assert_allclose(inv.predict(V, state="input")[0], y, rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ["numerical", "analytic"])
def test_inverse_model_accepts_a_forward_state(method, pi_model):
    inv = InverseModel(of=pi_model, method=method)
    _, p = pi_model.predict(random_walk(1500, 30))
    u = random_walk(3000, 31)
    z, _ = pi_model.predict(u, state=p)
    np.testing.assert_allclose(inv.predict(z, state=p)[0], u, rtol=0, atol=1e-9)
    # MPIM: a forward state handed to the numerical inverse
    y = np.clip(0.4 + np.cumsum(np.random.default_rng(32).normal(0, 0.02, 3000)), 0.0, 1.0)
    _, s0 = TABLE_I.predict(y[:1000])
    V, _ = TABLE_I.predict(y[1000:], state=s0)
    np.testing.assert_allclose(InverseModel(of=TABLE_I).predict(V, state=s0)[0], y[1000:],
                               rtol=0, atol=1e-9)


# --- targets beyond a fold of the model -------------------------------------------------
# f(v) = 3 v - v^3 (one r = 0 operator with weight 0) rises to its maximum 2 at v = 1 and
# falls beyond; its minimum is -2 at v = -1.


def _fold_solve(target, v0):
    from hystctl.inverse.kernels import solve_step

    s = np.zeros(1)
    return solve_step(target, v0, np.array([0.0]), np.array([0.0]), -1.0, 3.0, 0.0, s, True, 1.0)


@pytest.mark.parametrize("target, fold", [(2.5, 1.0), (-2.5, -1.0)])
def test_target_beyond_fold_returns_the_fold(target, fold):
    v = _fold_solve(target, 0.0)
    assert abs(v - fold) < 1e-6  # golden section on a flat top: sqrt(eps) in v
    assert 3 * v - v**3 == pytest.approx(2.0 * np.sign(fold), abs=1e-12)


def test_start_beyond_fold_still_finds_the_root_on_the_rising_branch():
    # from v0 = 1.5 (past the maximum) the target 1.0 is reached on the rising branch:
    # the root of 3 v - v^3 = 1 in (-1, 1) is 2 cos(4 pi / 9)
    v = _fold_solve(1.0, 1.5)
    assert v == pytest.approx(2 * np.cos(4 * np.pi / 9), abs=1e-12)



@pytest.mark.parametrize("target, v0, expected", [
    # the fold itself as the start (the previous sample's answer to a target beyond reach),
    # f falls on both sides of it: the answer stays the fold (it used to double away to 1e58)
    (2.5, 1.0, 1.0), (2.5, 1.0 + 1e-9, 1.0), (-2.5, -1.0, -1.0), (-2.5, -1.0 - 1e-9, -1.0),
    # past the maximum (below the minimum), the target beyond reach: the fold
    (2.5, 1.5, 1.0), (-2.5, -1.5, -1.0),
    # past the maximum or below the minimum, the target within reach: the root on the rising
    # branch (-1, 1); 3 v - v^3 = +-1 there at v = +-2 cos(4 pi / 9)
    (1.0, 1.5, 2 * np.cos(4 * np.pi / 9)), (-1.0, 1.5, -2 * np.cos(4 * np.pi / 9)),
    (1.0, -1.5, 2 * np.cos(4 * np.pi / 9)), (-1.0, -1.5, -2 * np.cos(4 * np.pi / 9)),
    # from the fold, a target just within reach: back down the rising branch
    (1.9, 1.0, brentq(lambda x: 3 * x - x**3 - 1.9, -1.0, 1.0, xtol=1e-15)),
])
def test_starts_beyond_a_fold(target, v0, expected):
    v = _fold_solve(target, v0)
    tol = 1e-6 if abs(target) > 2 else 1e-12  # a flat top: sqrt(eps) in v
    assert v == pytest.approx(expected, abs=tol)
    assert 3 * v - v**3 == pytest.approx(max(-2.0, min(2.0, target)), abs=1e-12)


def test_a_target_beyond_reach_held_for_many_samples_stays_at_the_fold():
    # Table I's weights 5 % larger: the MPIM's largest output on its rising branch from rest
    # is below V_n = 1 (3.5 kV); the solve holds the fold sample after sample
    from hystctl.inverse.kernels import solve_step

    m = TABLE_I
    w = m.weights * 1.05
    g1, g2, g3 = m.poly
    h = np.linspace(0.0, 1.5, 150001)
    top = w @ np.maximum(h[None, :] - m.thresholds[:, None], 0.0) + g3 + h * (g2 + g1 * h * h)
    assert top.max() < 1.0
    s = np.zeros(m.n_operators)
    v = 0.0
    for _ in range(1000):
        v = solve_step(1.0, v, m.thresholds, w, g1, g2, g3, s, True, 1.0)
        assert abs(v - h[np.argmax(top)]) < 2e-5


def test_table_i_never_returns_an_unbounded_input():
    # random histories on [0, 1.2]: target V_n = 1 (3.5 kV) is sometimes past the fold of the
    # Table I MPIM; the solve must then return the fold, a finite input near the range
    from hystctl.inverse.kernels import eval_step, solve_step

    m = TABLE_I
    g1, g2, g3 = m.poly
    rng = np.random.default_rng(0)
    s = np.zeros(m.n_operators)
    for uk in rng.uniform(0.0, 1.2, 2000):
        for i in range(m.n_operators):
            s[i] = max(uk - m.thresholds[i], min(uk, s[i]))
        for target in (1.0, 1.05):
            ss = s.copy()
            v = solve_step(target, uk, m.thresholds, m.weights, g1, g2, g3, ss, True, 1.0)
            assert np.isfinite(v) and -0.5 < v < 1.5
            def f_at(x, s=s):
                return eval_step(x, m.thresholds, m.weights, g1, g2, g3, s, True)[0]

            f = f_at(v)
            if abs(f - target) > 1e-9:
                # unreachable: v must be the fold, the local maximum of f below the target
                assert f < target
                assert f >= f_at(v - 1e-3) and f >= f_at(v + 1e-3)


@pytest.mark.parametrize("tau", [0.0, 3e-4])
def test_rdpi_inverse_step_pre_equals_eqs_19_21_as_printed(tau):
    # the compensator's step with its constants precomputed (1/dt, cumulative sums) against
    # the plain transcription of eqs. 19-21 (rdpi_inverse_step_py), on a random-reversal target
    # with slopes large enough that some rates have no inverse (NaN on both sides)
    from numba import njit

    from hystctl.inverse.analytic import pi_inverse_params
    from hystctl.inverse.crpi import (
        inverse_size,
        rate_bounds,
        rdpi_inverse_step_pre,
        rdpi_inverse_step_py,
    )

    @njit
    def run(x, st, r, k, a, inv_dt, alpha, r0, w0, ca, ck, lo, hi):
        out = np.empty(x.shape[0])
        for t in range(x.shape[0]):
            out[t] = rdpi_inverse_step_pre(x[t], st, 0, r, k, a, inv_dt, alpha, r0, w0, ca, ck,
                                           lo, hi)
        return out

    r = np.array([0.0, 5, 10, 15, 20, 25, 45])
    a = np.array([0.65, 0.16, 0.05, 0.04, 0.01, 0.07, 0.02])
    k = np.array([1e-4, 3e-6, -9e-5, -4e-5, 2e-5, -1e-4, -1e-4])
    bias, dt = 0.3, 1e-4
    alpha = dt / (tau + dt)
    r0, w0 = pi_inverse_params(r, a)
    rng = np.random.default_rng(3)
    z = np.cumsum(rng.normal(scale=0.4, size=1500)) + 20.0
    m = r.size
    st0 = np.zeros(inverse_size(m))
    st0[m] = st0[2 * m + 2] = np.nan
    st_c = st0.copy()
    ca, ck = np.cumsum(a), np.cumsum(k)
    u_c = run(z - bias, st_c, r, k, a, 1.0 / dt, alpha, r0, w0, ca, ck, *rate_bounds(ca, ck))
    st_p = list(st0)
    u_p = np.array([rdpi_inverse_step_py(zt, st_p, 0, r, k, a, bias, dt, alpha, r0, w0)
                    for zt in z])
    assert np.array_equal(np.isnan(u_c), np.isnan(u_p))
    assert np.isnan(u_p).any() and not np.isnan(u_p).all()
    ok = ~np.isnan(u_p)
    assert np.max(np.abs(u_c[ok] - u_p[ok])) < 1e-12 * max(1.0, np.max(np.abs(u_p[ok])))
    assert np.max(np.abs(st_c - np.array(st_p))) < 1e-12 * max(1.0, np.max(np.abs(st_c)))


def test_rate_bounds_give_the_loops_verdict_to_the_last_bit():
    # the two bounds against the loop over the operators' W_i = ca_i + ck_i dh <= 0 they
    # replace, on rates at and a few ulps around every operator's boundary, and far away
    from hystctl.inverse.crpi import rate_bounds

    rng = np.random.default_rng(5)
    for _ in range(20):
        ca = np.cumsum(rng.uniform(0.01, 1.0, size=6))
        ck = np.cumsum(rng.normal(scale=1e-3, size=6))
        ck[rng.integers(6)] = 0.0
        lo, hi = rate_bounds(ca, ck)
        dhs = [np.nan, np.inf, -np.inf, 0.0, 1e300, -1e300]
        for c0, c1 in zip(ca, ck, strict=True):
            if c1 != 0.0:
                t = -c0 / c1
                for n in range(-4, 5):
                    dhs.append(t + n * np.spacing(t))
        for dh in dhs:
            with np.errstate(invalid="ignore"):  # 0 * inf: NaN, no verdict, as in the loop
                loop = bool(np.any(ca + ck * dh <= 0.0))
            assert (dh <= lo or dh >= hi) == loop, (ca, ck, dh)


def test_pi_inverse_step_pre_is_the_rate_step_at_zero_slopes_bit_for_bit():
    # a rate-free part (every k_i = 0, the piezo load model) skips the rate estimate: the same
    # voltage, to the last bit, as the full step with k = 0 on a random-reversal target
    from numba import njit

    from hystctl.inverse.analytic import pi_inverse_params
    from hystctl.inverse.crpi import (
        inverse_size,
        pi_inverse_step_pre,
        rate_bounds,
        rdpi_inverse_step_pre,
    )

    @njit
    def run(x, st_full, st_free, r, k, a, inv_dt, alpha, r0, w0, ca, ck, lo, hi):
        out = np.empty((x.shape[0], 2))
        for t in range(x.shape[0]):
            out[t, 0] = rdpi_inverse_step_pre(x[t], st_full, 0, r, k, a, inv_dt, alpha, r0, w0,
                                              ca, ck, lo, hi)
            out[t, 1] = pi_inverse_step_pre(x[t], st_free, 0, r, a, inv_dt, alpha, ca)
        return out

    r = np.array([0.0, 10, 20, 30, 40])
    a = np.array([0.014, 0.0, 3e-4, 3e-3, -4e-3])
    k = np.zeros(5)
    dt = 1e-4
    r0, w0 = pi_inverse_params(r, a)
    rng = np.random.default_rng(11)
    x = np.cumsum(rng.normal(scale=2.0, size=3000))
    st = np.zeros(inverse_size(5))
    st[5] = st[12] = np.nan
    ca, ck = np.cumsum(a), np.cumsum(k)
    out = run(x, st.copy(), st.copy(), r, k, a, 1.0 / dt, 0.5, r0, w0, ca, ck,
              *rate_bounds(ca, ck))
    assert np.array_equal(out[:, 0], out[:, 1])
    assert np.ptp(out[:, 0]) > 100.0  # the input moves through every operator
