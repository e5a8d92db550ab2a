"""Closed loop: compiled kernel vs the plain Python reference, chunking, limits, errors."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hystctl.controllers import make_controller
from hystctl.errors import InputError
from hystctl.loop import LoopState, simulate, simulate_reference
from hystctl.models import MPIM, TABLE_I
from hystctl.noise import NOISE_BLOCK
from hystctl.plants import DEATwin

DT = 1e-3
FWD = MPIM(thresholds=[0.0, 0.2, 0.5], weights=[0.6, 0.2, 0.1], poly=[0.05, 0.1, 0.0])


def _ref(n, f=1.0, y_range=5.0):
    t = np.arange(n) * DT
    return y_range * (0.5 - 0.4 * np.cos(2 * np.pi * f * t))


def _controllers(nz):
    # an identified-looking model: Table I with its weights perturbed, not the twin's own
    ident = TABLE_I.copy(weights=TABLE_I.weights * 0.9)
    return [
        make_controller("none", normalization=nz),
        make_controller("none", map="no_bias", normalization=nz),
        make_controller("feedforward", model=ident, normalization=nz),
        make_controller("feedforward", model=FWD, normalization=nz),
        make_controller("pi", normalization=nz),
        make_controller("combined", model=ident, normalization=nz),
        make_controller("combined", model=FWD, kp=2.0, ki=40.0, normalization=nz),
    ]


def test_compiled_agrees_with_plain_reference():
    twin = DEATwin()
    r = _ref(2500, f=2.0)
    for c in _controllers(twin.normalization):
        a, sa = simulate(twin, c, r, DT, seed=11)
        b, sb = simulate_reference(twin, c, r, DT, seed=11)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12, err_msg=c.kind)
        np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12, err_msg=c.kind)
        # states to rounding relative to their size (the mode's velocity p' reaches ~3 1/s)
        np.testing.assert_allclose(sa.plant, sb.plant, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sa.controller, sb.controller, rtol=0, atol=1e-12)


def test_chunked_equals_whole_exactly():
    twin = DEATwin()
    n = NOISE_BLOCK + 3000  # chunks cross a noise block
    r = _ref(n, f=0.7)
    c = make_controller("combined", model=TABLE_I.copy(weights=TABLE_I.weights * 0.9))
    whole, s_whole = simulate(twin, c, r, DT, seed=4)
    cuts = [0, 1, 999, 40_000, NOISE_BLOCK + 1, n]
    state = None
    parts = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        res, state = simulate(twin, c, r[a:b], DT, seed=4, state=state)
        parts.append(res)
    for name in ("t", "r", "u", "y", "y_n", "u_n"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]),
                                      getattr(whole, name))
    np.testing.assert_array_equal(state.plant, s_whole.plant)
    assert state.k == n
    # the reference continues from the compiled loop's state as well
    ra, st1 = simulate_reference(twin, c, r[:300], DT, seed=4)
    rb, _ = simulate_reference(twin, c, r[300:600], DT, seed=4, state=st1)
    np.testing.assert_allclose(np.concatenate([ra.u, rb.u]), whole.u[:600], atol=1e-12)


def test_result_columns_and_units():
    twin = DEATwin()
    c = make_controller("none")
    res, _ = simulate(twin, c, _ref(1000), DT)
    df = res.to_pandas()
    # the order of a run's data.csv: t, reference, inputs, outputs, the plant's derived columns
    assert list(df.columns) == ["t", "r", "u", "y", "r_n", "u_n", "y_n"]
    np.testing.assert_allclose(df.t.to_numpy(), np.arange(1000) * DT)
    np.testing.assert_allclose(df.u_n, (df.u - 0.5) / 3.0, atol=1e-15)
    np.testing.assert_allclose(df.y_n, df.y / 5.0, atol=1e-15)


def test_bad_calls():
    twin = DEATwin()
    r = _ref(10)
    with pytest.raises(InputError, match="dt = 0.002"):
        simulate(twin, make_controller("pi", dt=0.002), r, DT)
    with pytest.raises(InputError, match="exceed the plant's limits"):
        simulate(twin, make_controller("none", limits=(0.0, 3.5)), r, DT)
    _, st1 = simulate(twin, make_controller("none"), r, DT, seed=1)
    with pytest.raises(InputError, match="seed"):
        simulate(twin, make_controller("none"), r, DT, seed=2, state=st1)
    with pytest.raises(InputError, match="controller part"):
        simulate(twin, make_controller("pi"), r, DT, seed=1,
                 state=LoopState(st1.plant, np.zeros(9), st1.k, 1))
    with pytest.raises(InputError, match="NaN"):
        simulate(twin, make_controller("none"), np.array([1.0, np.nan]), DT)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["none", "feedforward", "pi", "combined"]),
    model=st.sampled_from([TABLE_I, FWD]),
    kp=st.floats(0.0, 20.0),
    ki=st.floats(0.0, 200.0),
    lo=st.floats(0.5, 2.0),
    width=st.floats(0.05, 1.5),
    amp=st.floats(0.0, 20.0),
    off=st.floats(-10.0, 20.0),
    freq=st.floats(0.05, 20.0),
    seed=st.integers(0, 2**31),
)
def test_loop_never_leaves_limits(kind, model, kp, ki, lo, width, amp, off, freq, seed):
    twin = DEATwin(noise_std=0.01)
    hi = min(lo + width, 3.5)
    params = {"limits": (lo, hi)}
    if kind in ("pi", "combined"):
        params.update(kp=kp, ki=ki)
    # DIHC evaluating an inverse-direction model, or inverting a forward one
    c = make_controller(kind, model=model if kind in ("feedforward", "combined") else None,
                        **params)
    t = np.arange(2000) * DT
    r = off + amp * np.sin(2 * np.pi * freq * t) + np.random.default_rng(seed).normal(0, 1, 2000)
    res, _ = simulate(twin, c, r, DT, seed=seed)
    assert np.all(res.u >= lo) and np.all(res.u <= hi)


def test_borrowed_parameters_keep_nested_tuples_alive():
    """Parameters with nested tuples of arrays survive many borrowed calls (a double release
    would free the arrays: garbage values or a crash)."""
    from numba import njit

    from hystctl.loop.borrow import borrow_tuple

    @njit
    def use(p):
        b = borrow_tuple(p)
        acc = 0.0
        for _ in range(100):
            inner = b[1]
            acc += b[0][0] + inner[0][1] + inner[1]
        return acc

    a, c = np.ones(3), np.arange(4.0)
    for _ in range(20_000):
        assert use((a, (c, 2.0))) == 400.0
    np.testing.assert_array_equal(c, np.arange(4.0))
    np.testing.assert_array_equal(a, np.ones(3))
