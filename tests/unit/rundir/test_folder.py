"""Run folders: columns, statuses, incremental data on failure and Ctrl-C, parallel == serial."""

from __future__ import annotations

import io
import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hystctl.engine.track as runner
from hystctl.rundir.folder import SUMMARY_COLUMNS, format_block, format_summary
from hystctl.rundir.sink import RunFolder

#: four short closed-loop runs (1 Hz, 2 cycles) and chunks of 0.3 s, so every run is written
#: in 7 chunks; the model is the published Table I MPIM given inline
SMALL = """\
experiment: small
plant: {kind: dea_twin}
seed: 11
dt: 0.001
chunk: 0.3
model:
  kind: mpim
  direction: inverse
  thresholds: [0.0, 0.1, 0.2, 0.4, 0.9]
  weights: [-0.7243, -0.1067, -0.1150, -0.0415, -0.0435]
  poly: [-0.2657, 2.1901, 0.0012]
controller: {kind: feedforward}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0}
cycles: 2
score: {cycles: last}
sweep:
  controller: [{kind: none}, {kind: feedforward}, {kind: pi}, {kind: combined}]
"""

DRIVE = """\
experiment: open
plant: {kind: dea_twin}
seed: 3
chunk: 0.25
drive: {kind: staircase, frequency: 2.0}
"""

N = 2000  # samples of a SMALL run (2 s at 1 ms)
CHUNK = 300


@pytest.fixture
def small(tmp_path) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL, encoding="utf-8")
    return p


def read_data(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "data.csv")


def test_run_folder_contract(small, tmp_path):
    out = tmp_path / "out"
    df = runner.run_spec(small, out, jobs=1)
    assert list(df.columns) == list(SUMMARY_COLUMNS)
    assert list(df["controller"]) == ["none", "feedforward", "pi", "combined"]
    assert set(df["status"]) == {"COMPLETED"}
    csv = pd.read_csv(out / "summary.csv")
    assert list(csv.columns) == list(SUMMARY_COLUMNS)
    assert list(csv["run"]) == list(df["run"])
    for col in ("experiment", "run", "plant", "controller", "frequency_hz", "e_rms_pct",
                "e_m_pct", "status"):
        assert csv[col].notna().all(), col
    assert (csv["window_start_s"] == 1.0).all() and (csv["window_end_s"] == 2.0).all()
    for run_id in df["run"]:
        folder = out / run_id
        data = read_data(folder)
        assert list(data.columns) == ["t", "r", "u", "y", "r_n", "u_n", "y_n"]
        assert len(data) == N
        np.testing.assert_allclose(data["t"], np.arange(N) * 0.001, rtol=0, atol=1e-12)
        meta = json.loads((folder / "meta.json").read_text())
        assert meta["status"] == "COMPLETED"
        assert meta["samples"] == N
        assert meta["seed"] == int(csv.loc[csv["run"] == run_id, "seed"].iloc[0])
        assert {"hystctl", "numpy", "numba"} <= set(meta["versions"])
        assert meta["duration_s"] >= 0 and meta["started"] <= meta["ended"]
        assert meta["spec"]["controller"]["kind"] in ("none", "feedforward", "pi", "combined")
        assert meta["plant"]["kind"] == "dea_twin"
        assert not list(folder.glob("*.tmp"))
        # e_rms and e_m (DEA eqs. 6, 7) of the last cycle, recomputed by hand from data.csv
        w = data[(data["t"] >= 1.0 - 1e-9) & (data["t"] < 2.0 - 1e-9)]
        e = (w["r"] - w["y"]).to_numpy()
        span = w["r"].max() - w["r"].min()
        row = csv[csv["run"] == run_id].iloc[0]
        assert row["e_rms_pct"] == pytest.approx(100 * math.sqrt(np.mean(e**2)) / span, abs=6e-5)
        assert row["e_m_pct"] == pytest.approx(100 * np.max(np.abs(e)) / span, abs=6e-5)


