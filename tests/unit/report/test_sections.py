"""Tests of the report's sections, builder, index composition, figure contents and facts.

The synthetic run folders of ``test_report.make_runs`` (planted values, coarse dt) stand in for
the twin; expected values are recomputed here with numpy from the same data.
"""

from __future__ import annotations

import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.dea_runs import BASELINE_ERMS, FREQS, PI_SWEEP_EM, PI_UNITS_EM, make_runs, spec_dir
from support.sections import TinySection

from hystctl.errors import DataError, InputError
from hystctl.registry import Entry
from hystctl.report import SECTIONS
from hystctl.report.dea import SECTION
from hystctl.report.section import ExperimentDef, FigureDef, Section, SectionResult


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("sections") / "runs")




@pytest.fixture
def two_sections(monkeypatch, runs, tmp_path):
    """``dea`` and ``tiny`` registered, a fake runner copying the synthetic runs."""
    monkeypatch.setitem(SECTIONS._entries, "tiny",
                        Entry("tiny", "support.sections:TINY", "a tiny test section"))
    calls = {"interrupt": None}

    def run_spec(path, out, **kw):
        name = Path(path).stem
        if name == calls["interrupt"]:
            raise KeyboardInterrupt
        src = runs / ("tracking" if name == "tiny" else name)
        shutil.copytree(src, out)
        return pd.read_csv(Path(out) / "summary.csv")

    def identify_spec(path, out):
        shutil.copytree(runs / "identify", out, dirs_exist_ok=True)
        from hystctl.files.modelfile import load_model

        return types.SimpleNamespace(model_=load_model(Path(out) / "model.yaml"),
                                     to_dict=lambda: {"rms_pct": 0.5})

    runner = types.ModuleType("hystctl.engine.track")
    runner.run_spec, runner.identify_spec = run_spec, identify_spec
    spec = types.ModuleType("hystctl.spec.load")
    spec.load_spec = lambda path: object()
    monkeypatch.setitem(sys.modules, "hystctl.engine.track", runner)
    monkeypatch.setitem(sys.modules, "hystctl.spec.load", spec)
    dea_specs = spec_dir(tmp_path)
    tiny_specs = tmp_path / "tiny_specs"
    tiny_specs.mkdir()
    (tiny_specs / "tiny.yaml").write_text("experiment: tiny\n")
    calls["dirs"] = {"dea": dea_specs, "tiny": tiny_specs}
    return calls


def test_registry_entry_is_the_dea_section():
    assert isinstance(SECTIONS.get("dea"), Section) and SECTIONS.get("dea") is SECTION
    assert SECTION.table_experiments() == ("identify", "tracking", "pi_only")
    assert [t.stem for t in SECTION.tables] == ["table1", "table2"]
    assert SECTION.experiments_dir().name == "dea"
    for e in SECTION.experiments:
        assert (SECTION.experiments_dir() / e.spec).is_file(), e.spec


def test_section_declarations_are_checked():
    with pytest.raises(ValueError, match="how="):
        ExperimentDef("x", "x.yaml", "simulate")

    class Twice(TinySection):
        experiments = (ExperimentDef("a", "a.yaml"), ExperimentDef("a", "b.yaml"))

    with pytest.raises(ValueError, match=r"declared twice: \['a'\]"):
        Twice().check()

    class NoHeading(TinySection):
        def _index(self, result, *, base):
            return "text without a heading"

    with pytest.raises(DataError, match="level-2 heading"):
        NoHeading().index_part(SectionResult(NoHeading(), Path("."), None), base=Path("."))


def test_caption_template_is_filled_from_what_was_drawn():
    fd = FigureDef("f", "Fig. 1", "at {frequency:g} Hz", lambda rs: None)
    assert fd.caption_for({"frequency": 0.25}) == "at 0.25 Hz"
    with pytest.raises(ValueError, match="caption needs 'frequency'"):
        fd.caption_for({})


def test_unknown_section_lists_the_registered_ones(tmp_path):
    from hystctl.report.build import build

    with pytest.raises(InputError) as info:
        build(tmp_path / "out", sections=["quantum"])
    assert "unknown report section 'quantum'" in info.value.message
    assert "registered: dea, piezo" in info.value.message and info.value.exit_code == 2
    assert not (tmp_path / "out").exists()


