"""Identification: planted parameters recovered from data made by plain-Python models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.reference import plain_mpim, plain_pi, plain_rdpi

from hystctl.errors import DataError, InputError
from hystctl.identify import FitResult, evaluate, fit, uniform_thresholds
from hystctl.models import MPIM, PIModel, Signal

# --- plain references (written out here on purpose, not hystctl's) ------------------------


def plain_staircase(f, dt):
    """DEA eq. (1): five sine cycles of growing amplitude and offset, phase -pi/2."""
    amps = [0.50, 0.75, 1.00, 1.25, 1.50]
    offs = [1.00, 1.25, 1.50, 1.75, 2.00]
    t = [k * dt for k in range(int(round(5 / f / dt)))]
    v = []
    for tk in t:
        c = min(int(tk * f), 4)
        v.append(amps[c] * math.sin(2 * math.pi * f * tk - 0.5 * math.pi) + offs[c])
    return np.array(v)








def plain_multi_loop(dt, amps=(50.0, 30.0, 20.0), f=5.0):
    """Piezo Fig. 4b: sine loops of decreasing amplitude, one cycle each."""
    u = []
    for amp in amps:
        for n in range(int(round(1 / f / dt))):
            u.append(amp * math.sin(2 * math.pi * f * n * dt))
    return np.array(u)


# DEA Table I
R_I = [0.0, 0.1, 0.2, 0.4, 0.9]
A_I = [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
G_I = [-0.2657, 2.1901, 0.0012]
# piezo Table 2, classical PI
R_2 = [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 45.0]
W_2 = [0.644080, 0.124298, 0.121281, 0.089255, 0.080102, -0.254660, 0.543367]


@pytest.fixture(scope="module")
def dea_data():
    v = plain_staircase(1.0, 1e-3)
    y = (v - 0.5) / 3.0  # staircase spans [0.5, 3.5]: normalized displacement in [0, 1]
    return y, plain_mpim(y, R_I, A_I, G_I)


# --- fixed thresholds ---------------------------------------------------------------------


def test_dea_table_i_recovered(dea_data):
    y, V = dea_data
    res = fit("mpim", y, V, thresholds=R_I, direction="inverse",
              input=Signal("y", "normalized displacement"),
              output=Signal("V", "normalized voltage"))
    m = res.model_
    assert isinstance(m, MPIM) and m.direction == "inverse" and m.input.name == "y"
    assert abs(m.poly[0] - (-0.2657)) < 1e-9
    assert abs(m.poly[1] - (2.1901 - 0.7243)) < 1e-9  # g2 + a_1 = 1.4658
    assert abs(m.poly[2] - 0.0012) < 1e-9
    assert m.weights[0] == 0.0
    np.testing.assert_allclose(m.weights[1:], A_I[1:], rtol=0, atol=1e-9)
    assert "merged into g2" in res.notes
    assert res.rms_pct < 1e-9 and res.max_pct < 1e-9
    assert res.n_samples == y.size and res.method == "lsq" and 1.0 <= res.cond < 1e6


def test_piezo_table_2_pi_recovered():
    dt = 1e-4
    u = plain_multi_loop(dt)
    z = plain_pi(u, R_2, W_2)
    res = fit("pi", u, z, thresholds=R_2)
    assert isinstance(res.model_, PIModel)
    np.testing.assert_allclose(res.model_.weights, W_2, rtol=0, atol=1e-9)
    assert abs(res.model_.bias) < 1e-9 and res.model_.input_bias == 0.0


@pytest.mark.parametrize("tau", [0.0, 2e-4])
def test_rdpi_planted_recovered(tau):
    dt = 1e-4
    t = np.arange(3000) * dt
    # changing frequency so that rate and level are not collinear
    u = 40.0 * np.sin(2 * np.pi * (5.0 * t + 20.0 * t**2)) * (1.0 - 0.5 * t / t[-1])
    r = [0.0, 5.0, 12.0, 20.0]
    k = [1e-4, 3e-4, -2e-4, 5e-4]
    a = [0.6, 0.15, 0.1, 0.05]
    z = plain_rdpi(list(u), r, k, a, 0.3, dt, tau)
    res = fit("rdpi", u, z, thresholds=r, dt=dt, rate_tau=tau)
    m = res.model_
    np.testing.assert_allclose(m.slopes, k, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.weights, a, rtol=0, atol=1e-9)
    assert abs(m.bias - 0.3) < 1e-9 and m.rate_tau == tau


def test_default_thresholds_follow_documented_rule(dea_data):
    y, V = dea_data
    np.testing.assert_allclose(uniform_thresholds("mpim", y, 5), [0, 0.2, 0.4, 0.6, 0.8],
                               atol=1e-15)
    u = plain_multi_loop(1e-4)
    # symmetric: i * (max - min) / (2 n) = i * 100 / 8
    np.testing.assert_allclose(uniform_thresholds("pi", u, 4), [0, 12.5, 25, 37.5], atol=1e-12)
    res = fit("mpim", y, V, n_operators=5)
    np.testing.assert_allclose(res.model_.thresholds, [0, 0.2, 0.4, 0.6, 0.8], atol=1e-15)


# --- free thresholds ----------------------------------------------------------------------


def test_varpro_recovers_planted_pi_thresholds():
    dt = 2e-4
    u = plain_multi_loop(dt, amps=(50.0, 35.0, 20.0, 45.0))
    r_true = [0.0, 7.0, 16.0, 31.0]
    w_true = [0.5, 0.2, 0.15, 0.3]
    z = plain_pi(u, r_true, w_true, bias=1.0)
    at_truth = fit("pi", u, z, thresholds=r_true)
    res = fit("pi", u, z, n_operators=4, method="varpro")
    np.testing.assert_allclose(res.model_.thresholds, r_true, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.model_.weights, w_true, rtol=0, atol=1e-6)
    assert res.rms <= at_truth.rms + 1e-9
    assert "varpro" in res.notes


def test_varpro_recovers_planted_mpim_thresholds():
    y = (plain_staircase(1.0, 2e-3) - 0.5) / 3.0
    r_true = [0.0, 0.15, 0.35, 0.7]
    a_true = [0.4, -0.2, -0.1, -0.15]
    g = [-0.3, 1.2, 0.01]
    V = plain_mpim(y, r_true, a_true, g)
    res = fit("mpim", y, V, n_operators=4, method="varpro")
    np.testing.assert_allclose(res.model_.thresholds, r_true, rtol=0, atol=1e-6)
    at_truth = fit("mpim", y, V, thresholds=r_true)
    assert res.rms <= at_truth.rms + 1e-9


def test_varpro_free_first_threshold_recovers_positive_r1():
    # the DEA paper's model class: every threshold free, here a planted r_1 > 0
    y = (plain_staircase(1.0, 2e-3) - 0.5) / 3.0
    r_true = [0.05, 0.2, 0.45, 0.7]
    a_true = [0.4, -0.2, -0.1, -0.15]
    g = [-0.3, 1.2, 0.01]
    V = plain_mpim(y, r_true, a_true, g)
    res = fit("mpim", y, V, n_operators=4, method="varpro", free_first=True)
    np.testing.assert_allclose(res.model_.thresholds, r_true, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.model_.weights, a_true, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.model_.poly, g, rtol=0, atol=1e-6)
    assert "first threshold free" in res.notes and "merged" not in res.notes
    # without the option the first threshold stays exactly 0 (one parameter fewer): worse
    fixed = fit("mpim", y, V, n_operators=4, method="varpro")
    assert fixed.model_.thresholds[0] == 0.0
    assert res.rms < 1e-9 < fixed.rms
    with pytest.raises(InputError, match="free_first: only method='varpro'"):
        fit("mpim", y, V, n_operators=4, method="lsq", free_first=True)


@pytest.mark.parametrize("kind", ["mpim", "pi"])
def test_varpro_screening_cost_matches_plain_lstsq(kind):
    from hystctl.identify.varpro import _Dictionary

    if kind == "mpim":
        u = (plain_staircase(1.0, 5e-3) - 0.5) / 3.0
        z = plain_mpim(u, R_I, A_I, G_I) + 0.01 * np.sin(40 * u)
        cand = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.9])
    else:
        u = plain_multi_loop(1e-3)
        z = plain_pi(u, [0.0, 7.0, 16.0, 31.0], [0.5, 0.2, 0.15, 0.3], 1.0) + np.sin(u / 7)
        cand = np.array([0.0, 3.0, 7.0, 12.0, 16.0, 24.0, 31.0])
    dic = _Dictionary(kind, u, z, cand, fixed_zero=True, dt=None, rate_tau=0.0)
    subsets = np.array([[1, 3, 5], [2, 3, 6], [1, 2, 4]])  # r = 0 always included
    for row, cost in zip(subsets, dic.costs(subsets), strict=True):
        r = [0.0] + [float(cand[k]) for k in row]
        if kind == "mpim":  # y^3, y, 1 and plain one-sided plays, DEA eqs. (3)-(4)
            cols = [u**3, u, np.ones_like(u)]
            cols += [plain_mpim(u, [ri], [1.0], [0.0, 0.0, 0.0]) for ri in r[1:]]
        else:  # plain plays, piezo eqs. (4)-(5)
            cols = [plain_pi(u, [ri], [1.0]) for ri in r] + [np.ones_like(u)]
        A = np.column_stack(cols)
        e = A @ np.linalg.lstsq(A, z, rcond=None)[0] - z
        # normal equations: accurate to ~cond^2 * 1e-16 of ||z||^2 (cond ~ 1e2 here)
        assert abs(cost - float(e @ e)) <= 1e-11 * float(z @ z)
        assert cost >= 0.0


def test_multistart_returns_valid_sorted_model():
    y = (plain_staircase(1.0, 5e-3) - 0.5) / 3.0
    V = plain_mpim(y, R_I, A_I, G_I)
    res = fit("mpim", y, V, n_operators=5, method="multistart", n_starts=2, max_iter=12,
              seed=1)
    m = res.model_
    assert np.all(m.thresholds >= 0) and np.all(np.diff(m.thresholds) > 0)
    assert res.method == "multistart" and "multistart" in res.notes
    # its reported errors are the model's errors, recomputed by the plain model
    V_hat = plain_mpim(y, list(m.thresholds), list(m.weights), list(m.poly))
    e = np.abs(V - V_hat)
    assert abs(res.rms - math.sqrt(float(np.mean(e * e)))) < 1e-12
    assert abs(res.max_abs - float(e.max())) < 1e-12
    again = fit("mpim", y, V, n_operators=5, method="multistart", n_starts=2, max_iter=12,
                seed=1)
    np.testing.assert_array_equal(again.model_.thresholds, m.thresholds)  # seeded


# --- constraints ----------------------------------------------------------------------------


def test_pi_invertible_constraint():
    dt = 1e-4
    u = plain_multi_loop(dt)
    r = [0.0, 10.0, 20.0, 30.0]
    w = [1.0, -0.7, -0.6, 0.2]  # cumulative sums 1, 0.3, -0.3, -0.1: not invertible
    z = plain_pi(u, r, w)
    free = fit("pi", u, z, thresholds=r)
    assert np.min(np.cumsum(free.model_.weights)) < 0
    res = fit("pi", u, z, thresholds=r, constraint="invertible")
    c = np.cumsum(res.model_.weights)
    assert np.all(c > 0)
    # the same problem solved another way: trust-region bounded least squares on the plain
    # regressor in cumulative variables c = cumsum(w) >= eps (w = D c)
    from scipy.optimize import lsq_linear

    P = np.column_stack([plain_pi(u, r, np.eye(4)[i]) for i in range(4)] + [np.ones(u.size)])
    eps = 1e-6 * np.ptp(z) / np.ptp(u)
    D = np.eye(5)
    for j in range(1, 4):
        D[j, j - 1] = -1.0
    ref = lsq_linear(P @ D, z, bounds=([eps] * 4 + [-np.inf], np.inf), method="trf",
                     tol=1e-14, lsmr_tol="auto", max_iter=5000)
    x_ref = D @ ref.x
    np.testing.assert_allclose(res.model_.weights, x_ref[:4], rtol=0, atol=1e-6)
    ours = np.sum((P @ np.concatenate([res.model_.weights, [res.model_.bias]]) - z) ** 2)
    assert ours <= np.sum((P @ x_ref - z) ** 2) * (1 + 1e-9)


def test_pi_nonneg_matches_nnls():
    from scipy.optimize import nnls

    dt = 1e-4
    u = plain_multi_loop(dt)
    r = [0.0, 10.0, 20.0, 30.0]
    z = plain_pi(u, r, [1.0, -0.3, 0.2, -0.1], bias=0.5)
    res = fit("pi", u, z, thresholds=r, constraint="nonneg")
    assert np.all(res.model_.weights >= 0)
    # bias is free: split it into two non-negative columns +1 and -1
    P = np.column_stack([plain_pi(u, r, np.eye(4)[i]) for i in range(4)]
                        + [np.ones(u.size), -np.ones(u.size)])
    x, _ = nnls(P, z)
    np.testing.assert_allclose(res.model_.weights, x[:4], rtol=0, atol=1e-7)
    assert abs(res.model_.bias - (x[4] - x[5])) < 1e-6


def test_mpim_invertible_constraint(dea_data):
    y, _ = dea_data
    g = [-0.8, 2.1901, 0.0012]  # strongly negative cubic: the slope falls below 0 near y = 1
    V = plain_mpim(y, R_I, A_I, g)
    free = fit("mpim", y, V, thresholds=R_I)
    assert free.model_.min_slope(0.0, 1.0) < 0
    res = fit("mpim", y, V, thresholds=R_I, constraint="invertible")
    assert res.model_.min_slope(0.0, 1.0) > 0
    assert "invertible" in res.notes
    # already-invertible data: the constraint is inactive and Table I comes back exactly
    ok = fit("mpim", y, plain_mpim(y, R_I, A_I, G_I), thresholds=R_I, constraint="invertible")
    assert abs(ok.model_.poly[0] - G_I[0]) < 1e-9


def test_rdpi_invertible_constraint():
    dt = 1e-4
    t = np.arange(3000) * dt
    u = 40.0 * np.sin(2 * np.pi * (5.0 * t + 20.0 * t**2))
    r = [0.0, 5.0, 12.0]
    k = [-8e-4, 0.0, 0.0]  # at high rates the first dynamic weight turns negative
    a = [0.6, 0.1, 0.1]
    z = plain_rdpi(list(u), r, k, a, 0.0, dt)
    rate = np.concatenate([[0.0], np.diff(u) / dt])
    free = fit("rdpi", u, z, thresholds=r, dt=dt)
    worst = lambda m: min(np.cumsum(m.slopes * d + m.weights).min()  # noqa: E731
                          for d in (rate.min(), rate.max()))
    assert worst(free.model_) < 0
    res = fit("rdpi", u, z, thresholds=r, dt=dt, constraint="invertible")
    assert worst(res.model_) > 0


# --- evaluate, results, errors ----------------------------------------------------------------


def test_evaluate_by_hand():
    model = PIModel(thresholds=[0.0], weights=[2.0], bias=1.0)  # y_hat = 2 u + 1 = 1, 3, 5, 7
    y = [1.5, 3.0, 4.0, 7.0]  # errors 0.5, 0, 1, 0; range 7 - 1.5 = 5.5
    e = evaluate(model, [0.0, 1.0, 2.0, 3.0], y)
    rms = math.sqrt((0.25 + 1.0) / 4)
    assert e["rms"] == pytest.approx(rms, abs=1e-15)
    assert e["max_abs"] == pytest.approx(1.0, abs=1e-15)
    assert e["rms_pct"] == pytest.approx(100 * rms / 5.5, abs=1e-13)
    assert e["max_pct"] == pytest.approx(100 / 5.5, abs=1e-13)


def test_fit_result_plain_dict(dea_data):
    y, V = dea_data
    res = fit("mpim", y, V, thresholds=R_I)
    assert isinstance(res, FitResult)
    d = res.to_dict()
    assert all(type(d[k]) is float for k in ("rms_pct", "max_pct", "rms", "max_abs", "cond",
                                              "seconds"))
    assert type(d["n_samples"]) is int and d["method"] == "lsq"
    df = res.to_pandas()
    assert df.shape[0] == 1 and df["kind"][0] == "mpim"


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(kind="prandtl"), "valid kinds: pi, mpim, rdpi"),
        (dict(method="lbfgs"), "valid: lsq, varpro, multistart"),
        (dict(constraint="positive"), "valid: none, nonneg, invertible"),
        (dict(thresholds=[0.0, 0.5, 0.2]), "strictly increasing"),
        (dict(thresholds=[-0.1, 0.2]), ">= 0"),
        (dict(y=[1.0, 2.0]), "lengths differ"),
        (dict(y=[0.0, np.nan, 1.0, 2.0] * 5), "NaN"),
        (dict(u=[0.0, 1.0, 0.5], y=[0.0, 1.0, 2.0], thresholds=[0.0, 0.3]),
         "3 samples cannot determine 3 parameters"),
        (dict(kind="rdpi"), "dt > 0"),
        (dict(n_operators=0), "integer >= 1"),
        (dict(thresholds=[0.0, 0.2], n_operators=3), "disagrees"),
        (dict(method="multistart", constraint="nonneg"), "constraint='none'"),
    ],
)
def test_bad_inputs(kwargs, match):
    u = np.sin(np.linspace(0, 6, 20))
    args = dict(kind="pi", u=u, y=2 * u)
    args.update(kwargs)
    kind, uu, yy = args.pop("kind"), args.pop("u"), args.pop("y")
    with pytest.raises(InputError, match=match):
        fit(kind, uu, yy, **args)


def test_dead_operator_named():
    u = np.sin(np.linspace(0, 6, 200))  # range 2: symmetric thresholds must stay below 1
    with pytest.raises(DataError, match=r"p\(r=1.5\).*identically zero"):
        fit("pi", u, u, thresholds=[0.0, 0.5, 1.5])


@pytest.mark.parametrize("kind", ["pi", "mpim", "rdpi"])
def test_varpro_jacobian_matches_central_differences(kind):
    from hystctl.identify.regressors import design
    from hystctl.identify.varpro import _Projection

    dt = 2e-4
    if kind == "mpim":
        u = (plain_staircase(1.0, 2e-3) - 0.5) / 3.0
        z = plain_mpim(u, R_I, A_I, G_I) + 0.01 * np.sin(40 * u)  # residual != 0
        r = np.array([0.0, 0.1313, 0.2571, 0.4433, 0.8537])  # off the staircase peaks
    else:
        u = plain_multi_loop(dt)
        z = plain_pi(u, [0.0, 7.0, 16.0, 31.0], [0.5, 0.2, 0.15, 0.3], 1.0) + np.sin(u / 7)
        z = z + (1e-3 * np.gradient(u) / dt * np.tanh(u / 10) if kind == "rdpi" else 0.0)
        r = np.array([0.0, 9.0, 14.0, 33.0])
    free = np.arange(1, r.size)

    def rho(rr):
        return _Projection(design(kind, u, rr, dt=dt, check=False), z).rho

    J = _Projection(design(kind, u, r, dt=dt, check=False), z).jacobian(u, free)
    h = 1e-6 * np.ptp(u)
    for jj, i in enumerate(free):
        e = np.zeros(r.size)
        e[i] = h
        fd = (rho(r + e) - rho(r - e)) / (2 * h)
        # piecewise-smooth in r: a few samples switch branch inside +-h, so compare in norm
        assert np.linalg.norm(J[:, jj] - fd) <= 1e-4 * np.linalg.norm(fd)


def test_mpim_without_zero_threshold_keeps_every_weight():
    y = (plain_staircase(1.0, 2e-3) - 0.5) / 3.0
    r = [0.05, 0.3, 0.6]
    a = [-0.3, 0.2, -0.1]
    g = [-0.2, 1.5, 0.02]
    res = fit("mpim", y, plain_mpim(y, r, a, g), thresholds=r)
    np.testing.assert_allclose(res.model_.weights, a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.model_.poly, g, rtol=0, atol=1e-9)
    assert "merged" not in res.notes


def test_model_file_round_trip_with_fit_block(tmp_path, dea_data):
    from hystctl.files.modelfile import load_model, save_model

    y, V = dea_data
    res = fit("mpim", y, V, thresholds=R_I, direction="inverse")
    save_model(res.model_, tmp_path / "m.yaml", fit=res.to_dict())
    back = load_model(tmp_path / "m.yaml")
    np.testing.assert_array_equal(back.weights, res.model_.weights)
    np.testing.assert_array_equal(back.poly, res.model_.poly)
    assert back.direction == "inverse"
    e = evaluate(back, y, V)
    assert e["rms_pct"] < 1e-9


def test_varpro_with_invertible_constraint():
    u = plain_multi_loop(5e-4)
    z = plain_pi(u, [0.0, 10.0, 20.0, 30.0], [1.0, -0.7, -0.6, 0.2])  # not invertible
    res = fit("pi", u, z, n_operators=4, method="varpro", constraint="invertible",
              n_starts=1, max_iter=10)
    assert np.all(np.cumsum(res.model_.weights) > 0)
    assert np.all(np.diff(res.model_.thresholds) > 0) and res.model_.thresholds[0] == 0.0
