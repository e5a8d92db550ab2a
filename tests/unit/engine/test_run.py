"""The one run engine (``hystctl.engine.run.run_one``): every way of running goes through it.

Checked against independent references: the score against DEA eq. 6-7 computed here with numpy
from the rows on disk; a run kept in memory against the same run written to its folder; the
engine's chunked, compiled loop against the plain Python loop called once on parts built here
from the spec; a failure or a stop mid-run against the rows of the complete run; a study's
variation (memory) against ``track``'s run of the same drawn plant; the pre-roll's reference
against its closed form; and, from the source, that the tracking score and the run's parts
are computed in one place.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hystctl.engine.preroll import preroll_reference
from hystctl.engine.run import MemorySink, run_one
from hystctl.engine.study import make_plan, simulate_variation
from hystctl.engine.track import execute_run, run_spec
from hystctl.loop import simulate_reference
from hystctl.plants import DEATwin
from hystctl.rundir.sink import RunFolder
from hystctl.spec import builders
from hystctl.spec.load import load_spec
from hystctl.spec.schema import RunSpec

PKG = Path(__file__).resolve().parents[3] / "hystctl"

SPEC = """\
experiment: one
plant: {kind: dea_twin}
seed: 9
dt: 0.001
chunk: 0.3
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: combined, kp: 0.4, ki: 4.0}
preroll: {ramp: 0.5, hold: 0.1}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 3
"""


#: ``SPEC`` as a study of three drawn plants (the nominal run with its pre-roll, each variation)
STUDY = SPEC + """\
variations:
  n: 3
  seed: 7
  draw:
    plant.params.creep_fraction: {truncnormal: [0.06, 0.01, 0.0, 0.2]}
    plant.params.mode_hz: {uniform: [4.5, 5.5]}