def test_cli_unknown_section_exits_2(tmp_path):
    from typer.testing import CliRunner

    from hystctl.cli import app

    res = CliRunner().invoke(app, ["report", "--section", "nope", "--out", str(tmp_path)])
    assert res.exit_code == 2, res.output
    assert "unknown report section 'nope'" in res.output and "registered: dea, piezo" in res.output
    assert "Traceback" not in res.output


def test_one_section_built_alone_keeps_the_others_part(two_sections, tmp_path):
    from hystctl.report.build import build

    out = tmp_path / "reports"
    dirs = two_sections["dirs"]
    build(out, sections=["dea"], experiments_dirs=dirs, figures=False)
    readme = (out / "README.md").read_text()
    assert "## DEA paper" in readme and "| `tiny` | not built |" in readme
    build(out, sections=["tiny"], experiments_dirs=dirs, figures=False)
    readme = (out / "README.md").read_text()
    first = float(pd.read_csv(out / "tiny" / "tinytable.csv")["e_rms_pct"].iloc[0])
    assert f"First e_rms: {first:.3f} %." in readme
    assert "## DEA paper" in readme, "building tiny alone erased the dea part"
    # registry order, whatever the build order: dea's part first
    assert readme.index("## DEA paper") < readme.index("## Tiny paper")
    assert (out / "dea" / "index.md").read_text().strip() in readme
    build(out, sections=["dea"], experiments_dirs=dirs, figures=False)
    assert "## Tiny paper" in (out / "README.md").read_text()


def test_ctrl_c_keeps_the_old_section_and_says_where_the_partial_one_is(two_sections, tmp_path):
    from hystctl.report.build import BuildInterrupted, build

    out = tmp_path / "reports"
    dirs = two_sections["dirs"]
    build(out, sections=["dea"], experiments_dirs=dirs, figures=False)
    before = (out / "dea" / "table2.csv").read_bytes()
    two_sections["interrupt"] = "creep"
    with pytest.raises(KeyboardInterrupt) as info:
        build(out, sections=["dea"], experiments_dirs=dirs, figures=False)
    assert isinstance(info.value, BuildInterrupted)
    assert info.value.incomplete == out / "dea.incomplete"
    assert (out / "dea" / "table2.csv").read_bytes() == before
    assert "interrupted" in (out / "dea.incomplete" / "INCOMPLETE.md").read_text()
    assert not list(out.glob(".dea-*"))


