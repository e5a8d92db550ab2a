"""``hystctl validate / track / identify SPEC`` end to end, the actuator limits, and Table II."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import hystctl.engine.track as runner
from hystctl.cli import app
from hystctl.errors import SpecError

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments" / "dea"

SMALL = """\
experiment: small
plant: {kind: dea_twin}
seed: 5
dt: 0.001
chunk: 0.5
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
sweep:
  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]
"""

#: DEA paper, Table II: e_rms in % (without controller, DIHC, DIHC + PI)
TABLE_II = {
    0.1: (27.04, 1.73, 0.19), 0.2: (27.38, 1.53, 0.37), 0.3: (27.63, 1.59, 0.74),
    0.4: (27.19, 1.85, 1.16), 0.5: (27.52, 1.98, 1.38), 0.6: (27.33, 1.94, 1.33),
    0.7: (27.55, 1.98, 1.64), 0.8: (28.38, 1.86, 1.86), 0.9: (27.36, 1.95, 1.80),
    1.0: (27.52, 2.93, 0.92),
}


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture
def small(tmp_path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL, encoding="utf-8")
    return p


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_validate_ok(small):
    res = cli("validate", small)
    assert res.exit_code == 0, res.output
    assert "OK: experiment small: 4 run(s); controllers none, feedforward, pi, combined" in \
        res.output
    assert "8 s simulated" in res.output


BAD = [
    ("seed: 5", "seed: 5\nsede: 1", "sede:", "sede: unknown key"),
    ("controller: {kind: feedforward}", "controller: {kind: pid}", "controller:",
     "controller.kind: unknown kind 'pid'; valid kinds: none, feedforward, pi, combined"),
    ("dt: 0.001", "dt: [1]", "dt:", "dt: Input should be a valid number"),
    ("frequency: 1.0", "frequency: -1.0", "reference:",
     "reference.frequency: Input should be greater"),
    ("dt: 0.001", "dt: 0.08", "dt:", "dt: 0.08 s resolves the 1 Hz signal with 12.5 samples"),
    ("seed: 5", "seed: 5\nlimits: [0.5, 1.5]", "model:", "outside the limits [0.5, 1.5] kV"),
    ("poly: [-0.2657, 2.1901, 0.0012]", "poly: [-0.2657, 0.5, 0.0012", "controller:",
     "YAML error"),
    ("poly: [-0.2657, 2.1901, 0.0012]", "poly: [-0.2657, 0.5, 0.0012]", "model:",
     "model: mpim: not invertible"),
    ("seed: 5", "seed: !!python/object/new:os.system [echo hi]", "seed:",
     "tags that construct objects are refused"),
]


@pytest.mark.parametrize(("old", "new", "needle", "expect"), BAD)
def test_validate_and_track_refuse_bad_specs(tmp_path, monkeypatch, old, new, needle, expect):
    assert old in SMALL
    text = SMALL.replace(old, new, 1)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith(needle))
    spec = tmp_path / "bad.yaml"
    spec.write_text(text, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    for cmd in (["validate", spec], ["track", spec, "--out", tmp_path / "out", "--quiet"]):
        res = cli(*cmd)
        assert res.exit_code == 2, res.output
        assert "Traceback" not in res.output
        assert f"bad.yaml:{line}:" in res.output and expect in res.output, res.output
        assert listing(tmp_path) == before  # nothing run, nothing written


def test_track_end_to_end(small, tmp_path):
    out = tmp_path / "out"
    res = cli("track", small, "--out", out, "--jobs", "1")
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output and "summary.csv" in res.output
    csv = pd.read_csv(out / "summary.csv")
    assert list(csv["controller"]) == ["none", "feedforward", "pi", "combined"]
    assert (csv["status"] == "COMPLETED").all()
    for rid in csv["run"]:
        assert rid in res.output
        meta = json.loads((out / rid / "meta.json").read_text())
        assert meta["status"] == "COMPLETED"
        assert len(pd.read_csv(out / rid / "data.csv")) == 2000
    quiet = cli("track", small, "--out", tmp_path / "q", "--jobs", "1", "--quiet")
    assert quiet.exit_code == 0 and "000-none" not in quiet.output
    assert (out / "summary.csv").read_bytes() == (tmp_path / "q" / "summary.csv").read_bytes()


#: a user's controller (a real part, docs/parts.md) that tracks with a proportional law and
#: raises at sample ``at``: how a run fails, through the engine's own seams
BOMB = """\
from dataclasses import dataclass

import numpy as np

from hystctl.controllers.base import Controller


@dataclass
class Bomb(Controller):
    kp: float = 0.5
    at: int = 600
    interrupt: bool = False

    def initial_state(self):
        return np.zeros(1)  # the samples stepped so far

    def step(self, r, y, state):
        k = state[0] + 1
        if k == self.at:
            if self.interrupt:
                raise KeyboardInterrupt
            raise ValueError("plant exploded")
        u = min(max(2.0 + self.kp * (r - y), self.limits[0]), self.limits[1])
        return u, np.array([k])
