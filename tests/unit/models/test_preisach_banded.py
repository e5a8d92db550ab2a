"""The O(K) Preisach step (``banded_step``) against the O(K^2) one and the plain equations.

``banded_step`` touches the row and the column of the input's band only (and the rows or
columns between two bands when the input changes band), keeping the block sum of the
untouched hysterons with the band: it must give the outputs and the states of eqs. P1-P3 as
:func:`preisach_step` (every hysteron each sample, kept as the reference) and the plain-Python
transcription give them, to 1e-12, on long random reversal inputs, for every transition,
from any state, and outside the grid.
"""

import numpy as np
import pytest
from numba import njit
from support.reference import plain_preisach, reversal_input

from hystctl.models.preisach import PreisachModel, demagnetized, preisach_step
from hystctl.models.preisach_banded import AUX, banded_step, banded_sums


@njit(cache=False)
def _both(u, lo, h, t, w, b, g0, cum, n):
    """Outputs of the full step (the reference) and of the banded step, and the largest
    difference of their states over all samples."""
    y_old = np.empty(u.shape[0])
    y_new = np.empty(u.shape[0])
    g_old = g0.copy()
    g_new = g0.copy()
    rho = np.empty(n)
    aux = np.zeros(AUX)
    aux[0] = -1.0
    worst = 0.0
    for k in range(u.shape[0]):
        y_old[k] = preisach_step(u[k], lo, h, t, w, b, g_old, rho)
        y_new[k] = banded_step(u[k], lo, h, t, w, b, g_new, aux, cum, n)
        for q in range(g0.shape[0]):
            d = abs(g_new[q] - g_old[q])
            if d > worst:
                worst = d
    return y_old, y_new, worst


def _weights(K, seed, signed=False):
    """Random weights scaled to a full stroke of 50 output units (the twin's ~50 um)."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.0, 1.0, K * (K + 1) // 2)
    if signed:
        w -= 0.3
    return w * (50.0 / abs(w.sum()))


@pytest.mark.parametrize("t", [1.0, 0.5, 0.0])
@pytest.mark.parametrize("K", [1, 2, 7, 40, 90])
def test_banded_step_equals_the_full_step_on_long_reversal_inputs(t, K):
    lo, hi = -30.0, 150.0
    h = (hi - lo) / K
    w = _weights(K, K, signed=True)
    cum = banded_sums(w, K)
    # beyond both ends now and then, a few samples exactly on band edges and centres
    u = reversal_input(K, lo - 20.0, hi + 20.0, n_reversals=400, per_unit=8.0)
    edges = lo + h * np.arange(K + 1)
    u[::97] = edges[np.arange(u[::97].size) % (K + 1)]
    u[::89] = (edges[:-1] + h / 2)[np.arange(u[::89].size) % K]
    g0 = demagnetized(lo, hi, K, t, 0.0)
    y_old, y_new, dg = _both(u, lo, h, t, w, 0.3, g0, cum, K)
    assert u.size > 50_000
    assert np.max(np.abs(y_new - y_old)) <= 1e-12
    assert dg <= 1e-12


def test_banded_step_from_any_state_and_nan():
    # a state no input leaves (not monotone), NaN samples (the clamps do nothing)
    K, lo, hi, t = 12, 0.0, 10.0, 1.0
    h = (hi - lo) / K
    w = _weights(K, 5)
    g0 = np.random.default_rng(1).uniform(0.0, 1.0, w.size)
    u = reversal_input(3, lo, hi, n_reversals=50, per_unit=30.0)
    u[[5, 400, 401, 2000]] = np.nan
    y_old, y_new, dg = _both(u, lo, h, t, w, 0.0, g0, banded_sums(w, K), K)
    assert np.max(np.abs(y_new - y_old)) <= 1e-12
    assert dg <= 1e-12


@njit(cache=False)
def _banded(u, lo, h, t, w, b, g0, cum, n):
    out = np.empty(u.shape[0])
    g = g0.copy()
    aux = np.zeros(AUX)
    aux[0] = -1.0
    for k in range(u.shape[0]):
        out[k] = banded_step(u[k], lo, h, t, w, b, g, aux, cum, n)
    return out


@pytest.mark.parametrize("t", [1.0, 0.5, 0.0])
def test_banded_step_equals_the_plain_equations_on_a_long_walk(t):
    K, lo, hi = 9, 0.0, 10.0
    rng = np.random.default_rng(2)
    rows = [list(rng.uniform(0.05, 1.0, i + 1)) for i in range(K)]
    u = reversal_input(11, lo - 1.0, hi + 1.0, n_reversals=150, per_unit=10.0)
    m = PreisachModel(weights=rows, input_range=(lo, hi), bias=0.25, transition=t)
    g0 = m.initial_state(u[0], "zero")
    y = _banded(u, lo, m.step, t, m.weights, 0.25, g0, banded_sums(m.weights, K), K)
    np.testing.assert_allclose(y, plain_preisach(u, lo, hi, rows, 0.25, t), rtol=0, atol=1e-12)
