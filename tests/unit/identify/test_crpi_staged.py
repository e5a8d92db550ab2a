"""The paper's staged CRPI fit with ``H1`` over several voltage-only recordings; ``rate_ridge``.

References: a planted ``H1[u] + H2[F] + theta u F`` (piezo eq. 9 with eq. 8's lowest-order
term), each voltage-only recording simulated from its own zero state at its own rate; the
fit must return the planted parameters (noise free), and the command line the same model.
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.identify import Recording, fit_recordings
from hystctl.identify.crpi import fit_crpi_separate
from hystctl.models import RDPIModel

DT = 1e-3
R = np.array([0.0, 8.0, 16.0, 24.0, 32.0])
H1 = RDPIModel(thresholds=R, weights=[0.9, 0.15, 0.12, -0.08, 0.3],
               slopes=[2e-4, -1e-4, 5e-5, 1e-4, -2e-5], bias=1.5)
R2 = np.array([0.0, 8.0, 16.0])
H2 = RDPIModel(thresholds=R2, weights=[-0.06, -0.02, 0.012], slopes=[1e-5, -2e-5, 5e-6],
               bias=0.0)
THETA = -1e-3
N = 1500


def _sine(f: float, off: float = 40.0, amp: float = 35.0) -> np.ndarray:
    """One pure rate profile per recording (a constant amplitude: on its own, every rate
    term is a function of the branch and the position on it)."""
    return off + amp * np.sin(2 * np.pi * f * np.arange(N) * DT)


def _planted(u, F):
    return H1.predict(u, dt=DT)[0] + H2.predict(F, dt=DT)[0] + THETA * u * F


def _staged_data():
    volt = [Recording(u, H1.predict(u, dt=DT)[0], DT, 0, "zero", f"{f:g} Hz")
            for f, u in ((1.0, _sine(1.0)), (4.0, _sine(4.0)))]
    F = 25.0 + 20.0 * np.sin(2 * np.pi * 1.5 * np.arange(N) * DT)
    y_load = _planted(np.zeros(N), F) - H1.bias  # its sensor zeroed at rest
    u_c = _sine(2.0)
    return volt, (F, y_load), (u_c, 0.5 * u_c, _planted(u_c, 0.5 * u_c))


def test_planted_model_recovered_with_h1_over_two_voltage_only_recordings():
    volt, load, coupled = _staged_data()
    # one voltage-only recording at one rate cannot place the rate terms: it says so
    one = fit_crpi_separate((volt[0].u, volt[0].y), load, coupled, dt=DT, thresholds=R,
                            load_thresholds=R2)
    assert any("one rate profile" in w for w in one.warnings)
    res = fit_crpi_separate(volt, load, coupled, dt=DT, thresholds=R, load_thresholds=R2)
    m = res.model_
    np.testing.assert_allclose(m.h1.weights, H1.weights, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.h1.slopes, H1.slopes, rtol=0, atol=1e-11)
    assert m.h1.bias == pytest.approx(H1.bias, abs=1e-9)
    np.testing.assert_allclose(m.h2.weights, H2.weights, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.h2.slopes, H2.slopes, rtol=0, atol=1e-10)
    assert res.diagnostics["coupling"]["theta"] == pytest.approx(THETA, abs=1e-9)
    assert not any("one rate profile" in w for w in res.warnings)  # two rates together
    assert "unpenalized" in res.diagnostics["H1_recordings"]  # the planted slopes kept
    rows = {r["name"]: r for r in res.recordings}
    assert [k for k in rows if k.startswith("voltage-only")] == [
        "voltage-only (H1): 1 Hz", "voltage-only (H1): 4 Hz"]
    assert max(r["rms"] for r in rows.values() if "no lambda" not in r["name"]) < 1e-9
    # held out at another rate and phase relation: the planted model's output
    u_h = _sine(6.0, amp=30.0)
    F_h = 22.0 + 20.0 * np.cos(2 * np.pi * 3.0 * np.arange(N) * DT)
    y_hat = m.predict(np.column_stack([u_h, F_h]), dt=DT)[0]
    np.testing.assert_allclose(y_hat, _planted(u_h, F_h), rtol=0, atol=1e-8)


def test_a_given_rate_ridge_shrinks_the_slopes_and_bad_values_are_refused():
    volt, _, _ = _staged_data()
    plain = fit_recordings("rdpi", volt, thresholds=R, rate_ridge="none")
    given = fit_recordings("rdpi", volt, thresholds=R, rate_ridge=10.0)
    zero = fit_recordings("rdpi", volt, thresholds=R, rate_ridge="inf")
    norm = [float(np.linalg.norm(r.model_.slopes)) for r in (plain, given, zero)]
    assert norm[0] == pytest.approx(float(np.linalg.norm(H1.slopes)), rel=1e-6)
    assert norm[0] > norm[1] > norm[2] == 0.0
    assert "given ridge" in given.notes
    for bad in ("gcv", -1.0, "nan", True):
        with pytest.raises(InputError, match="rate_ridge: .* is not valid; use auto"):
            fit_recordings("rdpi", volt, thresholds=R, rate_ridge=bad)
    # compare passes the option on: its rdpi is the fit with the same ridge
    from hystctl.identify.compare import compare_recordings
    from hystctl.identify.recordings import score_recordings

    held = [Recording(_sine(2.0), H1.predict(_sine(2.0), dt=DT)[0], DT, 0, "zero", "2 Hz")]
    cmp = compare_recordings(["rdpi"], volt, held, dt=DT, n_operators=5,
                             options={"rdpi": {"rate_ridge": 10.0}})
    (c,) = [c for c in cmp.candidates if c.kind == "rdpi"]
    mine = fit_recordings("rdpi", volt, n_operators=5, rate_ridge=10.0)
    np.testing.assert_array_equal(c.fit.model_.slopes, mine.model_.slopes)
    assert c.held["rms_pct"] == score_recordings(mine.model_, held)[1]["rms_pct"]


def _run(*args):
    from typer.testing import CliRunner

    from hystctl.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def test_cli_staged_fit_with_repeated_data_and_rate_ridge_checked(tmp_path):
    import pandas as pd
    import yaml

    from hystctl.files.modelfile import load_model

    volt, (F, y_load), (u_c, F_c, y_c) = _staged_data()
    t = np.arange(N) * DT
    files = {}
    for name, cols in (("v1", {"u": volt[0].u, "F": np.zeros(N), "y": volt[0].y}),
                       ("v4", {"u": volt[1].u, "F": np.zeros(N), "y": volt[1].y}),
                       ("load", {"u": np.zeros(N), "F": F, "y": y_load}),
                       ("coupled", {"u": u_c, "F": F_c, "y": y_c})):
        files[name] = tmp_path / f"{name}.csv"
        pd.DataFrame({"t": t, **cols}).to_csv(files[name], index=False, float_format="%.15g")
    out = tmp_path / "crpi.yaml"
    common = ["--input", "u", "--load", "F", "--output", "y", "--time", "t", "--model", "crpi",
              "--thresholds", ",".join(f"{x:g}" for x in R), "--load-thresholds",
              ",".join(f"{x:g}" for x in R2), "--no-figures"]
    res = _run("identify", "--data", files["v1"], "--data", files["v4"], "--load-data",
               files["load"], "--coupled-data", files["coupled"], *common, "--out", out)
    assert res.exit_code == 0, res.output
    m = load_model(out)
    np.testing.assert_allclose(m.h1.slopes, H1.slopes, rtol=0, atol=1e-10)
    np.testing.assert_allclose(m.h1.weights, H1.weights, rtol=0, atol=1e-8)
    fitb = yaml.safe_load(out.read_text())["fit"]
    assert fitb["data"]["voltage_only"] == [str(files["v1"]), str(files["v4"])]
    for value in ("often", "-2"):
        bad = _run("identify", "--data", files["v1"], "--data", files["v4"], "--load-data",
                   files["load"], "--coupled-data", files["coupled"], *common,
                   "--rate-ridge", value, "--out", tmp_path / "x.yaml")
        assert bad.exit_code == 2 and "--rate-ridge:" in bad.output, bad.output
        assert "is not valid" in bad.output and "Traceback" not in bad.output
    bad = _run("identify", "--data", files["v1"], "--input", "u", "--output", "y", "--time",
               "t", "--model", "rdpi", "--rate-ridge", "auto", "--out", tmp_path / "y.yaml")
    assert bad.exit_code == 2 and "several recordings" in bad.output
    bad = _run("compare", "--data", files["v1"], "--data", files["v4"], "--input", "u",
               "--output", "y", "--time", "t", "--models", "pi,rdpi", "--validate",
               files["v4"], "--set", "rdpi.rate_ridge=sometimes")
    assert bad.exit_code == 2 and "--set rdpi.rate_ridge:" in bad.output
