"""The coupling network's lanes: exp_lanes against math.exp, network_eval against eq. 8."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hystctl.models import CouplingNetwork
from hystctl.models.lanes import LANES, exp_lanes
from hystctl.models.network import network_eval, network_eval_py


@njit
def _exp_all(x):
    out = np.empty_like(x)
    for i in range(x.shape[0]):  # the loop LLVM vectorizes, as the network's
        out[i] = exp_lanes(x[i])
    return out


def _math_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def test_exp_lanes_is_within_one_ulp_of_math_exp_over_the_whole_double_range():
    rng = np.random.default_rng(7)
    edges = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 0.5 * math.log(2), -0.5 * math.log(2),
             709.782712893384, 709.7827128933841, 709.79, 710.0, 1e300, math.inf,
             -708.39641853226408, -708.4, -745.1332191019411, -745.14, -746.0, -1e300,
             -math.inf]
    x = np.concatenate([rng.uniform(-750.0, 715.0, 60_000), rng.uniform(-1.0, 1.0, 20_000),
                        rng.uniform(-40.0, 40.0, 20_000), rng.uniform(-745.2, -708.0, 20_000),
                        np.array(edges)])
    got = _exp_all(x)
    ref = np.array([_math_exp(v) for v in x])
    # both non-negative: the distance of the bit patterns is the distance in ulps (subnormal
    # results included; 0 and inf exact)
    ulps = np.abs(got.view(np.int64) - ref.view(np.int64))
    assert ulps.max() <= 1
    assert np.mean(ulps == 0) > 0.8
    assert got[x > 709.79].tolist() == [math.inf] * int(np.sum(x > 709.79))
    assert np.all(got[x < -745.14] == 0.0)
    assert np.isnan(_exp_all(np.array([math.nan]))[0])


def test_network_eval_in_lanes_equals_eq_8_for_one_two_and_partial_blocks():
    # 6 units (one padded block), 11 (two) and the unpadded coefficients (the one-by-one
    # remainder): the compiled lanes against the plain transcription with math.exp
    rng = np.random.default_rng(1)
    for n in (6, 11):
        net = CouplingNetwork(w_in=rng.normal(size=(n, 2)), b_in=rng.normal(size=n),
                              w_out=rng.normal(size=n), input_offset=[40, 0],
                              input_scale=[40, 90], b_out=0.3)
        coef = net.loop_coefficients()
        assert coef[0].size % LANES == 0 and coef[0].size >= n
        a, b, c, w = (np.ascontiguousarray(v[:n]) for v in coef[:4])
        u = rng.uniform(-30.0, 150.0, 200)
        f = rng.uniform(-60.0, 60.0, 200)
        # extremes: every sigmoid saturated both ways
        u[:2], f[:2] = (1e4, -1e4), (1e4, -1e4)
        for ui, fi in zip(u, f, strict=True):
            ref = network_eval_py(ui, fi, a, b, c, w, *coef[4:])
            scale = max(1.0, abs(ref))
            assert abs(network_eval(ui, fi, *coef) - ref) < 1e-14 * scale
            assert abs(network_eval(ui, fi, a, b, c, w, *coef[4:]) - ref) < 1e-14 * scale


def test_network_eval_in_range_is_network_eval_bit_for_bit_within_its_bound():
    # where arguments_in_range holds (|u| <= 150 V, |F| <= 100 N) the network without exp's
    # clamp gives network_eval's value to the last bit, the limits themselves included; at
    # limits that would take an argument beyond exp's range the bound says no
    from hystctl.models.network import arguments_in_range, network_eval_in_range

    rng = np.random.default_rng(2)
    net = CouplingNetwork(w_in=rng.normal(size=(6, 2)), b_in=rng.normal(size=6),
                          w_out=rng.normal(size=6), input_offset=[40, 0],
                          input_scale=[40, 90], b_out=0.3)
    coef = net.loop_coefficients()
    assert arguments_in_range(*coef[:3], 150.0, 100.0)
    assert not arguments_in_range(*coef[:3], 1e5, 100.0)
    assert not arguments_in_range(*coef[:3], math.inf, 100.0)
    u = np.r_[rng.uniform(-150.0, 150.0, 300), -150.0, 150.0, 150.0, np.nan]
    f = np.r_[rng.uniform(-100.0, 100.0, 300), -100.0, 100.0, -100.0, 0.0]
    got = np.array([network_eval_in_range(ui, fi, *coef) for ui, fi in zip(u, f, strict=True)])
    ref = np.array([network_eval(ui, fi, *coef) for ui, fi in zip(u, f, strict=True)])
    assert np.array_equal(got, ref, equal_nan=True)
