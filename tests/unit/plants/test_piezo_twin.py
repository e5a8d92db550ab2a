"""The piezo twin: compiled vs plain Python, return-point memory, Fig. 4a, Table 2 mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.loop import respond, simulate, simulate_reference
from hystctl.metrics.loops import loop_width
from hystctl.models.preisach import n_hysterons
from hystctl.plants.piezo_twin import TABLE2_PI, PiezoTwin, poled, preisach_density

DT = 1e-4


def _inputs(n: int, seed: int = 0) -> np.ndarray:
    t = np.arange(n) * DT
    u = 60 + 55 * np.sin(2 * np.pi * 7 * t) + 20 * np.sin(2 * np.pi * 53 * t)
    F = 70 * np.sin(2 * np.pi * 3 * t + 0.3) + 10 * np.random.default_rng(seed).standard_normal(n)
    return np.column_stack([u, F])  # exceeds both limits now and then: clipping is tested too


def test_table2_mode_compiled_agrees_with_python():
    twin = PiezoTwin(hysteresis="table2_pi", amp_hz=None, mode_hz=None, noise_std=0.0)
    u = _inputs(1500)
    y_c, _ = twin.respond(u, DT)
    y_p, _ = respond(twin, u, DT, reference=True)
    assert np.max(np.abs(y_c - y_p)) < 1e-12


def test_amplitude_dependence_as_fig4b():
    twin = PiezoTwin(noise_std=0.0)
    widths = [_width(twin, a) for a in (20.0, 30.0, 50.0)]
    assert widths[0] < widths[1] < widths[2]  # "the loop got wider with a larger amplitude"


def test_load_acts_through_the_stiffness_quasi_statically():
    # no voltage: a slow load ramp compresses by F / k less its hysteretic part (alpha_F)
    twin = PiezoTwin(noise_std=0.0, mode_hz=None)
    F = np.linspace(0, 60, 4000)
    y, _ = twin.respond(np.column_stack([np.zeros_like(F), F]), DT)
    k = twin.stiffness
    assert -y[-1, 0] == pytest.approx(60 / k, rel=0.2)
    assert -y[-1, 0] < 60 / k  # the hysteretic part lags the elastic one on first loading


def test_table2_mode_is_the_published_pi():
    from hystctl.models import PIModel

    twin = PiezoTwin(hysteresis="table2_pi", amp_hz=None, mode_hz=None, noise_std=0.0,
                     coupling=0.0)
    u = 50 * np.sin(5 * np.pi * np.arange(2000) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT)
    z_pi, _ = PIModel(thresholds=TABLE2_PI[0], weights=TABLE2_PI[1]).predict(u)
    # the twin measures before u(k) acts: z(k) = PI(u)(k - 1)
    assert np.max(np.abs(y[1:, 0] - z_pi[:-1])) < 1e-12
    assert z_pi.max() == pytest.approx(44.526, abs=1e-3)


def test_classical_identification_recovers_table2_weights():
    from hystctl.identify import fit

    twin = PiezoTwin(hysteresis="table2_pi", amp_hz=None, mode_hz=None, noise_std=0.0)
    u = 50 * np.sin(5 * np.pi * np.arange(2001) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT)
    res = fit("pi", u[:-1], y[1:, 0], thresholds=TABLE2_PI[0])
    assert np.max(np.abs(res.model_.weights - np.array(TABLE2_PI[1]))) < 1e-6
    assert abs(res.model_.bias) < 1e-6


def test_chunked_closed_loop_equals_one_call_and_the_reference():
    from hystctl.controllers.open_loop import OpenLoop  # noqa: F401  (a DEA kind: not used)

    twin = PiezoTwin()
    u = _inputs(2000)
    one, _ = simulate(twin, None, None, DT, seed=3, exo={"u": u[:, 0], "F": u[:, 1]})
    st = None
    parts = []
    for a in range(0, 2000, 700):
        res, st = simulate(twin, None, None, DT, seed=3, state=st,
                           exo={"u": u[a:a + 700, 0], "F": u[a:a + 700, 1]})
        parts.append(res.y)
    assert np.array_equal(np.concatenate(parts), one.y)
    ref, _ = simulate_reference(twin, None, None, DT, seed=3, exo={"u": u[:, 0], "F": u[:, 1]})
    assert np.max(np.abs(ref.y - one.y)) < 1e-12


def test_inputs_are_limited_and_bad_parameters_refused():
    twin = PiezoTwin()
    res, _ = simulate(twin, None, None, DT, exo={"u": np.full(10, 500.0),
                                                 "F": np.full(10, -900.0)})
    assert res.u.max() == 150.0 and res.F.min() == -100.0
    with pytest.raises(InputError, match="levels"):
        PiezoTwin(levels=1)
    with pytest.raises(InputError, match="hyst_gain"):
        PiezoTwin(hyst_gain=-1.0)
    with pytest.raises(InputError, match="hysteresis"):
        PiezoTwin(hysteresis="bouc_wen")
    with pytest.raises(InputError, match="amp_hz"):
        PiezoTwin(amp_hz=-3.0)
    f = PiezoTwin().amp_hz
    assert math.isclose(PiezoTwin().amp_coefficient(DT), math.exp(-2 * math.pi * f * DT))


def _width(twin, amp, f=5.0):
    """Max width of one half-sine ``amp sin(2 pi f t)`` from rest against the applied voltage."""
    n = int(round(0.5 / f / DT))
    u = amp * np.sin(2 * np.pi * f * np.arange(n) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros(n)]), DT)
    a = twin.amp_coefficient(DT)
    v = np.zeros(n)
    for k in range(1, n):
        v[k] = a * v[k - 1] + (1 - a) * u[k - 1]
    return loop_width(v, y[:, 0])


def test_compiled_step_agrees_with_plain_python_step():
    twin = PiezoTwin()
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
    twin = PiezoTwin()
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
    per = _triangles(PiezoTwin())
    later = per[1:]
    assert later.max() / later.min() - 1 < 0.10  # triangles 2-8 agree to 10 %
    assert per[1] <= 1.5 * per[0]
    # and the loops close: with the compensator's periodic voltage, not only u = r / g


def test_calibration_reproduces_the_documented_figures():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "scripts" / "calibrate_piezo_twin.py"
    spec = importlib.util.spec_from_file_location("calibrate_piezo_twin", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fig = mod.figures(PiezoTwin(noise_std=0.0, load_noise_std=0.0))
    assert mod.check(fig) == []
    # against the paper (Fig. 4a, Table 2's PI computed), with the gaps docs/piezo_twin.md
    # states: lengths within 1.6 V, widths within 0.3 um, the peak within 0.6 um, the loop
    # within Table 2's PI's own error on the paper's data (0.8173 um, Fig. 5)
    peak, _ = mod.table2_targets()
    for f, (length, width) in mod.FIG4A.items():
        assert abs(fig[f"len_{f:g}"] - length) < 1.65
        assert abs(fig[f"width_{f:g}"] - width) < 0.3
    assert abs(fig["peak"] - peak) < 0.6
    assert fig["loop_mean"] < 0.8173




def test_repeated_triangles_under_the_analytic_compensator_are_periodic():
    # Fig. 8's triangle 8 times under the paper's compensator (eq. 14, eqs. 19-21) with an
    # RDPI identified as the paper does (u = 50 sin(5 pi t) from rest, Table 2's thresholds)
    from hystctl.controllers.crpi_ff import CRPICompensator
    from hystctl.engine.track import preroll
    from hystctl.identify import fit
    from hystctl.models import CRPIModel
    from hystctl.signals import waveforms

    twin = PiezoTwin()
    u = 50 * np.sin(5 * np.pi * np.arange(2001) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros_like(u)]), DT, seed=1)
    rdpi = fit("rdpi", u[:-1], y[1:, 0], thresholds=TABLE2_PI[0], dt=DT).model_
    F = 60 * np.sin(5 * np.pi * np.arange(2001) * DT)
    yf, _ = twin.respond(np.column_stack([np.zeros_like(F), F]), DT, seed=2)
    h2 = fit("rdpi", F[:-1], yf[1:, 0], thresholds=[0, 10, 20, 30, 40], dt=DT).model_
    c = CRPICompensator(model=CRPIModel(h1=rdpi, h2=h2), inverse="analytic",
                        limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    _, r = waveforms.triangle(DT, low=10, high=46, period=0.15, cycles=8)
    r = r[:-1]
    st, _ = preroll(twin, c, r, DT, ramp=0.1, hold=0.0, seed=5)
    res, _ = simulate(twin, c, r, DT, seed=5, state=st)
    per = np.abs(r - res.y).reshape(8, -1).mean(axis=1)
    assert per[1:].max() / per[1:].min() - 1 < 0.10  # triangles 2-8 agree to 10 %
    # the first triangle leaves the pre-roll's ramp from rest, the branch the identification
    # saw; the later ones leave the reversal at 10 um, which it did not (docs/piezo_twin.md):
    # the second is not within 1.5x the first under the compensator (several times it)
    assert per[1] > 1.5 * per[0]


def test_compiled_step_agrees_with_plain_python_on_a_long_random_reversal_input():
    # the compiled Preisach stages touch the input's band alone (banded_step) and keep a
    # cache in the state; the plain step updates every hysteron (eqs. P2, P3): equal to 1e-12
    from support.reference import reversal_input

    twin = PiezoTwin(amp_hz=None)  # the voltage reaches the stage unfiltered: more reversals
    u = reversal_input(1, -40.0, 160.0, n_reversals=300, per_unit=1.0)
    F = reversal_input(2, -110.0, 110.0, n_reversals=300, per_unit=1.0)
    n = min(u.size, F.size, 20_000)
    uF = np.column_stack([u[:n], F[:n]])
    y_c, s_c = twin.respond(uF, DT, seed=4)
    y_p, s_p = respond(twin, uF, DT, seed=4, reference=True)
    assert n == 20_000
    assert np.max(np.abs(y_c - y_p)) < 1e-12
    assert np.max(np.abs(s_c - s_p)) < 1e-12 * max(1.0, np.max(np.abs(s_c)))
