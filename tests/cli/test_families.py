"""The families in the loop, in specs and on the command line.

* a ``hysteresis_twin`` whose physics is each family, driven by DIHC from the family's exact
  inverse: the compiled loop against the plain Python loop (1e-12), the tracking exact up to
  the twin's one-sample delay (noise free), a run in chunks equal to one run;
* specs: a family as the twin's physics and as the controller's model (validate, track), a
  reference beyond the model's reach and a model without an inverse refused up front, and the
  DEA twin's identification stage fitting each family;
* ``predict`` and ``invert`` on model files of the families.
"""

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.controllers.combined import Combined
from hystctl.controllers.feedforward import Feedforward
from hystctl.files.modelfile import save_model
from hystctl.loop import simulate, simulate_reference
from hystctl.models import BoucWenModel, GPIModel, PreisachModel
from hystctl.plants import HysteresisTwin

DT = 1e-3


def _rows(K=6, seed=1):
    rng = np.random.default_rng(seed)
    return [list(rng.uniform(0.1, 1.0, i + 1)) for i in range(K)]


MODELS = {
    "preisach": lambda: PreisachModel(weights=_rows(), input_range=(0.0, 10.0), bias=0.3),
    "gpi": lambda: GPIModel(thresholds=np.linspace(0, 4, 6),
                            weights=[0.5, 0.2, 0.15, 0.1, 0.05, 0.05],
                            poly=[0.0, 0.01, -0.001], bias=1.0, input_range=(0.0, 10.0)),
    "bouc_wen": lambda: BoucWenModel(kx=1.0, kw=-0.3, rho=0.8, sigma=0.7, n=1.5, bias=0.2,
                                     substeps=2),
}


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _reference(model, n=2500):
    y0, y1 = model.predict(np.array([0.0, 10.0]))[0]
    t = np.arange(n) * DT
    return y0 + (0.2 + 0.6 * (0.5 - 0.5 * np.cos(2 * np.pi * 1.3 * t))) * (y1 - y0)


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_feedforward_from_the_inverse_compiled_and_python(kind):
    model = MODELS[kind]()
    twin = HysteresisTwin(model=model, u_min=0.0, u_max=10.0)
    r = _reference(model)
    ff = Feedforward(model=model, dt=DT, limits=(0.0, 10.0))
    res, _ = simulate(twin, ff, r, DT)
    ref, _ = simulate_reference(twin, ff, r, DT)
    assert res.path == "compiled" and ref.path.startswith("python")
    assert np.max(np.abs(res.y - ref.y)) < 1e-12 and np.max(np.abs(res.u - ref.u)) < 1e-12
    # the exact inverse: y(k+1) = r(k) (the twin measures before u(k) acts)
    assert np.max(np.abs(res.y[1:] - r[:-1])) < 1e-9
    # the loop continued in two chunks is the same run
    a, st = simulate(twin, ff, r[:1234], DT)
    b, _ = simulate(twin, ff, r[1234:], DT, state=st)
    assert np.array_equal(np.concatenate([a.y, b.y]), res.y)
    # DIHC + PI and an inverse-direction model evaluated on the reference (its own step)
    comb = Combined(model=model, dt=DT, limits=(0.0, 10.0), kp=0.1, ki=2.0)
    c1, _ = simulate(twin, comb, r, DT)
    c2, _ = simulate_reference(twin, comb, r, DT)
    assert np.max(np.abs(c1.u - c2.u)) < 1e-12
    inv_dir = model.copy(direction="inverse")
    e1, _ = simulate(twin, Feedforward(model=inv_dir, dt=DT, limits=(0.0, 10.0)), r * 0.5, DT)
    e2, _ = simulate_reference(twin, Feedforward(model=inv_dir, dt=DT, limits=(0.0, 10.0)),
                               r * 0.5, DT)
    assert e1.path == "compiled" and np.max(np.abs(e1.u - e2.u)) < 1e-12


def test_feedforward_refuses_a_model_without_inverse():
    from hystctl.errors import NotInvertibleError

    ideal = PreisachModel(weights=_rows(), input_range=(0.0, 10.0), transition=0.0)
    with pytest.raises(NotInvertibleError, match="feedforward.model: preisach: .*ideal relays"):
        Feedforward(model=ideal, dt=DT, limits=(0.0, 10.0))


