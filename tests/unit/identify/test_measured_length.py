"""Identification on measured-length records: the block solver against the in-memory one,
bounded memory, warm-up and initial memory, and bad inputs that once gave tracebacks."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from support.measured import T2_R, T2_W, multi_loop, pi_recording
from support.reference import plain_mpim, plain_pi, plain_rdpi

import hystctl.identify.streaming as streaming
from hystctl.errors import DataError, InputError
from hystctl.identify import MAX_OPERATORS, SampleError, fit, predict
from hystctl.identify.constraints import linear_fit, slope_margin
from hystctl.identify.regressors import design, layout
from hystctl.identify.thresholds import uniform_thresholds
from hystctl.models import TABLE_I, PIModel


def _today(kind, u, y, r, constraint="none", dt=None):
    """Today's solver: the whole regressor in memory (hystctl.identify.linear.solve & co)."""
    d = design(kind, u, r, dt=dt)
    return linear_fit(d, y, constraint, eps=slope_margin(u, y), lo=float(u.min()),
                      hi=float(u.max()))


def _blocks(kind, u, y, r, constraint="none", dt=None):
    d = layout(kind, u, r, dt=dt)
    return linear_fit(d, y, constraint, eps=slope_margin(u, y), lo=float(u.min()),
                      hi=float(u.max()))


def _forgotten(u, r):
    """First sample from which every play's output no longer depends on its initial state:
    the plain operator run from the two extreme consistent states agrees (piezo eq. 4)."""
    k = 0
    for ri in r:
        lo = plain_pi(u, [ri], [1.0], state=[u[0] - ri])
        hi = plain_pi(u, [ri], [1.0], state=[u[0] + ri])
        k = max(k, int(np.argmax(lo == hi)) if np.any(lo == hi) else u.size)
    return k


def _staircase(n):
    k = np.arange(n)
    return 0.55 + 0.45 * np.sin(2 * np.pi * k / 700.0) * (0.4 + 0.6 * k / n)


@pytest.mark.parametrize("kind", ["pi", "mpim", "rdpi"])
@pytest.mark.parametrize("constraint", ["none", "nonneg", "invertible"])
def test_block_solver_matches_todays_solver(kind, constraint):
    rng = np.random.default_rng(3)
    n, dt = 20_000, 2e-4
    if kind == "mpim":
        u = _staircase(n)
        y = TABLE_I.predict(u)[0] + 1e-3 * rng.standard_normal(n)
        r = TABLE_I.thresholds
    else:
        u = multi_loop(n, fs=1 / dt)
        y = plain_pi(u, T2_R, T2_W) + 0.05 * np.tanh(u / 9) + 1e-3 * rng.standard_normal(n)
        r = np.array(T2_R)
    x0, c0 = _today(kind, u, y, r, constraint, dt=dt)
    x1, c1 = _blocks(kind, u, y, r, constraint, dt=dt)
    assert c1 == pytest.approx(c0, rel=1e-6)
    tol = 1e-9 if constraint == "none" else 1e-7  # the constrained solvers iterate
    np.testing.assert_allclose(x1, x0, rtol=0, atol=tol * np.max(np.abs(x0)))


@pytest.mark.parametrize("csne", [1e6, 0.0])  # refined semi-normal equations / TSQR
def test_block_solver_ill_conditioned_matches_svd(monkeypatch, csne):
    monkeypatch.setattr(streaming, "CSNE_COND", csne)
    n = 30_000
    u = multi_loop(n)
    y = np.tanh(u / 30) + 1e-3 * np.random.default_rng(0).standard_normal(n)
    r = uniform_thresholds("pi", u, 120)
    x0, c0 = _today("pi", u, y, r)  # cond > 1e4: today's SVD path
    assert 1e4 < c0 < 1e6
    x1, c1 = _blocks("pi", u, y, r)
    assert c1 == pytest.approx(c0, rel=1e-4)
    np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-8 * np.max(np.abs(x0)))


