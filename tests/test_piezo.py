"""Piezo paper models, inverses, compensator, identification stage, report tables (golden)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hystctl.errors import HystctlError, ModelFileError
from hystctl.identify import fit
from hystctl.identify.network import train_network
from hystctl.inverse import rdpi_inverse
from hystctl.loop import simulate
from hystctl.modelfile import load_model, model_from_dict
from hystctl.models import CouplingNetwork, CRPIModel, RDPIModel
from hystctl.plants.piezo_twin import PiezoTwin

DT = 1e-4
ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "piezo"


def _net(seed=0):
    rng = np.random.default_rng(seed)
    return CouplingNetwork(w_in=rng.normal(size=(4, 2)), b_in=rng.normal(size=4),
                           w_out=0.1 * rng.normal(size=4), b_out=0.01,
                           input_offset=[50, 0], input_scale=[50, 60])


def test_network_forward_matches_the_formula_and_round_trips():
    net = _net()
    x = np.column_stack([np.linspace(0, 100, 50), np.linspace(-60, 60, 50)])
    xs = (x - net.input_offset) / net.input_scale
    ref = (1 / (1 + np.exp(-(xs @ net.w_in.T + net.b_in)))) @ net.w_out + net.b_out
    assert np.max(np.abs(net.predict(x)[0] - ref)) < 1e-14
    back = model_from_dict(net.to_dict())
    assert np.array_equal(back.predict(x)[0], net.predict(x)[0])


def test_network_shape_mismatch_is_one_clear_error(tmp_path):
    d = _net().to_dict()
    d["hidden"]["weights"][1] = [1.0, 2.0, 3.0]
    p = tmp_path / "net.yaml"
    import yaml

    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ModelFileError, match=r"net.yaml:\d+.*one per input"):
        load_model(p)


def test_training_recovers_a_planted_network_both_methods():
    planted = _net(3)
    rng = np.random.default_rng(1)
    u, F = rng.uniform(0, 100, 3000), rng.uniform(-60, 60, 3000)
    y = planted.predict(np.column_stack([u, F]))[0]
    fast = train_network(u, F, y, n_hidden=4, method="lbfgs", seed=2)
    slow = train_network(u, F, y, n_hidden=4, method="sdbp", seed=2, max_iter=300)
    span = np.ptp(y)
    assert fast.rms < 5e-3 * span
    assert slow.mse_scaled > fast.mse_scaled  # lr 0.01 steepest descent is far slower
    assert slow.iterations == 300


def test_analytic_step_equals_the_existing_rdpi_inverse():
    # the compensator's per-sample eqs. 19-21 against hystctl.inverse.rdpi_inverse, F = 0,
    # no coupling: same voltages to 1e-12
    from hystctl.controllers.crpi_ff import CRPICompensator

    h1 = RDPIModel(thresholds=[0, 5, 10, 20], weights=[0.6, 0.15, 0.1, 0.05],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6])
    h2 = RDPIModel(thresholds=[0, 20], weights=[-0.014, -0.002], slopes=[0, 0],
                   input=__import__("hystctl.models", fromlist=["Signal"]).Signal("F", "N"))
    twin = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    c = CRPICompensator(model=CRPIModel(h1=h1, h2=h2), inverse="analytic", limits=(-30., 150.))
    t = np.arange(1500) * DT
    r = 20 - 15 * np.cos(2 * np.pi * 5 * t)
    res, _ = simulate(twin, c, r, DT)
    u_ref, _ = rdpi_inverse(h1).predict(np.append(r[1:], r[-1]) - h2.bias, dt=DT)
    assert np.max(np.abs(res.u - np.clip(u_ref, -30, 150))) < 1e-9


def test_exact_inverse_composed_with_the_model_is_identity():
    from hystctl.controllers.crpi_ff import CRPICompensator

    h1 = RDPIModel(thresholds=[0, 5, 10, 20], weights=[0.6, 0.15, 0.1, 0.05],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6])
    h2 = RDPIModel(thresholds=[0, 20], weights=[-0.014, -0.002], slopes=[0, 0])
    model = CRPIModel(h1=h1, h2=h2, coupling=_net())
    twin = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    c = CRPICompensator(model=model, inverse="exact", limits=(-30., 150.))
    t = np.arange(1500) * DT
    r = 20 - 15 * np.cos(2 * np.pi * 5 * t)
    res, _ = simulate(twin, c, r, DT)
    # the model on (u(k), F_m(k)) with the analytic rate is what the solve inverts; check
    # through the coupling: z_model(u) + lambda = target where H1's rate is the estimate's,
    # so compare the zero-slope case exactly
    model0 = CRPIModel(h1=h1.copy(slopes=np.zeros(4)), h2=h2, coupling=_net())
    c0 = CRPICompensator(model=model0, inverse="exact", limits=(-30., 150.))
    res0, _ = simulate(twin, c0, r, DT)
    x = np.column_stack([res0.u, res0.F_m])
    z1 = model0.h1.predict(res0.u, dt=DT)[0] + model0.h2.predict(res0.F_m, dt=DT)[0] \
        + model0.coupling.predict(x)[0]
    assert np.max(np.abs(z1[:-1] - r[1:])) < 1e-9
    assert np.all(np.isfinite(res.u))


@pytest.fixture(scope="module")
def piezo_report(tmp_path_factory):
    from hystctl.report.build import run_experiments
    from hystctl.report.piezo import SECTION
    from hystctl.report.render import render

    out = tmp_path_factory.mktemp("piezo")
    run_experiments(SECTION, out / "runs", only=SECTION.table_experiments())
    return render(SECTION, out / "runs", out, figures=False)


def test_acceptance_numbers(piezo_report):
    t2 = piezo_report.tables["table2"]
    assert np.nanmax(np.abs(t2["table2_mode_err"])) < 1e-6
    t3 = piezo_report.tables["table3"].set_index(["case", "run", "model"])
    run = sorted(piezo_report.tables["table3"].query("case == 'case2'")["run"])[0]
    mean = {m: t3.loc[("case2", run, m), "mean_err"] for m in ("pi", "rdpi", "crpi")}
    assert mean["crpi"] <= mean["rdpi"] <= mean["pi"]
    comp = piezo_report.tables["compensation"].set_index("controller")
    assert comp.loc["analytic", "reduction_mean_pct"] > 85


@pytest.mark.parametrize("stem", ["table2", "table3", "compensation"])
def test_golden_tables(piezo_report, stem):
    from hystctl.report.golden import Tolerance, check_golden, format_diff
    from hystctl.report.piezo import SECTION

    td = SECTION.table(stem)
    tol = {c: Tolerance(*v) for c, v in td.golden_tolerances.items()}
    bad = check_golden(piezo_report.tables[stem], GOLDEN / f"{stem}.csv", keys=td.golden_keys,
                       tolerances=tol, regenerate=bool(os.environ.get("HYSTCTL_REGEN_GOLDEN")))
    assert not bad, format_diff(bad, name=f"piezo/{stem}")


def test_bad_inputs_are_one_clear_message(tmp_path):
    from hystctl.spec import load_spec

    spec = (ROOT / "experiments" / "piezo" / "fig8.yaml").read_text()
    p = tmp_path / "dea.yaml"
    p.write_text(spec.replace("plant: {kind: piezo_twin}", "plant: {kind: dea_twin}"))
    with pytest.raises(HystctlError, match=r"dea.yaml:\d+: model.kind: .* \(no load\)"):
        load_spec(p)
    p2 = tmp_path / "far.yaml"
    p2.write_text((ROOT / "experiments" / "piezo" / "case2.yaml").read_text()
                  .replace("[[60], [45]]", "[[160], [45]]"))
    with pytest.raises(HystctlError, match=r"far.yaml:\d+: inputs.F: spans .* outside the plant"):
        load_spec(p2)
    with pytest.raises(HystctlError, match="needs a crpi model"):
        from hystctl.controllers.crpi_ff import CRPICompensator

        CRPICompensator(model=fit("pi", np.sin(np.arange(50.0)), np.sin(np.arange(50.0)),
                                  thresholds=[0, 0.5]).model_)
