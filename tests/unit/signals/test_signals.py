"""Signals against hand-evaluated formulas (DEA eq. 1, piezo Fig. 4b and Fig. 8)."""

import math

import numpy as np
import pytest

from hystctl import signals
from hystctl.errors import InputError


def test_time_vector_half_open_and_endpoint():
    t = signals.time_vector(50.0, 1e-3)
    assert t.dtype == np.float64 and t.size == 50000
    assert t[0] == 0.0 and t[-1] == pytest.approx(49.999, abs=1e-12)
    te = signals.time_vector(0.3, 1e-4, endpoint=True)
    assert te.size == 3001 and te[-1] == pytest.approx(0.3, abs=1e-12)


def test_sine_values():
    t = np.array([0.0, 0.25, 0.5, 0.75])
    v = signals.sine(t, amplitude=2.0, offset=1.0, frequency=1.0, phase=-math.pi / 2)
    np.testing.assert_allclose(v, [-1.0, 1.0, 3.0, 1.0], atol=1e-15)


def _eq1_by_hand(t, f):
    # DEA eq. 1, written out case by case
    cases = [(0.50, 1.00), (0.75, 1.25), (1.00, 1.50), (1.25, 1.75), (1.50, 2.00)]
    for k, (a, o) in enumerate(cases):
        if k / f <= t < (k + 1) / f:
            return a * math.sin(2 * math.pi * f * t - 0.5 * math.pi) + o
    raise AssertionError(t)


@pytest.mark.parametrize("f", [0.1, 0.5, 1.0])
def test_staircase_matches_eq1(f):
    dt = 1e-3
    t, v = signals.staircase(f, dt)
    assert t.size == round(5 / (f * dt))
    idx = np.linspace(0, t.size - 1, 97).astype(int)
    for i in idx:
        assert v[i] == pytest.approx(_eq1_by_hand(t[i], f), abs=1e-12)


def test_staircase_hand_points_at_01hz():
    t, v = signals.staircase(0.1, 1e-3)
    # t = 0: minimum 0.5 kV; t = 5 s: first peak 1.5 kV; t = 45 s: last peak 3.5 kV
    assert v[0] == pytest.approx(0.5, abs=1e-15)
    assert v[5000] == pytest.approx(1.5, abs=1e-12)
    assert v[45000] == pytest.approx(3.5, abs=1e-12)
    # t = 12.5 s, cycle 2: 0.75 sin(2 pi 1.25 - pi/2) + 1.25 = 0.75 * 0 + 1.25
    assert v[12500] == pytest.approx(1.25, abs=1e-12)
    # t = 31 s, cycle 4: 1.25 sin(2 pi 3.1 - pi/2) + 1.75
    assert v[31000] == pytest.approx(1.25 * math.sin(2 * math.pi * 3.1 - math.pi / 2) + 1.75,
                                     abs=1e-12)


def test_staircase_continuous_at_cycle_boundaries():
    f, dt = 0.1, 1e-3
    t, v = signals.staircase(f, dt)
    for k in range(1, 5):
        i = round(k / (f * dt))
        # every cycle starts at its minimum 0.5 kV, the previous ends there
        assert v[i] == pytest.approx(0.5, abs=1e-12)
        assert abs(v[i] - v[i - 1]) < 1e-5
    # largest step anywhere is the steepest slope times dt: 1.5 * 2 pi f dt
    assert np.max(np.abs(np.diff(v))) <= 1.5 * 2 * math.pi * f * dt * (1 + 1e-9)


def test_staircase_custom_and_errors():
    t, v = signals.staircase(1.0, 0.25, amplitudes=(1.0, 2.0), offsets=(0.0, 10.0), phase=0.0)
    np.testing.assert_allclose(v, [0, 1, 0, -1, 10, 12, 10, 8], atol=1e-12)
    with pytest.raises(InputError, match="same length"):
        signals.staircase(1.0, 0.01, amplitudes=(1.0,), offsets=(1.0, 2.0))
    with pytest.raises(InputError, match="frequency"):
        signals.staircase(0.0, 0.01)


def test_log_sweep_law():
    f0, f1, T, dt = 0.01, 10.0, 100.0, 1e-3
    t, v = signals.log_sweep(f0, f1, T, dt, amplitude=1.0, offset=2.0, phase=0.0)
    k = math.log(f1 / f0)

    def phi(tt):
        return 2 * math.pi * f0 * T / k * (math.exp(k * tt / T) - 1.0)

    for i in [0, 1, 777, 50000, 99999, 100000]:
        assert v[i] == pytest.approx(2.0 + math.sin(phi(t[i])), abs=1e-9)
    # instantaneous frequency = d phi / dt / 2 pi, checked by central differences
    h = 1e-6
    for tt in [0.0 + h, 10.0, 50.0, 99.0]:
        fi = (phi(tt + h) - phi(tt - h)) / (2 * h) / (2 * math.pi)
        assert signals.log_sweep_frequency(tt, f0, f1, T) == pytest.approx(fi, rel=1e-6)
    assert signals.log_sweep_frequency(0.0, f0, f1, T) == pytest.approx(f0)
    assert signals.log_sweep_frequency(T, f0, f1, T) == pytest.approx(f1)
    assert signals.log_sweep_frequency(T / 3, f0, f1, T) == pytest.approx(0.1)  # a decade / third
    t2, v2 = signals.log_sweep(f0, f1, T, dt, amplitude=1.5, offset=2.0)
    assert v2[0] == pytest.approx(0.5)  # default phase -pi/2: starts at the minimum


def test_multi_loop_fig4b():
    dt = 1e-4
    t, v = signals.multi_loop(dt)
    assert t.size == 3001 and t[-1] == pytest.approx(0.3)

    def by_hand(tt):
        if tt <= 0.1:
            return 50 * math.sin(10 * math.pi * tt)
        if tt <= 0.2:
            return 30 * math.sin(10 * math.pi * (tt - 0.1))
        return 20 * math.sin(10 * math.pi * (tt - 0.2))

    for i in range(0, 3001, 37):
        assert v[i] == pytest.approx(by_hand(t[i]), abs=1e-9)
    assert v[500] == pytest.approx(50.0) and v[1500] == pytest.approx(30.0)
    assert v[2500] == pytest.approx(20.0)
    np.testing.assert_allclose(v[[0, 1000, 2000, 3000]], 0.0, atol=1e-9)


def test_piezo_triangle_is_the_papers_two_lines():
    t, z = signals.piezo_triangle(1e-4)
    assert t[-1] == pytest.approx(0.15)
    up = t <= 0.075
    np.testing.assert_allclose(z[up], 480 * t[up] + 10, atol=1e-9)
    np.testing.assert_allclose(z[~up], -480 * t[~up] + 82, atol=1e-9)


def test_triangle_cycles_and_ramp():
    t, v = signals.triangle(0.25, low=-1.0, high=1.0, period=2.0, cycles=2)
    np.testing.assert_allclose(
        v, [-1, -0.5, 0, 0.5, 1, 0.5, 0, -0.5, -1, -0.5, 0, 0.5, 1, 0.5, 0, -0.5, -1], atol=1e-12
    )
    t, v = signals.ramp(0.1, start=2.0, stop=-3.0, duration=1.0)
    np.testing.assert_allclose(v, 2.0 - 5.0 * np.arange(11) / 10, atol=1e-12)
    with pytest.raises(InputError, match="cycles"):
        signals.triangle(0.1, low=0, high=1, period=1, cycles=0)
