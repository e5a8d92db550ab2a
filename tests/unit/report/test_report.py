"""Tests of hystctl.report: tables, golden comparison, figures, the DEA builder.

Synthetic run folders (written here, with planted metric values) test the table/figure code
without the twin; the golden test and the perturbation test run the real experiments.
"""

from __future__ import annotations

import os
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from support.dea_runs import (
    FREQS,
    PAPER_COMB_EM,
    PAPER_FF_ERMS,
    make_runs,
    planted,
    spec_dir,
)

from hystctl.errors import HystctlError, InputError, RunError, SpecError
from hystctl.report import golden, tables
from hystctl.report.dea import SECTION, paper


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("runs") / "runs")


# -- paper constants -------------------------------------------------------------------------
def test_paper_table_ii_matches_typed_columns():
    t = paper.table_ii()
    ff = t[t.controller == "feedforward"].sort_values("frequency_hz")
    assert ff["e_rms_pct"].tolist() == PAPER_FF_ERMS
    comb = t[t.controller == "combined"].sort_values("frequency_hz")
    assert comb["e_m_pct"].tolist() == PAPER_COMB_EM
    # the text's reductions follow from the table (Sec. IV: 89.01 % and 73.89 %, truncated)
    assert np.floor(10000 * (1 - 0.19 / 1.73)) / 100 == paper.TEXT["fig12_0.1hz_reduction_e_rms"]
    assert np.floor(10000 * (1 - 1.24 / 4.75)) / 100 == paper.TEXT["fig12_0.1hz_reduction_e_m"]
    # the abstract's worst cases are the table's column maxima
    assert t[t.controller == "none"]["e_rms_pct"].max() == paper.TEXT["abstract_e_rms_without"]
    assert t[t.controller == "none"]["e_m_pct"].max() == paper.TEXT["abstract_e_m_without"]
    assert comb["e_m_pct"].max() == paper.TEXT["abstract_e_m_combined"]
    assert comb["e_rms_pct"].max() == paper.TEXT["abstract_e_rms_combined"]


# -- table writers ---------------------------------------------------------------------------
def test_markdown_exact():
    df = pd.DataFrame({"name": ["a|b", "c"], "x": [1.0, np.nan], "n": [3, 4]})
    # tabulate's pipe format (pandas' to_markdown): padded cells, alignment colons
    assert tables.to_markdown(df, digits=1) == (
        "| name   |   x |   n |\n"
        "|:-------|----:|----:|\n"
        "| a\\|b   | 1.0 |   3 |\n"
        "| c      |   – |   4 |\n"
    )


def test_latex_booktabs_grouped_header_and_escaping():
    cols = pd.MultiIndex.from_tuples([("", "f [Hz]"), ("DIHC", "ours"), ("DIHC", "paper")])
    df = pd.DataFrame([["0.1", "1.80", "1.73"]], columns=cols)
    tex = tables.to_latex(df, caption="e_rms in %", label="tab:x")
    lines = tex.splitlines()
    assert lines[0] == "\\begin{table}[htbp]"
    assert "\\caption{e\\_rms in \\%}" in lines
    assert "\\begin{tabular}{rrr}" in lines
    i = lines.index("\\toprule")
    assert lines[i + 1] == " & \\multicolumn{2}{c}{DIHC} \\\\"
    assert lines[i + 2] == "\\cmidrule(lr){2-3}"
    assert lines[i + 3] == "f [Hz] & ours & paper \\\\"
    assert lines[i + 4] == "\\midrule"
    assert lines[i + 5] == "0.1 & 1.80 & 1.73 \\\\"
    assert lines[i + 6] == "\\bottomrule"
    assert tables.latex_escape("a_b & 5% > 1") == "a\\_b \\& 5\\% \\textgreater{} 1"


# -- golden comparison -----------------------------------------------------------------------
def _t2_like():
    return pd.DataFrame({"controller": ["none", "combined"], "frequency_hz": [0.1, 0.1],
                         "e_rms_pct": [9.0, 0.25], "role": ["baseline", "prediction"]})