def test_chunked_data_equals_one_plain_reference_loop(small, tmp_path):
    """data.csv (7 chunks, compiled loop) against one call of the plain Python reference."""
    from hystctl.controllers import make_controller
    from hystctl.loop import simulate_reference
    from hystctl.models import TABLE_I
    from hystctl.plants import DEATwin

    out = tmp_path / "out"
    df = runner.run_spec(small, out, jobs=1)
    plant = DEATwin()
    t = np.arange(N) * 0.001
    r = plant.normalization.y_from_n(0.5 + 0.4 * np.sin(2 * np.pi * t - np.pi / 2))
    for row in df.itertuples():
        kind = row.controller
        ctrl = make_controller(kind, model=TABLE_I if kind in ("feedforward", "combined")
                               else None, dt=0.001, normalization=plant.normalization)
        ref, _ = simulate_reference(plant, ctrl, r, 0.001, seed=row.seed)
        data = read_data(out / row.run)
        np.testing.assert_allclose(data["r"], r, rtol=0, atol=1e-9)
        np.testing.assert_allclose(data["u"], ref.u, rtol=0, atol=1e-8)
        np.testing.assert_allclose(data["y"], ref.y, rtol=0, atol=1e-8)
        np.testing.assert_allclose(data["u_n"], (ref.u - 0.5) / 3.0, rtol=0, atol=1e-8)


def test_open_loop_drive_folder(tmp_path):
    from hystctl.plants import DEATwin
    from hystctl.signals import staircase

    spec = tmp_path / "open.yaml"
    spec.write_text(DRIVE, encoding="utf-8")
    df = runner.run_spec(spec, tmp_path / "out", jobs=1)
    assert list(df["status"]) == ["COMPLETED"] and df["controller"][0] == "open_loop"
    assert math.isnan(df["e_rms_pct"][0])
    data = read_data(tmp_path / "out" / df["run"][0])
    assert list(data.columns) == ["t", "u", "y", "u_n", "y_n"]
    _, v = staircase(2.0, 0.001)
    y, _ = DEATwin().respond(v, 0.001, seed=int(df["seed"][0]))  # one call, not chunked
    np.testing.assert_allclose(data["u"], v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["y"], y, rtol=0, atol=1e-8)


class _FailingFolder(RunFolder):
    """A run folder whose ``at``-th block of rows raises ``exc`` instead of being written: a
    fault on demand through the engine's public sink (``run_spec(sink=...)``)."""

    def __init__(self, folder, exc, at: int) -> None:
        super().__init__(folder)
        self.exc, self.at, self.blocks = exc, at, 0

    def append(self, block):
        self.blocks += 1
        if self.blocks == self.at:
            raise self.exc
        super().append(block)


def _failing(exc, *, run_kind: str, at_chunk: int):
    """A sink factory: the run of controller ``run_kind`` fails at chunk ``at_chunk``
    (1-based), every other run writes its folder as usual."""
    def sink(run, folder):
        if run.spec.controller.kind == run_kind:
            return _FailingFolder(folder, exc, at_chunk)
        return RunFolder(folder)

    return sink


def test_failure_mid_run_keeps_data_and_other_runs(small, tmp_path):
    ok = runner.run_spec(small, tmp_path / "ok", jobs=1)
    df = runner.run_spec(small, tmp_path / "bad", jobs=1, sink=_failing(
        FloatingPointError("solver diverged"), run_kind="pi", at_chunk=3))
    assert list(df["status"]) == ["COMPLETED", "COMPLETED", "FAILED", "COMPLETED"]
    assert runner.failed_runs(df) == ["002-pi"]
    assert "FloatingPointError: solver diverged" in df["error"][2]
    csv = pd.read_csv(tmp_path / "bad" / "summary.csv")
    assert list(csv["status"]) == list(df["status"])
    meta = json.loads((tmp_path / "bad" / "002-pi" / "meta.json").read_text())
    assert meta["status"] == "FAILED" and meta["samples"] == 2 * CHUNK
    assert "solver diverged" in meta["error"]
    # the two chunks before the failure are on disk, identical to the undisturbed run
    got = (tmp_path / "bad" / "002-pi" / "data.csv").read_bytes().splitlines()
    want = (tmp_path / "ok" / "002-pi" / "data.csv").read_bytes().splitlines()
    assert len(got) == 1 + 2 * CHUNK
    assert got == want[: 1 + 2 * CHUNK]
    # the runs after it completed normally
    for rid in ("000-none", "001-feedforward", "003-combined"):
        a = (tmp_path / "bad" / rid / "data.csv").read_bytes()
        assert a == (tmp_path / "ok" / rid / "data.csv").read_bytes()
    with pytest.raises(runner.RunError, match="002-pi: FloatingPointError") as info:
        runner.raise_on_failures(df)
    assert info.value.exit_code == 1
    assert ok["status"].eq("COMPLETED").all()