"""


def _with_bomb(small: Path, **params) -> Path:
    """``small`` with its third run (``002-pi``) a :data:`BOMB` controller named pi."""
    (small.parent / "bomb.py").write_text(BOMB, encoding="utf-8")
    args = ", ".join(f"{k}: {json.dumps(v)}" for k, v in params.items())
    text = small.read_text().replace(
        "{kind: pi}", '{kind: python, target: "bomb:Bomb", name: pi, params: {' + args + "}}")
    small.write_text(text, encoding="utf-8")
    return small


def test_track_failed_run_exit_1_names_it(small, tmp_path):
    # the part fails in the run's second chunk (chunk 0.5 s = 500 samples, at sample 600)
    res = cli("track", _with_bomb(small, at=600), "--out", tmp_path / "out", "--jobs", "1",
              "--quiet")
    assert res.exit_code == 1, res.output
    assert "1 run(s) failed" in res.output and "002-pi: " in res.output
    assert "ValueError: plant exploded" in res.output
    assert "Traceback" not in res.output
    csv = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(csv["status"]) == ["COMPLETED", "COMPLETED", "FAILED", "COMPLETED"]
    # the samples before the failure are on disk: the whole first chunk and 99 of the second
    meta = json.loads((tmp_path / "out" / "002-pi" / "meta.json").read_text())
    assert meta["status"] == "FAILED" and meta["samples"] == 599 == csv["n_samples"][2]


def test_track_ctrl_c_exit_130(small, tmp_path):
    # a stop request in the middle of the third run: it is INTERRUPTED, the runs before it
    # are COMPLETED, the one after it PENDING
    res = cli("track", _with_bomb(small, at=600, interrupt=True), "--out", tmp_path / "out",
              "--jobs", "1", "--quiet")
    assert res.exit_code == 130, res.output
    assert "interrupted" in res.output
    meta = json.loads((tmp_path / "out" / "002-pi" / "meta.json").read_text())
    assert meta["status"] == "INTERRUPTED"
    assert json.loads((tmp_path / "out" / "000-none" / "meta.json").read_text())["status"] \
        == "COMPLETED"
    csv = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(csv["status"]) == ["COMPLETED", "COMPLETED", "INTERRUPTED", "PENDING"]


def test_identify_spec_recovers_the_internal_mpim_on_an_ideal_twin(tmp_path):
    """Planted parameters: a twin without creep, mode and noise is its internal MPIM's inverse
    (plus the twin's one-sample output delay), so the staircase fit must give that MPIM back,
    with a_1 merged into g2."""
    from hystctl.files.modelfile import load_model
    from hystctl.plants import DEATwin
    from hystctl.signals import staircase

    spec = tmp_path / "id.yaml"
    spec.write_text(
        "experiment: planted\n"
        "plant: {kind: dea_twin, params: {creep_fraction: 0.0, mode_hz: null, noise_std: 0}}\n"
        "model:\n  kind: identify\n  excitation: {kind: staircase, frequency: 0.1}\n"
        "  fit: {kind: mpim, thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]}\n",
        encoding="utf-8",
    )
    res = cli("identify", spec, "--out", tmp_path / "id")
    assert res.exit_code == 0, res.output
    m = load_model(tmp_path / "id" / "model.yaml")
    assert m.direction == "inverse" and m.input.name == "y"
    planted = DEATwin().model
    a, g = planted.weights, planted.poly
    # the 1 ms output delay at 0.1 Hz biases the fit by a few 1e-3 (measured 3.7e-3 on a_2)
    np.testing.assert_allclose(m.weights, [0.0, *a[1:]], atol=5e-3)
    np.testing.assert_allclose(m.poly, [g[0], g[1] + a[0], g[2]], atol=5e-3)
    data = pd.read_csv(tmp_path / "id" / "data.csv")
    _, v = staircase(0.1, 0.001)
    y, _ = DEATwin(creep_fraction=0.0, mode_hz=None, noise_std=0.0).respond(v, 0.001)
    np.testing.assert_allclose(data["u"], v, atol=1e-9)
    np.testing.assert_allclose(data["y"], y, atol=1e-9)


def test_identify_spec_without_stage_is_exit_2(small):
    res = cli("identify", small)
    assert res.exit_code == 2 and "has no identification stage" in res.output


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(["none", "feedforward", "pi", "combined"]),
    lo=st.floats(0.5, 1.5),
    width=st.floats(0.3, 3.0),
    amplitude=st.floats(0.02, 0.5),
    offset=st.floats(0.0, 1.0),
    frequency=st.floats(0.2, 5.0),
    kp=st.floats(0.0, 5.0),
    ki=st.floats(0.0, 100.0),
)
def test_commands_never_leave_the_limits(tmp_path_factory, kind, lo, width, amplitude, offset,
                                         frequency, kp, ki):
    """Randomized references, limits and controllers: either the spec is refused (exit 2
    reasons) before anything runs, or every command in data.csv is inside the limits."""
    hi = min(3.5, lo + width)
    offset = min(max(offset, amplitude), 1.0 - amplitude)
    gains = f", kp: {kp}, ki: {ki}" if kind in ("pi", "combined") else ""
    text = SMALL.split("sweep:")[0].replace(
        "controller: {kind: feedforward}", f"controller: {{kind: {kind}{gains}}}"
    ).replace(
        "amplitude: 0.4, offset: 0.5, frequency: 1.0",
        f"amplitude: {amplitude}, offset: {offset}, frequency: {frequency}",
    ).replace("cycles: 2", "duration: 1.0").replace("seed: 5", f"seed: 5\nlimits: [{lo}, {hi}]")
    tmp = tmp_path_factory.mktemp("lim")
    spec = tmp / "s.yaml"
    spec.write_text(text, encoding="utf-8")
    try:
        df = runner.run_spec(spec, tmp / "out", jobs=1)
    except SpecError:
        assert not (tmp / "out").exists()
        return
    assert list(df["status"]) == ["COMPLETED"]
    u = pd.read_csv(tmp / "out" / df["run"][0] / "data.csv")["u"].to_numpy()
    assert u.size == 1000
    assert u.min() >= lo - 1e-9 and u.max() <= hi + 1e-9


@pytest.fixture(scope="module")
def table2(real_report) -> pd.DataFrame:
    # the runs of experiments/dea/tracking.yaml that the report's golden tables are built from
    # (conftest.py, once per session)
    out = real_report.runs.folder / "tracking"
    df = pd.read_csv(out / "summary.csv", dtype={"run": str})
    rows = []
    for row in df.itertuples():
        # e_rms (DEA eq. 6) over the last cycle, recomputed by hand from data.csv
        d = pd.read_csv(out / row.run / "data.csv")
        f = row.frequency_hz
        t = d["t"].to_numpy()
        # the last complete cycle: the record ends at t[-1] + dt
        last = math.floor(round((t[-1] + 0.001) * f, 9)) - 1
        assert last == round(60 * f) - 1  # 60 s recorded after the pre-roll, cycles complete
        assert row.steady  # and the runner found it in periodic steady state
        w = d[np.floor(np.round(t * f, 9)) == last]
        e = (w["r"] - w["y"]).to_numpy()
        rms = 100 * math.sqrt(np.mean(e**2)) / (w["r"].max() - w["r"].min())
        assert rms == pytest.approx(row.e_rms_pct, abs=6e-5)
        rows.append({"f": round(f, 6), "controller": row.controller, "e_rms": rms})
    return pd.DataFrame(rows).pivot(index="f", columns="controller", values="e_rms")


@pytest.mark.golden
def test_table_ii_acceptance_on_the_twin(table2):
    """Issue 3: at every Table II frequency e_rms(none) > e_rms(feedforward) > e_rms(combined),
    feedforward within a factor 1.5 of the paper's, combined <= 2.5 %."""
    assert list(table2.index) == sorted(TABLE_II)
    for f, (_, paper_ff, _) in TABLE_II.items():
        none, ff, comb = (table2.loc[f, c] for c in ("none", "feedforward", "combined"))
        assert none > ff > comb, (f, none, ff, comb)
        assert paper_ff / 1.5 <= ff <= paper_ff * 1.5, (f, ff, paper_ff)
        assert comb <= 2.5, (f, comb)


def test_identified_model_checked_before_the_first_run(tmp_path):
    """An identified model is checked like a given one, right after identification: here its
    feedforward for a reference down to the rest position (r_n = 0) asks for less than the
    0.5 kV lower limit (exit 2, no run folder). The twin creeps more than the calibrated one
    (25 %): the calibrated twin identifies as Table I, whose voltage at r_n = 0 is g3 = +0.0012,
    inside the limits; the stronger creep bends the identified g3 below zero."""
    text = (EXPERIMENTS / "creep.yaml").read_text(encoding="utf-8")
    text = text.replace("amplitude: 0.4", "amplitude: 0.5").replace(
        "cycles: 60", "cycles: 2").replace(
        "plant: {kind: dea_twin}", "plant: {kind: dea_twin, params: {creep_fraction: 0.25}}")
    spec = tmp_path / "creep_lim.yaml"
    spec.write_text(text, encoding="utf-8")
    assert cli("validate", spec).exit_code == 0  # the model does not exist yet
    res = cli("track", spec, "--out", tmp_path / "out", "--quiet", "--jobs", "1")
    assert res.exit_code == 2, res.output
    assert "creep_lim.yaml:" in res.output and "model: the feedforward voltage" in res.output
    assert "outside the limits [0.5, 3.5] kV" in res.output
    assert "[run 000-feedforward]" in res.output
    # the folder is claimed for this spec (its marker) and holds nothing but the model
    listing = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert listing == [".hystctl-folder.json", "identify"]
    marker = json.loads((tmp_path / "out" / ".hystctl-folder.json").read_text())
    assert marker["command"] == "track" and marker["spec"] == str(spec.resolve())