def test_golden_within_and_beyond_tolerance():
    exp = _t2_like()
    tol = {"e_rms_pct": golden.Tolerance(atol=0.01)}
    act = exp.assign(e_rms_pct=[9.009, 0.2409])
    assert golden.compare_tables(act, exp, keys=["controller", "frequency_hz"],
                                 tolerances=tol) == []
    act = exp.assign(e_rms_pct=[9.0, 0.2611])
    mm = golden.compare_tables(act, exp, keys=["controller", "frequency_hz"], tolerances=tol)
    assert [(dict(m.key)["controller"], m.column) for m in mm] == [("combined", "e_rms_pct")]
    text = golden.format_diff(mm, name="table2")
    assert "controller=combined frequency_hz=0.1" in text
    assert "expected" in text and "0.25" in text and "0.2611" in text and "+0.0111" in text


def test_golden_rows_columns_text():
    exp = _t2_like()
    keys = ["controller", "frequency_hz"]
    act = exp.iloc[:1].assign(extra=1.0)
    mm = golden.compare_tables(act, exp, keys=keys)
    msgs = sorted(m.message for m in mm)
    assert msgs == ["row missing", "unexpected column"]
    assert golden.compare_tables(act.drop(columns="extra"), exp, keys=keys, rows="actual") == []
    act = exp.assign(role=["baseline", "target"])
    mm = golden.compare_tables(act, exp, keys=keys)
    assert [(m.column, m.expected, m.actual) for m in mm] == [("role", "prediction", "target")]


def test_golden_regenerate_roundtrip(tmp_path):
    df = _t2_like().assign(e_rms_pct=[1 / 3, 2 / 3])
    path = tmp_path / "g.csv"
    assert golden.check_golden(df, path, keys=["controller", "frequency_hz"]) != []  # missing
    assert golden.check_golden(df, path, keys=["controller"], regenerate=True) == []
    assert golden.check_golden(df, path, keys=["controller", "frequency_hz"]) == []


# -- tables from run folders -------------------------------------------------------------------
def test_table_ii_from_summary(synthetic):
    from hystctl.report.dea.tables import table_ii
    from hystctl.report.rundata import read_experiment

    t2 = table_ii(read_experiment(synthetic / "tracking").summary,
                  read_experiment(synthetic / "pi_only").summary)
    assert list(t2["controller"]) == ["none"] * 10 + ["feedforward"] * 10 + ["combined"] * 10 + [
        "pi"]
    ff = t2[t2.controller == "feedforward"]
    for k, (f, p) in enumerate(zip(FREQS, PAPER_FF_ERMS, strict=True)):
        row = ff.iloc[k]
        assert row["frequency_hz"] == f
        assert row["e_rms_pct"] == planted("feedforward", k)[0]
        assert row["paper_e_rms_pct"] == p
        assert row["diff_e_rms_pct"] == pytest.approx(planted("feedforward", k)[0] - p, abs=1e-12)
    comb = t2[t2.controller == "combined"]
    assert comb["paper_e_m_pct"].tolist() == PAPER_COMB_EM
    pi = t2[t2.controller == "pi"].iloc[0]
    assert (pi["e_rms_pct"], pi["e_m_pct"]) == planted("pi", 0)
    assert np.isnan(pi["paper_e_rms_pct"]) and pi["role"] == "predicted"
    assert set(t2[t2.controller == "feedforward"]["role"]) == {"fitted (creep, mode)"}
    # the DIHC+PI column: its 0.1 Hz cell fitted (the noise), every other cell predicted
    roles = dict(zip(comb["frequency_hz"], comb["role"], strict=True))
    assert roles.pop(0.1) == "fitted (sensor noise)"
    assert set(roles.values()) == {"predicted"} and len(roles) == 9