def test_keyboard_interrupt_marks_interrupted_and_keeps_data(small, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        runner.run_spec(small, out, jobs=1, sink=_failing(
            KeyboardInterrupt(), run_kind="feedforward", at_chunk=4))
    meta = json.loads((out / "001-feedforward" / "meta.json").read_text())
    assert meta["status"] == "INTERRUPTED" and meta["samples"] == 3 * CHUNK
    lines = (out / "001-feedforward" / "data.csv").read_text().splitlines()
    assert len(lines) == 1 + 3 * CHUNK
    assert json.loads((out / "000-none" / "meta.json").read_text())["status"] == "COMPLETED"
    assert not (out / "002-pi").exists()  # never started
    csv = pd.read_csv(out / "summary.csv")
    assert list(csv["status"]) == ["COMPLETED", "INTERRUPTED", "PENDING", "PENDING"]


def test_parallel_equals_serial_byte_for_byte(small, tmp_path):
    runner.run_spec(small, tmp_path / "serial", jobs=1)
    runner.run_spec(small, tmp_path / "parallel", jobs=2)
    a, b = tmp_path / "serial", tmp_path / "parallel"
    assert (a / "summary.csv").read_bytes() == (b / "summary.csv").read_bytes()
    folders = sorted(p.name for p in a.iterdir() if p.is_dir())
    assert folders == sorted(p.name for p in b.iterdir() if p.is_dir())
    assert len(folders) == 4
    for name in folders:
        assert (a / name / "data.csv").read_bytes() == (b / name / "data.csv").read_bytes()


def test_format_block_is_exact_fixed_point():
    rows = np.array([[0.0, 0.5, -0.25, 12.0, 1e-12, -1e-12, 0.003, 2.9999999999, 1.5e-9]])
    assert format_block(rows) == b"0,0.5,-0.25,12,0,0,0.003,3,0.000000002\n"
    rng = np.random.default_rng(0)
    block = rng.uniform(-5, 5, (500, 4)) * 10.0 ** rng.integers(-6, 4, (500, 4))
    back = np.loadtxt(io.BytesIO(format_block(block)), delimiter=",")
    np.testing.assert_allclose(back, block, rtol=0, atol=0.5e-9 * (1 + 1e-6))
    # each value as Python would round it to 9 decimals (independent formatting)
    want = "\n".join(",".join(_py_fixed(x) for x in row) for row in block) + "\n"
    assert format_block(block).decode() == want
    assert format_block(np.array([[np.nan, 2e9]])) == b"nan,2000000000\n"


def _py_fixed(x: float) -> str:
    s = f"{x:.9f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def test_summary_format_is_fixed():
    rows = [
        {"index": 1, "experiment": "e", "run": "001", "e_rms_pct": 1.23456789,
         "frequency_hz": 0.1, "status": "FAILED", "error": 'bad, "quoted"'},
        {"index": 0, "experiment": "e", "run": "000", "e_rms_pct": float("nan"),
         "frequency_hz": 1.0, "status": "COMPLETED"},
    ]
    text = format_summary(rows)
    lines = text.splitlines()
    assert lines[0] == ",".join(SUMMARY_COLUMNS)
    assert lines[1].startswith("e,000,0,,,,1,,,")
    assert lines[2].startswith("e,001,1,,,,0.1,,,1.2346,")  # seed, dt_s empty
    assert lines[2].endswith(',FAILED,"bad, ""quoted"""')
    assert format_summary(list(reversed(rows))) == text


def test_textwrap_dedent_kept():  # the module's spec texts are plain YAML, not indented
    assert textwrap.dedent(SMALL) == SMALL
