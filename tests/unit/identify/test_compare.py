"""``compare``: families ranked by held-out error on data from twins whose physics is known.

The reference is the twin itself: on data from a ``hysteresis_twin`` whose physics is one
family (with sensor noise), that family must rank first on held-out data; when the held-out
data leave the training range, the in-sample best (a Preisach grid, which saturates beyond its
range) must lose to a family that extrapolates -- the ranking is the held-out one.
"""

import numpy as np
import pandas as pd
import pytest
import yaml
from support.reference import reversal_input
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import InputError
from hystctl.files.modelfile import load_model
from hystctl.identify import compare
from hystctl.identify.compare import default_kinds
from hystctl.models import BoucWenModel, GPIModel, PreisachModel
from hystctl.plants import HysteresisTwin

DT = 1e-3


def planted(kind):
    """Each family's twin physics (input 0-100 V, output in um)."""
    if kind == "preisach":
        L = (np.arange(10) + 0.5) * 10.0
        rows = [[0.6 * np.exp(-((L[i] - L[j] - 20.0) / 25.0) ** 2) * (1.0 + L[j] / 100.0)
                 + (0.8 if i == j else 0.0) for j in range(i + 1)] for i in range(10)]
        return PreisachModel(weights=rows, input_range=(0.0, 100.0))
    if kind == "gpi":
        return GPIModel(thresholds=np.array([0.0, 6, 12, 18, 24, 30]),
                        weights=np.array([0.05, 0.03, 0.025, 0.02, 0.015, 0.01]),
                        poly=np.array([0.0, 1.5e-3, -8e-6]), input_range=(0.0, 100.0))
    return BoucWenModel(kx=0.12, kw=-1.2, rho=0.05, sigma=0.7, n=1.3)


def twin_data(kind, seed, hi=100.0, noise=5e-4):
    """The twin driven by a random walk, its noisy response aligned with the input applied
    (the twin measures ``y(k)`` before ``u(k)`` acts: ``y(k+1)`` answers ``u(k)``)."""
    twin = HysteresisTwin(model=planted(kind), u_min=0.0, u_max=100.0, noise_std=noise)
    u = reversal_input(seed, 0.0, hi, n_reversals=60, per_unit=4.0)
    y, _ = twin.respond(u, DT, seed=seed)
    return u[:-1], y[1:]


@pytest.mark.parametrize("kind", ["preisach", "gpi", "bouc_wen"])
def test_the_twins_own_family_ranks_first(kind):
    u, y = twin_data(kind, 1)
    c = compare([], u, y, dt=DT, split=0.5)
    table = c.to_pandas()
    assert c.best.kind == kind, table.to_string()
    # with the sample time known, the defaults also rank rdpi and pi + dynamics (hammerstein)
    assert set(table["family"]) == set(default_kinds(DT))
    ok = table[table["status"] == "ok"]
    assert table["family"].tolist()[0] == kind
    assert ok["rank"].tolist() == list(range(1, len(ok) + 1))
    assert list(ok["heldout_rms_pct"]) == sorted(ok["heldout_rms_pct"])
    # the twin's own family predicts held-out data near the sensor noise (0.05 % of the
    # stroke; the default grid or thresholds are not the twin's, which adds a little); the
    # others leave a model error several times larger
    own, second = c.candidates[0].held["rms_pct"], c.candidates[1].held["rms_pct"]
    assert own < 0.2 and second > 3 * own
    # the planted gpi and Bouc-Wen physics are invertible and so are their fits; the plain
    # NNLS Preisach fit may zero a band's reversible weight (constraint='invertible' avoids it)
    assert c.candidates[0].invertible or kind == "preisach"


def test_held_out_recording_with_warm_up():
    u, y = twin_data("gpi", 1)
    uv, yv = twin_data("gpi", 2)
    c = compare(["pi", "gpi"], u, y, dt=DT, validate=(uv, yv), warmup=0.5)
    assert c.best.kind == "gpi" and c.n_scored == uv.size - 500 and c.n_train == u.size
    assert np.array_equal(c.u_scored, uv[500:]) and c.t_scored[0] == pytest.approx(0.5)