def _spec(tmp_path, model: dict, reference: dict, **extra):
    spec = {
        "experiment": "fam",
        "plant": {"kind": "hysteresis_twin",
                  "params": {"model": model, "u_min": 0.0, "u_max": 10.0, "noise_std": 0.0}},
        "dt": DT,
        "model": model,
        "controller": {"kind": "feedforward"},
        "reference": {"kind": "sine", "units": "um", "frequency": 1.0,
                      "phase": -1.5707963267948966, **reference},
        "cycles": 2,
        **extra,
    }
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(spec, sort_keys=False))
    return p


def test_spec_family_as_physics_and_as_feedforward(tmp_path):
    m = MODELS["preisach"]()
    d = m.to_dict()
    y0, y1 = m.predict(np.array([0.0, 10.0]))[0]
    mid, amp = 0.5 * (y0 + y1), 0.3 * (y1 - y0)
    spec = _spec(tmp_path, d, {"amplitude": float(amp), "offset": float(mid)})
    res = run("validate", spec)
    assert res.exit_code == 0, res.output
    res = run("track", spec, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    # exact inverse, noise free: only the twin's one-sample delay remains (1 Hz, 1 ms)
    assert summary["status"].tolist() == ["COMPLETED"]
    assert summary["e_rms_pct"].iloc[0] < 0.5
    # beyond the model's reach, and a model without an inverse: refused before running
    far = _spec(tmp_path, d, {"amplitude": float(2 * (y1 - y0)), "offset": float(mid)})
    res = run("validate", far)
    assert res.exit_code == 2 and "beyond" not in res.output
    assert "the model reaches only" in res.output
    ideal = _spec(tmp_path, {**d, "transition": 0.0}, {"amplitude": float(amp),
                                                      "offset": float(mid)})
    res = run("validate", ideal)
    assert res.exit_code == 2 and "ideal relays" in res.output


def test_dea_identification_stage_fits_a_family(tmp_path):
    # one family here (each new pair of parts compiles its loop once, seconds); the others
    # share the identification path (identify.fit) and the feedforward steps tested above
    kind, options, limit = "preisach", {"n_levels": 10}, 6.0
    spec = {
        "experiment": f"dea-{kind}",
        "plant": {"kind": "dea_twin"},
        "seed": 3,
        "dt": DT,
        "model": {"kind": "identify",
                  "excitation": {"kind": "staircase", "frequency": 0.25},
                  "fit": {"kind": kind, "direction": "forward", "options": options}},
        "controller": {"kind": "feedforward"},
        "reference": {"kind": "sine", "units": "normalized", "amplitude": 0.3, "offset": 0.5,
                      "frequency": 0.5, "phase": -1.5707963267948966},
        "cycles": 2,
    }
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(spec, sort_keys=False))
    res = run("track", p, "--out", tmp_path / "out", "--quiet")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert summary["status"].tolist() == ["COMPLETED"]
    # the DEA twin has creep and a mode the rate-independent families do not model: a
    # feedforward-only error of a few percent, as the MPIM's (docs/twin.md)
    assert summary["e_rms_pct"].iloc[0] < limit


def test_predict_and_invert_model_files(tmp_path):
    u = np.concatenate([np.linspace(0, 10, 300), np.linspace(10, 2, 200)])
    pd.DataFrame({"u": u}).to_csv(tmp_path / "u.csv", index=False)
    for kind, make in MODELS.items():
        m = make()
        save_model(m, tmp_path / f"{kind}.yaml")
        res = run("predict", tmp_path / f"{kind}.yaml", "--data", tmp_path / "u.csv", "--input",
                  "u", "--out", tmp_path / f"{kind}_pred.csv")
        assert res.exit_code == 0, res.output
        pred = pd.read_csv(tmp_path / f"{kind}_pred.csv")
        np.testing.assert_allclose(pred["y_pred"], m.predict(u)[0], rtol=0, atol=1e-12)
        res = run("invert", tmp_path / f"{kind}.yaml", "--out", tmp_path / f"{kind}_inv.yaml")
        assert res.exit_code == 0, res.output
        pd.DataFrame({"y": m.predict(u)[0]}).to_csv(tmp_path / "y.csv", index=False)
        res = run("predict", tmp_path / f"{kind}_inv.yaml", "--data", tmp_path / "y.csv",
                  "--input", "y", "--out", tmp_path / f"{kind}_back.csv")
        assert res.exit_code == 0, res.output
        back = pd.read_csv(tmp_path / f"{kind}_back.csv")["u_pred"].to_numpy()
        assert np.max(np.abs(back - u)) < 1e-9
    ideal = PreisachModel(weights=_rows(), input_range=(0.0, 10.0), transition=0.0)
    save_model(ideal, tmp_path / "ideal.yaml")
    res = run("invert", tmp_path / "ideal.yaml", "--out", tmp_path / "ideal_inv.yaml")
    assert res.exit_code == 2 and "ideal relays" in res.output and "cannot invert" in res.output
    assert not (tmp_path / "ideal_inv.yaml").exists()


