"""Kind ``oscillator_ff``: the per-sample inverse of a Bouc–Wen oscillator as feedforward.

References, each independent of the inverse under test:

* the model itself: its ``hold`` simulation (:func:`osc_simulate`, and the plain-Python
  :func:`osc_simulate_py`) driven by the commands the controller gave must put ``x(t_k)`` on
  the reference ``r(k)`` from the first sample on, to rounding (the preview delay is the one
  sample the held command needs to show);
* the oscillator's own twin (model = plant, no noise) in the compiled loop: the same;
* the controller's plain-Python step, through the Python loop, against the compiled step;
* limits: the commands and the model's state against a run of the model on the clipped
  commands;
* on the piezo twin (another physics): the same model's hysteresis inverse alone, and the
  error's own cycle-to-cycle course (stability).
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.controllers import CONTROLLERS, make_controller
from hystctl.errors import InputError, NotInvertibleError
from hystctl.loop import simulate, simulate_reference
from hystctl.models.bouc_wen_oscillator import BoucWenOscillator, osc_simulate_py
from hystctl.plants.oscillator_twin import OscillatorTwin

DT_B = 1.0 / 750.0
DT_P = 1e-4
W_P = 2 * np.pi * 1500.0


def _benchmark():
    return BoucWenOscillator(substeps=20), DT_B, (-1000.0, 1000.0)


def _piezo():
    m = BoucWenOscillator(form="piezo", m=1.0, c=2 * 0.1 * W_P, k=W_P * W_P, alpha=0.35,
                          beta=0.02, gamma=0.008, d=0.2, substeps=4)
    return m, DT_P, (-200.0, 200.0)


def _reference(form, n):
    if form == "benchmark":  # a 1 mm, 20 Hz sine from rest
        t = np.arange(n) * DT_B
        return 1e-3 * np.sin(2 * np.pi * 20.0 * t) * (1 - np.exp(-t / 0.2)) ** 3
    t = np.arange(n) * DT_P  # 10 units at 200 Hz from rest
    return 5.0 * (1 - np.cos(2 * np.pi * 200.0 * t)) * (1 - np.exp(-t / 0.01)) ** 3


@pytest.mark.parametrize("make", [_benchmark, _piezo], ids=["benchmark", "piezo"])
def test_the_model_driven_by_the_inverse_is_the_reference(make):
    model, dt, lim = make()
    r = _reference(model.form, 1200)
    twin = OscillatorTwin(model=model, u_min=lim[0], u_max=lim[1])
    ctrl = make_controller("oscillator_ff", model=model, dt=dt, limits=lim)
    res, _ = simulate(twin, ctrl, r, dt)
    assert res.path == "compiled"
    u, y = res.inputs["u"], res.outputs["y"]
    peak = np.max(np.abs(r))
    assert lim[0] < u[:-1].min() and u[:-1].max() < lim[1]  # never at a limit here
    # the twin (model = plant, no noise) is on the reference from sample 1 (the preview)
    assert np.max(np.abs(y[1:] - r[1:])) <= 1e-13 * peak
    # the model's own simulation of those commands: the same, compiled and in plain Python
    ys, _ = model.simulate(u, dt)
    assert np.max(np.abs(ys[1:] - r[1:])) <= 1e-13 * peak
    n = 200
    yp, _ = osc_simulate_py(1 if model.form == "piezo" else 0, model.params(),
                            np.append(np.repeat(u[:n], model.substeps), u[n - 1]), False,
                            model.substeps, dt, np.zeros(4))
    assert np.max(np.abs(yp[1:] - r[1:n])) <= 1e-13 * peak
    # the plain-Python step, through the Python loop, gives the same commands (the last
    # sample of a shorter run sees its reference held, so it is left out)
    ref, _ = simulate_reference(twin, make_controller("oscillator_ff", model=model, dt=dt,
                                                      limits=lim), r[:n + 1], dt)
    assert np.max(np.abs(ref.inputs["u"][:n] - u[:n])) <= 1e-12 * np.max(np.abs(u[:n]))


def test_limits_clip_the_feedforward_and_its_model_follows():
    model, dt, _ = _piezo()
    lim = (-1.0, 20.0)  # far inside what the 200 Hz reference needs
    r = _reference("piezo", 400)
    twin = OscillatorTwin(model=model, u_min=-200.0, u_max=200.0)
    ctrl = make_controller("oscillator_ff", model=model, dt=dt, limits=lim)
    res, state = simulate(twin, ctrl, r, dt)
    u = res.inputs["u"]
    assert u.min() >= lim[0] and u.max() <= lim[1]
    assert np.sum(u == lim[1]) > 20 and np.sum(u == lim[0]) > 20
    # the controller's model is the model run on the commands it gave
    _, st = model.simulate(u, dt)
    assert np.allclose(state.controller[2:], st, rtol=1e-12, atol=1e-12)
    # and the twin the same plant: its state too
    assert np.allclose(state.plant, st, rtol=1e-12, atol=1e-12)


def test_pi_on_top_corrects_a_model_error():
    """The model's mode 10 % off the plant's: the feedforward alone misses; PI on the error
    ``r(k) - y(k)`` reduces it, and the Python loop agrees with the compiled one."""
    model, dt, lim = _piezo()
    plant_model = dataclasses.replace(model, k=0.81 * model.k, d=1.1 * model.d)
    twin = OscillatorTwin(model=plant_model, u_min=lim[0], u_max=lim[1])
    r = _reference("piezo", 600)
    errs = {}
    for kp, ki in ((0.0, 0.0), (0.5, 1e4)):
        ctrl = make_controller("oscillator_ff", model=model, dt=dt, limits=lim, kp=kp, ki=ki)
        res, _ = simulate(twin, ctrl, r, dt)
        errs[kp] = np.mean(np.abs(res.outputs["y"][300:] - r[300:]))
        py, _ = simulate_reference(twin, make_controller("oscillator_ff", model=model, dt=dt,
                                                         limits=lim, kp=kp, ki=ki),
                                   r[:151], dt)
        assert np.max(np.abs(py.inputs["u"][:150] - res.inputs["u"][:150])) <= 1e-11 * 50
    assert errs[0.5] < 0.5 * errs[0.0], errs


def test_refuses_what_it_cannot_invert():
    assert "oscillator_ff" in CONTROLLERS
    with pytest.raises(InputError, match="bouc_wen_oscillator"):
        make_controller("oscillator_ff", model=None, dt=DT_P, limits=(0.0, 1.0))
    bad = BoucWenOscillator(form="piezo", m=1.0, c=100.0, k=1e6, alpha=1.2, beta=0.02,
                            gamma=0.008, d=0.2, substeps=2)
    with pytest.raises(NotInvertibleError, match="alpha < 1"):
        make_controller("oscillator_ff", model=bad, dt=DT_P, limits=(0.0, 1.0))


def test_from_a_spec_on_the_oscillator_twin(tmp_path):
    """``controller: {kind: oscillator_ff}`` with a model file: the data's ``y`` is ``r`` one
    sample on; a model of another kind is one message, exit code 2."""
    model, dt, lim = _benchmark()
    model_d = {k: v for k, v in model.to_dict().items() if k != "fit"}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(model_d))
    spec = {"experiment": "osc", "plant": {"kind": "oscillator_twin", "params": {
        "model": model_d, "u_min": lim[0], "u_max": lim[1]}},
        "dt": dt, "seed": 1, "model": {"kind": "file", "path": "m.yaml"},
        "controller": {"kind": "oscillator_ff"},
        "reference": {"kind": "sine", "units": "m", "amplitude": 5e-4, "offset": 5e-4,
                      "frequency": 10.0},
        "cycles": 2}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    res = CliRunner().invoke(app, ["track", str(tmp_path / "s.yaml"), "--out",
                                   str(tmp_path / "run"), "--quiet"])
    assert res.exit_code == 0, res.output
    data = pd.read_csv(next((tmp_path / "run").glob("*/data.csv")))
    r, y = data["r"].to_numpy(), data["y"].to_numpy()
    assert np.max(np.abs(y[1:] - r[1:])) <= 1e-12 * 1e-3
    (tmp_path / "pi.yaml").write_text(yaml.safe_dump({
        "kind": "pi", "direction": "forward", "thresholds": [0.0, 1.0], "weights": [1.0, 0.5]}))
    spec["model"] = {"kind": "file", "path": "pi.yaml"}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    res = CliRunner().invoke(app, ["validate", str(tmp_path / "s.yaml")])
    assert res.exit_code == 2 and "bouc_wen_oscillator" in res.output, res.output


def test_an_identified_oscillator_passes_the_kinds_own_check(tmp_path):
    """After an identification stage, the model is checked by the controller's
    ``check_model`` (the generic check would refuse a dynamic model: no static inverse)."""
    from hystctl.errors import SpecError
    from hystctl.spec.load import load_spec
    from hystctl.stages.identify import check_identified

    spec = {"experiment": "osc", "plant": {"kind": "dea_twin"}, "dt": 0.001, "seed": 1,
            "model": {"kind": "identify", "excitation": {"kind": "staircase", "frequency": 0.1},
                      "fit": {"kind": "bouc_wen_oscillator", "direction": "forward"}},
            "controller": {"kind": "oscillator_ff"},
            "reference": {"kind": "sine", "units": "normalized", "amplitude": 0.4,
                          "offset": 0.5, "frequency": 1.0},
            "cycles": 1}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    loaded = load_spec(tmp_path / "s.yaml")
    check_identified(loaded, BoucWenOscillator(form="piezo", c=1e3, k=1e6, alpha=0.3,
                                               beta=0.02, gamma=0.01, d=1.0))
    with pytest.raises(SpecError, match="alpha < 1"):
        check_identified(loaded, BoucWenOscillator(form="piezo", c=1e3, k=1e6, alpha=1.3,
                                                   beta=0.02, gamma=0.01, d=1.0))


def test_stable_on_the_piezo_twin_and_ahead_of_its_static_part():
    """The model identified on the piezo twin by ``experiments/piezo/oscillator_ff.yaml``
    (rounded) on the twin itself at 200 Hz, 10 -> 46 um, from rest: commands inside the
    limits, the error does not grow from cycle to cycle, and it is far below that of the same
    model's hysteresis inverse alone (``d u - h(u) = r``, the mode ignored: its lag)."""
    from hystctl.inverse.bouc_wen_oscillator import _piezo_inputs
    from hystctl.plants.piezo_twin import PiezoTwin

    model = BoucWenOscillator(form="piezo", m=1.0, c=8047.1, k=2.01024e7, alpha=0.3196,
                              beta=0.038108, gamma=0.024549, d=0.95044, substeps=5)
    n, cycles = 50, 8  # 200 Hz at 10 kHz
    t = np.arange(n * cycles) * DT_P
    ramp = np.minimum(t / 0.01, 1.0)  # into the sine from rest over two cycles
    r = ramp * (28.0 - 18.0 * np.cos(2 * np.pi * 200.0 * t))
    twin = PiezoTwin(noise_std=0.0, load_noise_std=0.0)
    exo = {"F": np.zeros(r.size)}
    ctrl = make_controller("oscillator_ff", model=model, dt=DT_P, limits=(-30.0, 150.0))
    # the plain Python loop of both parts: no loop of this pair to compile for one test
    res, _ = simulate_reference(twin, ctrl, r, DT_P, exo=exo)
    u, e = res.inputs["u"], np.abs(res.outputs["y"] - r)
    assert np.all(np.isfinite(u)) and u.min() >= -30.0 and u.max() <= 150.0
    per_cycle = e.reshape(cycles, n).mean(axis=1)
    assert per_cycle[-1] <= 1.1 * per_cycle[3], per_cycle
    u_static = _piezo_inputs(r[1:], model.params(), 0.0)  # aimed at r(k + 1), as the preview
    res_s, _ = simulate_reference(twin, None, None, DT_P,
                        exo={"u": np.append(u_static, u_static[-1]), "F": exo["F"]})
    e_s = np.abs(res_s.outputs["y"] - r)
    assert e[-n:].mean() < 0.5 * e_s[-n:].mean(), (e[-n:].mean(), e_s[-n:].mean())