def test_ranking_is_held_out_not_in_sample():
    # trained on 0-60 V only, held out on 0-100 V: the Preisach grid (fitted on the training
    # range) saturates beyond it; it fits its own twin's training data best, but loses held out
    u, y = twin_data("preisach", 1, hi=60.0)
    uv, yv = twin_data("preisach", 2)
    c = compare(["gpi", "preisach"], u, y, dt=DT, validate=(uv, yv))
    by_kind = {x.kind: x for x in c.candidates}
    assert by_kind["preisach"].fit.rms_pct < by_kind["gpi"].fit.rms_pct
    assert c.best.kind == "gpi"
    assert by_kind["preisach"].held["rms_pct"] > by_kind["gpi"].held["rms_pct"]


def test_a_failed_family_is_reported_with_keep_going():
    u, y = twin_data("bouc_wen", 1)
    c = compare(["pi", "bouc_wen"], u, y, split=0.5, options={"bouc_wen": {"max_iter": 2}},
                keep_going=True)
    assert [x.kind for x in c.candidates] == ["pi", "bouc_wen"]
    failed = c.candidates[1]
    assert failed.status == "failed" and "rms residual" in failed.note and failed.rank is None
    with pytest.raises(Exception, match="compare: family bouc_wen: .*did not converge"):
        compare(["pi", "bouc_wen"], u, y, split=0.5, options={"bouc_wen": {"max_iter": 2}})


@pytest.mark.parametrize(("kw", "needle"), [
    ({}, "give held-out data"),
    ({"split": 0.5, "validate": ([0.0, 1.0], [0.0, 1.0])}, "exactly one"),
    ({"split": 1.5}, "--split"),
    ({"split": 0.5, "warmup": 1.0}, "needs the sample time"),
    ({"split": 0.5, "warmup": 100.0, "dt": DT}, "leaves 0 held-out"),
    ({"split": 0.5, "kinds": ["pi", "inverse"]}, "unknown or unfittable kind"),
    ({"split": 0.5, "kinds": ["pi", "hammerstein"]}, "dynamics need the sample time"),
    ({"split": 0.5, "dt": DT, "kinds": ["hammerstein"],
      "options": {"hammerstein": {"order": 2}}}, "hammerstein takes no option 'order'"),
    ({"split": 0.5, "kinds": ["pi", "pi"]}, "named twice"),
    ({"split": 0.5, "options": {"gpi": {"smoothness": 1.0}}}, "does not take smoothness"),
    ({"split": 0.5, "dt": DT, "kinds": ["pi", "rdpi"],
      "options": {"rdpi": {"rate_ridge": "auto"}}}, "rdpi.rate_ridge applies to a fit over "
                                                      "several training recordings"),
])
def test_bad_input(kw, needle):
    u, y = twin_data("gpi", 1)
    kinds = kw.pop("kinds", ["pi", "gpi"])
    with pytest.raises(InputError, match=needle):
        compare(kinds, u, y, **kw)


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def csvs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    for name, seed in (("train", 1), ("held", 2)):
        u, y = twin_data("bouc_wen", seed)
        pd.DataFrame({"u": u, "y": y}).to_csv(d / f"{name}.csv", index=False)
    return d


def test_cli_prints_and_writes(csvs, tmp_path):
    out = tmp_path / "cmp"
    res = run("compare", "--data", csvs / "train.csv", "--input", "u", "--output", "y",
              "--validate", csvs / "held.csv", "--sample-rate", 1000, "--warmup", 0.2,
              "--levels", 8, "--input-unit", "V", "--output-unit", "um", "--out", out)
    assert res.exit_code == 0, res.output
    assert "best by held-out rms error: bouc_wen" in res.output
    table = pd.read_csv(out / "compare.csv")
    assert table["family"][0] == "bouc_wen" and table["rank"][0] == 1
    assert set(table.columns) >= {"heldout_rms_pct", "fit_rms_pct", "parameters",
                                  "fit_seconds", "invertible"}
    md = (out / "compare.md").read_text()
    assert "| bouc_wen" in md and "held-out recording after a warm-up of 0.2 s" in md
    assert (out / "loops.png").stat().st_size > 10_000 and (out / "loops.pdf").exists()
    model = load_model(out / "models" / "bouc_wen.yaml")
    assert model.kind == "bouc_wen"
    fit_block = yaml.safe_load((out / "models" / "bouc_wen.yaml").read_text())["fit"]
    assert fit_block["held_out"]["rms_pct"] == pytest.approx(table["heldout_rms_pct"][0])
    preisach = yaml.safe_load((out / "models" / "preisach.yaml").read_text())
    assert len(preisach["weights"]) == 8
    assert not list(tmp_path.glob(".cmp.staging*"))