def test_identify_cli_fits_and_writes_each_family(tmp_path):
    u = np.concatenate([np.linspace(0, 10, 400), np.linspace(10, 1, 300),
                        np.linspace(1, 7, 200), np.linspace(7, 3, 150), np.linspace(3, 10, 250)])
    for kind, make in MODELS.items():
        m = make()
        pd.DataFrame({"u": u, "y": m.predict(u)[0]}).to_csv(tmp_path / "d.csv", index=False)
        extra = {"preisach": ["--operators", "6"], "bouc_wen": [],
                 "gpi": ["--thresholds", "0,0.8,1.6,2.4,3.2,4"]}[kind]
        out = tmp_path / f"{kind}.yaml"
        res = run("identify", "--data", tmp_path / "d.csv", "--input", "u", "--output", "y",
                  "--model", kind, *extra, "--out", out)
        assert res.exit_code == 0, res.output
        fitted = yaml.safe_load(out.read_text())
        # the model's own structure: recovered to rounding (Bouc-Wen: up to its substeps)
        assert fitted["kind"] == kind and fitted["fit"]["rms_pct"] < 1e-3, fitted["fit"]
    res = run("identify", "--data", tmp_path / "d.csv", "--input", "u", "--output", "y",
              "--model", "preisach", "--operators", "900", "--out", tmp_path / "fine.yaml")
    assert res.exit_code == 2 and "too fine" in res.output and "<= n_levels <=" in res.output
    assert not (tmp_path / "fine.yaml").exists()


def test_twin_with_pi_physics_is_the_pi_model():
    # a PI model (with input and output offsets) runs through the generalized PI update
    from hystctl.models import PIModel

    pi = PIModel(thresholds=[0.0, 1.0, 2.5], weights=[0.6, 0.3, 0.2], bias=0.4, input_bias=0.7)
    twin = HysteresisTwin(model=pi, u_min=0.0, u_max=10.0)
    u = np.concatenate([np.linspace(0, 10, 300), np.linspace(10, 3, 200), np.linspace(3, 8, 100)])
    y, _ = twin.respond(u, DT)
    s0 = pi.initial_state(0.0, "zero")
    _, s_rest = pi.predict(np.array([0.0]), state=s0)  # the twin rests at u_min first
    expect, _ = pi.predict(u, state=s_rest)
    np.testing.assert_allclose(y[1:], expect[:-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_fit_takes_a_warm_up_and_the_input_state(kind):
    from support.reference import reversal_input

    from hystctl.errors import InputError
    from hystctl.identify import fit

    m = MODELS[kind]()
    u = reversal_input(6, 0.0, 10.0, n_reversals=80, per_unit=20.0, start=5.0)
    y, _ = m.predict(u, state=m.initial_state(u[0], "input"))  # a record starting mid-range
    opts = {"preisach": {"n_levels": 6, "input_range": (0.0, 10.0)},
            "gpi": {"degree": 3}, "bouc_wen": {"substeps": 2}}[kind]
    kw = {"thresholds": m.thresholds} if kind == "gpi" else {}
    res = fit(kind, u, y, warmup=150, initial_state="input", options=opts, **kw)
    assert res.warmup == 150 and res.n_samples == u.size - 150
    assert res.initial_state == "input" and res.rms_pct < 1e-6
    y_hat, _ = res.model_.predict(u, state=res.state_)
    assert np.max(np.abs(y_hat - y)) < 1e-6 * np.ptp(y)
    with pytest.raises(InputError, match="does not estimate"):
        fit(kind, u, y, initial_state="estimate", options=opts, **kw)
