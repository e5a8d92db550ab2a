"""One model from several recordings, two-input fits that cannot fool, sample-time tolerance.

References: planted parameters, a stacked least-squares problem built here by hand from a
plain-Python play operator, and held-out data of the piezo twin at another phase relation.
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.identify import fit, fit_crpi, predict
from hystctl.identify.confounding import block_report
from hystctl.identify.crpi import crpi_diagnostics, fit_crpi_separate
from hystctl.identify.recordings import Recording, fit_recordings
from hystctl.identify.result import errors
from hystctl.models import PIModel, RDPIModel
from hystctl.signals.sampling import format_dts, same_dt

DT = 1e-3
R = np.array([0.0, 8.0, 16.0, 24.0, 32.0])


def _drive(f: float, n: int, amp: float = 40.0, off: float = 45.0, phase: float = 0.0):
    t = np.arange(n) * DT
    env = 0.6 + 0.4 * np.cos(2 * np.pi * t / (n * DT))
    return off + amp * env * np.sin(2 * np.pi * f * t + phase)


def _plays(u: np.ndarray, r: np.ndarray, s0: np.ndarray) -> np.ndarray:
    """Plain-Python symmetric plays (piezo eq. 4), independent of the compiled kernels."""
    P = np.empty((u.size, r.size))
    s = s0.astype(float).copy()
    for k, x in enumerate(u):
        s = np.maximum(x - r, np.minimum(x + r, s))
        P[k] = s
    return P


PLANTED = RDPIModel(thresholds=R, weights=[0.9, 0.15, 0.12, -0.08, 0.3],
                    slopes=[2e-4, -1e-4, 5e-5, 1e-4, -2e-5], bias=1.5)


def _recordings(model, freqs=(1.0, 4.0), n=3000, warmup=400):
    recs = []
    for j, f in enumerate(freqs):
        u = _drive(f, n, phase=0.3 * j)
        y, _ = model.predict(u, dt=DT)  # each from its own zero state
        recs.append(Recording(u, y, DT, warmup, "zero", f"{f:g} Hz"))
    return recs


def test_planted_rdpi_recovered_from_two_recordings_each_from_its_own_state():
    res = fit_recordings("rdpi", _recordings(PLANTED), thresholds=R)
    m = res.model_
    np.testing.assert_allclose(m.weights, PLANTED.weights, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.slopes, PLANTED.slopes, rtol=0, atol=1e-11)
    assert abs(m.bias - PLANTED.bias) < 1e-9
    assert res.rms < 1e-9 and len(res.recordings) == 2
    assert [r["n"] for r in res.recordings] == [2600, 2600]


def test_concatenating_the_recordings_would_carry_one_history_into_the_next():
    recs = _recordings(PLANTED)
    u = np.concatenate([r.u for r in recs])
    y = np.concatenate([r.y for r in recs])
    joined = fit("rdpi", u, y, thresholds=R, dt=DT)  # the seam: history and a rate jump
    assert np.max(np.abs(joined.model_.weights - PLANTED.weights)) > 1e-4


def test_stacked_fit_equals_a_hand_built_stacked_least_squares():
    rng = np.random.default_rng(3)
    recs = []
    for j, (f, w, s0) in enumerate(((1.0, 300, "zero"), (3.0, 0, "input"), (6.0, 150, "zero"))):
        u = _drive(f, 2000, phase=0.7 * j)
        y = PIModel(thresholds=R, weights=[1.0, 0.2, 0.1, -0.1, 0.25], bias=0.5).predict(u)[0]
        recs.append(Recording(u, y + rng.normal(0.0, 0.05, u.size), None, w, s0, str(j)))
    res = fit_recordings("pi", recs, thresholds=R)
    blocks, rhs = [], []
    for rec in recs:
        s0 = (np.zeros(R.size) if rec.initial_state == "zero"
              else np.full(R.size, rec.u[0]))  # "input": relaxed at u[0]
        P = _plays(rec.u, R, s0)
        blocks.append(np.hstack([P, np.ones((rec.u.size, 1))])[rec.warmup:])
        rhs.append(rec.y[rec.warmup:])
    x, *_ = np.linalg.lstsq(np.vstack(blocks), np.concatenate(rhs), rcond=None)
    got = np.concatenate([res.model_.weights, [res.model_.bias]])
    np.testing.assert_allclose(got, x, rtol=0, atol=1e-9 * np.max(np.abs(x)))
    # the overall error is over every scored sample together
    assert res.n_samples == sum(b.shape[0] for b in blocks)


def test_block_boundaries_inside_and_between_recordings_do_not_matter(monkeypatch):
    from hystctl.identify import streaming

    recs = _recordings(PLANTED, freqs=(1.0, 3.0, 5.0), n=2500, warmup=300)
    for r in recs:
        r.y = r.y + np.random.default_rng(len(r.name)).normal(0.0, 0.01, r.y.size)
    whole = fit_recordings("rdpi", recs, thresholds=R, constraint="invertible")
    monkeypatch.setattr(streaming, "BLOCK_BYTES", 8 * 11 * 97)  # 1024-row blocks
    blocks = fit_recordings("rdpi", recs, thresholds=R, constraint="invertible")
    np.testing.assert_allclose(blocks.model_.weights, whole.model_.weights, rtol=0, atol=1e-10)
    np.testing.assert_allclose(blocks.model_.slopes, whole.model_.slopes, rtol=0, atol=1e-12)


def test_recordings_that_start_mid_history_each_get_their_own_estimated_state():
    model = PIModel(thresholds=R, weights=[1.0, 0.2, 0.1, -0.1, 0.25], bias=0.5)
    recs, zero = [], []
    for j, f in enumerate((1.0, 2.5)):
        u_all = _drive(f, 4000, phase=0.4 + j)
        y_all = model.predict(u_all)[0]  # the actuator ran before the logger started
        cut = 700 + 300 * j
        recs.append(Recording(u_all[cut:], y_all[cut:], None, 0, "estimate", str(j)))
        zero.append(Recording(u_all[cut:], y_all[cut:], None, 0, "zero", str(j)))
    est = fit_recordings("pi", recs, thresholds=R)
    empty = fit_recordings("pi", zero, thresholds=R)  # an empty memory assumed: biased
    assert np.max(np.abs(empty.model_.weights - model.weights)) > 1e-3
    np.testing.assert_allclose(est.model_.weights, model.weights, rtol=0, atol=1e-4)
    assert est.rms_pct < 1e-3 * empty.rms_pct
    assert len(est.states_) == 2 and not np.allclose(est.states_[0], est.states_[1])
    d = est.to_dict()
    assert d["initial_state"] == "estimate" and len(d["recordings"][1]["state"]) == R.size


def test_several_recordings_refused_for_a_family_and_named_per_recording():
    recs = _recordings(PLANTED)
    with pytest.raises(InputError, match="fit_several"):  # the families have their own fits
        fit_recordings("preisach", recs)
    bad = [recs[0], Recording(recs[1].u, recs[1].y[:-1], DT, 0, "zero", "short.csv")]
    with pytest.raises(InputError, match="short.csv"):
        fit_recordings("rdpi", bad)


# -- two inputs on the piezo twin ---------------------------------------------------------
TS = 1e-4


def _twin(f_u=2.5, amp_u=50.0, f_F=None, amp_F=50.0, phase=0.0, periods=2, seed=0):
    from hystctl.plants.piezo_twin import PiezoTwin

    t = np.arange(int(round(periods / f_u / TS))) * TS
    u = amp_u - amp_u * np.cos(2 * np.pi * f_u * t)
    F = amp_F - amp_F * np.cos(2 * np.pi * (f_F or f_u) * t + phase)
    out, _ = PiezoTwin().respond(np.column_stack([u, F]), TS, seed=seed)
    return u, out[:, 1], out[:, 0]  # F as the load cell reads it


@pytest.fixture(scope="module")
def twin_case():
    return {"confounded": _twin(seed=1), "held_half_pi": _twin(phase=np.pi / 2, seed=2),
            "held_pi": _twin(phase=np.pi, seed=6), "voltage": _twin(amp_F=0.0, seed=3),
            "load": _twin(amp_u=0.0, seed=4),
            "excited": _twin(f_F=1.5, periods=3, seed=5)}


def _held(model, rec):
    u, F, y = rec
    return errors(y, model.predict(np.column_stack([u, F]), dt=TS)[0])["rms_pct"]


def test_confounding_detector_fires_on_the_confounded_recording_only(twin_case):
    u, F, y = twin_case["confounded"]
    res = fit_crpi(u, F, y, dt=TS)
    d = res.diagnostics
    assert d["H1_H2"]["confounded"] and d["H1_H2"]["canonical_correlations"][0] > 0.999
    assert not d["coupling_identifiable"] and res.model_.coupling is None
    assert any("confounded" in w for w in res.warnings)
    assert res.to_dict()["warnings"] == res.warnings  # recorded in the fit: block
    u2, F2, _ = twin_case["excited"]  # u at 2.5 Hz, F at 1.5 Hz
    d1, w1 = crpi_diagnostics(u2, F2, dt=TS)
    assert not d1["H1_H2"]["confounded"] and d1["H1_H2"]["canonical_correlations"][0] < 0.9
    assert d1["coupling_identifiable"] and not any("confounded" in w for w in w1)
    # block_report itself: identical blocks at 1, independent signals near 0
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(500, 2)), rng.normal(size=(500, 2))
    assert block_report(a, a @ [[1.0, 2.0], [0.5, -1.0]], ("a", "b")).n_confounded == 2
    assert block_report(a, b, ("a", "b")).rho[0] < 0.2


def test_crpi_on_a_confounded_recording_before_and_after(twin_case):
    u, F, y = twin_case["confounded"]
    pi = fit("pi", u, y).model_
    before = fit_crpi(u, F, y, dt=TS, regularize="none", max_iter=50).model_
    after = fit_crpi(u, F, y, dt=TS).model_
    for key in ("held_half_pi", "held_pi"):
        hu, _, hy = twin_case[key]
        e_pi = predict(pi, hu, hy).errors["rms_pct"]
        assert _held(before, twin_case[key]) > 2 * e_pi  # the trade of H1 against H2
        # the default leaves the confounded load directions to H1: not worse than the PI
        assert _held(after, twin_case[key]) < e_pi


def test_no_coupling_network_on_the_residual_of_a_confounded_fit(twin_case):
    # u and F a quarter period apart at one frequency: not on one line of the (u, F) plane,
    # but H1 and H2 confounded (every signal a function of one phase): no network
    u, F, y = twin_case["held_half_pi"]
    res = fit_crpi(u, F, y, dt=TS)
    assert res.diagnostics["H1_H2"]["confounded"] and abs(res.diagnostics["u_F_correlation"]) < 0.9
    assert res.model_.coupling is None and not res.diagnostics["coupling_identifiable"]
    assert any("no coupling network" in w for w in res.warnings)


def test_paper_procedure_has_half_the_voltage_only_pis_error_held_out(twin_case):
    u, F, y = twin_case["confounded"]
    pi = fit("pi", u, y).model_
    res = fit_crpi_separate(twin_case["voltage"][::2], twin_case["load"][1:], (u, F, y),
                            dt=TS)
    # u, F together on the coupled recording: lambda is the bilinear term, said so
    assert res.diagnostics["coupling"]["form"] == "bilinear" and res.warnings
    # one voltage-only recording at 2.5 Hz: the rate terms are fitted on one rate profile
    assert res.diagnostics["H1_rate_profile_r2"] > 0.99
    assert any("one rate profile" in w for w in res.warnings)
    # the twin's coupling x_v (1 - c_uF P): theta ~ -c_uF x_v / u (3e-4 um/N, ~0.8 um/V)
    assert -3.5e-4 < res.diagnostics["coupling"]["theta"] < -1.5e-4
    ratios = []
    for key in ("held_half_pi", "held_pi"):
        hu, _, hy = twin_case[key]
        ratios.append(_held(res.model_, twin_case[key]) / predict(pi, hu, hy).errors["rms_pct"])
    # about 0.2 of the PI's error at a quarter and half a period of phase shift
    assert max(ratios) < 0.5


# -- two inputs, planted: the paper's procedure recovers H1, H2 and lambda = theta u F --------
PLANTED_H1 = RDPIModel(thresholds=R, weights=PLANTED.weights, slopes=PLANTED.slopes / 10,
                       bias=PLANTED.bias)
R2 = np.array([0.0, 8.0, 16.0])
PLANTED_H2 = RDPIModel(thresholds=R2, weights=[-0.06, -0.02, 0.012],
                       slopes=[1e-5, -2e-5, 5e-6], bias=0.0)
THETA = -1e-3


def _planted_two_inputs(u, F):
    """``H1[u] + H2[F] + theta u F`` (eq. 9 with eq. 8's lowest-order term), from zero."""
    return (PLANTED_H1.predict(u, dt=DT)[0] + PLANTED_H2.predict(F, dt=DT)[0]
            + THETA * u * F)


def test_paper_procedure_recovers_a_planted_model_and_halves_the_pis_error():
    import yaml

    from hystctl.files.modelfile import model_from_dict, model_text

    n = 2000
    u = _drive(2.0, n)
    F_alone = 25.0 + 20.0 * np.sin(2 * np.pi * 1.5 * np.arange(n) * DT)
    # the load-only recording's sensor zeroed at rest: its displacement at rest is 0, not
    # H1's 1.5 (a fit of H2 to y - H1[0] without its own constant would be biased)
    y_load = _planted_two_inputs(np.zeros(n), F_alone) - PLANTED_H1.bias
    F_c = 0.5 * u  # the coupled recording: u and F in phase
    y_c = _planted_two_inputs(u, F_c)
    res = fit_crpi_separate((u, PLANTED_H1.predict(u, dt=DT)[0]), (F_alone, y_load),
                            (u, F_c, y_c), dt=DT, thresholds=R, load_thresholds=R2)
    m = res.model_
    np.testing.assert_allclose(m.h1.weights, PLANTED_H1.weights, atol=1e-9)
    np.testing.assert_allclose(m.h1.slopes, PLANTED_H1.slopes, atol=1e-11)
    np.testing.assert_allclose(m.h2.weights, PLANTED_H2.weights, atol=1e-9)
    np.testing.assert_allclose(m.h2.slopes, PLANTED_H2.slopes, atol=1e-10)
    assert abs(res.diagnostics["coupling"]["theta"] - THETA) < 1e-9
    assert abs(res.diagnostics["load_only_rest"]) < 1e-9
    assert not any("one rate profile" in w for w in res.warnings)  # the envelope varies it
    rows = {r["name"]: r["rms"] for r in res.recordings}  # each recording reproduced
    assert max(rows["voltage-only (H1)"], rows["load-only (its rest + H2)"],
               rows["coupled (the model)"]) < 1e-9 < rows["coupled (H1 + H2, no lambda)"]
    # held out at another phase relation, where the load matters: a PI of the voltage alone
    # errs several times more with the load than on the same voltage without it
    F_h = 22.0 + 20.0 * np.cos(2 * np.pi * 2.0 * np.arange(n) * DT)
    y_h, y_0 = _planted_two_inputs(u, F_h), _planted_two_inputs(u, np.zeros(n))
    pi_v = fit("pi", u, y_0, thresholds=R).model_
    assert (errors(y_h, pi_v.predict(u)[0])["rms_pct"]
            > 3 * errors(y_0, pi_v.predict(u)[0])["rms_pct"])
    e = errors(y_h, m.predict(np.column_stack([u, F_h]), dt=DT)[0])["rms_pct"]
    for pi in (pi_v, fit("pi", u, y_c, thresholds=R).model_):  # and on the coupled samples
        assert e < 1e-6 < 0.5 * errors(y_h, pi.predict(u)[0])["rms_pct"]
    # the bilinear coupling is a coupling model file like the network's
    back = model_from_dict(yaml.safe_load(model_text(m.coupling)))
    x = np.column_stack([u, F_h])
    np.testing.assert_allclose(back.predict(x)[0], THETA * u * F_h, rtol=1e-12, atol=1e-12)


def test_one_rate_profile_is_told_from_several():
    from hystctl.identify.confounding import rate_explained
    from hystctl.identify.regressors import rate_sequence

    t = np.arange(20000) * 1e-4
    one = 50.0 - 50.0 * np.cos(2 * np.pi * 2.5 * t)  # the rate a function of (u, direction)
    two = 50.0 - 25.0 * np.cos(2 * np.pi * 2.0 * t) - 25.0 * np.cos(2 * np.pi * 5.3 * t)
    noisy = one + 0.05 * np.random.default_rng(0).normal(size=t.size)
    r2 = [rate_explained(u, rate_sequence(u, 1e-4)) for u in (one, two, noisy)]
    assert r2[0] > 0.99 and r2[1] < 0.9 and r2[2] > 0.99
    assert rate_explained(np.full(10, 2.0), np.zeros(10)) == 1.0


# -- sample times ----------------------------------------------------------------------------
def test_sample_times_compared_with_a_relative_tolerance():
    assert same_dt(0.00133333, 1.0 / 750.0) is False  # 2.5e-6 relative: different
    assert same_dt(float(f"{1 / 750:.12g}"), 1.0 / 750.0)
    assert same_dt(1e-3, 1e-3 * (1 + 5e-7)) and not same_dt(1e-3, 1.00001e-3)
    a, b = format_dts(0.001333333, 0.001333334)
    assert a != b
    assert format_dts(1e-3, 1e-3) == ["0.001", "0.001"]


def test_hammerstein_predict_accepts_a_twelve_digit_time_column():
    from hystctl.models.hammerstein import HammersteinModel

    static = PIModel(thresholds=[0.0, 1.0], weights=[1.0, 0.5])
    m = HammersteinModel(static=static, b=[0.5], a=[1.0, -0.5], dt=1.0 / 750.0)
    u = np.sin(np.linspace(0, 6, 50))
    y1 = m.predict(u, dt=float(f"{1 / 750:.12g}"))[0]
    np.testing.assert_array_equal(y1, m.predict(u, dt=1.0 / 750.0)[0])
    with pytest.raises(InputError, match=r"0\.0013333\d* s; the data's sample time is "
                                         r"0\.0013\d* s"):
        m.predict(u, dt=0.0013334)


# -- the command line --------------------------------------------------------------------------
def _run(*args):
    from typer.testing import CliRunner

    from hystctl.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def _csv(path, **cols):
    import pandas as pd

    pd.DataFrame(cols).to_csv(path, index=False, float_format="%.12g")
    return path


def test_cli_identify_over_several_recordings_each_with_its_own_warmup(tmp_path):
    import yaml

    recs = _recordings(PLANTED, freqs=(1.0, 4.0, 2.0), n=2000, warmup=0)
    files = [_csv(tmp_path / f"r{j}.csv", t=np.arange(r.u.size) * DT, u=r.u, y=r.y)
             for j, r in enumerate(recs)]
    out = tmp_path / "m.yaml"
    thr = ",".join(f"{x:g}" for x in R)
    res = _run("identify", "--data", files[0], "--data", files[1], "--validate", files[2],
               "--input", "u", "--output", "y", "--time", "t", "--model", "rdpi",
               "--thresholds", thr, "--warmup", 0.2, "--warmup", 0.1, "--warmup", 0.05,
               "--out", out)
    assert res.exit_code == 0, res.output
    assert "identification (all files)" in res.output
    fitb = yaml.safe_load(out.read_text())["fit"]
    assert [r["first_scored"] for r in fitb["recordings"]] == [200, 100]
    assert fitb["validation"]["first_scored"] == 50
    assert fitb["validation"]["rms"] < 1e-8 and fitb["rms"] < 1e-8  # planted, noise free
    assert fitb["data"]["files"] == [str(files[0]), str(files[1])]
    # the same with the model file reproduced from its fit: the weights are the planted ones
    from hystctl.files.modelfile import load_model

    np.testing.assert_allclose(load_model(out).weights, PLANTED.weights, atol=1e-9)
    bad = _run("identify", "--data", files[0], "--data", files[1], "--input", "u", "--output",
               "y", "--time", "t", "--model", "rdpi", "--split", 0.5, "--out", out, "--force")
    assert bad.exit_code == 2 and "--split" in bad.output and "Traceback" not in bad.output
    bad = _run("identify", "--data", files[0], "--data", files[1], "--input", "u", "--output",
               "y", "--time", "t", "--model", "rdpi", "--warmup", 0.1, "--warmup", 0.2,
               "--warmup", 0.3, "--out", out, "--force")
    assert bad.exit_code == 2 and "once per file" in bad.output


def test_cli_compare_ranks_over_several_recordings(tmp_path):
    recs = _recordings(PLANTED, freqs=(1.0, 4.0, 2.0), n=2000, warmup=0)
    files = [_csv(tmp_path / f"r{j}.csv", t=np.arange(r.u.size) * DT, u=r.u, y=r.y)
             for j, r in enumerate(recs)]
    res = _run("compare", "--data", files[0], "--data", files[1], "--validate", files[2],
               "--input", "u", "--output", "y", "--time", "t", "--models", "pi,rdpi,gpi",
               "--operators", "5", "--keep-going")
    assert res.exit_code == 0, res.output
    assert "best by held-out rms error: rdpi" in res.output
    assert "failed" not in res.output  # gpi too is fitted over both recordings


def test_cli_crpi_warns_on_a_confounded_recording_and_records_it(tmp_path, twin_case):
    import yaml

    t = np.arange(twin_case["confounded"][0].size) * TS
    names = {}
    for key in ("confounded", "held_pi", "voltage", "load"):
        u, F, y = twin_case[key]
        names[key] = _csv(tmp_path / f"{key}.csv", t=t, u=u, F=F, y=y)
    out = tmp_path / "crpi.yaml"
    res = _run("identify", "--data", names["confounded"], "--input", "u", "--load", "F",
               "--output", "y", "--time", "t", "--model", "crpi", "--validate",
               names["held_pi"], "--out", out)
    assert res.exit_code == 0, res.output
    assert "warning: H1 and H2 are confounded" in " ".join(res.output.split())
    fitb = yaml.safe_load(out.read_text())["fit"]
    assert fitb["diagnostics"]["H1_H2"]["confounded"] is True
    assert fitb["validation"]["pi_rms_pct"] > 0 and fitb["warnings"]
    # the paper's procedure from the command line
    out3 = tmp_path / "crpi3.yaml"
    res = _run("identify", "--data", names["voltage"], "--load-data", names["load"],
               "--coupled-data", names["confounded"], "--input", "u", "--load", "F",
               "--output", "y", "--time", "t", "--model", "crpi", "--validate",
               names["held_pi"], "--out", out3)
    assert res.exit_code == 0, res.output
    v = yaml.safe_load(out3.read_text())["fit"]["validation"]
    assert v["rms_pct"] < v["pi_rms_pct"]
    bad = _run("identify", "--data", names["voltage"], "--load-data", names["load"],
               "--input", "u", "--load", "F", "--output", "y", "--time", "t", "--model",
               "crpi", "--out", tmp_path / "x.yaml")
    assert bad.exit_code == 2 and "--coupled-data" in bad.output
    # a classical H1 (eq. 5), no rate terms; refused for a model without H1
    out4 = tmp_path / "crpi_pi.yaml"
    res = _run("identify", "--data", names["voltage"], "--load-data", names["load"],
               "--coupled-data", names["confounded"], "--input", "u", "--load", "F",
               "--output", "y", "--time", "t", "--model", "crpi", "--h1", "pi", "--out", out4,
               "--no-figures")
    assert res.exit_code == 0, res.output
    assert yaml.safe_load(out4.read_text())["h1"]["kind"] == "pi"
    bad = _run("identify", "--data", names["voltage"], "--input", "u", "--output", "y",
               "--time", "t", "--model", "pi", "--h1", "pi", "--out", tmp_path / "y.yaml")
    assert bad.exit_code == 2 and "--h1" in bad.output and "Traceback" not in bad.output
