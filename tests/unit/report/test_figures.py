"""The figures identify, track, import and plot draw by default, and the Python API.

Every figure is checked against the files it was drawn from: the arrays handed to matplotlib
equal the run's columns (thinned), the limits drawn are the plant's, the shaded window is the
scored one, the per-cycle e_rms is :func:`hystctl.metrics.tracking.cycle_errors` of the data, the
model
line is the model's prediction, axes carry units and legends sit off the data.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hystctl.cli import app

ROOT = Path(__file__).resolve().parents[3]
SPEC = """\
experiment: tiny
plant: {kind: dea_twin}
seed: 3
dt: 0.001
controller: {kind: pi, kp: 0.4, ki: 4.0}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}
preroll: {ramp: 1.0, hold: 1.0}
duration: 6.0
score: {cycles: last}
sweep:
  controller:
    - {kind: pi, kp: 0.4, ki: 4.0}
    - {kind: pi, name: soft, kp: 0.2, ki: 2.0}
"""


def run(*args):
    # the suite sets HYSTCTL_NO_FIGURES=1 (tests/conftest.py); these tests check the defaults
    return CliRunner().invoke(app, [str(a) for a in args], env={"HYSTCTL_NO_FIGURES": "0"})


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    d = tmp_path_factory.mktemp("fig")
    spec = d / "tiny.yaml"
    spec.write_text(SPEC)
    res = run("track", spec, "--out", d / "runs", "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    return d / "runs"


def _no_legend_on_data(drawn):
    fig = drawn.figure
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in drawn.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        box = leg.get_window_extent(r)
        for line in ax.get_lines():
            xy = ax.transData.transform(np.column_stack(line.get_data()).astype(float))
            inside = ((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0)
                      & (xy[:, 1] < box.y1))
            # a legend may sit on a reference line (limits, y = r), never on many data points
            assert inside.mean() < 0.02, (ax.get_title(loc="left"), line.get_label())


def test_track_writes_the_run_and_summary_figures_by_default(tracked):
    summary = pd.read_csv(tracked / "summary.csv")
    assert (tracked / "summary.png").is_file() and (tracked / "summary.pdf").is_file()
    for name in summary["run"]:
        assert (tracked / name / "run.png").stat().st_size > 10_000
        assert (tracked / name / "run.pdf").is_file()


def test_run_figure_draws_the_run_data_with_units_limits_and_the_scored_window(tracked):
    from hystctl.metrics.tracking import cycle_errors
    from hystctl.report.figure import pyplot, thin
    from hystctl.report.run_figures import read_run, run_figure

    folder = sorted(p for p in tracked.iterdir() if p.is_dir())[0]
    run_ = read_run(folder)
    d = run_figure(run_)
    df = pd.read_csv(folder / "data.csv")
    meta = json.loads((folder / "meta.json").read_text())
    # the columns as written, thinned for drawing only (every k-th sample)
    (y,) = thin(df["y"].to_numpy())
    (r,) = thin(df["r"].to_numpy())
    np.testing.assert_array_equal(d.data["y"]["y"], y)
    np.testing.assert_array_equal(d.data["r"]["y"], r)
    np.testing.assert_array_equal(d.data["e"]["y"], r - y)
    # the plant's declared range of u, drawn as its limits
    assert d.info["u_limits"] == (meta["plant"]["u_min"], meta["plant"]["u_max"])
    # the shaded window is the scored one of the summary
    s = meta["summary"]
    assert d.info["window"] == (float(s["window_start_s"]), float(s["window_end_s"]))
    # the per-cycle e_rms is the metrics' own, and the steady-state marker the score's
    ce = cycle_errors(df["t"], df["r"], df["y"], 1.0)["e_rms_pct"]
    np.testing.assert_allclose(d.data["cycle_e_rms"]["y"], ce, rtol=0, atol=0)
    assert d.info["settled_cycle"] == meta["score"]["settled_cycle"]
    assert abs(ce[-1] - meta["score"]["e_rms_pct"]) < 1e-9
    labels = [ax.get_ylabel() for ax in d.axes[:5]]
    assert "[mm]" in labels[0] and "[kV]" in labels[1] and "[mm]" in labels[2]
    assert all(ax.get_xlabel() for ax in d.axes[:5])
    assert "tiny" in "".join(t.get_text() for t in d.figure.texts)  # which experiment
    _no_legend_on_data(d)
    pyplot().close(d.figure)


def test_experiment_figure_has_one_line_per_controller_from_the_summary(tracked):
    from hystctl.report.colors import color_of
    from hystctl.report.figure import pyplot
    from hystctl.report.run_figures import experiment_figure

    d = experiment_figure(tracked)
    s = pd.read_csv(tracked / "summary.csv").set_index("controller")
    for ctrl in s.index:
        assert d.data[f"{ctrl} e_rms"]["y"][0] == s.loc[ctrl, "e_rms_pct"]
        assert d.data[f"{ctrl} e_m"]["y"][0] == s.loc[ctrl, "e_m_pct"]
        # the same colour for the same controller in every figure
        assert d.artists[f"{ctrl} e_rms"].get_color() == color_of(ctrl)
    assert len(d.axes[0].get_lines()) == len(s)
    pyplot().close(d.figure)


def test_plot_redraws_a_folder_from_its_files(tracked):
    run_dir = sorted(p for p in tracked.iterdir() if p.is_dir())[0]
    (run_dir / "run.png").unlink()
    (tracked / "summary.png").unlink()
    res = run("plot", tracked)
    assert res.exit_code == 0, res.output
    assert (run_dir / "run.png").is_file() and (tracked / "summary.png").is_file()
    res = run("plot", run_dir / "data.csv")  # a data file is not something to redraw
    assert res.exit_code == 2 and "--data" in res.output


def test_identify_draws_the_loops_and_errors_by_default_and_not_with_no_figures(tmp_path):
    from hystctl.files.modelfile import load_model
    from hystctl.identify import evaluate
    from hystctl.report.fit_figures import FitRecord, fit_figure

    out = tmp_path / "m.yaml"
    args = ("identify", "--data", ROOT / "data" / "dea_staircase_noisy.csv", "--input", "y",
            "--output", "V", "--model", "mpim", "--thresholds", "0,0.1,0.2,0.4,0.9",
            "--direction", "inverse", "--validate", ROOT / "data" / "dea_validation.csv")
    res = run(*args, "--out", out)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "m.png").is_file() and (tmp_path / "m.pdf").is_file()
    res = run(*args, "--out", tmp_path / "n.yaml", "--no-figures")
    assert res.exit_code == 0 and not (tmp_path / "n.png").exists()
    # what is drawn is the model's prediction, and the titles carry identify's errors
    model = load_model(out)
    held = pd.read_csv(ROOT / "data" / "dea_validation.csv")
    d = fit_figure(model, [FitRecord("held out", held["y"].to_numpy(), held["V"].to_numpy())])
    np.testing.assert_array_equal(d.data["held out model"]["y"],
                                  model.predict(held["y"].to_numpy())[0])  # short: not thinned
    assert d.info["errors"]["held out"] == evaluate(model, held["y"], held["V"])
    _no_legend_on_data(d)


def test_plot_a_model_against_its_data(tmp_path):
    m = tmp_path / "pi.yaml"
    res = run("identify", "--data", ROOT / "data" / "piezo_multiloop.csv", "--input", "u",
              "--output", "z", "--model", "pi", "--operators", "6", "--out", m, "--no-figures")
    assert res.exit_code == 0, res.output
    res = run("plot", m)
    assert res.exit_code == 2 and "--data" in res.output
    res = run("plot", m, "--data", ROOT / "data" / "piezo_multiloop.csv", "--data",
              ROOT / "data" / "piezo_validation.csv", "--input", "u", "--output", "z")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "pi.png").is_file()


def test_python_api_fits_predicts_inverts_and_plots_as_the_cli(tmp_path):
    import hystctl
    from hystctl.errors import HystctlError
    from hystctl.files.modelfile import load_model

    rec = pd.read_csv(ROOT / "data" / "dea_staircase.csv")
    m = hystctl.fit(rec["y"], rec["V"], model="mpim", thresholds=[0, 0.1, 0.2, 0.4, 0.9],
                    direction="inverse")
    # the same numbers as the command line
    out = tmp_path / "cli.yaml"
    res = run("identify", "--data", ROOT / "data" / "dea_staircase.csv", "--input", "y",
              "--output", "V", "--model", "mpim", "--thresholds", "0,0.1,0.2,0.4,0.9",
              "--direction", "inverse", "--out", out, "--no-figures")
    assert res.exit_code == 0
    cli = load_model(out)
    np.testing.assert_array_equal(m.model.weights, cli.weights)
    # predict, and the inverse composed with the model is the identity
    y = rec["y"].to_numpy()
    v = m.predict(y)
    assert np.max(np.abs(m.inverse().predict(v) - y)) < 1e-12
    d = m.plot(rec["y"], rec["V"])
    np.testing.assert_array_equal(d.data["data model"]["y"], v)
    saved = m.save(tmp_path / "api.yaml")
    np.testing.assert_array_equal(hystctl.load(saved).predict(y), v)
    with pytest.raises(HystctlError, match="unknown model kind"):
        hystctl.fit(rec["y"], rec["V"], model="nope")
    with pytest.raises(HystctlError, match="load"):
        hystctl.fit(rec["y"], rec["V"], model="crpi")


def test_import_hystctl_stays_light():
    # the API is imported on first use, so `import hystctl` (and `hystctl --help`) stays fast
    code = "import sys, hystctl; print('numpy' in sys.modules, hystctl.fit.__module__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "hystctl.api"] or out[1] == "hystctl.api"
    code = "import sys, hystctl; print('numpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip() == "False"


def test_a_rig_run_gets_the_paced_loops_lateness_histogram(tmp_path):
    # a rig run's data.csv has the measured cycle start t and the round trip rtt
    from hystctl.report.figure import pyplot
    from hystctl.report.run_figures import run_figure

    dt, n = 1e-3, 4000
    rng = np.random.default_rng(0)
    late = rng.exponential(20e-6, n)  # s
    k = np.arange(n)
    r = 2.5 + 2.0 * np.sin(2 * np.pi * 1.0 * k * dt)
    pd.DataFrame({"t": k * dt + late, "r": r, "u": 1 + r / 3, "y": r + 0.01,
                  "rtt": 1e-4 + late}).to_csv(tmp_path / "data.csv", index=False)
    meta = {"experiment": "rig", "run": "000", "dt": dt, "status": "COMPLETED",
            "signals": {"u": {"role": "input", "unit": "kV"}, "y": {"role": "output",
                                                                      "unit": "mm"}},
            "plant": {"kind": "rig", "u_min": 0.5, "u_max": 3.5},
            "timing": {"lateness_us": {"p99": 92.0}, "overruns": 0},
            "summary": {"frequency_hz": 1.0, "window_start_s": 3.0, "window_end_s": 4.0}}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    d = run_figure(tmp_path)
    edges, counts = d.data["lateness"]["x"], d.data["lateness"]["y"]
    assert counts.sum() == n  # every cycle, the slowest 0.1 % in the last bin
    want, _ = np.histogram(np.clip(late * 1e6, 0, edges[-1]), bins=edges)
    np.testing.assert_array_equal(counts, want)
    assert "lateness" in d.axes[5].get_xlabel() and "µs" in d.axes[5].get_xlabel()
    pyplot().close(d.figure)
