"""Periodic steady state, the stable region of a repeated excitation, the pre-roll, the
second mode of the twin, and DIHC + PI worked by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal

from hystctl.controllers import make_controller
from hystctl.engine.track import preroll
from hystctl.loop import simulate, simulate_reference
from hystctl.metrics.tracking import Settling, cycle_errors, score, settling, stable_region
from hystctl.models import TABLE_I
from hystctl.plants import DEATwin

DT = 1e-3


# -- settling ----------------------------------------------------------------------------------
def test_settling_finds_the_band_of_an_exponential_approach():
    # e_c = 2 + 0.5 exp(-c / 4): within 2 % + 0.01 pp of the final value from the cycle where
    # 0.5 (exp(-c/4) - exp(-59/4)) <= 0.02 * e_59 + 0.01, computed here by brute force
    c = np.arange(60)
    e = 2.0 + 0.5 * np.exp(-c / 4.0)
    band = 0.02 * e[-1] + 0.01
    want = int(np.argmax(np.abs(e - e[-1]) <= band))
    v = settling(e, frequency=1.0)
    assert v["settled_cycle"] == want and v["steady"] is True
    assert v["band_pp"] == pytest.approx(band)


def test_settling_flags_a_run_that_still_drifts_or_is_too_short():
    drifting = 2.0 + 0.02 * np.arange(30)  # 1 % of the value per cycle, until the end
    v = settling(drifting, frequency=1.0)
    assert v["steady"] is False
    # 3 cycles inside the band but only 3 s: not the 10 s the default test asks for
    v = settling(np.array([5.0, 3.0, 2.0, 2.0, 2.0]), frequency=1.0)
    assert v["settled_cycle"] == 2 and v["steady"] is False
    assert settling(np.array([5.0, 3.0, 2.0, 2.0, 2.0]), frequency=1.0,
                    test=Settling(min_seconds=3.0))["steady"] is True


def test_score_reports_the_verdict_and_the_scored_samples():
    f = 1.0
    t = np.arange(20000) * DT
    r = np.sin(2 * np.pi * f * t)
    y = r - (0.01 + 0.05 * np.exp(-t / 2.0)) * np.cos(2 * np.pi * f * t)  # settles with 2 s
    s = score(t, r, y, frequency=f, cycles="last")
    assert s["steady"] is True and s["n_samples"] == 1000 and s["cycles"] == [19]
    per = cycle_errors(t, r, y, f)["e_rms_pct"]
    assert s["e_rms_pct"] == pytest.approx(per[-1])
    # scoring a cycle before the run settled is flagged
    early = score(t, r, y, frequency=f, cycles=0)
    assert early["steady"] is False


# -- the stable region of a repeated excitation -------------------------------------------------
def test_stable_region_of_the_twins_staircase():
    from hystctl.signals import staircase

    _, u = staircase(0.1, DT, amplitudes=[0.5, 0.75, 1.0, 1.25, 1.5] * 3,
                     offsets=[1.0, 1.25, 1.5, 1.75, 2.0] * 3)
    twin = DEATwin(noise_std=0.0)
    y, _ = twin.respond(u, DT)
    sr = stable_region(y, 50_000)
    # the creep (6 %, 5 s) moves the second staircase's mean against the first's; afterwards
    # nothing moves (noise-free): e^(-50/5) of the creep is left
    assert sr["repetitions"] == 3 and sr["first_stable"] == 1
    assert abs(sr["drift"][1]) > 1e-3 and abs(sr["drift"][2]) < 1e-6
    one = stable_region(y[:50_000], 50_000)
    assert one["first_stable"] is None  # one staircase: nothing to compare


def test_identify_stage_fits_the_stable_region_and_records_it(tmp_path):
    from hystctl.engine.track import identify_spec

    spec = tmp_path / "id.yaml"
    spec.write_text(
        "experiment: stable\nplant: {kind: dea_twin}\nseed: 3\n"
        "model:\n  kind: identify\n  excitation: {kind: staircase, frequency: 0.1, repeats: 3}\n"
        "  fit: {kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}\n  region: stable\n",
        encoding="utf-8")
    res = identify_spec(spec, tmp_path / "out")
    fitj = json.loads((tmp_path / "out" / "fit.json").read_text())
    region = fitj["region"]
    assert region["kind"] == "stable" and region["first_stable"] == 1
    assert region["t_start_s"] == pytest.approx(50.0) and region["t_end_s"] == pytest.approx(150.0)
    assert region["samples_used"] == 100_000 == res.n_samples
    import pandas as pd

    data = pd.read_csv(tmp_path / "out" / "data.csv")
    used = data["used"].to_numpy().astype(bool)
    assert used.sum() == 100_000 and not used[:50_000].any() and used[50_000:].all()


def test_stable_region_errors_name_the_field(tmp_path):
    from hystctl.engine.track import identify_spec
    from hystctl.errors import SpecError

    spec = tmp_path / "id.yaml"
    spec.write_text(
        "experiment: stable\nplant: {kind: dea_twin}\n"
        "model:\n  kind: identify\n  excitation: {kind: staircase, frequency: 0.1}\n"
        "  fit: {kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}\n  region: stable\n",
        encoding="utf-8")
    with pytest.raises(SpecError, match=r"id.yaml:7: model.region: stable needs at least two"):
        identify_spec(spec, tmp_path / "out")


# -- the pre-roll ------------------------------------------------------------------------------
def test_preroll_starts_the_run_at_the_reference_without_a_step():
    twin = DEATwin()
    nz = twin.normalization
    t = np.arange(3000) * DT
    r = nz.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * t))
    c = make_controller("combined", model=TABLE_I.copy(weights=TABLE_I.weights * 0.9),
                        normalization=nz, dt=DT)
    cold, _ = simulate(twin, c, r, DT, seed=9)
    state, info = preroll(twin, c, r, DT, ramp=2.0, hold=10.0, seed=9)
    warm, _ = simulate(twin, c, r, DT, seed=9, state=state)
    noise = 6 * twin.noise_std * twin.y_range
    assert abs(cold.y[0] - r[0]) > r[0] - noise  # from rest: the whole 0.5 mm step
    # after the pre-roll the first sample is within the sensor noise (+ residual) of r(0)
    assert abs(warm.y[0] - r[0]) < noise
    assert info["samples"] == 12_000 and info["seed"] != 9
    # the recorded run keeps its own noise: the noise of sample k depends on (9, k) only,
    # so a noise-free pre-roll twin differs from the noisy one only by that noise
    quiet = DEATwin(noise_std=0.0)
    st_q, _ = preroll(quiet, make_controller("none", normalization=nz), r, DT, ramp=1.0,
                      hold=0.0, seed=9)
    assert st_q.k == 0 and st_q.seed == 9


# -- the twin's second mode --------------------------------------------------------------------
def test_second_mode_compiled_equals_reference_and_the_analytic_response():
    twin = DEATwin(model=TABLE_I, mode_hz=1.5, mode_zeta=0.1, mode2_hz=3.0, mode2_zeta=0.05,
                   mode2_fraction=0.4,
                   noise_std=0.0, creep_fraction=0.0)
    nz = twin.normalization
    c = make_controller("pi", normalization=nz, dt=DT)
    r = nz.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * 0.7 * np.arange(3000) * DT))
    a, _ = simulate(twin, c, r, DT, seed=2)
    b, _ = simulate_reference(twin, c, r, DT, seed=2)
    assert a.path == "compiled"
    np.testing.assert_allclose(a.u, b.u, atol=1e-12)
    np.testing.assert_allclose(a.y, b.y, atol=1e-12)
    # linear part alone (no creep): y_n = (0.6 H1 + 0.4 H2) h with unit-DC second-order modes;
    # a step of the normalized voltage to 0.3 gives h = MPIM^-1(0.3) once; compare the sampled
    # response with scipy's continuous one (ZOH held h, one-sample measurement delay)
    from hystctl.inverse import numerical_inverse

    u = np.full(4000, nz.u_from_n(0.3))
    y, _ = twin.respond(u, DT)
    h = float(numerical_inverse(TABLE_I, np.array([0.3]))[0][0])  # MPIM(h) = 0.3 from rest
    t = np.arange(4000) * DT
    resp = np.zeros_like(t)
    for frac, f, z in ((0.6, 1.5, 0.1), (0.4, 3.0, 0.05)):
        w = 2 * np.pi * f
        sys = scipy.signal.lti([w * w], [1.0, 2 * z * w, w * w])
        _, s = scipy.signal.step(sys, T=t)
        resp += frac * s
    # y(k) is read before u(k) acts: the response to h held since t = 0, at t = k Ts
    np.testing.assert_allclose(y / twin.y_range, h * resp, atol=1e-9)


def test_second_creep_and_lag_compiled_equal_reference_and_the_analytic_response():
    """Creep with two time constants, the mode and an output lag (the candidates of
    docs/twin.md): the compiled loop equals the Python reference, and the twin's step response
    equals scipy's continuous transfer function of the chain, sampled (ZOH-held h)."""
    k1, t1, k2, t2, f, z, lag = 0.06, 5.0, 0.05, 0.3, 5.0, 0.1, 0.02
    twin = DEATwin(model=TABLE_I, creep_fraction=k1, creep_tau=t1, creep2_fraction=k2,
                   creep2_tau=t2, mode_hz=f, mode_zeta=z, lag_tau=lag, noise_std=0.0)
    nz = twin.normalization
    c = make_controller("pi", normalization=nz, dt=DT)
    r = nz.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * 0.7 * np.arange(3000) * DT))
    a, _ = simulate(twin, c, r, DT, seed=2)
    b, _ = simulate_reference(twin, c, r, DT, seed=2)
    assert a.path == "compiled" and twin.n_linear == 5
    np.testing.assert_allclose(a.u, b.u, atol=1e-12)
    np.testing.assert_allclose(a.y, b.y, atol=1e-12)
    from hystctl.inverse import numerical_inverse

    u = np.full(4000, nz.u_from_n(0.3))
    y, _ = twin.respond(u, DT)
    h = float(numerical_inverse(TABLE_I, np.array([0.3]))[0][0])
    t = np.arange(4000) * DT
    w = 2 * np.pi * f
    # q/h = (1 - k1 - k2) + k1 / (t1 s + 1) + k2 / (t2 s + 1), then the mode, then the lag
    num = np.polyadd(np.polyadd((1 - k1 - k2) * np.polymul([t1, 1], [t2, 1]), [k1 * t2, k1]),
                     [k2 * t1, k2])
    den = np.polymul([t1, 1], [t2, 1])
    num = np.polymul(num, [w * w])
    den = np.polymul(np.polymul(den, [1.0, 2 * z * w, w * w]), [lag, 1.0])
    _, s = scipy.signal.step(scipy.signal.lti(num, den), T=t)
    np.testing.assert_allclose(y / twin.y_range, h * s, atol=1e-9)
    # unit DC gain, and no element: the general matrices are the three-state ones
    from hystctl.plants.dea_twin import general_matrices, twin_matrices

    ad, bd, cc = twin.matrices(DT)
    assert cc @ np.linalg.solve(np.eye(5) - ad, bd) == pytest.approx(1.0, abs=1e-10)
    for got, want in zip(general_matrices(DT, ((k1, t1), (0.0, 1.0)), f, z),
                         twin_matrices(DT, k1, t1, f, z), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


# -- DIHC + PI worked by hand --------------------------------------------------------------
def _mpim_by_hand(r_n, state):
    """Table I MPIM (DEA eq. 4) with its one-sided plays (eq. 3), written out here."""
    thresholds = [0.0, 0.1, 0.2, 0.4, 0.9]
    a = [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
    g1, g2, g3 = -0.2657, 2.1901, 0.0012
    out = g1 * r_n ** 3 + g2 * r_n + g3
    for i, (ri, ai) in enumerate(zip(thresholds, a, strict=True)):
        state[i] = max(r_n - ri, min(r_n, state[i]))
        out += ai * state[i]
    return out


@pytest.mark.parametrize("path", ["compiled", "python"])
def test_dihc_plus_pi_worked_by_hand(path):
    """u(k) = 0.5 + 3 (MPIM_TableI(r_n(k)) + 0.4 e_n(k) + I(k)), I(k) = I(k-1) + 4 Ts e_n(k),
    clipped to 0.5-3.5 kV (DEA eq. 8, Fig. 11), from the measured y the run recorded."""
    twin = DEATwin(noise_std=0.0)
    nz = twin.normalization
    r_n = np.array([0.30, 0.32, 0.35, 0.37, 0.36, 0.33])
    c = make_controller("combined", model=TABLE_I, normalization=nz, dt=DT)
    run = simulate if path == "compiled" else simulate_reference
    res, _ = run(twin, c, nz.y_from_n(r_n), DT)
    assert res.path.startswith(path)
    state = [0.0] * 5
    integral = 0.0
    for k in range(r_n.size):
        e = r_n[k] - res.y[k] / 5.0
        integral += 4.0 * 0.001 * e
        v = _mpim_by_hand(r_n[k], state) + 0.4 * e + integral
        u = min(max(0.5 + 3.0 * v, 0.5), 3.5)
        assert res.u[k] == pytest.approx(u, abs=1e-12), k
