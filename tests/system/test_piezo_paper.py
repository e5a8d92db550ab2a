"""Piezo paper models, inverses, compensator, identification stage, report tables (golden)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hystctl.errors import HystctlError, ModelFileError
from hystctl.files.modelfile import load_model, model_from_dict
from hystctl.identify import fit
from hystctl.identify.network import train_network
from hystctl.inverse import rdpi_inverse
from hystctl.loop import simulate, simulate_reference
from hystctl.models import CouplingNetwork, CRPIModel, RDPIModel
from hystctl.plants.piezo_twin import PiezoTwin

DT = 1e-4
ROOT = Path(__file__).resolve().parents[2]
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
    # eq. 8 as printed (plain form): L-BFGS recovers a planted network's map; the paper's
    # steepest descent, at its learning rate, is far behind after the same data
    planted = _net(3)
    rng = np.random.default_rng(1)
    u, F = rng.uniform(0, 100, 3000), rng.uniform(-60, 60, 3000)
    y = planted.predict(np.column_stack([u, F]))[0]
    fast = train_network(u, F, y, n_hidden=4, method="lbfgs", seed=2, form="plain")
    slow = train_network(u, F, y, n_hidden=4, method="sdbp", seed=2, max_iter=300,
                         form="plain")
    span = np.ptp(y)
    assert fast.rms < 5e-3 * span
    assert fast.converged and fast.grad_max < 1e-9
    assert slow.mse_scaled > fast.mse_scaled  # lr 0.01 steepest descent is far slower
    assert slow.iterations == 300


def _product_net(seed=0):
    rng = np.random.default_rng(seed)
    return CouplingNetwork(w_in=rng.normal(size=(3, 2)), b_in=rng.normal(size=3),
                           w_out=0.5 * rng.normal(size=3), b_out=0.2,
                           input_offset=[20, 0], input_scale=[60, 80], output_scale=0.3,
                           form="product", product_scale=[80, 80])


def test_product_form_is_zero_on_both_axes_and_matches_its_compiled_step():
    from hystctl.models.network import network_eval, network_eval_du, network_eval_py

    net = _product_net()
    u = np.linspace(-40, 80, 13)
    zeros = np.zeros_like(u)
    # the paper's definition lambda = z(u, F) - z(u, 0) - z(0, F): exactly 0 on both axes
    assert np.all(net.predict(np.column_stack([u, zeros]))[0] == 0.0)
    assert np.all(net.predict(np.column_stack([zeros, u]))[0] == 0.0)
    # the formula of the module docstring, written out
    x = np.column_stack([u, np.linspace(-70, 70, 13)])
    xs = (x - net.input_offset) / net.input_scale
    n = (1 / (1 + np.exp(-(xs @ net.w_in.T + net.b_in)))) @ net.w_out + net.b_out
    ref = n * net.output_scale * (x[:, 0] / 80) * (x[:, 1] / 80)
    assert np.max(np.abs(net.predict(x)[0] - ref)) < 1e-14
    coef = net.loop_coefficients()
    for (ui, fi), r in zip(x, ref, strict=True):
        assert abs(network_eval(ui, fi, *coef) - r) < 1e-13
        assert abs(network_eval_py(ui, fi, *coef) - r) < 1e-13
        lam, der = network_eval_du(ui, fi, *coef)
        h = 1e-5
        fd = (network_eval_py(ui + h, fi, *coef) - network_eval_py(ui - h, fi, *coef)) / (2 * h)
        assert abs(lam - r) < 1e-13 and abs(der - fd) < 1e-8
    back = model_from_dict(net.to_dict())
    assert back.form == "product" and np.array_equal(back.predict(x)[0], net.predict(x)[0])


def test_product_form_training_recovers_a_planted_coupling():
    planted = _product_net(2)
    rng = np.random.default_rng(5)
    u, F = rng.uniform(-60, 80, 2000), rng.uniform(-80, 80, 2000)
    y = planted.predict(np.column_stack([u, F]))[0]
    res = train_network(u, F, y, n_hidden=3, seed=1)
    assert res.model_.form == "product" and res.converged
    assert res.rms < 5e-3 * np.ptp(y)  # the bound of the plain form's recovery test
    # the same data and seed give the same network, bit for bit
    again = train_network(u, F, y, n_hidden=3, seed=1)
    assert np.array_equal(again.model_.w_in, res.model_.w_in)


def test_network_training_does_not_depend_on_the_blas_kernel(tmp_path):
    # the training is run to the minimum itself (gradient tolerance, then Newton steps), so two
    # OpenBLAS kernels with different rounding (FMA or not) give the same network
    import json
    import subprocess
    import sys

    code = (
        "import json, numpy as np\n"
        "from hystctl.identify.network import train_network\n"
        "rng = np.random.default_rng(7)\n"
        "u, F = rng.uniform(-50, 50, 800), rng.uniform(-90, 90, 800)\n"
        "y = -2e-4 * u * F * (1 + 0.01 * u) + 0.01 * rng.normal(size=800)\n"
        "r = train_network(u, F, y, n_hidden=6, seed=3)\n"
        "g = np.column_stack([np.linspace(-50, 50, 9), np.linspace(-90, 90, 9)])\n"
        "print(json.dumps([float(v) for v in r.model_.predict(g)[0]] + [r.grad_max]))\n"
    )
    out = {}
    for kernel in ("Haswell", "Sandybridge"):
        env = {**os.environ, "OPENBLAS_CORETYPE": kernel, "OPENBLAS_NUM_THREADS": "1"}
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=300, check=True)
        out[kernel] = np.array(json.loads(done.stdout.strip().splitlines()[-1]))
    a, b = out["Haswell"], out["Sandybridge"]
    assert a[-1] < 1e-9 and b[-1] < 1e-9
    assert np.max(np.abs(a[:-1] - b[:-1])) <= 1e-9 * np.max(np.abs(a[:-1]))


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


def test_analytic_step_on_a_random_target_equals_eqs_19_to_21():
    # the compiled step's piece walk against hystctl.inverse.rdpi_inverse (eqs. 19-21 built
    # every sample) on a target with reversals of every size
    from hystctl.controllers.crpi_ff import CRPICompensator

    h1 = RDPIModel(thresholds=[0, 2, 5, 10, 20, 35], weights=[0.5, 0.2, -0.1, 0.15, 0.1, 0.2],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6, -1e-6, 2e-6], bias=-0.3)
    h2 = RDPIModel(thresholds=[0, 20], weights=[-0.014, -0.002], slopes=[0, 0])
    twin = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    rng = np.random.default_rng(4)
    r = np.clip(20 + np.cumsum(rng.normal(scale=0.4, size=3000)), 0.0, 60.0)
    c = CRPICompensator(model=CRPIModel(h1=h1, h2=h2), inverse="analytic", limits=(-30., 150.))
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


def _crpi(seed=0):
    from hystctl.models import Signal

    h1 = RDPIModel(thresholds=[0, 5, 10, 20, 45], weights=[0.6, 0.15, 0.1, 0.05, 0.02],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6, -1e-6], bias=0.1)
    h2 = RDPIModel(thresholds=[0, 20, 40], weights=[-0.014, -0.002, 0.001],
                   slopes=[1e-6, 0, 0], input=Signal("F", "N"))
    return CRPIModel(h1=h1, h2=h2, coupling=_net(seed))


def _triangle(n):
    t = np.arange(n) * DT
    return 10 + 36 * (1 - np.abs(2 * np.mod(t / 0.05, 1.0) - 1))


@pytest.mark.parametrize("kind, inverse, n", [("crpi_ff", "analytic", 2000),
                                              ("crpi_ff", "exact", 600),
                                              ("crpi_ff", "linear", 600),
                                              ("crpi_split", "analytic", 2000),
                                              ("crpi_split", "exact", 600)])
def test_compensator_python_step_equals_the_compiled_step(kind, inverse, n):
    # the plain Python step (the *_py twins, bisection for the exact solve) against the
    # compiled step, on the same twin with noise, a load acting and the coupling network
    from hystctl.controllers.crpi_ff import CRPICompensator, CRPISplit

    cls = CRPICompensator if kind == "crpi_ff" else CRPISplit
    twin = PiezoTwin()
    r = _triangle(n)
    exo = {"F": 50 * np.sin(2 * np.pi * 30 * np.arange(n) * DT)} if kind == "crpi_ff" else None
    c = cls(model=_crpi(), inverse=inverse, limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    fast, sf = simulate(twin, c, r, DT, seed=7, exo=exo)
    slow, ss = simulate_reference(twin, c, r, DT, seed=7, exo=exo)
    assert fast.path == "compiled" and slow.path.startswith("python")
    for name in ("u", "F", "y"):
        assert np.max(np.abs(getattr(fast, name) - getattr(slow, name))) < 1e-12, name
    # the state holds the mode's velocity (~1e3 um/s): relative
    assert np.all(np.abs(sf.plant - ss.plant) <= 1e-12 * (1.0 + np.abs(ss.plant)))


def test_a_users_subclass_runs_the_python_step():
    # a subclass that overrides step runs in the Python loop (never in the parent's compiled
    # step), bound to the plant, with the same preview: same samples as the compiled parent
    from hystctl.controllers.crpi_ff import CRPISplit
    from hystctl.loop import loop_path

    class Logged(CRPISplit):
        def step(self, r, y, state):
            self.seen = getattr(self, "seen", 0) + 1
            return super().step(r, y, state)

    twin = PiezoTwin()
    r = _triangle(800)
    parent = CRPISplit(model=_crpi(), inverse="analytic", limits=(-30.0, 150.0))
    child = Logged(model=_crpi(), inverse="analytic", limits=(-30.0, 150.0))
    assert loop_path(twin, child, DT)[0].startswith("python")
    a, _ = simulate(twin, parent, r, DT, seed=5)
    b, _ = simulate(twin, child, r, DT, seed=5)
    assert child.seen == r.size and b.path.startswith("python")
    assert np.max(np.abs(a.u - b.u)) < 1e-12 and np.max(np.abs(a.y - b.y)) < 1e-12


def test_preview_is_the_reference_one_sample_ahead_and_chunking_changes_nothing():
    from hystctl.controllers.crpi_ff import CRPISplit

    twin = PiezoTwin()
    r = _triangle(1500)
    c = CRPISplit(model=_crpi(), inverse="analytic", limits=(-30.0, 150.0))
    assert c.preview == 1
    one, _ = simulate(twin, c, r, DT, seed=2)
    st, parts = None, []
    for a in range(0, r.size, 400):
        res, st = simulate(twin, c, r[a:a + 400], DT, seed=2, state=st, ahead=r[a + 400:a + 401])
        parts.append(res.u)
    assert np.array_equal(np.concatenate(parts), one.u)
    assert np.array_equal(one.r, r)  # data.csv's r is r(k), not the preview
    # the Python loop hands the step r(k + 1) too: the step alone, fed r shifted by hand
    c2 = CRPISplit(model=_crpi(), inverse="analytic", limits=(-30.0, 150.0), dt=DT)
    c2.bind_plant(twin)
    ys = twin.output(twin.initial_state(), np.zeros(2))
    first, _ = c2.step(r[1], ys, c2.initial_state())
    assert first[0] == pytest.approx(one.u[0], abs=1e-12)


def test_python_step_needs_a_plant():
    from hystctl.controllers.crpi_ff import CRPICompensator

    c = CRPICompensator(model=_crpi(), inverse="analytic", limits=(-30.0, 150.0), dt=DT)
    with pytest.raises(HystctlError, match="not bound to a plant"):
        c.step(10.0, np.zeros(2), c.initial_state())


def test_exact_inverse_is_exact_for_the_model_and_the_analytic_is_not():
    # "the exact CRPI inverse does at least as well as the analytic one", as inverses of the
    # model: the CRPI model driven by each compensator's (u, F) against the target z_d(k + 1).
    # The rate in H1's weights is the analytic inverse's estimate in both, so the check uses
    # zero slopes (then eq. 6 is eq. 5 and the model's own predict is the reference).
    from hystctl.controllers.crpi_ff import CRPISplit

    base = _crpi()
    model = CRPIModel(h1=base.h1.copy(slopes=np.zeros(5)),
                      h2=base.h2.copy(slopes=np.zeros(3)), coupling=base.coupling)
    twin = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    r = _triangle(1500)
    resid = {}
    for inverse in ("analytic", "exact"):
        c = CRPISplit(model=model, inverse=inverse, limits=(-30.0, 150.0), load_share=0.02)
        res, _ = simulate(twin, c, r, DT)
        z = model.predict(np.column_stack([res.u, res.F]), dt=DT)[0]
        resid[inverse] = float(np.max(np.abs(z[:-1] - r[1:])))
    assert resid["exact"] < 1e-9
    assert resid["analytic"] > 1e3 * resid["exact"]  # lambda at the previous voltage


def test_track_writes_t_r_u_y_with_units_and_common_noise(tmp_path):
    # DESIGN.md's data.csv contract (t, r, u, y; F where a load acts), the signals' units and
    # descriptions in meta.json, the pre-roll to the reference's first value, and one noise
    # for every run of the sweep with common_noise
    import json

    import pandas as pd

    from hystctl.engine.track import run_spec
    from hystctl.files.modelfile import save_model

    save_model(_crpi(), tmp_path / "crpi.yaml")
    (tmp_path / "spec.yaml").write_text(
        "experiment: tri\nplant: {kind: piezo_twin}\nseed: 3\ndt: 0.0001\n"
        "model: {kind: file, path: crpi.yaml}\n"
        "reference: {kind: triangle, units: um, low: 10, high: 46, period: 0.02}\n"
        "preroll: {ramp: 0.01, hold: 0.005}\ncommon_noise: true\n"
        "sweep:\n  controller:\n    - {kind: crpi_ff, name: a, inverse: analytic}\n"
        "    - {kind: crpi_ff, name: e, inverse: exact}\n")
    summary = run_spec(tmp_path / "spec.yaml", tmp_path / "out", jobs=1)
    assert list(summary["status"]) == ["COMPLETED", "COMPLETED"]
    assert summary["seed"].nunique() == 1
    run = tmp_path / "out" / str(summary["run"][0])
    data = pd.read_csv(run / "data.csv")
    assert list(data.columns) == ["t", "r", "u", "F", "y", "F_m"]
    assert data["r"][0] == 10.0 and abs(data["y"][0] - 10.0) < 2.0  # pre-rolled, not at rest
    meta = json.loads((run / "meta.json").read_text())
    assert meta["signals"]["y"]["unit"] == "um"
    assert "z" in meta["signals"]["y"]["description"]
    assert meta["signals"]["F"] == {"role": "input", "unit": "N", "description": ""}
    assert meta["preroll"]["samples"] == 150


def _two_input_record(n=1200, coupling=True):
    t = np.arange(n) * DT
    u = 25 + 20 * np.sin(2 * np.pi * 9 * t) + 12 * np.sin(2 * np.pi * 31 * t)
    F = 50 * np.sin(2 * np.pi * 13 * t + 0.4) + 10 * np.sin(2 * np.pi * 47 * t)
    model = _crpi() if coupling else _crpi().without_coupling()
    y = model.predict(np.column_stack([u, F]), dt=DT)[0]
    return t, u, F, y, model


def test_fit_crpi_recovers_planted_h1_and_h2():
    # a planted H1 + H2 (no coupling): the joint least-squares fit returns its offsets and
    # slopes, the network then has nothing left to learn
    from hystctl.identify import fit_crpi

    _, u, F, y, planted = _two_input_record(coupling=False)
    res = fit_crpi(u, F, y, dt=DT, thresholds=planted.h1.thresholds,
                   load_thresholds=planted.h2.thresholds, n_hidden=2, max_iter=50)
    m = res.model_
    for part in ("h1", "h2"):
        got, want = getattr(m, part), getattr(planted, part)
        assert np.max(np.abs(got.weights - want.weights)) < 1e-8, part
        assert np.max(np.abs(got.slopes - want.slopes)) < 1e-10, part
    assert abs(m.h1.bias + m.h2.bias - planted.h1.bias) < 1e-8
    assert res.max_abs < 1e-3


def test_cli_identify_and_predict_with_a_load(tmp_path):
    import pandas as pd
    from typer.testing import CliRunner

    from hystctl.cli import app

    def run(*args):
        return CliRunner().invoke(app, [str(a) for a in args])

    t, u, F, y, planted = _two_input_record()
    rec = tmp_path / "rec.csv"
    pd.DataFrame({"t": t, "volt": u, "load": F, "disp": y}).to_csv(rec, index=False)
    pd.DataFrame({"t": t, "volt": u, "disp": y}).to_csv(tmp_path / "noload.csv", index=False)
    model = tmp_path / "crpi.yaml"
    thr = ",".join(f"{x:g}" for x in planted.h1.thresholds)
    lthr = ",".join(f"{x:g}" for x in planted.h2.thresholds)
    res = run("identify", "--data", rec, "--input", "volt", "--load", "load", "--output",
              "disp", "--time", "t", "--model", "crpi", "--thresholds", thr,
              "--load-thresholds", lthr, "--hidden", "4", "--out", model)
    assert res.exit_code == 0, res.output
    fitted = load_model(model)
    assert fitted.kind == "crpi" and fitted.coupling is not None
    assert [s.name for s in fitted.inputs] == ["volt", "load"]
    pred = tmp_path / "pred.csv"
    res = run("predict", model, "--data", rec, "--input", "volt", "--load", "load", "--time",
              "t", "--output", "disp", "--out", pred)
    assert res.exit_code == 0, res.output
    out = pd.read_csv(pred)
    assert list(out.columns) == ["t", "volt", "load", "disp_pred"]
    direct = fitted.predict(np.column_stack([u, F]), dt=DT)[0]
    assert np.max(np.abs(out["disp_pred"].to_numpy() - direct)) < 1e-9
    # a model that needs a load, given data without one: one message naming --load, exit 2,
    # nothing written
    bad = tmp_path / "bad.csv"
    res = run("predict", model, "--data", tmp_path / "noload.csv", "--input", "volt", "--time",
              "t", "--out", bad)
    assert res.exit_code == 2
    assert "--load" in res.output and "Traceback" not in res.output and not bad.exists()
    res = run("identify", "--data", rec, "--input", "volt", "--output", "disp", "--time", "t",
              "--model", "crpi", "--out", tmp_path / "x.yaml")
    assert res.exit_code == 2 and "--load" in res.output and not (tmp_path / "x.yaml").exists()
    res = run("identify", "--data", rec, "--input", "volt", "--load", "load", "--output",
              "disp", "--time", "t", "--model", "pi", "--out", tmp_path / "x.yaml")
    assert res.exit_code == 2 and "--load" in res.output
    res = run("predict", model, "--data", rec, "--input", "volt", "--load", "nope", "--time",
              "t")
    assert res.exit_code == 2 and "--load" in res.output and "nope" in res.output
    # the coupling network alone (eq. 8): trained, not solved, so no condition number (it
    # printed "condition number nan")
    net = tmp_path / "net.yaml"
    res = run("identify", "--data", rec, "--input", "volt", "--load", "load", "--output",
              "disp", "--time", "t", "--model", "coupling", "--hidden", "4", "--out", net)
    assert res.exit_code == 0, res.output
    assert "no condition number" in res.output and "nan" not in res.output
    assert load_model(net).kind == "coupling"


def test_paper_reductions_follow_from_its_printed_errors():
    from hystctl.report.piezo import paper

    red = paper.reductions()
    # Fig. 8's text: 1.7485 -> 0.1527 um mean, 3.4861 -> 0.5284 um max, "about 91%"
    assert red["mean_pct"] == pytest.approx(100 * (1 - 0.1527 / 1.7485), abs=1e-12)
    assert red["max_pct"] == pytest.approx(100 * (1 - 0.5284 / 3.4861), abs=1e-12)
    assert round(red["mean_pct"], 1) == 91.3 and round(red["max_pct"], 1) == 84.8
    # the text's "about 91%" is the mean reduction, not the max one
    assert round(red["mean_pct"]) == paper.COMPENSATION["reduction_text_pct"]
    assert round(red["max_pct"]) != paper.COMPENSATION["reduction_text_pct"]


@pytest.mark.golden
def test_acceptance_numbers(piezo_report):
    t2 = piezo_report.tables["table2"]
    assert np.nanmax(np.abs(t2["table2_mode_err"])) < 1e-6
    t3 = piezo_report.tables["table3"].set_index(["case", "run", "model"])
    run = sorted(piezo_report.tables["table3"].query("case == 'case2'")["run"])[0]
    mean = {m: t3.loc[("case2", run, m), "mean_err"] for m in ("pi", "rdpi", "crpi")}
    assert mean["crpi"] <= mean["rdpi"] <= mean["pi"]


def test_the_row_compared_with_the_paper_drives_u_and_f(piezo_report):
    # the paper's Fig. 8a, b: u and F both compensated; the u-only rows keep F = 0
    from hystctl.report.piezo.tables import PAPER_ROW

    e = piezo_report.runs.experiment("fig8")
    both = e.data(e.first_run(PAPER_ROW))
    assert np.ptp(both["F"].to_numpy()) > 10.0  # N: a commanded load, not a measured 0
    assert np.all(e.data(e.first_run("u_only"))["F"].to_numpy() == 0.0)
    comp = piezo_report.tables["compensation"].set_index(["protocol", "controller"])
    assert np.isfinite(comp.loc[("printed", PAPER_ROW), "paper_reduction_mean_pct"])
    assert np.isnan(comp.loc[("printed", "u_only"), "paper_reduction_mean_pct"])
    # the repeated triangle is beyond the paper: no paper column beside it
    assert comp.loc["repeated"][["paper_max", "paper_mean", "paper_reduction_max_pct",
                                 "paper_reduction_mean_pct"]].isna().all().all()


def test_the_scored_triangle_is_the_papers_one_entered_at_speed(piezo_report):
    # the paper's Fig. 8 as printed: one triangle z = 480 t + 10 up, back to 10 at 0.15 s, all
    # scored; the pre-roll from the twin's rest joins its slope (no hold, no reversal before)
    from hystctl.report.piezo.tables import PAPER_ROW

    e = piezo_report.runs.experiment("fig8")
    row = e.select(PAPER_ROW).iloc[0]
    run = e.first_run(PAPER_ROW)
    data = e.data(run)
    t, r = data["t"].to_numpy(), data["r"].to_numpy()
    assert int(row["n_scored"]) == int(row["n_samples"]) == 1500
    assert float(row["window_start_s"]) == 0.0 and t[0] == 0.0
    # the printed triangle, sample by sample (t = k dt, the apex at 0.075 s)
    want = np.where(t <= 0.075 + 1e-12, 480 * t + 10, -480 * t + 82)
    np.testing.assert_allclose(r, want, rtol=0, atol=1e-9)
    pre = e.meta(run)["preroll"]
    twin = PiezoTwin()
    rest = float(twin.output(twin.initial_state(), np.zeros(twin.n_noise))[0])
    assert pre["join"] == "slope" and pre["hold_s"] == 0.0 and pre["rest"] == rest
    assert pre["slope_joined"] == pytest.approx(480.0, rel=1e-9)  # um/s, the triangle's
    assert pre["exponent"] >= 2.0  # from rest at zero velocity (hystctl.signals.joins)
    # the twin arrives at speed: its displacement over the first 5 ms rises at the slope
    y = data["y"].to_numpy()
    assert np.polyfit(t[:50], y[:50], 1)[0] == pytest.approx(480.0, rel=0.05)


def test_the_repeated_triangle_scores_the_second_after_a_reversal(piezo_report):
    # beyond the paper: two triangles after a half-cosine pre-roll that halts at 10 um, the
    # second scored; its first samples are a slope that leaves the reversal at 10 um
    from hystctl.report.piezo.tables import PAPER_ROW

    e = piezo_report.runs.experiment("fig8_repeated")
    row = e.select(PAPER_ROW).iloc[0]
    run = e.first_run(PAPER_ROW)
    data = e.data(run)
    t, r = data["t"].to_numpy(), data["r"].to_numpy()
    k0 = int(np.searchsorted(t, float(row["window_start_s"]) - 1e-9))
    assert k0 == 1500 and int(row["n_scored"]) == 1500 and int(row["n_samples"]) == 3000
    assert r[k0 - 1] > r[k0] < r[k0 + 1]  # the reversal at the scored window's start
    assert (r[k0 + 1] - r[k0]) / 1e-4 == pytest.approx(480.0, rel=1e-9)  # um/s
    assert e.meta(run)["preroll"]["join"] == "value"


@pytest.mark.golden
def test_compensator_reaches_the_papers_reductions(piezo_report):
    # the paper's experiment as printed, u and F compensated (eqs. 14-15, 19-21): its mean
    # and max reductions, computed from its printed errors, against ours
    from hystctl.report.piezo import paper
    from hystctl.report.piezo.tables import PAPER_ROW

    comp = piezo_report.tables["compensation"]
    printed = comp[comp["protocol"] == "printed"].set_index("controller")
    red = paper.reductions()
    assert printed.loc[PAPER_ROW, "reduction_mean_pct"] >= red["mean_pct"]
    assert printed.loc[PAPER_ROW, "reduction_max_pct"] >= red["max_pct"]
    # the best with both inputs: at least as good as the row compared with the paper
    both = printed.loc[[c for c in printed.index if c.startswith("crpi")]]
    assert both["reduction_mean_pct"].max() >= red["mean_pct"]
    assert both["reduction_max_pct"].max() >= red["max_pct"]


@pytest.mark.parametrize("name", ["fig5", "fig6", "fig8"])
def test_figures_plot_the_run_data_and_no_legend_covers_a_title(piezo_report, name):
    from hystctl.report.figure import pyplot
    from hystctl.report.piezo import figures as F

    d = getattr(F, name)(piezo_report.runs)
    fig = d.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = fig.legends + [ax.get_legend() for ax in d.axes if ax.get_legend()]
    assert len(legends) == 1  # one legend row for the figure
    box = legends[0].get_window_extent(renderer)
    for ax in d.axes:
        texts = [ax.title, ax._left_title, *ax.texts]
        for text in texts:
            if text.get_text():
                assert not box.overlaps(text.get_window_extent(renderer)), text.get_text()
        assert not box.overlaps(ax.get_window_extent(renderer))
    if name == "fig8":
        e = piezo_report.runs.experiment("fig8")
        data = e.data(e.first_run("crpi"))
        np.testing.assert_array_equal(d.data["e_crpi"]["y"],
                                      np.abs(data["r"].to_numpy() - data["y"].to_numpy()))
    pyplot().close(fig)


@pytest.mark.golden
@pytest.mark.parametrize("stem", ["table2", "table3", "compensation"])
def test_golden_tables(piezo_report, regenerate_golden, stem):
    from hystctl.report.golden import Tolerance, check_golden, format_diff
    from hystctl.report.piezo import SECTION

    td = SECTION.table(stem)
    tol = {c: Tolerance(*v) for c, v in td.golden_tolerances.items()}
    bad = check_golden(piezo_report.tables[stem], GOLDEN / f"{stem}.csv", keys=td.golden_keys,
                       tolerances=tol, regenerate=regenerate_golden)
    assert not bad, format_diff(bad, name=f"piezo/{stem}")


def test_bad_inputs_are_one_clear_message(tmp_path):
    from hystctl.spec.load import load_spec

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
