"""Every family fitted over several recordings, each from its own history.

References: planted parameters (Preisach weights, Bouc–Wen and LuGre parameters) recovered
from two recordings at different frequencies (and, for LuGre, different sample times), each
simulated from its own state with its own warm-up; the one-recording fit (covered by its own
tests and goldens) for one recording and for a recording given twice; the one-recording
Hammerstein fit for one recording; and the piezo twin's recordings ranked by ``compare``.
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import DataError, InputError
from hystctl.identify import Recording, fit, fit_several
from hystctl.identify.compare import compare_recordings
from hystctl.identify.families import several_kinds
from hystctl.identify.hammerstein import fit_hammerstein
from hystctl.identify.hammerstein_recordings import fit_hammerstein_recordings
from hystctl.models import BoucWenModel, PreisachModel
from hystctl.models.lugre import LuGreModel
from hystctl.models.preisach import n_hysterons

DT = 1e-3


def _sweep(f, n, dt=DT, phase=-np.pi / 2):
    """A decaying oscillation over [0, 10] from 0: first-order reversal curves at many levels."""
    t = np.arange(n) * dt
    return np.clip(5.0 + 5.0 * np.exp(-t * f / 3.0) * np.sin(2 * np.pi * f * t + phase),
                   0.0, 10.0)


def test_planted_preisach_recovered_from_two_recordings_at_two_frequencies():
    K = 6
    w = np.random.default_rng(3).uniform(0.1, 1.0, n_hysterons(K))
    planted = PreisachModel(weights=w, input_range=(0.0, 10.0), bias=0.3)
    recs = []
    for f, n, warm in ((2.0, 3000, 0), (5.0, 1500, 100)):
        u = _sweep(f, n)
        y, _ = planted.predict(u)  # each recording from its own demagnetized state
        recs.append(Recording(u, y, DT, warm, "zero", f"{f:g} Hz"))
    res = fit_several("preisach", recs, n_levels=K, input_range=(0.0, 10.0))
    np.testing.assert_allclose(res.model_.weights, w, rtol=0, atol=1e-9)
    assert abs(res.model_.bias - 0.3) < 1e-9
    assert [r["first_scored"] for r in res.recordings] == [0, 100]
    assert res.rms < 1e-9 and res.n_samples == 3000 + 1400


BW = BoucWenModel(kx=1.0, kw=-0.3, rho=0.8, sigma=0.7, n=1.5, bias=0.2, substeps=2)


def _bw_recordings(model=BW, noise=0.0, sweep=False):
    recs = []
    for j, (f, n, warm) in enumerate(((2.0, 1000, 0), (7.0, 600, 50))):
        u = (_sweep(f, 3 * n) if sweep else
             5.0 - 5.0 * np.cos(2 * np.pi * f * np.arange(n) * DT))
        y, _ = model.predict(u)
        y = y + noise * np.random.default_rng(j).standard_normal(u.size)
        recs.append(Recording(u, y, DT, warm, "zero", f"{f:g} Hz"))
    return recs


def test_planted_bouc_wen_recovered_from_two_recordings_at_two_frequencies():
    m = fit_several("bouc_wen", _bw_recordings(), substeps=2).model_
    got = [m.kx, m.kw, m.rho, m.sigma, m.n, m.bias]
    np.testing.assert_allclose(got, [1.0, -0.3, 0.8, 0.7, 1.5, 0.2], rtol=1e-8, atol=1e-9)


def test_planted_lugre_recovered_from_recordings_with_their_own_sample_times():
    planted = LuGreModel(sigma0=2000.0, fc=40.0, fs=60.0, vs=5.0, sigma1=3.0, sigma2=1.5,
                         bias=0.5)
    recs = []
    for f, dt, n, warm in ((0.5, 1e-3, 2400, 0), (2.0, 5e-4, 1500, 40)):
        u = 2.0 * np.sin(2 * np.pi * f * np.arange(n) * dt)
        y, _ = planted.predict(u, dt=dt)
        recs.append(Recording(u, y, dt, warm, "zero", f"{f:g} Hz"))
    m = fit_several("lugre", recs).model_
    got = [m.sigma0, m.fc, m.fs, m.vs, m.sigma1, m.sigma2, m.bias]
    np.testing.assert_allclose(got, [2000.0, 40.0, 60.0, 5.0, 3.0, 1.5, 0.5], rtol=1e-6)


def test_planted_oscillator_recovered_from_two_recordings_of_two_bands():
    from hystctl.models import BoucWenOscillator
    from hystctl.signals.multisine import random_phase_multisine

    dt = 1.0 / 750.0
    truth = BoucWenOscillator(form="piezo", m=1.0, c=120.0, k=(2 * np.pi * 90) ** 2,
                              alpha=0.35, beta=0.02, gamma=0.008, d=0.12, substeps=8,
                              interpolation="linear")
    recs = []
    for j, (lo, hi, n, warm) in enumerate(((1.0, 40.0, 600, 0), (20.0, 150.0, 500, 30))):
        u = 60.0 + 50.0 * random_phase_multisine(n, 750.0, lo, hi, 0.4,
                                                 rng=np.random.default_rng(8 + j))
        y, _ = truth.predict(u, dt=dt)
        recs.append(Recording(u, y, dt, warm, "zero", f"{lo:g}-{hi:g} Hz"))
    opts = {"form": "piezo", "substeps": 8, "interpolation": "linear"}
    m = fit_several("bouc_wen_oscillator", recs, **opts).model_
    for name in ("c", "k", "alpha", "beta", "gamma", "d"):
        assert abs(getattr(m, name) / getattr(truth, name) - 1.0) < 1e-8, name
    one = fit("bouc_wen_oscillator", recs[1].u, recs[1].y, dt=dt, warmup=30, options=opts)
    alone = fit_several("bouc_wen_oscillator", recs[1:], **opts)
    np.testing.assert_array_equal(alone.model_.params(), one.model_.params())


def _params(model):
    keys = {"gpi": ("weights", "poly", "bias"), "preisach": ("weights", "bias"),
            "bouc_wen": ("kx", "kw", "rho", "sigma", "n", "bias"),
            "lugre": ("sigma0", "fc", "fs", "vs", "sigma1", "sigma2", "bias")}[model.kind]
    return np.concatenate([np.ravel(getattr(model, k)) for k in keys])


@pytest.mark.parametrize("kind", ["gpi", "preisach", "bouc_wen"])
def test_one_recording_and_a_copy_of_it_give_the_one_recording_fit(kind):
    rec = _bw_recordings(noise=2e-3, sweep=True)[0]  # reversals at many levels: full rank
    rec = Recording(rec.u, rec.y, DT, 30, "input", "a")
    one = fit(kind, rec.u, rec.y, dt=DT, warmup=30, initial_state="input")
    alone = fit_several(kind, [rec])
    np.testing.assert_array_equal(_params(alone.model_), _params(one.model_))
    assert alone.rms_pct == one.rms_pct
    twice = fit_several(kind, [rec, Recording(rec.u, rec.y, DT, 30, "input", "b")])
    np.testing.assert_allclose(_params(twice.model_), _params(one.model_), rtol=1e-7,
                               atol=1e-9)
    assert twice.n_samples == 2 * one.n_samples


def test_bad_recordings_and_options_are_one_message():
    recs = _bw_recordings()
    with pytest.raises(InputError, match="7 Hz: initial_state: .*estimate"):
        fit_several("bouc_wen", [recs[0], Recording(recs[1].u, recs[1].y, DT, 0,
                                                    "estimate", "7 Hz")])
    with pytest.raises(InputError, match="the gpi family does not take n_levels"):
        fit_several("gpi", recs, n_levels=4)
    with pytest.raises(InputError, match="each recording carries its own"):
        fit_several("preisach", recs, warmup=10)
    with pytest.raises(InputError, match="2 Hz: dt: the lugre model is rate dependent"):
        fit_several("lugre", [Recording(r.u, r.y, None, 0, "zero", r.name) for r in recs])
    assert set(several_kinds()) == {"pi", "mpim", "rdpi", "gpi", "preisach", "bouc_wen",
                                    "bouc_wen_oscillator", "lugre"}


def test_hammerstein_over_one_recording_is_the_one_recording_fit_and_refuses_a_rank_drop():
    from scipy.signal import lfilter

    from hystctl.models.pi import PIModel

    pi = PIModel(thresholds=np.array([0.0, 1.0, 2.0]), weights=np.array([1.0, 0.5, 0.3]))
    u = 5.0 - 5.0 * np.cos(2 * np.pi * 3.0 * np.arange(1500) * DT)
    w, _ = pi.predict(u)
    y = lfilter([0.0, 0.1], [1.0, -0.9], w) + 1e-3 * np.random.default_rng(1).standard_normal(
        u.size)
    thr = pi.thresholds
    one = fit_hammerstein("pi", u, y, ("arx", 1, 1), dt=DT, thresholds=thr)
    rec = fit_hammerstein_recordings("pi", [Recording(u, y, DT, 0, "zero", "r")],
                                     ("arx", 1, 1), thresholds=thr, refine=True)
    for key in ("a", "b"):
        np.testing.assert_array_equal(getattr(rec.model_, key), getattr(one.model_, key))
    np.testing.assert_array_equal(rec.model_.static.weights, one.model_.static.weights)
    assert "separable output-error LS" in rec.notes  # the same final refinement
    # a static recording (no dynamics at all) cannot determine two poles: refused, named
    w2, _ = pi.predict(_sweep(2.0, 1200))
    flat = [Recording(_sweep(2.0, 1200), np.concatenate([[0.0], w2[:-1]]), DT, 0, "zero", "s")]
    with pytest.raises(DataError, match="do not support this order"):
        fit_hammerstein_recordings("pi", flat * 2, ("arx", 2, 2), thresholds=thr)


def test_compare_ranks_every_family_over_twin_recordings():
    from hystctl.plants.piezo_twin import PiezoTwin

    ts = 1e-3

    def record(f, seed):
        t = np.arange(int(round(3 / f / ts))) * ts
        u = 50.0 - 50.0 * np.cos(2 * np.pi * f * t)
        out, _ = PiezoTwin().respond(np.column_stack([u, np.zeros_like(u)]), ts, seed=seed)
        return u, out[:, 0]

    train = [Recording(*record(f, 10 + j), ts, 0, "zero", f"{f:g} Hz")
             for j, f in enumerate((2.0, 5.0))]
    held = [Recording(*record(12.5, 12), ts, 0, "zero", "12.5 Hz")]
    kinds = ["pi", "mpim", "rdpi", "gpi", "preisach", "bouc_wen", "lugre", "hammerstein"]
    res = compare_recordings(kinds, train, held, dt=ts, options={
        "preisach": {"n_levels": 8},
        "hammerstein": {"dynamics": "arx:1,1", "static": "pi", "nk": 1}})
    assert sorted(c.kind for c in res.candidates) == sorted(kinds)
    assert all(c.status == "ok" and c.rank is not None for c in res.candidates), [
        (c.kind, c.note) for c in res.candidates if c.status != "ok"]
    assert all(len(c.fit.recordings) == 2 for c in res.candidates if c.kind != "hammerstein")


def _run(*args):
    from typer.testing import CliRunner

    from hystctl.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def test_cli_identify_and_compare_over_several_recordings(tmp_path):
    import pandas as pd
    import yaml

    from hystctl.files.modelfile import load_model

    files = []
    for j, rec in enumerate(_bw_recordings()):
        files.append(tmp_path / f"r{j}.csv")
        pd.DataFrame({"t": np.arange(rec.u.size) * DT, "u": rec.u, "y": rec.y}).to_csv(
            files[-1], index=False, float_format="%.12g")
    out = tmp_path / "bw.yaml"
    common = ["--input", "u", "--output", "y", "--time", "t"]
    res = _run("identify", "--data", files[0], "--data", files[1], *common, "--model",
               "bouc_wen", "--warmup", 0, "--warmup", 0.05, "--out", out, "--no-figures")
    assert res.exit_code == 0, res.output
    fitb = yaml.safe_load(out.read_text())["fit"]
    assert [r["first_scored"] for r in fitb["recordings"]] == [0, 50]
    m = load_model(out)  # the planted model, from the file (RK4 with its own substeps, not
    np.testing.assert_allclose([m.rho, m.sigma, m.n], [0.8, 0.7, 1.5], rtol=1e-4)  # the 2)
    bad = _run("identify", "--data", files[0], "--data", files[1], *common, "--model",
               "bouc_wen", "--initial-state", "estimate", "--out", out, "--force")
    assert bad.exit_code == 2 and "estimate" in bad.output and "Traceback" not in bad.output
    bad = _run("compare", "--data", files[0], "--data", files[1], "--validate", files[1],
               *common, "--models", "pi,preisach", "--set", "preisach.bogus=1")
    assert bad.exit_code == 2 and "bogus" in bad.output and "Traceback" not in bad.output
    assert len(bad.output.strip().splitlines()) <= 3