"""


def _write(tmp_path: Path, text: str, name: str = "one.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.fixture
def spec(tmp_path) -> Path:
    return _write(tmp_path, SPEC)


def _model(loaded):
    return builders.build_model(loaded.spec.model, loaded.path, loaded.doc)  # Table I


def test_the_score_of_a_run_is_dea_eq_6_and_7_of_its_rows(spec, tmp_path):
    """e_rms and e_m of the summary are DEA eq. 6 and 7 over the last cycle, recomputed
    here from data.csv (r and y as written, at their printed precision)."""
    df = run_spec(spec, tmp_path / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"]
    data = pd.read_csv(tmp_path / "out" / df["run"][0] / "data.csv")
    last = (data["t"] >= 2.0 - 1e-9) & (data["t"] < 3.0 - 1e-9)  # cycle 2 of 0-2 at 1 Hz
    r, y = data["r"][last].to_numpy(), data["y"][last].to_numpy()
    span = r.max() - r.min()
    e_rms = 100 * np.sqrt(np.mean((r - y) ** 2)) / span
    e_m = 100 * np.max(np.abs(r - y)) / span
    assert int(last.sum()) == 1000 == df["n_scored"][0]
    assert df["e_rms_pct"][0] == pytest.approx(e_rms, rel=1e-5)
    assert df["e_m_pct"][0] == pytest.approx(e_m, rel=1e-5)


def test_a_run_kept_in_memory_is_the_run_written_to_its_folder(spec, tmp_path):
    """The same engine with two sinks: the rows a study keeps in memory are the rows track
    writes, and their scores are the same numbers."""
    loaded = load_spec(spec)
    run = loaded.runs[0]
    model = builders.build_model(loaded.spec.model, loaded.path, loaded.doc)  # Table I
    row = execute_run(run, tmp_path, model)
    sink = MemorySink(keep=True)
    out = run_one(run, sink, model=model)
    assert out.status == row["status"] == "COMPLETED"
    assert out.score["e_rms_pct"] == row["e_rms_pct"] and out.samples == row["n_samples"]
    disk = pd.read_csv(tmp_path / run.run_id / "data.csv")
    assert list(disk.columns) == list(sink.data)
    for col in disk.columns:
        np.testing.assert_allclose(disk[col], sink.data[col], rtol=0, atol=1e-9)
    meta = json.loads((tmp_path / run.run_id / "meta.json").read_text())
    assert meta["preroll"] == json.loads(json.dumps(out.meta["preroll"]))
    assert meta["summary"]["e_rms_pct"] == row["e_rms_pct"]


def test_a_failing_part_is_the_outcome_with_the_rows_before_it(spec):
    """A sink's failure mid-run (here: after two chunks) is a FAILED outcome with the rows
    it holds, never an exception."""

    class Breaks(MemorySink):
        def append(self, block):
            if self.rows >= 600:
                raise FloatingPointError("diverged")
            super().append(block)

    loaded = load_spec(spec)
    sink = Breaks()
    out = run_one(loaded.runs[0], sink,
                  model=builders.build_model(loaded.spec.model, loaded.path, loaded.doc))
    assert out.status == "FAILED" and out.error == "FloatingPointError: diverged"
    assert out.samples == 600 and out.score is None and not out.io_fault


def test_a_run_is_the_python_loop_called_once_on_the_same_parts(tmp_path):
    """run_one (the compiled loop, 10 chunks of 0.3 s, the state carried between them) gives
    the rows of the plain Python loop (:func:`hystctl.loop.simulate_reference`) run once over
    the whole reference on a plant, a controller and signals built here from the spec; its
    score is DEA eq. 6-7 of that loop's last cycle."""
    loaded = load_spec(_write(tmp_path, SPEC.replace("preroll: {ramp: 0.5, hold: 0.1}\n", "")))
    run, model = loaded.runs[0], _model(loaded)
    s = run.spec
    sink = MemorySink(keep=True)
    out = run_one(run, sink, model=model)
    assert out.status == "COMPLETED" and out.samples == 3000
    plant = builders.build_plant(s.plant, limits=s.limits)
    sig = builders.build_signals(run, plant)
    ctrl = builders.build_controller(s.controller, model=model, plant=plant, dt=s.dt,
                                     limits=builders.plant_limits(plant))
    ref, _ = simulate_reference(plant, ctrl, sig.r, s.dt, seed=run.seed)
    want = ref.columns()
    assert list(sink.data) == list(want)
    for col, v in want.items():
        np.testing.assert_allclose(sink.data[col], v, rtol=0, atol=1e-9, err_msg=col)
    last = slice(2000, 3000)  # the third 1 Hz cycle of 1 ms samples
    err = sig.r[last] - want["y"][last]
    span = sig.r[last].max() - sig.r[last].min()
    assert out.score["e_rms_pct"] == pytest.approx(100 * np.sqrt(np.mean(err ** 2)) / span,
                                                   rel=1e-9)
    assert out.score["e_m_pct"] == pytest.approx(100 * np.max(np.abs(err)) / span, rel=1e-9)


class _Stops(RunFolder):
    """A run folder whose third block of rows raises ``exc`` instead of being written."""

    def __init__(self, folder, exc) -> None:
        super().__init__(folder)
        self.exc, self.blocks = exc, 0

    def append(self, block):
        self.blocks += 1
        if self.blocks == 3:
            raise self.exc
        super().append(block)


@pytest.mark.parametrize("exc, status", [(FloatingPointError("diverged"), "FAILED"),
                                         (KeyboardInterrupt(), "INTERRUPTED")])
def test_a_run_that_fails_or_is_stopped_keeps_its_rows_and_a_terminal_status(spec, tmp_path,
                                                                               exc, status):
    """A fault (FAILED, the outcome) or a stop (INTERRUPTED, raised) at the third chunk: the
    folder holds the first two chunks, the same rows as the complete run's first 600, and
    meta.json the terminal status with that many samples."""
    loaded = load_spec(spec)
    run, model = loaded.runs[0], _model(loaded)
    whole = MemorySink(keep=True)
    assert run_one(run, whole, model=model).status == "COMPLETED"
    folder = tmp_path / "out" / run.run_id
    if status == "INTERRUPTED":
        with pytest.raises(KeyboardInterrupt):
            run_one(run, _Stops(folder, exc), model=model)
    else:
        out = run_one(run, _Stops(folder, exc), model=model)
        assert out.status == "FAILED" and out.error == "FloatingPointError: diverged"
        assert out.samples == 600
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == status and meta["samples"] == 600
    assert meta["ended"] is not None
    disk = pd.read_csv(folder / "data.csv")
    assert len(disk) == 600
    for col in disk.columns:
        np.testing.assert_allclose(disk[col], whole.data[col][:600], rtol=0, atol=1e-9)


