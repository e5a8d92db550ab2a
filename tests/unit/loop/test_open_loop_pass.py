"""The run of a controller that does not read the plant's outputs (every command first, then
the plant: :func:`hystctl.loop.compiled.open_loop_for`) against the per-sample loop
(:func:`hystctl.loop.template.run`) on the same pair: the same samples, bit for bit.

The first pass hands the controller NaN outputs, so a controller that says it does not read them
and does would give other (lower-limit) commands here. The per-sample loop is forced by
replacing :func:`hystctl.loop.compiled.loop_for` with one that always returns it.
"""

import numpy as np
import pytest

import hystctl.loop as loop_mod
from hystctl.controllers import make_controller
from hystctl.controllers.crpi_ff import CRPICompensator, CRPISplit
from hystctl.loop import loop_path, simulate
from hystctl.models import MPIM, TABLE_I, CouplingNetwork, CRPIModel, RDPIModel, Signal
from hystctl.noise import NOISE_BLOCK
from hystctl.plants import DEATwin
from hystctl.plants.piezo_twin import PiezoTwin

DT_DEA = 1e-3
DT_PZ = 1e-4
FWD = MPIM(thresholds=[0.0, 0.2, 0.5], weights=[0.6, 0.2, 0.1], poly=[0.05, 0.1, 0.0])


def _crpi_model() -> CRPIModel:
    rng = np.random.default_rng(3)
    h1 = RDPIModel(thresholds=[0, 5, 10, 20, 45], weights=[0.6, 0.15, 0.1, 0.05, 0.02],
                   slopes=[1e-5, -2e-6, 3e-6, 1e-6, -1e-6], bias=0.1)
    h2 = RDPIModel(thresholds=[0, 20, 40], weights=[-0.014, -0.002, 0.001],
                   slopes=[1e-6, 0, 0], input=Signal("F", "N"))
    net = CouplingNetwork(w_in=rng.normal(size=(6, 2)), b_in=rng.normal(size=6),
                          w_out=0.1 * rng.normal(size=6), input_offset=[40, 0],
                          input_scale=[40, 90])
    return CRPIModel(h1=h1, h2=h2, coupling=net)


def _dea_ref(n):
    t = np.arange(n) * DT_DEA
    return 5.0 * (0.5 - 0.4 * np.cos(2 * np.pi * 2.0 * t))


def _pz_ref(n):
    t = np.arange(n) * DT_PZ
    return 20.0 * (1 - np.cos(2 * np.pi * 50.0 * t)) + 2.0 * np.sin(2 * np.pi * 310.0 * t)


def _cases():
    nz = DEATwin().normalization
    ident = TABLE_I.copy(weights=TABLE_I.weights * 0.9)
    lim = {"u": (-30.0, 150.0), "F": (-100.0, 100.0)}
    return {
        "dea-none": (DEATwin, lambda: make_controller("none", normalization=nz), _dea_ref,
                     DT_DEA, False),
        "dea-dihc": (DEATwin, lambda: make_controller("feedforward", model=ident,
                                                      normalization=nz), _dea_ref, DT_DEA,
                     False),
        "dea-exact-inverse": (DEATwin, lambda: make_controller("feedforward", model=FWD,
                                                               normalization=nz),
                              _dea_ref, DT_DEA, False),
        "dea-open-loop": (DEATwin, lambda: None, _dea_ref, DT_DEA, False),
        "dea-combined": (DEATwin, lambda: make_controller("combined", model=ident,
                                                          normalization=nz), _dea_ref,
                         DT_DEA, True),
        "piezo-crpi_split-analytic": (PiezoTwin, lambda: CRPISplit(
            model=_crpi_model(), inverse="analytic", dt=DT_PZ, limits=lim), _pz_ref, DT_PZ,
            False),
        "piezo-crpi_ff": (PiezoTwin, lambda: CRPICompensator(
            model=_crpi_model(), inverse="analytic", dt=DT_PZ, limits=lim), _pz_ref, DT_PZ,
            True),
    }


CASES = _cases()


def _per_sample(monkeypatch):
    real = loop_mod.loop_for

    def always_per_sample(output, update, step, *, reads_outputs=True):
        return real(output, update, step, reads_outputs=True)

    monkeypatch.setattr(loop_mod, "loop_for", always_per_sample)


def _run(plant_cls, make, r, dt, **kw):
    """Two chunks (the second continues the first's state) under a slew limit."""
    plant, ctrl = plant_cls(), make()
    kw = dict(seed=7, slew={"u": 2e4 if plant_cls is DEATwin else 2e6}, **kw)
    if ctrl is None:
        kw["exo"] = {"u": 0.5 + r / 5.0 * 3.0}
        a, st = simulate(plant, None, None, dt, **{**kw, "exo": {"u": kw["exo"]["u"][:700]}})
        b, st = simulate(plant, None, None, dt, state=st,
                         **{**kw, "exo": {"u": kw["exo"]["u"][700:]}})
    else:
        a, st = simulate(plant, ctrl, r[:700], dt, ahead=r[700:], **kw)
        b, st = simulate(plant, ctrl, r[700:], dt, state=st, **kw)
    cols = {name: np.concatenate([getattr(a, name), getattr(b, name)])
            for name in (*plant.input_names, *plant.output_names)}
    return cols, st


@pytest.mark.parametrize("name", list(CASES))
def test_commands_first_gives_the_per_sample_loops_samples(name, monkeypatch):
    plant_cls, make, ref, dt, reads = CASES[name]
    path, _, cc = loop_path(plant_cls(), make(), dt)
    assert path == "compiled"
    assert cc.reads_outputs is reads  # the case runs the loop it is named for
    r = ref(NOISE_BLOCK // 40 + 700)
    fast, st_fast = _run(plant_cls, make, r, dt)
    _per_sample(monkeypatch)
    slow, st_slow = _run(plant_cls, make, r, dt)
    for col in fast:
        assert np.all(np.isfinite(fast[col])), col
        np.testing.assert_array_equal(fast[col], slow[col], err_msg=col)
    np.testing.assert_array_equal(st_fast.plant, st_slow.plant)
    np.testing.assert_array_equal(st_fast.controller, st_slow.controller)
    np.testing.assert_array_equal(st_fast.u_last, st_slow.u_last)
