"""Metrics against hand computations (DEA eqs. 6-7, piezo Table 3)."""

import math

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.metrics import tracking as metrics


def test_e_rms_e_m_by_hand():
    r = np.array([0.0, 1.0, 2.0, 4.0])
    y = np.array([0.5, 1.0, 1.0, 4.0])
    # errors 0.5, 0, -1 (at r = 2), 0; range 4
    assert metrics.e_rms(r, y) == pytest.approx(100 * math.sqrt((0.25 + 1.0) / 4) / 4, rel=1e-15)
    # |r - y| max = 1 although r - y's own maximum is 0.5 (the reading of eq. 7)
    assert metrics.e_m(r, y) == pytest.approx(25.0, rel=1e-15)
    assert metrics.abs_errors(r, y) == {"max": 1.0, "min": 0.0, "mean": 0.375}


def test_sine_error_closed_form():
    # y = r + c sin: rms of the error is c / sqrt(2) over whole cycles, range of r is 2A
    t = np.arange(1000) * 1e-3
    r = 0.5 + 0.4 * np.sin(2 * np.pi * t)
    y = r - 0.01 * np.sin(2 * np.pi * 3 * t)
    assert metrics.e_rms(r, y) == pytest.approx(100 * 0.01 / math.sqrt(2) / 0.8, rel=1e-12)
    assert metrics.e_m(r, y) == pytest.approx(100 * 0.01 / 0.8, rel=1e-6)


def test_errors_are_rejected():
    with pytest.raises(InputError, match="same non-zero length"):
        metrics.e_rms([1, 2], [1, 2, 3])
    with pytest.raises(InputError, match="constant"):
        metrics.e_m([1, 1, 1], [1, 2, 3])
    with pytest.raises(InputError, match="NaN"):
        metrics.e_rms([1, 2], [1, np.nan])


def test_cycle_selection():
    f, dt = 0.5, 0.1  # 20 samples per cycle; 4.5 cycles recorded
    t = np.arange(90) * dt
    assert metrics.cycle_indices(t, f, "last") == [3]  # the half cycle 4 is not complete
    assert metrics.cycle_indices(t, f, "all") == [0, 1, 2, 3]
    assert metrics.cycle_indices(t, f, "2:") == [2, 3]
    assert metrics.cycle_indices(t, f, "-2:") == [2, 3]
    assert metrics.cycle_indices(t, f, [3, 1]) == [1, 3]
    assert metrics.cycle_indices(t, f, 0) == [0]
    mask = metrics.cycle_window(t, f, "1:3")
    assert mask.sum() == 40 and mask[20] and mask[59] and not mask[19] and not mask[60]
    with pytest.raises(InputError, match="out of range"):
        metrics.cycle_indices(t, f, [4])
    with pytest.raises(InputError, match="no complete cycle"):
        metrics.cycle_indices(t[:10], f, "last")
    with pytest.raises(InputError, match="cycles='x'"):
        metrics.cycle_indices(t, f, "x")


def test_score_window_by_hand():
    f, dt = 1.0, 0.01
    t = np.arange(300) * dt  # 3 cycles of 100 samples
    r = np.sin(2 * np.pi * t)
    y = r.copy()
    y[150] += 0.2  # error only in cycle 1
    y[250] -= 0.1  # and in cycle 2
    s = metrics.score(t, r, y, frequency=f, cycles="last")
    assert s["cycles"] == [2] and s["n_samples"] == 100
    rng = r[200:300].max() - r[200:300].min()
    assert s["e_m_pct"] == pytest.approx(100 * 0.1 / rng, rel=1e-12)
    assert s["e_rms_pct"] == pytest.approx(100 * math.sqrt(0.01 / 100) / rng, rel=1e-12)
    assert s["max_abs"] == pytest.approx(0.1) and s["min_abs"] == 0.0
    assert s["mean_abs"] == pytest.approx(0.001)
    assert s["window"] == "cycle 2 of 0-2 (t 2-3 s, 100 samples)"
    s2 = metrics.score(t, r, y, frequency=f, cycles="1:")
    assert s2["e_m_pct"] == pytest.approx(100 * 0.2 / (r[100:].max() - r[100:].min()), rel=1e-12)
    assert s2["window"].startswith("cycles 1-2 of 0-2")