def test_figure_draws_the_comparison(csvs):
    from hystctl.report.families import compare_figure
    from hystctl.report.figure import MAX_POINTS, pyplot

    u, y = pd.read_csv(csvs / "train.csv").to_numpy().T
    c = compare(["pi", "bouc_wen"], u, y, dt=DT, split=0.5)
    d = compare_figure(c)
    step = max(1, int(np.ceil(c.n_scored / MAX_POINTS)))
    assert np.array_equal(d.data["measured"]["x"], c.u_scored[::step])
    assert np.array_equal(d.data["measured"]["y"], c.y_scored[::step])
    for cand in c.candidates:
        assert np.array_equal(d.data[cand.kind]["y"], cand.y_hat[::step])
        assert np.array_equal(d.data[f"{cand.kind} error"]["y"],
                              (c.y_scored - cand.y_hat)[::step])
    assert d.info["best"] == c.best.kind
    pyplot().close(d.figure)


@pytest.mark.parametrize(("args", "needles"), [
    ([], ["give held-out data"]),
    (["--split", "0.5", "--levels", "500"], ["n_levels: 500 levels are too fine", "<= n_levels"]),
    (["--split", "0.5", "--models", "pi,gpi", "--levels", "8"], ["--levels", "not among"]),
    (["--split", "0.5", "--set", "gpi.degree"], ["--set", "KIND.OPTION=VALUE"]),
    (["--split", "0.5", "--models", "pi,inverse"], ["--models", "inverse"]),
    (["--split", "0.5", "--models", "pi,hammerstein"], ["hammerstein", "sample time"]),
    (["--split", "0.5", "--warmup", "3"], ["--warmup", "sample time"]),
])
def test_cli_bad_input_writes_nothing(csvs, tmp_path, args, needles):
    out = tmp_path / "cmp"
    res = run("compare", "--data", csvs / "train.csv", "--input", "u", "--output", "y", *args,
              "--out", out)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    for needle in needles:
        assert needle in res.output, (needle, res.output)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_cli_out_folder_guard(csvs, tmp_path):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    args = ["compare", "--data", csvs / "train.csv", "--input", "u", "--output", "y",
            "--split", "0.5", "--models", "pi,gpi", "--out", out]
    res = run(*args)
    assert res.exit_code == 2 and "not empty" in res.output and "--force" in res.output
    res = run(*args, "--force")
    assert res.exit_code == 0, res.output
    assert (out / "keep.txt").read_text() == "mine" and (out / "compare.csv").exists()


def test_training_data_get_the_warm_up_too():
    """One training and one held-out recording: the first ``warmup`` seconds of the training
    data are run, not fitted, as the held-out data's are not scored; a PI planted
    mid-history (its memory set by a drive before the recording) is then recovered."""
    from support.measured import T2_R, T2_W, multi_loop
    from support.reference import plain_pi

    n_before, n, fs = 3_000, 20_000, 5000.0
    u_all = multi_loop(n_before + n, fs=fs)
    z_all = np.asarray(plain_pi(u_all, T2_R, T2_W))
    u, y = u_all[n_before:], z_all[n_before:]
    kw = dict(dt=1.0 / fs, validate=(u, y), warmup=1.5, options={"pi": {"thresholds": T2_R}})
    warm = compare(["pi"], u, y, **kw)
    pi = warm.best
    assert pi.fit.warmup == 7_500 and pi.fit.n_samples == n - 7_500
    np.testing.assert_allclose(pi.model_.weights, T2_W, rtol=0, atol=1e-9)
    assert "the first 7500 training samples run, not fitted" in warm.held_out
    cold = compare(["pi"], u, y, train_warmup=0.0, **kw).best  # from rest: biased
    assert np.max(np.abs(cold.model_.weights - T2_W)) > 1e-3
    # several training recordings: each gets the same warm-up
    both = compare(["pi"], u, y, more=[(u, y)], **kw).best
    assert [r["first_scored"] for r in both.fit.recordings] == [7_500, 7_500]
    np.testing.assert_allclose(both.model_.weights, T2_W, rtol=0, atol=1e-9)
