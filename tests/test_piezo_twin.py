"""The piezo twin: compiled vs plain Python, the Bouc–Wen closed form, Fig. 4a, Table 2 mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.loop import respond, simulate, simulate_reference
from hystctl.loopgeometry import loop_length, loop_width
from hystctl.plants.bouc_wen import bw_step, bw_step_py
from hystctl.plants.piezo_twin import TABLE2_PI, PiezoTwin

DT = 1e-4


def _inputs(n: int, seed: int = 0) -> np.ndarray:
    t = np.arange(n) * DT
    u = 60 + 55 * np.sin(2 * np.pi * 7 * t) + 20 * np.sin(2 * np.pi * 53 * t)
    F = 70 * np.sin(2 * np.pi * 3 * t + 0.3) + 10 * np.random.default_rng(seed).standard_normal(n)
    return np.column_stack([u, F])  # exceeds both limits now and then: clipping is tested too


def test_compiled_step_agrees_with_plain_python_step():
    twin = PiezoTwin()
    u = _inputs(3000)
    y_c, s_c = twin.respond(u, DT, seed=4)
    y_p, s_p = respond(twin, u, DT, seed=4, reference=True)
    assert np.max(np.abs(y_c - y_p)) < 1e-12
    assert np.max(np.abs(s_c - s_p)) < 1e-12


def test_table2_mode_compiled_agrees_with_python():
    twin = PiezoTwin(hysteresis="table2_pi", amp_hz=None, mode_hz=None, noise_std=0.0)
    u = _inputs(1500)
    y_c, _ = twin.respond(u, DT)
    y_p, _ = respond(twin, u, DT, reference=True)
    assert np.max(np.abs(y_c - y_p)) < 1e-12


def _rk4(h, v0, v1, a, beta, gamma, n=20000):
    f = lambda hh, dv: a * dv - beta * abs(dv) * hh - gamma * dv * abs(hh)  # noqa: E731
    dv = (v1 - v0) / n
    for _ in range(n):
        k1 = f(h, dv)
        k2 = f(h + k1 / 2, dv)
        k3 = f(h + k2 / 2, dv)
        k4 = f(h + k3, dv)
        h += (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return h


@pytest.mark.parametrize("h0, dv", [(0.0, 30.0), (5.0, -40.0), (-3.0, 25.0), (2.0, -1.5),
                                    (-8.0, -10.0)])
def test_bouc_wen_closed_form_matches_the_ode(h0, dv):
    a, beta, gamma = 0.36, 0.0103, 0.0069
    exact = bw_step(h0, dv, a, beta, gamma)
    assert exact == pytest.approx(_rk4(h0, 0.0, dv, a, beta, gamma), abs=1e-9)
    assert bw_step_py(h0, dv, a, beta, gamma) == pytest.approx(exact, abs=1e-14)


def test_bouc_wen_step_is_additive_along_a_monotone_path():
    # rate independence: one step of 30 V equals three of 10 V
    a, beta, gamma = 0.36, 0.0103, 0.0069
    h = -4.0
    one = bw_step(h, 30.0, a, beta, gamma)
    for _ in range(3):
        h = bw_step(h, 10.0, a, beta, gamma)
    assert h == pytest.approx(one, abs=1e-12)


def _half_sine(twin, f, amp=50.0):
    n = int(round(0.5 / f / DT))
    u = amp * np.sin(2 * np.pi * f * np.arange(n) * DT)
    y, _ = twin.respond(np.column_stack([u, np.zeros(n)]), DT)
    a = twin.amp_coefficient(DT)
    v = np.zeros(n)
    for k in range(1, n):
        v[k] = a * v[k - 1] + (1 - a) * u[k - 1]
    return v, y[:, 0]


def test_fig4a_lengths_and_widths_as_calibrated():
    twin = PiezoTwin(noise_std=0.0)
    got = {}
    for f in (10.0, 100.0, 200.0):
        v, z = _half_sine(twin, f)
        got[f] = (loop_length(v), loop_width(v, z))
    # the calibration targets of docs/piezo_twin.md (lengths within the reading's 2 V)
    for f, (length, width) in {10.0: (50, 7), 100.0: (42, 9), 200.0: (30, 15)}.items():
        assert abs(got[f][0] - length) < 1.5
        assert abs(got[f][1] - width) < 0.05
    # shorter and wider with frequency (the paper's qualitative statement)
    assert got[10.0][0] > got[100.0][0] > got[200.0][0]
    assert got[10.0][1] < got[100.0][1] < got[200.0][1]


def test_amplitude_dependence_as_fig4b():
    twin = PiezoTwin(noise_std=0.0)
    widths = [loop_width(*_half_sine(twin, 5.0, a)) for a in (20.0, 30.0, 50.0)]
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
    with pytest.raises(InputError, match="beta > |gamma|"):
        PiezoTwin(beta=0.001, gamma=0.01)
    with pytest.raises(InputError, match="hysteresis"):
        PiezoTwin(hysteresis="preisach")
    with pytest.raises(InputError, match="amp_hz"):
        PiezoTwin(amp_hz=-3.0)
    assert math.isclose(PiezoTwin().amp_coefficient(DT), math.exp(-2 * math.pi * 125.03 * DT))
