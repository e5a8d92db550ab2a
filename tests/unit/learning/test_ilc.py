"""Iterative learning control: the law, its convergence bound computed two ways, the
compiled step against the Python one, the limits, bad gains, the DEA target, the table file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hystctl.controllers.ilc import IterativeLearning
from hystctl.errors import InputError, SpecError
from hystctl.learning import (
    LearningLaw,
    contraction,
    design,
    feedback_tf,
    gain_bound,
    learn,
    learning_plant,
    lifted_norm,
    linear_plant,
    period_samples,
)
from hystctl.learning.plantmodel import response
from hystctl.loop import simulate, simulate_reference
from hystctl.models import TABLE_I
from hystctl.plants import DEATwin

DT = 1e-3
#: the outputs the references of these tests visit (0.1-0.9 of the 5 mm range)
OUT = (0.5, 4.5)


def _ilc(base="combined", **kw):
    plant = DEATwin()
    kw.setdefault("q_hz", 8.0)
    return plant, IterativeLearning(base={"kind": base}, dt=DT, limits=(0.5, 3.5), model=TABLE_I,
                                    normalization=plant.normalization, **kw)


def _reference(plant, f):
    n = period_samples(f, DT)
    return plant.normalization.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * f * np.arange(n) * DT))


def test_q_is_zero_phase_and_equals_the_squared_butterworth_response():
    from scipy.signal import butter, freqz

    n = 1000
    law = LearningLaw(n=n, dt=DT, gain=0.5, q_hz=8.0, q_order=2, l0=np.ones(n // 2 + 1))
    b, a = butter(2, 8.0, fs=1 / DT)  # the same filter as transfer function, independently
    t = np.arange(n)
    for k in (1, 5, 8, 20):
        x = np.cos(2 * np.pi * k * t / n + 0.3)
        _, h = freqz(b, a, worN=[2 * np.pi * k / n])
        np.testing.assert_allclose(law.q(x), abs(h[0]) ** 2 * x, atol=1e-10)  # no phase
    np.testing.assert_allclose(law.q_response()[[1, 8]],
                               [abs(freqz(b, a, worN=[2 * np.pi * k / n])[1][0]) ** 2
                                for k in (1, 8)], rtol=1e-12)


def test_inverse_learning_filter_inverts_the_nominal_plant():
    plant, ilc = _ilc()
    d = design(plant, ilc, 1000, DT, output_range=OUT)
    lin = d.linear
    b, a = learning_plant(lin, feedback_tf(ilc.base, DT), lin.slopes[1])
    from scipy.signal import sosfilt, tf2sos

    # L0 (P0 e) = e for a periodic e without DC (the DC is not reachable under the PI)
    e = np.sin(2 * np.pi * 3 * np.arange(1000) / 1000)
    x = np.tile(e, 400)  # 400 s: forty creep time constants, transients gone
    pe = sosfilt(tf2sos(b, a), x)[-1000:]  # periodic steady state of P0 e, in the time domain
    np.testing.assert_allclose(d.law.learning_filter(pe), e, atol=1e-8)


def test_convergence_bound_frequency_domain_equals_the_lifted_matrix_norm():
    # 4 Hz on the twin (250 samples per period), DIHC + PI: the worst slope sets the bound
    plant, ilc = _ilc(gain=0.1)
    n = period_samples(4.0, DT)
    d = design(plant, ilc, n, DT, output_range=OUT)
    bound = d.bound
    assert 0 < bound.upper < 2
    lin = linear_plant(plant, DT, OUT)
    b, a = learning_plant(lin, feedback_tf(ilc.base, DT), bound.worst_slope)
    p = response(b, a, n)
    # way 1, brute force on (ILC-4): the contraction crosses 1 at the bound
    assert contraction(d.law, p, bound.upper * (1 - 1e-6)) < 1 < contraction(
        d.law, p, bound.upper * (1 + 1e-6))
    # way 2, the lifted N x N matrix in the time domain (filtfilt, FFT, circulant lfilter)
    below = lifted_norm(d.law, b, a, bound.upper * (1 - 1e-3))
    above = lifted_norm(d.law, b, a, bound.upper * (1 + 1e-3))
    assert below < 1 < above
    # and the norm equals the frequency-domain contraction at any gain
    for g in (0.5 * bound.upper,):
        assert lifted_norm(d.law, b, a, g) == pytest.approx(contraction(d.law, p, g), abs=1e-8)
    # the bound over the set is the smallest of the per-slope bounds
    per = [gain_bound(d.law, {s: response(*learning_plant(lin, feedback_tf(ilc.base, DT), s), n)})
           .upper for s in np.geomspace(lin.slopes[0], lin.slopes[2], 9)]
    assert bound.upper == pytest.approx(min(per), rel=1e-12)


def test_feedforward_base_bound_is_twice_the_slope_ratio():
    # without feedback P = slope G and L0 = 1 / (nominal G): at DC z = slope / nominal, Q = 1,
    # so (ILC-5) gives gain < 2 nominal / slope_max exactly
    plant, ilc = _ilc("feedforward", gain=0.1)
    d = design(plant, ilc, 1000, DT, output_range=OUT)
    lo, nom, hi = d.linear.slopes
    assert d.bound.upper == pytest.approx(2 * nom / hi, rel=1e-9)
    assert d.bound.worst_hz == 0.0


def test_a_gain_outside_the_bound_is_refused_with_the_bound_unless_forced():
    plant, ilc = _ilc(gain=5.0)
    with pytest.raises(InputError, match=r"outside the convergence bound.*0 < gain < 0\.5"):
        design(plant, ilc, 1000, DT, output_range=OUT)
    plant, ilc = _ilc(gain=5.0, force=True)
    assert design(plant, ilc, 1000, DT, output_range=OUT).forced


def test_compiled_step_equals_the_python_step_and_chunks():
    plant, ilc = _ilc()
    r = np.tile(_reference(plant, 1.0), 2)[:1300]  # past the period's end: the phase wraps
    rng = np.random.default_rng(3)
    ilc.set_table(0.05 * rng.standard_normal(1000))
    a, _ = simulate(plant, ilc, r, DT, seed=5)
    assert a.path == "compiled"
    b, _ = simulate_reference(plant, ilc, r, DT, seed=5)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12)
    c1, s1 = simulate(plant, ilc, r[:777], DT, seed=5)
    c2, _ = simulate(plant, ilc, r[777:], DT, seed=5, state=s1)
    np.testing.assert_array_equal(np.concatenate([c1.u, c2.u]), a.u)
    # a base of another kind gets a compiled step made for it (here the open-loop map)
    plant, other = _ilc("none")
    other.set_table(0.05 * rng.standard_normal(100))
    a, _ = simulate(plant, other, r[:250], DT, seed=5)
    b, _ = simulate_reference(plant, other, r[:250], DT, seed=5)
    assert a.path == "compiled"
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scale=st.floats(1e-3, 1e3), lo=st.floats(0.5, 1.5), width=st.floats(0.1, 2.0),
       seed=st.integers(0, 2**31 - 1), base=st.sampled_from(["combined", "feedforward", "pi"]))
def test_ilc_never_commands_outside_the_limits(scale, lo, width, seed, base):
    plant = DEATwin()
    limits = (lo, lo + width)
    ilc = IterativeLearning(base={"kind": base}, dt=DT, limits=limits, model=TABLE_I,
                            normalization=plant.normalization)
    rng = np.random.default_rng(seed)
    n = 50
    ilc.set_table(scale * rng.standard_normal(n))
    cc = ilc.compiled(plant, DT)
    ref = rng.uniform(0.0, 5.0, (n, 1))
    state = ilc.initial_state()
    py_state = ilc.initial_state()
    out = np.zeros(1)
    for k in range(n):
        y = np.array([rng.uniform(-1.0, 6.0)])
        cc.step(ref, k, y, state, cc.params, out)  # the compiled step itself, no loop clip
        u, py_state = ilc.step(ref[k, 0], y[0], py_state)
        assert limits[0] <= out[0] <= limits[1]
        assert limits[0] <= u <= limits[1]
        assert out[0] == pytest.approx(u, abs=1e-12)


def test_a_forced_divergent_gain_stays_within_the_limits():
    plant, ilc = _ilc(gain=20.0, force=True, iterations=4, periods=2)
    r = _reference(plant, 1.0)
    d = design(plant, ilc, r.size, DT, output_range=OUT)
    res = learn(plant, ilc, d.law, r, DT, seed=1)
    base = res.tables  # the projection keeps base + table in the range (the step clips too)
    assert np.all(np.isfinite(base))
    a, _ = simulate(plant, ilc, np.tile(r, 2), DT, seed=2)
    assert a.u.min() >= 0.5 and a.u.max() <= 3.5


@pytest.fixture(scope="module")
def identified():
    from hystctl.engine.track import identify_model
    from hystctl.spec.load import load_spec

    return identify_model(load_spec("experiments/dea/ilc.yaml", check=False)).model_


def test_dihc_pi_ilc_reaches_the_target_at_1_hz_and_stops_at_the_noise_floor(identified):
    from hystctl.engine.track import preroll

    # a sensor noise of 0.11 % of the range (the twin's before its third calibration), so that
    # the floor dominates what ten iterations leave; at the default 0.05 % the learned error
    # is still falling after ten (0.109, 0.098, 0.091 % against a floor of 0.0625 %)
    plant = DEATwin(noise_std=0.0011)
    ilc = IterativeLearning(base={"kind": "combined"}, iterations=10, gain=0.5, q_hz=8.0, dt=DT,
                            limits=(0.5, 3.5), model=identified,
                            normalization=plant.normalization)
    r = _reference(plant, 1.0)
    st0, _ = preroll(plant, ilc, np.tile(r, 2), DT, ramp=2.0, hold=30.0, seed=11)
    d = design(plant, ilc, r.size, DT, output_range=(r.min(), r.max()))
    res = learn(plant, ilc, d.law, r, DT, seed=11, state=st0)
    e = res.e_rms_pct
    assert e[0] > 0.5  # DIHC + PI alone misses the target
    assert e[-1] <= 0.5 and e[3:].max() <= 0.5  # the target within 10 (here 3) iterations
    floor = res.noise_floor_pct
    assert floor == pytest.approx(100 * 0.0011 / 0.8)
    # it stops at the sensor noise: not below the floor, within 25 % above it
    assert floor < e[-3:].mean() < 1.25 * floor
    assert res.clipped.max() == 0


def test_track_writes_the_table_and_replays_it(tmp_path, identified):
    from hystctl.engine.track import run_spec
    from hystctl.files.modelfile import save_model

    save_model(identified, tmp_path / "model.yaml")
    head = ("plant: {kind: dea_twin}\nseed: 3\ndt: 0.001\n"
            "model: {kind: file, path: model.yaml}\n"
            "reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, "
            "frequency: 1.0, phase: -1.5707963267948966}\n"
            "preroll: {ramp: 1.0, hold: 5.0}\nduration: 12.0\n"
            "score: {cycles: last, settle: {min_seconds: 3.0}}\n")
    (tmp_path / "learn.yaml").write_text(
        "experiment: learn\n" + head + "controller: {kind: ilc, base: {kind: combined}, "
        "iterations: 5, gain: 0.5, q_hz: 8.0}\n")
    s1 = run_spec(tmp_path / "learn.yaml", tmp_path / "out1", jobs=1)
    run1 = tmp_path / "out1" / s1["run"][0]
    meta = json.loads((run1 / "meta.json").read_text())
    learning = meta["learning"]
    assert len(learning["e_rms_pct"]) == 6 and learning["e_rms_pct"][-1] < 0.5
    assert learning["design"]["gain_upper"] > 0.5
    assert s1["e_rms_pct"][0] < 0.5
    from hystctl.learning.table import read_table

    table = read_table(run1 / "ilc_table.csv")
    assert table.size == 1000
    (tmp_path / "replay.yaml").write_text(
        "experiment: replay\n" + head + "controller: {kind: ilc, base: {kind: combined}, "
        f"iterations: 0, table: {run1 / 'ilc_table.csv'}}}\n")
    s2 = run_spec(tmp_path / "replay.yaml", tmp_path / "out2", jobs=1)
    assert s2["e_rms_pct"][0] == pytest.approx(s1["e_rms_pct"][0], abs=0.05)
    from hystctl.report.learning import learning_figure

    drawn = learning_figure(run1)
    np.testing.assert_allclose(drawn.data["e_rms"]["y"], learning["e_rms_pct"])
    np.testing.assert_allclose(drawn.data["table"]["y"], table)


def test_spec_refuses_a_bad_gain_a_bad_period_and_a_missing_table(tmp_path, hystctl_exe):
    import subprocess

    base = ("experiment: x\nplant: {kind: dea_twin}\ndt: 0.001\nmodel: {kind: mpim, "
            "direction: inverse, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9], weights: [0, -0.1067, "
            "-0.115, -0.0415, -0.0435], poly: [-0.2657, 1.4658, 0.0012]}\n"
            "reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, "
            "frequency: FREQ}\nduration: 10.0\n")
    cases = {
        "controller: {kind: ilc, base: {kind: combined}, gain: 3.0}\n":
            ("1.0", r"controller.gain: 3 is outside the convergence bound.*0 < gain < "),
        "controller: {kind: ilc, base: {kind: combined}}\n ":
            ("0.3", r"whole number of samples per period"),
        "controller: {kind: ilc, base: {kind: combined}, table: nope.csv}\n":
            ("1.0", r"controller.table: .*nope.csv: no such table file"),
        "controller: {kind: ilc, base: {kind: magic}}\n":
            ("1.0", r"base.kind: unknown kind 'magic'"),
    }
    import re

    from hystctl.spec.load import load_spec

    for i, (ctrl, (freq, msg)) in enumerate(cases.items()):
        p = tmp_path / f"s{i}.yaml"
        p.write_text(base.replace("FREQ", freq) + ctrl)
        with pytest.raises(SpecError) as exc:
            load_spec(p)
        assert re.search(msg, exc.value.message), exc.value.message
        assert exc.value.message.startswith(f"{p}:")
        assert exc.value.exit_code == 2
    # through the CLI: one message, exit code 2, no traceback
    out = subprocess.run([str(hystctl_exe), "validate", str(tmp_path / "s0.yaml")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "outside the convergence bound" in out.stderr and "s0.yaml:" in out.stderr
    # forced: accepted
    p = tmp_path / "forced.yaml"
    p.write_text(base.replace("FREQ", "1.0")
                 + "controller: {kind: ilc, base: {kind: combined}, gain: 3.0, force: true}\n")
    load_spec(p)