def test_block_boundaries_do_not_matter(monkeypatch):
    t, u, z = pi_recording(9_999, noise=1e-3)
    one = fit("pi", u, z, thresholds=T2_R)
    monkeypatch.setattr(streaming, "BLOCK_BYTES", 8 * 8 * 97)  # 1024-row minimum blocks
    assert streaming.block_rows(8) == 1024
    many = fit("pi", u, z, thresholds=T2_R)
    np.testing.assert_allclose(many.model_.weights, one.model_.weights, rtol=0, atol=1e-12)


def test_memory_is_bounded_by_operators_not_samples():
    n, m = 200_000, 100
    u = multi_loop(n)
    z = plain_pi(u[:2000], T2_R, T2_W)  # warm the kernels' caches outside the measurement
    fit("pi", u[:2000], z, n_operators=4)
    z = np.tanh(u / 30)
    tracemalloc.start()
    res = fit("pi", u, z, n_operators=m)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    whole = n * (m + 1) * 8  # the regressor today's solver materializes: 162 MB
    assert res.n_samples == n
    # a few blocks (the kernel's output, the block, a product), a few signals, O(m^2)
    bound = 4 * streaming.BLOCK_BYTES + 16 * n * 8
    assert peak < bound < 0.6 * whole, (peak, bound, whole)


def test_planted_table_2_recovered_from_a_recording_that_starts_mid_history():
    n_before, n = 3_000, 20_000
    u_all = multi_loop(n_before + n, fs=5000.0)
    z_all = plain_pi(u_all, T2_R, T2_W)  # the actuator ran before the logger started
    u, z = u_all[n_before:], z_all[n_before:]
    zero = fit("pi", u, z, thresholds=T2_R)  # empty memory assumed: biased
    assert np.max(np.abs(zero.model_.weights - T2_W)) > 1e-3
    w = _forgotten(u, T2_R) + 1  # a warm-up over which the drive wipes out every state
    assert 0 < w < n // 2
    warm = fit("pi", u, z, thresholds=T2_R, warmup=w)
    np.testing.assert_allclose(warm.model_.weights, T2_W, rtol=0, atol=1e-9)
    assert warm.n_samples == n - w and warm.warmup == w and warm.rms_pct < 1e-9
    est = fit("pi", u, z, thresholds=T2_R, initial_state="estimate")
    # the weights come back; the memory is determined only as far as the output shows it
    # (states of coupled operators trade off at the 1e-6-of-range level), so the check is
    # the output: four orders of magnitude below the empty-memory fit
    np.testing.assert_allclose(est.model_.weights, T2_W, rtol=0, atol=1e-4)
    assert est.rms_pct < 1e-4 * zero.rms_pct and est.initial_state == "estimate"
    d = est.to_dict()
    assert d["first_scored"] == 0 and d["initial_state"] == "estimate" and len(d["state"]) == 7
    # a memory some history can leave: p(0) = clip(s, u0 - r, u0 + r), and r = 0 is u0
    lo, hi = u[0] - np.array(T2_R), u[0] + np.array(T2_R)
    assert np.all(est.state_ >= lo) and np.all(est.state_ <= hi) and est.state_[0] == u[0]


