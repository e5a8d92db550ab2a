"""Generated C (``hystctl codegen``) against the project's compiled steps and the equations.

Every test compiles the generated files with the system compiler (``-std=c99 -Wall -Wextra
-Werror -O2``) into a shared library and calls it through ctypes; without a compiler they are
skipped with the reason. References: the project's compiled step on the same inputs
(:func:`hystctl.codegen.reference_commands`, the step the loops inline), and the forward model
composed with the generated inverse.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hystctl import codegen
from hystctl.codegen import TOLERANCES
from hystctl.controllers import make_controller
from hystctl.models import MPIM, CouplingNetwork, CRPIModel, PIModel, RDPIModel, Signal
from hystctl.plants import PLANTS

ROOT = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.skipif(
    codegen.find_compiler() is None,
    reason="no C compiler (cc, gcc, clang or $CC): the generated C cannot be compiled here")

TABLE_I = dict(thresholds=[0.0, 0.1, 0.2, 0.4, 0.9],
               weights=[-0.7243, -0.1067, -0.1150, -0.0415, -0.0435],
               poly=[-0.2657, 2.1901, 0.0012])


def _build(plan, folder, precision, name="ctl"):
    made = codegen.generate(plan, folder, name=name, precision=precision, n_test=64)
    lib = codegen.compile_library(folder, name)
    return codegen.Library(lib, made.manifest), made


def _dea(kind, **kw):
    plant = PLANTS.cls("dea_twin")()
    if kind in ("feedforward", "combined"):
        kw.setdefault("model", MPIM(**TABLE_I, direction="inverse"))
    c = make_controller(kind, dt=1e-3, limits=(0.5, 3.5), normalization=plant.normalization,
                        **kw)
    return codegen.plan_for(c, plant, 1e-3)


def _model_file(tmp_path, model, lim, **kw):
    from hystctl.files.modelfile import save_model

    path = tmp_path / "model.yaml"
    save_model(model, path)
    return codegen.plan_from_model_file(path, dt=1e-4, limits=lim, safe=lim[0], **kw)


def _net(seed=0, form="plain"):
    rng = np.random.default_rng(seed)
    extra = {"form": "product", "product_scale": [150.0, 100.0]} if form == "product" else {}
    return CouplingNetwork(w_in=rng.normal(size=(4, 2)), b_in=rng.normal(size=4),
                           w_out=0.1 * rng.normal(size=4), b_out=0.01,
                           input_offset=[50, 0], input_scale=[50, 60], **extra)


def _crpi_model(form="plain", load_slopes=(1e-6, 0, 0)):
    h1 = RDPIModel(thresholds=[0, 5, 10, 20, 45], weights=[0.6, 0.15, 0.1, 0.05, 0.02],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6, -1e-6], bias=0.1)
    h2 = RDPIModel(thresholds=[0, 20, 40], weights=[-0.014, -0.002, 0.001],
                   slopes=list(load_slopes), input=Signal("F", "N"))
    return CRPIModel(h1=h1, h2=h2, coupling=_net(form=form))


def _crpi(kind, inverse, coupling=True, form="plain", load_slopes=(1e-6, 0, 0)):
    from hystctl.controllers.crpi_ff import CRPICompensator, CRPISplit
    from hystctl.plants.piezo_twin import PiezoTwin

    cls = CRPICompensator if kind == "crpi_ff" else CRPISplit
    c = cls(model=_crpi_model(form, load_slopes), inverse=inverse, coupling=coupling, dt=1e-4,
            limits={"u": (-30.0, 150.0), "F": (-100.0, 100.0)})
    return codegen.plan_for(c, PiezoTwin(), 1e-4)


CASES = {
    "none": lambda tmp: _dea("none", map="no_bias"),
    "pi": lambda tmp: _dea("pi", kp=0.4, ki=4.0),
    "dihc-mpim": lambda tmp: _dea("feedforward"),
    "combined": lambda tmp: _dea("combined", kp=0.4, ki=4.0),
    "mpim-forward-exact": lambda tmp: _model_file(tmp, MPIM(**TABLE_I, direction="forward"),
                                                  (-0.2, 1.2)),
    "pi-forward-eqs16-18": lambda tmp: _model_file(
        tmp, PIModel(thresholds=[0, 5, 10, 15, 20, 25, 45],
                     weights=[0.4, 0.05, 0.04, 0.03, 0.02, 0.01, 0.01], bias=0.5,
                     input_bias=1.0), (0.0, 100.0)),
    "crpi_ff-analytic": lambda tmp: _crpi("crpi_ff", "analytic"),
    "crpi_ff-exact": lambda tmp: _crpi("crpi_ff", "exact"),
    "crpi_ff-linear": lambda tmp: _crpi("crpi_ff", "linear"),
    "crpi_ff-analytic-no-coupling": lambda tmp: _crpi("crpi_ff", "analytic", coupling=False),
    "crpi_ff-analytic-product": lambda tmp: _crpi("crpi_ff", "analytic", form="product"),
    "crpi_ff-exact-product": lambda tmp: _crpi("crpi_ff", "exact", form="product"),
    "crpi_split-analytic": lambda tmp: _crpi("crpi_split", "analytic"),
    "crpi_split-exact": lambda tmp: _crpi("crpi_split", "exact"),
    # a rate-free load model (every slope 0): its inverse without the rate estimate
    "crpi_split-analytic-rate-free-load": lambda tmp: _crpi("crpi_split", "analytic",
                                                            load_slopes=(0, 0, 0)),
    "crpi_split-exact-rate-free-load": lambda tmp: _crpi("crpi_split", "exact",
                                                         load_slopes=(0, 0, 0)),
}


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("case", list(CASES))
def test_generated_step_equals_the_compiled_step(case, precision, tmp_path):
    plan = CASES[case](tmp_path)
    lib, _ = _build(plan, tmp_path / "c", precision)
    ref, ys = codegen.test_inputs(plan, 6000, seed=3)
    u, status = lib.run(ref, ys)
    u_ref, finite, _ = codegen.reference_commands(plan, ref, ys)
    assert finite.all() and not status.any()
    d = codegen.compare(u, u_ref, plan)
    if precision == "float64":
        assert d["max_abs"] <= TOLERANCES["float64"][0], d
    else:
        assert d["max_fs"] <= TOLERANCES["float32"][1], d
        assert d["max_abs"] > 0  # really float arithmetic, not the double build again
    # and the C's own self-test, with the vector generated beside it
    bad, worst = lib.selftest()
    assert bad == 0, worst


def test_the_generated_inverse_composed_with_the_forward_model_is_the_identity(tmp_path):
    # independent of the compiled step: the forward MPIM of the model file on the C's commands
    # gives back the reference (the limits are wide enough never to act)
    fwd = MPIM(**TABLE_I, direction="forward")
    plan = _model_file(tmp_path, fwd, (-5.0, 5.0))
    lib, _ = _build(plan, tmp_path / "c", "float64")
    rng = np.random.default_rng(5)
    r = np.cumsum(rng.normal(0, 0.02, 4000)).clip(0.0, 0.9) + 0.05  # within its reach
    u, status = lib.run(r, np.zeros_like(r))
    z, _ = fwd.predict(u[:, 0])
    assert not status.any()
    assert np.max(np.abs(z - r)) < 1e-12


def test_the_commands_stay_inside_the_range_and_the_slew_band(tmp_path):
    # the rig example: range [0.5, 3.5] kV, 30 kV/s at 1 kHz (0.03 kV per sample), safe 0.5
    plan = codegen.plan_from_spec(ROOT / "docs" / "rig_example.yaml")
    assert plan.slew == pytest.approx([0.03]) and plan.safe.tolist() == [0.5]
    lib, _ = _build(plan, tmp_path / "c", "float64")
    rng = np.random.default_rng(2)
    ref = rng.uniform(-2.0, 8.0, 3000)  # far outside the normalized range: saturates
    ys = rng.uniform(-2.0, 8.0, 3000)
    u, _ = lib.run(ref, ys)
    steps = np.diff(np.concatenate([[0.5], u[:, 0]]))
    assert u.min() >= 0.5 and u.max() <= 3.5
    assert np.abs(steps).max() <= 0.03 + 1e-15
    assert np.isclose(np.abs(steps).max(), 0.03)  # the slew limit did act


def test_a_non_finite_command_is_the_safe_value_and_a_fault(tmp_path):
    plan = _dea("pi")
    lib, _ = _build(plan, tmp_path / "c", "float64")
    u, status = lib.run([0.3, 0.3, 0.3], [0.1, np.nan, 0.1])
    # a NaN measurement makes the command NaN: the safe value, and the fault; the integral is
    # NaN from then on (as in the project's step), so it stays a fault until NAME_init
    assert status.tolist() == [0, 1, 1]
    assert u[1, 0] == u[2, 0] == plan.safe[0]
    lib.reset()
    assert lib.run([0.3], [0.1])[1].tolist() == [0]


def test_the_self_test_detects_a_wrong_result(tmp_path):
    # the vector's test is not vacuous: one expected command changed by 1e-9 kV fails it
    plan = _dea("combined")
    folder = tmp_path / "c"
    made = codegen.generate(plan, folder, name="ctl", precision="float64", n_test=32)
    text = made.selftest.read_text()
    head, sep, rows = text.partition("static const double test_u")
    first = rows.index("{ ", rows.index("{\n")) + 2
    end = rows.index(" }", first)
    value = float(rows[first:end])
    made.selftest.write_text(head + sep + rows[:first] + repr(value + 1e-9) + rows[end:])
    lib = codegen.Library(codegen.compile_library(folder, "ctl"), made.manifest)
    bad, worst = lib.selftest()
    assert bad == 1 and worst == pytest.approx(1e-9, rel=1e-3)


def test_cli_writes_and_checks_the_files(tmp_path):
    from typer.testing import CliRunner

    from hystctl.cli import app

    out = tmp_path / "gen"
    res = CliRunner().invoke(app, ["codegen", str(ROOT / "docs" / "rig_example.yaml"), "--out",
                                   str(out), "--name", "dea_rig", "--precision", "float32"])
    assert res.exit_code == 0, res.output
    assert "self-test 256 samples" in res.output
    for f in ("dea_rig.h", "dea_rig.c", "dea_rig_selftest.c", "dea_rig.json"):
        assert (out / f).is_file()
    assert "typedef float dea_rig_real;" in (out / "dea_rig.h").read_text()


def test_cli_refuses_a_model_file_without_its_limits(tmp_path):
    from typer.testing import CliRunner

    from hystctl.cli import app
    from hystctl.files.modelfile import save_model

    path = tmp_path / "m.yaml"
    save_model(MPIM(**TABLE_I, direction="inverse"), path)
    res = CliRunner().invoke(app, ["codegen", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "--dt, --limits, --safe" in res.output
    res = CliRunner().invoke(app, ["codegen", str(path), "--out", str(tmp_path / "o"),
                                   "--dt", "1e-3", "--limits", "0.5", "--safe", "0"])
    assert res.exit_code == 2 and "--limits: expected 2" in res.output


def test_float32_integral_does_not_drift_over_a_long_run(tmp_path):
    # 200,000 samples of a PI against random measurements (the integral saturates and comes
    # back again and again): the float build's compensated integral stays within 1e-5 of the
    # full scale of the double step (a plain float sum drifted to 1e-3 in 100,000 samples)
    plan = _dea("pi")
    lib, _ = _build(plan, tmp_path / "c", "float32")
    ref, ys = codegen.test_inputs(plan, 200_000, seed=11)
    u, _ = lib.run(ref, ys)
    u_ref, _, _ = codegen.reference_commands(plan, ref, ys)
    assert codegen.compare(u, u_ref, plan)["max_fs"] <= TOLERANCES["float32"][1]


def test_the_device_loop_with_the_generated_c_is_the_simulated_loop(tmp_path):
    # the device side (hystctl.rig.device): the plant's compiled steps around the generated C,
    # called from the compiled loop through its function pointer, against hystctl.loop.simulate
    # with the project's controller: the same samples, bit for bit (a hysteresis twin with a PI
    # model, DIHC from a 5 % wrong PI inverse + PI feedback; its kernel compiles in ~4 s, the
    # DEA twin's in ~50 s on a loaded machine: that one is benchmarks/bench_device.py's)
    from hystctl.inverse import pi_inverse
    from hystctl.loop import simulate
    from hystctl.noise import noise_matrix
    from hystctl.plants.hysteresis_twin import HysteresisTwin
    from hystctl.rig.device import DeviceKernel

    fwd = PIModel(thresholds=[0, 5, 10, 15, 20, 25, 45],
                  weights=[0.4, 0.05, 0.04, 0.03, 0.02, 0.01, 0.01])
    plant = HysteresisTwin(model=fwd, u_min=0.0, u_max=100.0, noise_std=0.001)
    dt = 1e-4
    wrong = fwd.copy(weights=np.asarray(fwd.weights) * 1.05)
    c = make_controller("combined", model=pi_inverse(wrong), dt=dt, limits=(0.0, 100.0),
                        kp=0.3, ki=50.0)
    n = 6000
    r = 30 + 25 * np.sin(2 * np.pi * 20 * np.arange(n) * dt)
    res, _ = simulate(plant, c, r, dt, seed=3)
    lib, _ = _build(codegen.plan_for(c, plant, dt), tmp_path / "c", "float64")
    dev = DeviceKernel(plant, lib, dt)
    noise = noise_matrix(3, 0, n, plant.n_noise)
    y1, u1, s1 = dev.run(r[:2500], noise[:2500])  # in two blocks: the state carries over
    y2, u2, s2 = dev.run(r[2500:], noise[2500:])
    assert not s1.any() and not s2.any()
    assert np.array_equal(np.concatenate([y1, y2])[:, 0], res.y)
    assert np.array_equal(np.concatenate([u1, u2])[:, 0], res.u)
    assert np.ptp(res.u) > 50  # the loop really moved the actuator
