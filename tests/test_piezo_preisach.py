"""The Preisach piezo twin: compiled vs plain Python, return-point memory, its calibration."""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.loop import respond
from hystctl.models.preisach import n_hysterons
from hystctl.plants.piezo_preisach import PiezoPreisachTwin, poled, preisach_density
from hystctl.plants.piezo_twin import PiezoTwin

DT = 1e-4


def test_compiled_step_agrees_with_plain_python_step():
    twin = PiezoPreisachTwin()
    n = 400
    t = np.arange(n) * DT
    u = np.column_stack([60 + 55 * np.sin(2 * np.pi * 7 * t) + 20 * np.sin(2 * np.pi * 53 * t),
                         70 * np.sin(2 * np.pi * 3 * t)])  # beyond both limits now and then
    y_c, s_c = twin.respond(u, DT, seed=4)
    y_p, s_p = respond(twin, u, DT, seed=4, reference=True)
    assert np.max(np.abs(y_c - y_p)) < 1e-11
    # the mode's velocity (~1e3 um/s) is in the state: relative
    assert np.max(np.abs(s_c - s_p)) < 1e-12 * max(1.0, np.max(np.abs(s_c)))


def test_density_is_not_a_pi_models():
    # a PI model is the Preisach model whose density depends on alpha - beta alone; the
    # twin's weights differ between hysterons of the same width at different centres
    twin = PiezoPreisachTwin()
    w = preisach_density(twin.u_min, twin.u_max, twin.levels, twin.hyst_gain, twin.hyst_width,
                         twin.hyst_centre, twin.hyst_spread)
    K = twin.levels
    ii, jj = np.tril_indices(K)
    same_width = (ii - jj) == 10
    spread = w[same_width].max() / w[same_width].min()
    assert spread > 2.0
    assert w.size == n_hysterons(K)


def test_poled_rest_state_is_on_the_descending_branch():
    # every hysteron with beta < 0 on, every one with beta > 0 off (transition 1: the band
    # that holds 0 half-way)
    g = poled(-30.0, 150.0, 90)
    L = -30.0 + (np.arange(90) + 0.5) * 2.0
    _, jj = np.tril_indices(90)
    assert np.all(g[L[jj] < -1.0] == 1.0) and np.all(g[L[jj] > 1.0] == 0.0)


def _triangles(twin, n_tri=8, gain=44.5 / 50):
    """Mean |r - y| per triangle of Fig. 8's triangle (10 -> 46 -> 10 um in 0.15 s) repeated,
    the voltage u = r / g (the report's "none" row) after a ramp from rest to 10 um."""
    from hystctl.signals import waveforms

    _, r = waveforms.triangle(DT, low=10, high=46, period=0.15, cycles=n_tri)
    r = r[:-1]
    ramp = 10.0 * 0.5 * (1 - np.cos(np.pi * np.arange(1000) / 1000))
    ref = np.concatenate([ramp, r])
    y, _ = twin.respond(np.column_stack([ref / gain, np.zeros_like(ref)]), DT)
    e = np.abs(ref - y[:, 0])[ramp.size:].reshape(n_tri, -1)
    return e.mean(axis=1)


def test_repeated_triangles_are_periodic_after_the_first():
    per = _triangles(PiezoPreisachTwin())
    later = per[1:]
    assert later.max() / later.min() - 1 < 0.10  # triangles 2-8 agree to 10 %
    assert per[1] <= 1.5 * per[0]
    # the Bouc–Wen twin ratchets on the same input (the test tells the two apart)
    bw = _triangles(PiezoTwin())
    assert bw[1:].max() / bw[1:].min() - 1 > 0.10 or bw[1] > 1.5 * bw[0]


def test_calibration_reproduces_the_documented_figures():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "calibrate_piezo_preisach.py"
    spec = importlib.util.spec_from_file_location("calibrate_piezo_preisach", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fig = mod.figures(PiezoPreisachTwin(noise_std=0.0, load_noise_std=0.0))
    assert mod.check(fig) == []
    # against the paper (Fig. 4a, Table 2's PI computed), with the gaps docs/piezo_twin.md
    # states: lengths within 1.6 V, widths within 0.1 um, the peak within 0.1 um
    peak, _ = mod.table2_targets()
    for f, (length, width) in mod.FIG4A.items():
        assert abs(fig[f"len_{f:g}"] - length) < 1.65
        assert abs(fig[f"width_{f:g}"] - width) < 0.1
    assert abs(fig["peak"] - peak) < 0.1


def test_bad_parameters_are_refused():
    with pytest.raises(InputError, match="levels"):
        PiezoPreisachTwin(levels=1)
    with pytest.raises(InputError, match="hyst_gain"):
        PiezoPreisachTwin(hyst_gain=-1.0)
    with pytest.raises(InputError, match="hysteresis"):
        PiezoPreisachTwin(hysteresis="bouc_wen")