def test_predict_warmup_and_estimated_state():
    n_before, n = 3_000, 20_000
    u_all = multi_loop(n_before + n)
    model = PIModel(thresholds=T2_R, weights=T2_W, bias=0.3)
    z_all = plain_pi(u_all, T2_R, T2_W, bias=0.3)
    u, z = u_all[n_before:], z_all[n_before:]
    cold = predict(model, u, z)
    w = _forgotten(u, T2_R) + 1
    # the empty memory puts the errors at the start, none after the wipe-out
    assert cold.errors["max_pct"] > 1.0 and np.argmax(np.abs(cold.y_hat - z)) < w
    np.testing.assert_allclose(cold.y_hat[w:], z[w:], rtol=0, atol=1e-9)
    warm = predict(model, u, z, warmup=w)
    assert warm.n_scored == n - w and warm.errors["max_pct"] < 1e-9
    est = predict(model, u, z, initial_state="estimate")
    assert est.errors["max_pct"] < 1e-3 * cold.errors["max_pct"]
    assert est.to_dict()["initial_state"] == "estimate"
    inp = predict(model, u, z, initial_state="input")
    np.testing.assert_array_equal(inp.state_, np.full(7, u[0]))
    with pytest.raises(InputError, match="'estimate' needs the measured output"):
        predict(model, u, initial_state="estimate")
    with pytest.raises(InputError, match=r"warmup: 20000 warm-up samples leave 0 of the "
                                         r"20000 samples"):
        predict(model, u, z, warmup=20_000)


def test_mpim_and_rdpi_estimates():
    n_before, n = 1_500, 6_000
    y_all = _staircase(n_before + n)
    r, a, g = list(TABLE_I.thresholds), list(TABLE_I.weights), list(TABLE_I.poly)
    V_all = plain_mpim(y_all, r, a, g)
    res = fit("mpim", y_all[n_before:], V_all[n_before:], thresholds=r,
              initial_state="estimate")
    assert res.rms_pct < 1e-6
    np.testing.assert_allclose(res.model_.weights[1:], a[1:], rtol=0, atol=1e-6)
    dt = 1e-4
    t = np.arange(n_before + n) * dt
    u_all = 40.0 * np.sin(2 * np.pi * (5.0 * t + 20.0 * t**2)) * (1.0 - 0.4 * t / t[-1])
    k, aa = [1e-4, 3e-4, -2e-4, 5e-4], [0.6, 0.15, 0.1, 0.05]
    rr = [0.0, 5.0, 12.0, 20.0]
    z_all = plain_rdpi(list(u_all), rr, k, aa, 0.3, dt)
    res = fit("rdpi", u_all[n_before:], z_all[n_before:], thresholds=rr, dt=dt,
              warmup=2_000)
    np.testing.assert_allclose(res.model_.weights, aa, rtol=0, atol=1e-6)


def test_overflow_and_limits_are_messages():
    u = np.sin(np.linspace(0, 20, 500))
    y = 2 * u
    y[123] = 1e308  # once a LinAlgError traceback
    with pytest.raises(SampleError, match=r"output 'z': sample 123 is 1e\+308: too large"):
        from hystctl.models import Signal

        fit("pi", u, y, n_operators=3, output=Signal("z"))
    uu = u.copy()
    uu[7] = 1e60  # fine for a PI model's squares, but y^3 of an MPIM overflows
    with pytest.raises(SampleError, match=r"input: sample 7 is 1e\+60: too large .* mpim"):
        fit("mpim", uu, y, n_operators=3)
    y = 2 * u
    with pytest.raises(InputError, match=rf"n_operators: 100000 operators is above the fit's "
                                         rf"limit of {MAX_OPERATORS} \(raise it with "
                                         r"HYSTCTL_MAX_FIT_OPERATORS\)"):
        fit("pi", u, y, n_operators=100_000)
    with pytest.raises(InputError, match=r"warmup: 495 warm-up samples leave 5 of the 500 "
                                         r"samples to be fitted"):
        fit("pi", u, y, n_operators=5, warmup=495)
    with pytest.raises(InputError, match=r"method='varpro' fits from the papers' zero state"):
        fit("pi", u, y, n_operators=3, method="varpro", warmup=10)
    with pytest.raises(InputError, match="initial_state: unknown choice 'last'"):
        fit("pi", u, y, n_operators=3, initial_state="last")
    with pytest.raises(DataError, match=r"identically zero"):
        fit("pi", u, y, thresholds=[0.0, 0.5, 1.5])