def test_cli_ctrl_c_exits_130_naming_the_partial_build(two_sections, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from hystctl.cli import app

    monkeypatch.setattr(SECTION, "experiments_dir", lambda: two_sections["dirs"]["dea"])
    two_sections["interrupt"] = "tracking"
    out = tmp_path / "reports"
    res = CliRunner().invoke(app, ["report", "--section", "dea", "--out", str(out), "--quiet"])
    assert res.exit_code == 130, res.output
    assert "interrupted" in res.output and "dea.incomplete" in res.output.replace("\n", "")


# -- figure contents: the plotted arrays are the run data -------------------------------------
def _last_cycle(d: pd.DataFrame, f: float) -> pd.DataFrame:
    """Independent of hystctl: the rows with (n-1)/f <= t < n/f, n the whole cycles."""
    t = d["t"].to_numpy()
    dt = t[1] - t[0]
    n = int(np.floor((t[-1] - t[0] + dt) * f + 1e-6))
    return d[(t - t[0] > (n - 1) / f - dt / 2) & (t - t[0] < n / f - dt / 2)]


def test_fig10_and_fig12_plot_the_run_data_and_the_error_y_d_minus_y(runs):
    import matplotlib.pyplot as plt

    from hystctl.report.dea import figures as F
    from hystctl.report.rundata import read_experiment

    tr = read_experiment(runs / "tracking")
    ff, cb1, cb2 = (tr.run_data("feedforward", 0.1), tr.run_data("combined", 0.1),
                    tr.run_data("combined", 1.0))
    d = F.fig10_feedforward(ff, frequency=0.1)
    np.testing.assert_array_equal(d.data["y"]["x"], ff["t"].to_numpy())
    np.testing.assert_array_equal(d.data["y"]["y"], ff["y"].to_numpy())
    last = _last_cycle(ff, 0.1)
    np.testing.assert_array_equal(d.data["r_y"]["x"], last["r"].to_numpy())
    np.testing.assert_array_equal(d.data["u_y"]["y"], last["y"].to_numpy())
    assert d.info["frequency"] == 0.1
    plt.close(d.figure)
    d = F.fig12_combined({0.1: cb1, 1.0: cb2}, {0.1: ff})
    for f, run in ((0.1, cb1), (1.0, cb2)):
        np.testing.assert_allclose(d.data[f"e_{f:g}"]["y"], run["r"] - run["y"], rtol=0,
                                   atol=1e-15)
    np.testing.assert_allclose(d.data["e_ff_0.1"]["y"], ff["r"] - ff["y"], rtol=0, atol=1e-15)
    assert (d.info["f1"], d.info["f2"]) == (0.1, 1.0)
    for ax in d.axes[2::3]:
        assert ax.get_ylabel() == "tracking error $y_d - y$ [mm]"
    plt.close(d.figure)


def test_fig13_drift_is_the_cycle_mean_of_y_d_minus_y(runs):
    import matplotlib.pyplot as plt

    from hystctl.report.dea import figures as F
    from hystctl.report.rundata import read_experiment

    creep = read_experiment(runs / "creep")
    got = {k: creep.run_data(k) for k in ("feedforward", "combined")}
    d = F.fig13_creep(got, frequency=1.0)
    for kind, run in got.items():
        # 30 whole cycles of 100 samples each: a reshape is the cycle split
        e = (run["r"] - run["y"]).to_numpy()
        assert e.size == 3000
        np.testing.assert_allclose(d.data[f"drift_{kind}"]["y"], e.reshape(30, 100).mean(axis=1),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(d.data[f"drift_{kind}"]["x"], np.arange(30) + 0.5, atol=1e-12)
        np.testing.assert_array_equal(d.data[f"peak_{kind}"]["y"],
                                      run["y"].to_numpy().reshape(30, 100).max(axis=1))
    # the feedforward run was planted with y = ... - drift exp(-t/5): the drift y_d - y > 0
    assert d.data["drift_feedforward"]["y"][0] > 0.1
    assert d.axes[-1].get_ylabel() == "cycle mean of $y_d - y$ [mm]"
    plt.close(d.figure)


def test_fig5_fig8_fig14_plot_the_run_data(runs):
    import matplotlib.pyplot as plt

    from hystctl.report.dea import figures as F
    from hystctl.report.rundata import read_experiment, read_identification

    st = read_experiment(runs / "staircase").by_frequency()
    d = F.fig5_staircase(st, main=0.1)
    m = st[0.1]
    # the synthetic staircase is one staircase (5 cycles): panel C draws all of it
    assert d.info["staircases"] == 1 and not d.info["stable"]
    assert "only staircase" in d.info["c_what"]
    np.testing.assert_array_equal(d.data["loop"]["x"], m["u"].to_numpy())
    for f, run in st.items():
        last = _last_cycle(run, f)
        np.testing.assert_array_equal(d.data[f"loop_{f:g}"]["y"], last["y"].to_numpy())
    plt.close(d.figure)
    # two staircases back to back: the stable region is the second one
    two = pd.concat([m, m.assign(t=m["t"] + 50.0)], ignore_index=True)
    d = F.fig5_staircase({0.1: two}, main=0.1)
    assert d.info["staircases"] == 2 and d.info["stable"]
    np.testing.assert_array_equal(d.data["loop"]["x"], two["u"].to_numpy()[m.shape[0]:])
    plt.close(d.figure)

    ident = read_identification(runs / "identify")
    used = ident.used()
    assert len(used) == 500  # the synthetic fit used samples 100..599
    v_model = ident.model.predict(used["y_n"].to_numpy())[0]
    d = F.fig8_identification(used["y_n"], used["u_n"], v_model, t=used["t"])
    span = np.ptp(used["u_n"].to_numpy())
    np.testing.assert_allclose(d.data["error"]["y"], (used["u_n"] - v_model) / span * 100,
                               rtol=0, atol=1e-12)
    assert d.info["t0"] == pytest.approx(1.0) and d.info["t1"] == pytest.approx(6.0)
    assert "[% of range]" in d.axes[1].get_ylabel()
    plt.close(d.figure)

    pio = read_experiment(runs / "pi_only")
    got = {k: pio.run_data(k, 0.1) for k in ("pi", "feedforward", "combined")}
    d = F.fig14_controllers(got, frequency=0.1)
    for k, run in got.items():
        np.testing.assert_allclose(d.data[f"e_{k}"]["y"], run["r"] - run["y"], atol=1e-15)
        np.testing.assert_array_equal(d.data[f"ry_{k}"]["y"], _last_cycle(run, 0.1)["y"])
    plt.close(d.figure)


def test_every_axis_label_has_a_unit_fig4_fig8(runs):
    import matplotlib.pyplot as plt

    from hystctl.report.dea import figures as F
    from hystctl.report.rundata import read_experiment

    sw = read_experiment(runs / "sweep")
    data = sw.data(sw.first_run())
    d = F.fig4_sweep(data, sweep=(0.01, 10.0, 60.0))
    # the envelope keeps every extreme of the run data
    assert d.data["y"]["y"].max() == data["y"].max() and d.data["y"]["y"].min() == data["y"].min()
    d8 = F.fig8_identification(np.linspace(0, 1, 50), np.linspace(0, 1, 50) ** 2,
                               np.linspace(0, 1, 50) ** 2)
    for drawn in (d, d8):
        for ax in drawn.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:
                    assert "[" in label and "]" in label, label
        plt.close(drawn.figure)


# -- the numbers of the index, computed ---------------------------------------------------------
def test_facts_from_planted_runs(runs):
    from hystctl.report.dea import facts
    from hystctl.report.rundata import RunSet

    rs = RunSet(runs)
    pi = rs.experiment("pi_sweep").summary
    # 12.5 % at 0.1 Hz, below 12 % at 0.2-0.3 Hz, above from 0.4 Hz on
    assert facts.crossing_frequency(pi, "e_m_pct", 12.0) == 0.4
    assert facts.crossing_frequency(pi, "e_m_pct", 30.0) is None
    assert facts.error_range(rs.experiment("baseline").summary) == (min(BASELINE_ERMS),
                                                                    max(BASELINE_ERMS))
    assert facts.largest_drop(np.arange(4), np.array([1.0, 3.0, 1.5, 2.0])) == (1, 1.5)
    assert facts.largest_drop(np.arange(3), np.array([1.0, 2.0, 3.0])) is None
    assert facts.is_increasing([1, 2, 3]) and not facts.is_increasing([1, 3, 2])
    assert facts.twin_params(rs) == {"kind": "dea_twin", "params": {"mode_hz": 4.0}}
    assert facts.run_count(rs, ["tracking", "pi_only", "nothing"]) == 33


def test_sweep_facts_find_a_planted_resonance():
    from hystctl.report.dea import facts

    f0, f1, T, dt = 0.1, 10.0, 100.0, 1e-3
    t = np.arange(0.0, T, dt)
    f = f0 * (f1 / f0) ** (t / T)
    phase = f0 * T / np.log(f1 / f0) * ((f1 / f0) ** (t / T) - 1.0)
    amp = 1.0 + 3.0 * np.exp(-((f - 2.0) / 0.3) ** 2)  # a peak of 4 at 2 Hz
    y = 1.5 - amp * np.cos(2 * np.pi * phase)  # goes negative where amp > 1.5
    sf = facts.sweep_facts(pd.DataFrame({"t": t, "y": y}), f0, f1, T, y_range=5.0)
    assert sf.peak_hz == pytest.approx(2.0, abs=0.05)
    assert sf.peak_ptp_mm == pytest.approx(8.0, abs=0.05)
    assert sf.low_ptp_mm == pytest.approx(2.0, abs=0.01)
    # amp > 1.5 + 0.05 first where 3 exp(-((f-2)/0.3)^2) = 0.55
    f_neg = 2.0 - 0.3 * np.sqrt(np.log(3.0 / 0.55))
    assert sf.negative_mm == 0.05 and sf.negative_hz == pytest.approx(f_neg, abs=0.02)


def test_index_states_the_planted_numbers(two_sections, tmp_path):
    from hystctl.report.build import build

    out = tmp_path / "reports"
    build(out, sections=["dea"], experiments_dirs=two_sections["dirs"], figures=False)
    text = (out / "dea" / "index.md").read_text()
    # the "normalized" baseline and the PI-only crossing come from the planted runs
    assert f"gives {min(BASELINE_ERMS):.2f}–{max(BASELINE_ERMS):.2f} % on the same twin" in text
    assert "exceeds 12 % from 0.4 Hz on" in text
    assert f"e_m {min(PI_SWEEP_EM):.2f}–{max(PI_SWEEP_EM):.2f} %" in text
    # no leftover of the old hard-coded sentences
    for stale in ("about 9–10 %", "from 0.2 Hz on", "gives about 10 %"):
        assert stale not in text
    # the DIHC+PI column by the roles of its cells: the 0.1 Hz cell fitted, the rest predicted,
    # never averaged together
    comb = [0.5 + 0.01 * k for k in range(len(FREQS))]
    assert "(combined) at 0.1 Hz, *fitted (sensor noise)*: ours e_rms 0.50 %" in text
    assert (f"(combined) at 0.2–1.0 Hz, *predicted*: ours e_rms {min(comb[1:]):.2f}–"
            f"{max(comb[1:]):.2f} %") in text
    assert "*DIHC+PI* — fitted (sensor noise) at 0.1 Hz; predicted at 0.2–1.0 Hz" in text
    # the miss said plainly: planted 0.53-0.59 % against the paper's 1.16-1.86 % (and 0.92 %)
    assert "x too low at 0.4–1.0 Hz" in text
    # the PI-units sensitivity table, from the planted runs
    for em in PI_UNITS_EM.values():
        assert f"| {em:.2f} |" in text
    assert "| 1/3 | normalized error -> kV" in text and "| 10/3 | mm -> dSPACE control V" in text
    assert "[`dea/`](dea/)" in text and "`dea/runs/`" in text


# -- tables: a Table II cell recomputed from data.csv -------------------------------------------
def test_table_ii_cell_equals_e_rms_recomputed_from_data(tmp_path):
    """The real tracking run at 1 Hz, DIHC + PI: e_rms over the last cycle, by numpy."""
    import yaml

    from hystctl.engine.track import run_spec
    from hystctl.report.dea.tables import table_ii

    data = yaml.safe_load((SECTION.experiments_dir() / "tracking.yaml").read_text())
    data["sweep"]["controller"] = [c for c in data["sweep"]["controller"]
                                   if c["kind"] == "combined"]
    data["sweep"]["reference.frequency"] = [1.0]
    spec = tmp_path / "one.yaml"
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    summary = run_spec(spec, tmp_path / "runs", jobs=1)
    t2 = table_ii(summary)
    d = pd.read_csv(tmp_path / "runs" / str(summary["run"].iloc[0]) / "data.csv")
    last = _last_cycle(d, 1.0)
    assert len(last) == 1000
    e = (last["r"] - last["y"]).to_numpy()
    span = np.ptp(last["r"].to_numpy())
    want_rms = 100 * np.sqrt(np.mean(e**2)) / span
    want_m = 100 * np.max(np.abs(e)) / span
    row = t2[t2["controller"] == "combined"].iloc[0]
    # the summary keeps 6 significant digits
    assert row["e_rms_pct"] == pytest.approx(want_rms, abs=5e-4)
    assert row["e_m_pct"] == pytest.approx(want_m, abs=5e-4)


def test_fig6_symmetry_deviation_is_zero_for_a_point_symmetric_loop():
    """A backlash (play) loop is point-symmetric about its centre: deviation 0 everywhere; the
    same loop bent by y -> y^2 is not (its deviation at s = 1/2 worked by hand)."""
    from hystctl.report.dea.figures import fig6_asymmetry, loop_branches, symmetry_deviation

    t = np.linspace(0.0, 1.0, 20001)[:-1]
    x = 0.5 - 0.5 * np.cos(2 * np.pi * t)  # one cycle from its minimum, 0..1..0
    r = 0.1
    y = np.empty_like(x)
    prev = r  # the periodic state: where the loop's descent ends
    for i, v in enumerate(x):  # classical play operator of half-width r
        prev = min(max(prev, v - r), v + r)
        y[i] = prev
    s, up, down = loop_branches(x, y, n=50)
    dev = symmetry_deviation(up, down)
    assert np.nanmax(np.abs(dev)) < 0.5  # % of range; bins of 1/50 at slope 1
    _, up2, down2 = loop_branches(x, y**2, n=50)
    dev2 = symmetry_deviation(up2, down2)
    # at s = 1/2: up = 0.5 - r, down = 0.5 + r, squared: 2 (0.25 + r^2); the squared loop
    # spans r^2 .. (1 - r)^2
    lo, hi = r * r, (1 - r) ** 2
    mid = np.argmin(np.abs(s - 0.5))
    assert dev2[mid] == pytest.approx(100 * (2 * (0.25 + r * r) - lo - hi) / (hi - lo), abs=2.0)
    u = 0.5 + 3.0 * x
    d = fig6_asymmetry(pd.DataFrame({"u": u, "y": 5 * y}), frequency=0.1, u_zero=0.5, u_max=3.5)
    assert d.info["asym_v"] < 0.5 and d.info["asym_lin"] > 5.0
