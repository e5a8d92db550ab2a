"""Monte-Carlo studies: distributions, draws, the study, its backends.

The acceptance test runs a 200-variation study serially, on joblib and on a two-worker Dask
LocalCluster and checks that every file a study writes for its results is byte-identical. The
independent checks: each distribution's moments against scipy, a kept variation's data.csv
against the plain runner (``execute_run``) on the same plant and seed, study.csv's percentiles
recomputed from summary.csv, and the figure's arrays against study.csv.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.errors import InputError
from hystctl.spec.distributions import DISTRIBUTIONS

STUDY = """\
experiment: robust
plant: {kind: dea_twin}
seed: 5
dt: 0.001
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: combined, kp: 0.4, ki: 4.0}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 1
variations:
  n: 200
  seed: 7
  keep_data: {first: 2, worst: 1}
  draw:
    plant.params.creep_fraction: {truncnormal: [0.06, 0.01, 0.0, 0.2]}
    plant.params.mode_hz: {uniform: [4.5, 5.5]}
    plant.params.noise_std: {scale: {lognormal: [1.0, 0.2]}}
    plant.params.model.weights: {scale: {normal: [1.0, 0.05]}}
"""

#: what a study writes for its results (study.json and the figure also hold timing/backend)
RESULT_FILES = ("summary.csv", "study.csv")


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def write(tmp_path: Path, text: str, name: str = "study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# -- distributions --------------------------------------------------------------------------------
def test_distributions_match_scipy_moments():
    from scipy import stats

    rng = np.random.default_rng(3)
    n = 40_000
    cases = {
        "normal": ([0.06, 0.01], stats.norm(0.06, 0.01)),
        "uniform": ([4.5, 5.5], stats.uniform(4.5, 1.0)),
        "lognormal": ([0.0011, 0.2], stats.lognorm(0.2, scale=0.0011)),
        "truncnormal": ([0.06, 0.02, 0.05, 0.2],
                        stats.truncnorm((0.05 - 0.06) / 0.02, (0.2 - 0.06) / 0.02, 0.06, 0.02)),
    }
    assert set(cases) == set(DISTRIBUTIONS.kinds())
    for kind, (params, ref) in cases.items():
        x = DISTRIBUTIONS.cls(kind)(*params).sample(rng, n)
        assert x.shape == (n,)
        se = ref.std() / np.sqrt(n)
        assert abs(x.mean() - ref.mean()) < 5 * se, kind
        assert abs(x.std() - ref.std()) < 0.03 * ref.std(), kind
        lo, hi = ref.support()
        assert x.min() >= lo and x.max() <= hi, kind
    # by name is the same as by position; a draw takes exactly one number per value
    a = DISTRIBUTIONS.cls("truncnormal")(mean=0.06, std=0.02, low=0.05, high=0.2)
    b = DISTRIBUTIONS.cls("truncnormal")(0.06, 0.02, 0.05, 0.2)
    r1, r2 = np.random.default_rng(1), np.random.default_rng(1)
    assert np.array_equal(a.sample(r1, 5), b.sample(r2, 5))
    assert r1.random() == r2.random() == np.random.default_rng(1).random(6)[5]


@pytest.mark.parametrize(("kind", "args", "expect"), [
    ("normal", [0.0, -1.0], "normal.std: must be >= 0"),
    ("uniform", [2.0, 1.0], "low 2 > high 1"),
    ("lognormal", [0.0, 0.1], "lognormal.median: must be > 0"),
    ("truncnormal", [0.0, 1.0, 50.0, 60.0], "holds no probability"),
    ("normal", [0.0], "missing std"),
    ("uniform", [0, 1, 2], "takes 2 parameters [low, high], got 3"),
    ("normal", [0.0, float("nan")], "not a finite number"),
    ("normal", ["a", 1.0], "expected a number"),
])
def test_impossible_distribution_parameters(kind, args, expect):
    with pytest.raises(InputError, match=None) as exc:
        DISTRIBUTIONS.cls(kind)(*args)
    assert expect in exc.value.message


# -- draws ----------------------------------------------------------------------------------------
def test_draws_are_seeded_per_variation_and_per_parameter(tmp_path):
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec

    loaded = load_spec(write(tmp_path, STUDY))
    var = loaded.variations
    ps = loaded.runs[0].spec.plant
    plant = builders.build_plant(ps)
    v7 = var.values(ps, plant, 7)
    # one parameter fewer: the others' values do not move (seeded by their own path)
    fewer = STUDY.replace("    plant.params.mode_hz: {uniform: [4.5, 5.5]}\n", "")
    other = load_spec(write(tmp_path, fewer, "fewer.yaml")).variations
    w7 = other.values(ps, plant, 7)
    assert "plant.params.mode_hz" not in w7
    assert all(w7[k] == v7[k] for k in w7)
    # scale: the nominal (the twin's internal MPIM) times independent factors ~ N(1, 0.05), one
    # per weight
    from hystctl.plants import DEATwin

    nominal = DEATwin().model.weights
    f = np.array([var.values(ps, plant, i)["plant.params.model.weights"]
                  for i in range(var.n)]) / nominal
    assert abs(f.mean() - 1.0) < 0.01 and abs(f.std() - 0.05) < 0.01
    assert np.corrcoef(f[:, 0], f[:, 1])[0, 1] < 0.25
    # a variation's plant is the nominal spec with the drawn values set, nothing else
    vp = var.plant_spec(ps, plant, 7)
    assert vp.params["mode_hz"] == v7["plant.params.mode_hz"]
    assert vp.params["model"]["thresholds"] == [0.0, 0.1, 0.2, 0.4, 0.9]
    assert var.noise_seed(7) != var.noise_seed(8)


BAD = [
    ("{normal: [1.0, 0.05]}", "{normal: [1.0, -0.05]}", "    plant.params.model.weights",
     "variations.draw.plant.params.model.weights.scale: normal.std: must be >= 0"),
    ("{uniform: [4.5, 5.5]}", "{uniform: [5.5, 4.5]}", "    plant.params.mode_hz",
     "uniform: low 5.5 > high 4.5"),
    ("{uniform: [4.5, 5.5]}", "{gauss: [4.5, 5.5]}", "    plant.params.mode_hz",
     "unknown distribution 'gauss'; valid distributions: normal, uniform, lognormal, "
     "truncnormal"),
    ("plant.params.mode_hz", "plant.params.mode_khz", "    plant.params.mode_khz",
     "plant dea_twin has no parameter 'mode_khz'; its parameters: model, u_min"),
    ("plant.params.model.weights", "plant.params.model.wieghts", "    plant.params.model.wie",
     "plant.params.model has no 'wieghts'; its keys: kind, direction"),
    ("plant.params.mode_hz", "controller.kp", "    controller.kp",
     "only plant parameters are drawn"),
    ("{truncnormal: [0.06, 0.01, 0.0, 0.2]}", "{normal: [0.06, 0.05]}",
     "    plant.params.creep_fraction",
     "which plant dea_twin refuses: dea_twin.creep_fraction: must be in [0, 1)"),
    ("{scale: {normal: [1.0, 0.05]}}", "{normal: [1.0, 0.05]}", "    plant.params.model.weights",
     "a list parameter (5 values) takes {scale: DIST}"),
    ("  n: 200", "  n: 20000", "  n:", "variations.n: 20,000 variations x 1 run(s) are 20,000 "
     "runs, beyond the limit of 10,000 runs"),
    ("  seed: 7", "  seed: 7\n  sede: 1", "  sede", "variations.sede: unknown key"),
    ("controller: {kind: combined, kp: 0.4, ki: 4.0}\nreference: {kind: sine, units: "
     "normalized,", "drive: {kind: sine, units: normalized,", "variations:",
     "variations: a study scores a controller tracking a reference"),
]


@pytest.mark.parametrize(("old", "new", "needle", "expect"), BAD)
def test_bad_variations_are_refused_with_file_line(tmp_path, monkeypatch, old, new, needle,
                                                   expect):
    assert old in STUDY
    text = STUDY.replace(old, new, 1)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith(needle))
    spec = write(tmp_path, text, "bad.yaml")
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    for cmd in (["validate", spec], ["track", spec, "--out", tmp_path / "out", "--quiet"]):
        res = cli(*cmd)
        assert res.exit_code == 2, res.output
        assert "Traceback" not in res.output
        assert f"bad.yaml:{line}:" in res.output and expect in res.output, res.output
        assert listing(tmp_path) == before  # nothing run, nothing written


def test_a_scheduler_that_does_not_answer(tmp_path):
    spec = write(tmp_path, STUDY)
    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    res = cli("track", spec, "--out", tmp_path / "out", "--quiet", "--scheduler",
              f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "2")
    took = time.monotonic() - t0
    assert res.exit_code == 2, res.output
    assert f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered within 2 s" in \
        res.output
    assert not (tmp_path / "out").exists()  # nothing started, nothing written
    assert took < 30  # the timeout, plus loading the spec on a loaded machine
    for bad, expect in (("foo:bar", "not a scheduler address"),
                        ("local:0", "is not a number of workers >= 1")):
        res = cli("track", spec, "--out", tmp_path / "out", "--scheduler", bad)
        assert res.exit_code == 2 and expect in res.output, res.output
    res = cli("track", spec, "--out", tmp_path / "out", "--scheduler", "local", "--jobs", "2")
    assert res.exit_code == 2 and "give one of them" in res.output
    assert not (tmp_path / "out").exists()
    # a plain spec (no variations:) runs here, not on Dask; the plain runner refuses a study
    plain = write(tmp_path, STUDY.split("variations:")[0], "plain.yaml")
    res = cli("track", plain, "--out", tmp_path / "out", "--scheduler", "local:2")
    assert res.exit_code == 2 and "is not a study (no variations: section)" in res.output
    import hystctl.engine.track as runner
    from hystctl.errors import SpecError

    with pytest.raises(SpecError, match="variations: a Monte-Carlo study runs with"):
        runner.run_spec(spec, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    res = cli("validate", spec)
    assert res.exit_code == 0 and "a study of 200 variations x 1 run(s) (seed 7) drawing " \
        "creep_fraction, mode_hz, noise_std, model.weights" in res.output


# -- the study ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """The 200-variation study run serially, on joblib and on a local Dask cluster."""
    tmp = tmp_path_factory.mktemp("mc")
    spec = write(tmp, STUDY)
    outs = {}
    for name, opts in (("serial", ["--jobs", "1"]), ("joblib", ["--jobs", "2"]),
                       ("dask", ["--scheduler", "local:2"])):
        outs[name] = tmp / name
        res = cli("track", spec, "--out", outs[name], "--quiet", *opts)
        assert res.exit_code == 0, res.output
        assert {"serial": "serial (1 worker)", "joblib": "joblib (2 workers)",
                "dask": "dask (local cluster, 2 workers)"}[name] in res.output
    return spec, outs


def test_batches_shrink_toward_the_end_and_cover_every_variation(tmp_path):
    """The default batches: every variation once and in order, at most 250, never growing,
    and at least 20 (20,000 samples of 1000) except the study's last remainder."""
    from hystctl.engine.study import _batches, make_plan
    from hystctl.spec.load import load_spec

    loaded = load_spec(write(tmp_path, STUDY.replace("n: 200", "n: 1000")))
    plan = make_plan(loaded, None)
    todo = [(0, i) for i in range(plan.n)]
    for workers in (1, 2, 8):
        sizes = [len(b) for b in _batches(plan, todo, set(), workers)]
        items = [it for b in _batches(plan, todo, {(0, 1)}, workers) for it in b]
        assert [(p, i) for p, i, _ in items] == todo
        assert [i for _, i, keep in items if keep] == [1]
        assert max(sizes) <= 250 and min(sizes[:-1]) >= 20
        assert all(a >= b for a, b in zip(sizes, sizes[1:], strict=False))
        assert sizes[0] == min(250, -(-plan.n // (4 * workers)))


FORKED = """
import sys, threading
from hystctl.engine import backends
from hystctl.engine.backends import Joblib
from hystctl.engine.study import run_study
from hystctl.spec.load import load_spec

loaded = load_spec(sys.argv[1])
assert threading.active_count() == 1 and backends._fork_context() is not None
run_study(loaded, sys.argv[2], Joblib(2))
print("forked")
"""


def test_forked_workers_give_the_serial_results(studies, tmp_path):
    """A single-threaded process (``hystctl track``) forks its joblib workers (the test
    process runs threads, so the fixture's pools were spawned): the serial summary and table,
    byte for byte. (A local Dask cluster is forked the same way; the killed-parent test below
    runs one.)"""
    spec, outs = studies
    res = subprocess.run([sys.executable, "-c", FORKED, str(spec), str(tmp_path / "forked")],
                         capture_output=True, text=True, timeout=180, check=False)
    assert res.returncode == 0 and "forked" in res.stdout, res.stderr[-2000:]
    for f in RESULT_FILES:
        assert (tmp_path / "forked" / f).read_bytes() == (outs["serial"] / f).read_bytes()


def test_serial_joblib_and_dask_give_identical_results(studies):
    _, outs = studies
    ref = outs["serial"]
    kept = sorted(p.name for p in ref.iterdir() if p.is_dir())
    assert len(kept) == 3 and kept[:2] == ["v000", "v001"]  # first 2, worst 1
    for name in ("joblib", "dask"):
        for f in RESULT_FILES:
            assert (outs[name] / f).read_bytes() == (ref / f).read_bytes(), (name, f)
        assert sorted(p.name for p in outs[name].iterdir() if p.is_dir()) == kept
        for k in kept:
            assert (outs[name] / k / "data.csv").read_bytes() == \
                (ref / k / "data.csv").read_bytes(), (name, k)
    info = json.loads((outs["dask"] / "study.json").read_text())
    assert info["status"] == "COMPLETED" and info["backend"].startswith("dask (local cluster")
    summary = pd.read_csv(ref / "summary.csv")
    assert len(summary) == 200 and (summary["status"] == "COMPLETED").all()
    assert list(summary["variation"]) == list(range(200))
    assert summary["plant.params.mode_hz"].between(4.5, 5.5).all()


def test_study_percentiles_recomputed_from_the_summary(studies):
    _, outs = studies
    summary = pd.read_csv(outs["serial"] / "summary.csv")
    table = pd.read_csv(outs["serial"] / "study.csv")
    assert len(table) == 1 and table["completed"][0] == 200 and table["failed"][0] == 0
    for metric in ("e_rms_pct", "e_m_pct"):
        x = summary[metric].to_numpy()
        # pandas' linear quantile is numpy's linear percentile, computed another way
        for q, name in ((0.05, "p5"), (0.5, "p50"), (0.95, "p95")):
            assert table[f"{metric}_{name}"][0] == pytest.approx(summary[metric].quantile(q),
                                                                 abs=5e-5)
        assert table[f"{metric}_worst"][0] == pytest.approx(x.max(), abs=5e-5)
        assert table[f"{metric}_mean"][0] == pytest.approx(x.mean(), abs=5e-5)
    worst = summary.loc[summary["e_rms_pct"].idxmax(), "run"]
    assert table["worst_variation"][0] == worst
    assert (outs["serial"] / worst / "data.csv").is_file()  # the worst keeps its data


def test_a_kept_variation_is_the_plain_runner_on_its_plant(studies, tmp_path):
    """The variation's data and metrics are execute_run's on the drawn plant and its seed."""
    import hystctl.engine.track as runner
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec
    from hystctl.spec.schema import RunSpec

    spec, outs = studies
    loaded = load_spec(spec)
    var = loaded.variations
    base = loaded.runs[0]
    model = builders.build_model(loaded.spec.model, loaded.path, loaded.doc)
    nominal = builders.build_plant(base.spec.plant)
    summary = pd.read_csv(outs["serial"] / "summary.csv").set_index("run")
    for i, rid in ((1, "v001"), (int(summary.loc[summary["e_rms_pct"].idxmax(), "variation"]),
                                 None)):
        rid = rid or f"v{i:03d}"
        s = base.spec.model_copy(update={"plant": var.plant_spec(base.spec.plant, nominal, i),
                                         "variations": None})
        run = RunSpec(base.experiment, 0, rid, var.noise_seed(i), s, source=str(spec))
        row = runner.execute_run(run, tmp_path, model)
        assert (tmp_path / rid / "data.csv").read_bytes() == \
            (outs["serial"] / rid / "data.csv").read_bytes()
        assert f"{row['e_rms_pct']:.4f}" == f"{summary.loc[rid, 'e_rms_pct']:.4f}"
        assert f"{row['e_m_pct']:.4f}" == f"{summary.loc[rid, 'e_m_pct']:.4f}"
        meta = json.loads((outs["serial"] / rid / "meta.json").read_text())
        assert meta["status"] == "COMPLETED" and meta["samples"] == 1000
        assert meta["seed"] == var.noise_seed(i)
        assert meta["spec"]["plant"]["params"]["mode_hz"] == \
            summary.loc[rid, "plant.params.mode_hz"]


def test_the_bands_figure_draws_the_study(studies):
    from hystctl.report.montecarlo import plot_bands

    _, outs = studies
    table = pd.read_csv(outs["serial"] / "study.csv", dtype={"run": str})
    summary = pd.read_csv(outs["serial"] / "summary.csv")
    drawn = plot_bands(table, summary)
    try:
        assert drawn.data["e_rms_pct combined p50"]["y"][0] == table["e_rms_pct_p50"][0]
        assert drawn.data["e_m_pct combined worst"]["y"][0] == table["e_m_pct_worst"][0]
        band = drawn.data["e_rms_pct combined band"]
        assert band["y"][0] == table["e_rms_pct_p5"][0]
        assert band["y2"][0] == table["e_rms_pct_p95"][0]
        ecdf = drawn.data["ecdf 000"]
        assert np.array_equal(ecdf["x"], np.sort(summary["e_rms_pct"].to_numpy()))
        assert ecdf["y"][-1] == 1.0 and drawn.info["variations"] == 200
    finally:
        import matplotlib.pyplot as plt

        plt.close(drawn.figure)
    png = outs["serial"] / "bands.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_an_earlier_study_needs_force_or_resume(studies, tmp_path):
    import shutil

    spec, outs = studies
    out = tmp_path / "again"
    shutil.copytree(outs["serial"], out)
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 2 and "holds an earlier result of this spec" in res.output
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--resume")
    assert res.exit_code == 0, res.output
    assert "kept 200 completed variation(s), running 0" in res.output
    for f in RESULT_FILES:
        assert (out / f).read_bytes() == (outs["serial"] / f).read_bytes()


# -- stops and dead workers ---------------------------------------------------------------------
def test_ctrl_c_keeps_the_finished_variations_and_resume_completes(studies, tmp_path,
                                                                  monkeypatch):
    import hystctl.engine.study as mc

    spec, outs = studies
    real = mc.simulate_variation
    calls = {"n": 0}

    def stop_after_60(plan, p, i, *, keep=False):
        calls["n"] += 1
        if calls["n"] > 60:
            raise KeyboardInterrupt
        return real(plan, p, i, keep=keep)

    monkeypatch.setattr(mc, "simulate_variation", stop_after_60)
    out = tmp_path / "stopped"
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 130, res.output
    summary = pd.read_csv(out / "summary.csv")
    counts = summary["status"].value_counts().to_dict()
    assert counts["COMPLETED"] >= 50 and counts.get("PENDING", 0) > 0, counts
    assert set(counts) <= {"COMPLETED", "INTERRUPTED", "PENDING"}
    assert json.loads((out / "study.json").read_text())["status"] == "INTERRUPTED"
    monkeypatch.setattr(mc, "simulate_variation", real)
    res = cli("track", spec, "--out", out, "--quiet", "--jobs", "1", "--resume")
    assert res.exit_code == 0, res.output
    for f in RESULT_FILES:
        assert (out / f).read_bytes() == (outs["serial"] / f).read_bytes()
    for k in ("v000", "v001"):
        assert (out / k / "data.csv").read_bytes() == (outs["serial"] / k / "data.csv"
                                                       ).read_bytes()


KILLER = '''\
"""A plant whose process dies (SIGKILL) when its drawn ``fatal`` exceeds 0.9."""
import os
import signal
from dataclasses import dataclass

import numpy as np

from hystctl.plants import Plant


@dataclass
class Fragile(Plant):
    fatal: float = 0.0

    @property
    def input_limits(self):
        return {"u": (-10.0, 10.0)}

    def initial_state(self):
        return np.zeros(1)

    def output(self, state, noise):
        return np.array([state[0]])

    def update(self, u, state, dt):
        if self.fatal > 0.9:
            os.kill(os.getpid(), signal.SIGKILL)
        return np.array([0.5 * state[0] + 0.5 * u[0]])
'''

FRAGILE = """\
experiment: fragile
plant: {kind: python, target: "fragile_plant:Fragile"}
dt: 0.001
controller: {kind: pi, kp: 0.2, ki: 10.0}
reference: {kind: sine, amplitude: 0.4, offset: 0.5, frequency: 20.0}
cycles: 1
variations:
  n: 40
  seed: 3
  batch: 4
  draw:
    plant.params.fatal: {uniform: [0.0, 1.0]}
"""


@pytest.mark.parametrize("opts", [["--jobs", "2"], ["--scheduler", "local:2"]],
                         ids=["joblib", "dask"])
def test_a_dead_worker_fails_its_batch_and_the_study_goes_on(tmp_path, opts):
    (tmp_path / "fragile_plant.py").write_text(KILLER, encoding="utf-8")
    spec = write(tmp_path, FRAGILE)
    out = tmp_path / "out"
    res = cli("track", spec, "--out", out, "--quiet", *opts)
    assert res.exit_code == 1, res.output
    assert "variation(s) did not complete" in res.output and "Traceback" not in res.output
    summary = pd.read_csv(out / "summary.csv")
    fatal = summary["plant.params.fatal"] > 0.9
    assert fatal.any() and (~fatal).sum() > 10
    # every fatal variation failed, with the reason; the others completed, or failed with the
    # same reason (their batch, or on joblib a batch in flight when the pool broke); the
    # study went on to the end
    failed = summary["status"] == "FAILED"
    assert failed[fatal].all() and (summary["status"] == "COMPLETED").sum() >= 5
    assert set(summary["status"]) <= {"COMPLETED", "FAILED"}
    # on Dask, a batch of the first ones may have run in the process forked while the
    # cluster started (hystctl.engine.forking.HeadStart)
    why = ("a worker process died unexpectedly" if opts[0] == "--jobs" else
           "the Dask worker tcp://|the process that ran it while the Dask cluster started died")
    assert summary.loc[failed, "error"].str.contains(why, regex=True).all()
    assert (summary.loc[~failed, "plant.params.fatal"] <= 0.9).all()


def test_workers_end_with_a_killed_parent(tmp_path, hystctl_exe):
    """SIGKILL of the track process: its LocalCluster's worker processes go with it."""
    spec = write(tmp_path, STUDY.replace("cycles: 1", "cycles: 60").replace("n: 200", "n: 600"))
    proc = subprocess.Popen([str(hystctl_exe), "track", str(spec), "--out",
                             str(tmp_path / "out"), "--quiet", "--scheduler", "local:2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        children: set[int] = set()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and len(children) < 2:
            time.sleep(0.5)
            children = _workers_of(proc.pid)
        assert len(children) >= 2, "the local cluster's workers did not start"
        time.sleep(1.0)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(c) for c in children):
            time.sleep(0.2)
        assert not any(_alive(c) for c in children), "orphaned Dask workers"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def _workers_of(pid: int) -> set[int]:
    """The worker processes of ``pid``: its children started by spawn (``spawn_main``) or
    forked from it (its own command line)."""
    out = set()
    try:
        own = (Path(f"/proc/{pid}") / "cmdline").read_bytes()
    except OSError:
        return out
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if int(stat[1]) == pid and (b"spawn_main" in cmd or cmd == own):
            out.add(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return stat[0] != "Z"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))


def test_a_learning_controller_learns_on_every_variation(tmp_path):
    """ILC in a study learns its table on each drawn plant, as the runner's learning stage
    does for one run (it ran as its base controller before, without learning), and so does
    better than its base on every variation."""
    import hystctl.engine.track as runner
    from hystctl.spec import builders
    from hystctl.spec.load import load_spec
    from hystctl.spec.schema import RunSpec

    base = "{kind: combined, kp: 0.4, ki: 4.0}"
    # 0.12: inside every drawn variation's convergence bound (the tightest of the three, 0.136)
    ilc = "{kind: ilc, base: " + base + ", iterations: 3, gain: 0.12, q_hz: 8.0}"
    small = (STUDY.replace("n: 200", "n: 3").replace("keep_data: {first: 2, worst: 1}",
                                                     "keep_data: {first: 1, worst: 0}"))
    summaries = {}
    for name, ctrl in (("base", base), ("ilc", ilc)):
        spec = write(tmp_path, small.replace(f"controller: {base}", f"controller: {ctrl}"),
                     f"{name}.yaml")
        res = cli("track", spec, "--out", tmp_path / name, "--quiet", "--jobs", "1")
        assert res.exit_code == 0, res.output
        summaries[name] = pd.read_csv(tmp_path / name / "summary.csv").set_index("run")
    s_base, s_ilc = summaries["base"], summaries["ilc"]
    assert list(s_ilc["status"]) == ["COMPLETED"] * 3
    assert (s_ilc["e_rms_pct"] < 0.7 * s_base["e_rms_pct"]).all(), (s_ilc, s_base)
    meta = json.loads((tmp_path / "ilc" / "v000" / "meta.json").read_text())
    assert len(meta["learning"]["e_rms_pct"]) == 4  # before the first update, then 3
    # the kept variation is the runner's run (with its learning stage) on the drawn plant
    loaded = load_spec(tmp_path / "ilc.yaml")
    var = loaded.variations
    first = loaded.runs[0]
    model = builders.build_model(loaded.spec.model, loaded.path, loaded.doc)
    nominal = builders.build_plant(first.spec.plant)
    s = first.spec.model_copy(update={"plant": var.plant_spec(first.spec.plant, nominal, 0),
                                      "variations": None})
    run = RunSpec(first.experiment, 0, "v000", var.noise_seed(0), s, source=str(loaded.path))
    row = runner.execute_run(run, tmp_path / "direct", model)
    assert f"{row['e_rms_pct']:.4f}" == f"{s_ilc.loc['v000', 'e_rms_pct']:.4f}"  # as written
    assert (tmp_path / "direct" / "v000" / "data.csv").read_bytes() == \
        (tmp_path / "ilc" / "v000" / "data.csv").read_bytes()