def test_a_study_variation_is_tracks_run_on_its_drawn_plant(tmp_path):
    """A study's variation (its rows in memory, never written) and ``track``'s run of the
    same drawn plant and noise seed (its rows on disk) are the same rows and the same score."""
    loaded = load_spec(_write(tmp_path, STUDY, "study.yaml"))
    model = _model(loaded)
    plan = make_plan(loaded, model)
    var, base = loaded.variations, loaded.runs[0]
    nominal = builders.build_plant(base.spec.plant)
    for i in range(var.n):
        got = simulate_variation(plan, 0, i, keep=True)
        s = base.spec.model_copy(update={"plant": var.plant_spec(base.spec.plant, nominal, i),
                                         "variations": None})
        run = RunSpec(base.experiment, 0, f"v{i:03d}", var.noise_seed(i), s,
                      source=str(loaded.path))
        row = execute_run(run, tmp_path / "track", model)
        assert got["row"]["status"] == row["status"] == "COMPLETED"
        for key in ("e_rms_pct", "e_m_pct", "max_abs", "mean_abs", "n_scored"):
            assert got["row"][key] == row[key], key
        assert got["row"]["n_samples"] == row["n_samples"] == 3000
        disk = pd.read_csv(tmp_path / "track" / run.run_id / "data.csv")
        assert list(disk.columns) == list(got["data"])
        for col in disk.columns:
            np.testing.assert_allclose(disk[col], got["data"][col], rtol=0, atol=1e-9)
    # the drawn plants differ, so the comparison is not of one run with itself
    rows = [simulate_variation(plan, 0, i)["row"]["e_rms_pct"] for i in range(var.n)]
    assert len(set(rows)) == var.n


def test_the_preroll_reference_is_a_half_cosine_then_a_hold():
    plant = DEATwin()
    r = np.array([1.2, 1.3])
    pre = preroll_reference(plant, r, 0.001, ramp=0.01, hold=0.005, rest=0.2)
    k = np.arange(10)
    want = 0.2 + (1.2 - 0.2) * 0.5 * (1 - np.cos(np.pi * k / 10))
    np.testing.assert_allclose(pre[:10], want, rtol=0, atol=1e-15)
    assert pre.size == 15 and np.all(pre[10:] == 1.2)
    # without a measured rest, the simulated plant's output at rest
    rest = float(plant.output(plant.initial_state(), np.zeros(max(plant.n_noise, 1)))[0])
    assert preroll_reference(plant, r, 0.001, ramp=0.01, hold=0.0)[0] == rest


def _calls(path: Path, name: str) -> list[int]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            got = f.id if isinstance(f, ast.Name) else getattr(f, "attr", "")
            if got == name:
                out.append(node.lineno)
    return out


def test_the_tracking_score_and_a_runs_parts_are_computed_in_one_place():
    """The tracking score is metrics.tracking.score called by engine/score.py alone (track,
    study, rig and the importer call that); a run's controller is built by the run engine
    alone (track, study and rig call it), and so is its reference in plant units."""
    scoring = {str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
               if "score_fn" in p.read_text(encoding="utf-8")
               or _calls(p, "score") and "metrics.tracking import score" in p.read_text()}
    assert scoring == {"engine/score.py"}
    building = {str(p.relative_to(PKG)) for p in (PKG / "engine").rglob("*.py")
                if _calls(p, "build_controller")} | {
        str(p.relative_to(PKG)) for p in (PKG / "rig").rglob("*.py")
        if _calls(p, "build_controller")}
    assert building == {"engine/run.py", "engine/study.py", "rig/session.py"}
    for mod in ("engine/study.py", "rig/session.py"):  # they call the engine's, not builders'
        text = (PKG / mod).read_text(encoding="utf-8")
        assert "builders.build_controller" not in text and "builders.to_plant_units" not in text