def test_table_i_merges_g2_a1():
    from hystctl.models import MPIM
    from hystctl.report.dea.tables import table_i

    model = MPIM(thresholds=[0.0, 0.1, 0.2, 0.4, 0.9], weights=[0.0, -0.1, -0.12, -0.04, -0.05],
                 poly=[-0.25, 1.5, 0.002], direction="inverse")
    t1 = table_i(model, {"rms_pct": 0.7, "max_pct": 2.1}).set_index("parameter")
    assert t1.loc["g2 + a1", "paper"] == pytest.approx(2.1901 - 0.7243, abs=1e-12)
    assert t1.loc["g2 + a1", "ours"] == 1.5
    assert np.isnan(t1.loc["a1", "ours"]) and np.isnan(t1.loc["g2", "ours"])
    assert t1.loc["a3", "diff"] == pytest.approx(-0.12 + 0.1150, abs=1e-12)
    assert t1.loc["r5", "ours"] == 0.9 and t1.loc["g3", "paper"] == 0.0012
    assert t1.loc["fit e_rms [% of V range]", "ours"] == 0.7


def test_render_writes_everything_and_is_deterministic(synthetic, tmp_path):
    from hystctl.report.render import render

    stems = [f.stem for f in SECTION.figures]
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    rep = render(SECTION, synthetic, a)
    render(SECTION, synthetic, b, figures=False)
    for stem in ("table1", "table2"):
        for ext in ("csv", "md", "tex"):
            assert (a / f"{stem}.{ext}").read_bytes() == (b / f"{stem}.{ext}").read_bytes()
    assert sorted(rep.figures) == sorted(stems)
    for stem in stems:
        assert (a / f"{stem}.png").stat().st_size > 10_000
        assert (a / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    md = (a / "table2.md").read_text()
    assert "DIHC+PI: ours" in md and "PI feedback only (Fig. 14)" in md and "> 12" in md
    tex = (a / "table2.tex").read_text()
    assert tex.count("\\begin{tabular}") == 3 and "\\cmidrule(lr)" in tex


def test_figures_label_every_axis_with_units(synthetic):
    import matplotlib.pyplot as plt

    from hystctl.report.dea import figures as F
    from hystctl.report.figure import MAX_POINTS
    from hystctl.report.rundata import read_experiment

    tr = read_experiment(synthetic / "tracking")
    creep = read_experiment(synthetic / "creep")
    ff, cb = tr.run_data("feedforward", 0.1), tr.run_data("combined", 0.1)
    drawn = [
        F.fig10_feedforward(ff, frequency=0.1),
        F.fig12_combined({0.1: cb, 1.0: tr.run_data("combined", 1.0)}, {0.1: ff}),
        F.fig14_controllers({"feedforward": ff, "combined": cb}, frequency=0.1),
        F.fig5_staircase(read_experiment(synthetic / "staircase").by_frequency()),
        F.fig13_creep({k: creep.run_data(k) for k in ("feedforward", "combined")}, frequency=1.0),
    ]
    for d in drawn:
        for ax in d.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert "[" in label and "]" in label, label
        plt.close(d.figure)
    # a caller's axes are used, not a new figure; the last cycle is what panel A of Fig. 14 shows
    fig, axes = plt.subplots(1, 2)
    d = F.fig14_controllers({"combined": cb}, frequency=0.1, axes=axes)
    assert d.figure is fig
    x = d.artists["ry_combined"].get_xdata()
    # the run has 3 whole cycles of 10 s: the last one starts at t = 20 s (cycle k holds
    # k/f <= t < (k+1)/f; half a sample of slack for the floating-point sample times)
    last = cb[cb["t"] > 20.0 - 0.005]["r"].to_numpy()
    assert last.size == 1000
    np.testing.assert_array_equal(x, last[:: int(np.ceil(last.size / MAX_POINTS))])
    plt.close(fig)


# -- builder failures (fake runner, no twin needed) ---------------------------------------------
def build_report(out, *, experiments_dir=None, **kw):
    """The DEA section alone, with its specs from ``experiments_dir``; its finished folder."""
    from hystctl.report.build import build

    dirs = {"dea": experiments_dir} if experiments_dir is not None else None
    return build(out, sections=["dea"], experiments_dirs=dirs, **kw)["dea"]


@pytest.fixture
def fake_runner(monkeypatch, synthetic):
    """Replace hystctl.engine.track / hystctl.spec.load by fakes that copy the synthetic runs."""

    calls = {"fail": None, "bad_status": None, "bad_spec": None}

    def load_spec(path):
        if Path(path).name == calls["bad_spec"]:
            raise SpecError(f"{path}:3: controller.kind: unknown kind 'pid'")
        return object()

    def run_spec(path, out, **kw):
        name = Path(path).stem
        if name == calls["fail"]:
            raise RunError("twin diverged at t = 1.2 s")
        shutil.copytree(synthetic / name, out)
        s = pd.read_csv(Path(out) / "summary.csv")
        if name == calls["bad_status"]:
            s.loc[0, "status"] = "FAILED"
            (Path(out) / s.loc[0, "run"] / "meta.json").write_text('{"error": "NaN in y"}')
        return s

    def identify_spec(path, out):
        shutil.copytree(synthetic / "identify", out, dirs_exist_ok=True)
        from hystctl.files.modelfile import load_model

        return types.SimpleNamespace(model_=load_model(Path(out) / "model.yaml"),
                                     to_dict=lambda: {"rms_pct": 0.5, "max_pct": 1.5})

    runner = types.ModuleType("hystctl.engine.track")
    runner.run_spec, runner.identify_spec = run_spec, identify_spec
    spec = types.ModuleType("hystctl.spec.load")
    spec.load_spec = load_spec
    monkeypatch.setitem(sys.modules, "hystctl.engine.track", runner)
    monkeypatch.setitem(sys.modules, "hystctl.spec.load", spec)
    return calls


def test_build_report_with_fake_runner(fake_runner, tmp_path):
    out = tmp_path / "reports"
    final = build_report(out, experiments_dir=spec_dir(tmp_path), figures=False)
    assert final == out / "dea" and (final / "table2.csv").is_file()
    readme = (out / "README.md").read_text()
    assert (final / "table2.md").read_text().strip() in readme
    assert "fitted (sensor noise) at 0.1 Hz" in readme and "docs/twin.md" in readme
    assert "**Fig. 12** — not drawn" in readme  # figures=False: said, not silently missing
    assert not list(out.glob(".dea-*")) and not (out / "dea.incomplete").exists()


def test_published_section_has_the_umask_mode(fake_runner, tmp_path):
    """``report`` published ``reports/dea/`` with mode 0700 under umask 022 (each section is
    built in a ``tempfile.mkdtemp`` folder, then renamed into place): now 0755, as a folder
    made with mkdir under that umask."""
    out = tmp_path / "reports"
    old = os.umask(0o022)
    try:
        final = build_report(out, experiments_dir=spec_dir(tmp_path), figures=False)
    finally:
        os.umask(old)
    assert final.stat().st_mode & 0o777 == 0o755
    assert (final / "table2.csv").stat().st_mode & 0o777 == 0o644


@pytest.mark.parametrize(
    "what, value, needle, cls",
    [
        ("bad_spec", "tracking.yaml", "controller.kind: unknown kind 'pid'", SpecError),
        ("fail", "creep", "twin diverged", RunError),
        ("bad_status", "tracking", "NaN in y", RunError),
    ],
)
def test_failed_experiment_names_it_and_keeps_old_report(fake_runner, tmp_path, what, value,
                                                         needle, cls):
    specs = spec_dir(tmp_path)
    out = tmp_path / "reports"
    build_report(out, experiments_dir=specs, figures=False)
    before = (out / "dea" / "table2.csv").read_bytes()
    fake_runner[what] = value
    with pytest.raises(cls) as info:
        build_report(out, experiments_dir=specs, figures=False)
    name = value.removesuffix(".yaml")
    assert f"experiment {name!r}" in str(info.value) and needle in str(info.value)
    assert info.value.exit_code == (2 if cls is SpecError else 1)
    # the complete report is untouched; the partial one is marked
    assert (out / "dea" / "table2.csv").read_bytes() == before
    assert "INCOMPLETE" in (out / "dea.incomplete" / "INCOMPLETE.md").read_text()
    assert not list(out.glob(".dea-*"))


def test_out_not_writable(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError) as info:
        build_report(blocker / "reports")
    assert "--out" in str(info.value) and info.value.exit_code == 2
    assert isinstance(info.value, HystctlError)


# -- the real experiments: golden tables, a controller change, determinism ---------------------
GOLDEN_DIR = Path(__file__).resolve().parents[2] / "golden"


def _golden_check(name: str, table: pd.DataFrame, *, regenerate=False, rows="all"):
    t = SECTION.table(name)
    keys = t.golden_keys
    tol = {c: golden.Tolerance(*v) for c, v in t.golden_tolerances.items()}
    path = GOLDEN_DIR / f"{name}.csv"
    if regenerate:
        return golden.check_golden(table, path, keys=keys, tolerances=tol, regenerate=True)
    expected = pd.read_csv(path)
    actual = pd.read_csv(golden._roundtrip(table))
    return golden.compare_tables(actual, expected, keys=keys, tolerances=tol, rows=rows)


@pytest.mark.golden
@pytest.mark.parametrize("name", ["table1", "table2"])
def test_golden_tables(real_report, regenerate_golden, name):
    """The tables of the real experiments match tests/golden/ (``make golden`` to renew)."""
    table = real_report.tables[name]
    mm = _golden_check(name, table, regenerate=regenerate_golden)
    if mm:
        pytest.fail(
            golden.format_diff(mm, name=f"tests/golden/{name}.csv")
            + "\nIf the change is intended: `make golden`, then review `git diff tests/golden/`.",
            pytrace=False,
        )


def _tracking(tmp_path: Path, *, kp: float = 0.4, freqs: list[float] | None = None) -> Path:
    """experiments/dea/tracking.yaml with the combined PI gain kp (and only ``freqs``, Hz).

    Each run's noise seed derives from its index in the sweep, so only the full sweep gives
    the golden table's numbers; a reduced sweep is for run-to-run comparisons.
    """
    import yaml

    data = yaml.safe_load((SECTION.experiments_dir() / "tracking.yaml").read_text())
    for c in data["sweep"]["controller"]:
        if c["kind"] == "combined":
            c["kp"] = kp
    if freqs is not None:
        data["sweep"]["reference.frequency"] = freqs
    path = tmp_path / f"tracking_kp{kp:g}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_pi_gain_change_fails_golden_check(tmp_path):
    """A deliberate controller change (PI kp 0.4 -> 0.6) moves Table II beyond tolerance."""
    from hystctl.engine.track import run_spec
    from hystctl.report.dea.tables import table_ii

    summary = run_spec(_tracking(tmp_path, kp=0.6), tmp_path / "runs", jobs=1)
    t2 = table_ii(summary)
    mm = _golden_check("table2", t2, rows="actual")
    moved = {(dict(m.key)["controller"], m.column) for m in mm}
    # only the combined controller moved, and it moved in both metrics
    assert {k for k, _ in moved} == {"combined"}, golden.format_diff(mm)
    assert {"e_rms_pct", "e_m_pct"} <= {c for _, c in moved}
    text = golden.format_diff(mm, name="table2")
    assert "controller=combined frequency_hz=0.1" in text and "e_rms_pct" in text


def test_tables_are_deterministic_across_runs_and_jobs(tmp_path):
    """Two runs (1 and 2 worker processes) write byte-identical summary and table CSVs."""
    from hystctl.engine.track import run_spec
    from hystctl.report.dea.tables import table_ii
    from hystctl.report.tables import CSV_FLOAT_FORMAT

    spec = _tracking(tmp_path, freqs=[0.1, 1.0])
    texts = []
    for k, jobs in enumerate((1, 2)):
        out = tmp_path / f"run{k}"
        run_spec(spec, out, jobs=jobs)
        s = pd.read_csv(out / "summary.csv", dtype={"run": str})
        t2 = table_ii(s).to_csv(index=False, float_format=CSV_FLOAT_FORMAT, lineterminator="\n")
        texts.append(((out / "summary.csv").read_bytes(), t2))
    assert texts[0] == texts[1]


# -- the command ------------------------------------------------------------------------------
def test_cli_report_bad_out_exits_2(tmp_path):
    from typer.testing import CliRunner

    from hystctl.cli import app

    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = CliRunner().invoke(app, ["report", "--out", str(blocker / "reports"), "--quiet"])
    assert res.exit_code == 2
    assert "--out" in res.output and "cannot write" in res.output
    assert "Traceback" not in res.output


def test_cli_report_failed_experiment(fake_runner, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from hystctl.cli import app

    specs = spec_dir(tmp_path)
    monkeypatch.setattr(SECTION, "experiments_dir", lambda: specs)
    fake_runner["bad_spec"] = "creep.yaml"
    out = tmp_path / "reports"
    res = CliRunner().invoke(app, ["report", "--out", str(out), "--quiet"])
    assert res.exit_code == 2, res.output
    assert "experiment 'creep'" in res.output and "unknown kind 'pid'" in res.output
    assert not (out / "dea").exists() and not (out / "README.md").exists()
    fake_runner["bad_spec"] = None
    fake_runner["fail"] = "tracking"
    res = CliRunner().invoke(app, ["report", "--out", str(out), "--quiet"])
    assert res.exit_code == 1 and "experiment 'tracking'" in res.output
    assert "twin diverged" in res.output


def test_real_spec_validation_error_names_experiment_and_line(tmp_path):
    """A broken experiments/dea spec: nothing runs, the message has the file:line and field."""

    specs = tmp_path / "dea"
    shutil.copytree(SECTION.experiments_dir(), specs)
    text = (specs / "pi_only.yaml").read_text()
    broken = text.replace("controller: {kind: pi,", "controller: {kind: pid,", 1)
    (specs / "pi_only.yaml").write_text(broken)
    out = tmp_path / "reports"
    with pytest.raises(SpecError) as info:
        build_report(out, experiments_dir=specs)
    msg = str(info.value)
    assert "experiment 'pi_only'" in msg and "pi_only.yaml:" in msg and "pid" in msg
    assert info.value.exit_code == 2
    assert not (out / "dea").exists()
    assert not (out / "dea.incomplete" / "runs" / "tracking").exists()  # validated before running


def test_envelope_decimation_keeps_every_extreme():
    from hystctl.report.figure import envelope

    t = np.arange(200_000) * 1e-3
    x = np.sin(2 * np.pi * 9.7 * t) * (1 + t / 200)  # far faster than the 80-sample bins
    tt, xx = envelope(t, x, max_points=5000)
    assert tt.size <= 5000 and np.all(np.diff(tt) > 0)
    bins = x[: (x.size // 80) * 80].reshape(-1, 80)
    np.testing.assert_array_equal(xx[0::2], bins.min(axis=1))
    np.testing.assert_array_equal(xx[1::2], bins.max(axis=1))


def test_cycle_statistics_by_hand():
    from hystctl.report.cycles import cycle_extrema, cycle_means

    t = np.arange(0, 3.0, 0.25)  # 4 samples per 1 s cycle, 3 cycles
    y = np.array([0, 1, 2, 3, 1, 1, 1, 5, -2, 0, 0, 0], dtype=float)
    tc, peak, trough = cycle_extrema(t, y, 1.0)
    np.testing.assert_array_equal(tc, [0.5, 1.5, 2.5])
    np.testing.assert_array_equal(peak, [3, 5, 0])
    np.testing.assert_array_equal(trough, [0, 1, -2])
    _, means = cycle_means(t, y, 1.0)
    np.testing.assert_allclose(means, [1.5, 2.0, -0.5], rtol=0, atol=1e-15)
