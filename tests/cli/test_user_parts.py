"""A user's own plant and controller (``kind: python``) through validate and track, two plant
inputs (a commanded voltage and a load from the spec), and overrides that are never bypassed.

The reference for every sample is this file's own loop over the same classes, stepped by hand.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hystctl.cli import app
from hystctl.controllers import Feedforward, make_controller
from hystctl.loop import PartialRun, simulate
from hystctl.models import TABLE_I
from hystctl.plants import DEATwin

DT = 1e-3

USER_MODULE = textwrap.dedent('''
    """A user's parts, written as docs/parts.md shows."""
    from dataclasses import dataclass

    import numpy as np

    from hystctl.controllers import Controller
    from hystctl.models import Signal
    from hystctl.plants import Plant


    @dataclass
    class Stage(Plant):
        """First-order stage driven by a voltage u and pushed back by a load F."""
        inputs = (Signal("u", "V"), Signal("F", "N"))
        outputs = (Signal("y", "um"),)
        kind = "stage"

        gain: float = 2.0          # um / V
        compliance: float = 0.05   # um / N
        tau: float = 0.02          # s
        fail_at: float = float("inf")  # raise once the output passes this (um)

        @property
        def input_limits(self):
            return {"u": (0.0, 10.0), "F": (-20.0, 20.0)}

        def initial_state(self):
            return np.zeros(1)

        def output(self, state, noise):
            if state[0] > self.fail_at:
                raise RuntimeError("stage overheated")
            return np.array([state[0]])

        def update(self, u, state, dt):
            a = np.exp(-dt / self.tau)
            target = self.gain * u[0] - self.compliance * u[1]
            return np.array([a * state[0] + (1.0 - a) * target])


    @dataclass
    class PI(Controller):
        """A PI controller in physical units (V per um)."""
        kp: float = 0.5
        ki: float = 20.0

        def initial_state(self):
            return np.zeros(1)

        def step(self, r, y, state):
            e = r - y
            i = state[0] + self.ki * self.dt * e
            u = min(max(self.kp * e + i, self.limits[0]), self.limits[1])
            return u, np.array([i])


    class NotAPlant:
        pass
''')

SPEC = textwrap.dedent("""\
    experiment: user-parts
    plant: {kind: python, target: "userparts:Stage", params: {gain: 2.5}}
    controller: {kind: python, target: "userparts:PI", name: mypi, params: {kp: 0.3}}
    reference: {kind: sine, amplitude: 4.0, offset: 10.0, frequency: 2.0}
    inputs:
      F: {kind: sine, amplitude: 15.0, offset: 0.0, frequency: 0.5}
    dt: 0.001
    cycles: 4
    chunk: 0.7
    score: {cycles: last}
    """)


@pytest.fixture()
def user(tmp_path, monkeypatch):
    (tmp_path / "userparts.py").write_text(USER_MODULE, encoding="utf-8")
    (tmp_path / "spec.yaml").write_text(SPEC, encoding="utf-8")
    # imported from the spec's folder (not on sys.path): the spec's own folder is searched
    monkeypatch.syspath_prepend(str(tmp_path / "nowhere"))
    yield tmp_path
    import sys

    sys.modules.pop("userparts", None)


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)


def by_hand(mod, n):
    """The same classes, stepped by this test's own loop (no hystctl loop)."""
    plant = mod.Stage(gain=2.5)
    ctrl = mod.PI(kp=0.3, dt=DT, limits=(0.0, 10.0))
    cs = ctrl.initial_state()
    t = np.arange(n) * DT
    r = 10.0 + 4.0 * np.sin(2 * np.pi * 2.0 * t - np.pi / 2)
    f = 15.0 * np.sin(2 * np.pi * 0.5 * t - np.pi / 2)
    x = plant.initial_state()
    u = np.empty(n)
    y = np.empty(n)
    for k in range(n):
        y[k] = plant.output(x, np.zeros(0))[0]
        u[k], cs = ctrl.step(r[k], y[k], cs)
        x = plant.update(np.array([u[k], f[k]]), x, DT)
    return t, r, u, f, y


def test_user_classes_validate_and_track_as_stepped_by_hand(user):
    res = cli("validate", user / "spec.yaml")
    assert res.exit_code == 0, res.output
    assert "OK: experiment user-parts: 1 run(s); controllers mypi" in res.output
    out = user / "out"
    res = cli("track", user / "spec.yaml", "--out", out, "--jobs", "1", "--quiet")
    assert res.exit_code == 0, res.output
    import userparts

    data = pd.read_csv(out / "000" / "data.csv")
    assert list(data.columns) == ["t", "r", "u", "F", "y"]
    t, r, u, f, y = by_hand(userparts, 2000)
    np.testing.assert_allclose(data["t"], t, atol=1e-9)
    np.testing.assert_allclose(data["r"], r, atol=1e-9)
    np.testing.assert_allclose(data["u"], u, atol=1e-9)
    np.testing.assert_allclose(data["F"], f, atol=1e-9)
    np.testing.assert_allclose(data["y"], y, atol=1e-9)
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "COMPLETED" and meta["loop"].startswith("python")
    assert meta["dt"] == 0.001
    summary = pd.read_csv(out / "summary.csv")
    last = t >= 1.5
    e = r[last] - y[last]
    want = 100 * np.sqrt(np.mean(e**2)) / np.ptp(r[last])
    assert summary["e_rms_pct"][0] == pytest.approx(want, abs=5e-5)
    assert summary["controller"][0] == "mypi"


def test_parallel_workers_import_the_users_module(user):
    text = SPEC + "sweep:\n  controller.params.kp: [0.2, 0.3]\n"
    (user / "spec.yaml").write_text(text, encoding="utf-8")
    res = cli("track", user / "spec.yaml", "--out", user / "out", "--jobs", "2", "--quiet")
    assert res.exit_code == 0, res.output
    import userparts

    data = pd.read_csv(user / "out" / "001-kp=0.3" / "data.csv")
    np.testing.assert_allclose(data["y"], by_hand(userparts, 2000)[4], atol=1e-9)


@pytest.mark.parametrize(
    ("plant", "expect"),
    [
        ('{kind: python, target: "nosuchmod:Stage"}', "plant.target: cannot import 'nosuchmod'"),
        ('{kind: python, target: "userparts:NotAPlant"}',
         "is not a subclass of hystctl.plants.base.Plant"),
        ('{kind: python, target: "userparts:Nope"}', "module 'userparts' has no 'Nope'"),
        ('{kind: python, target: "userparts"}', "is not of the form 'package.module:Class'"),
        ('{kind: python, target: "userparts:Stage", params: {gains: 2.5}}',
         "plant.params: unknown parameter(s) gains of python; valid: gain, compliance"),
    ],
)
def test_bad_python_targets_are_refused_up_front(user, plant, expect):
    line = SPEC.splitlines()[1]
    (user / "spec.yaml").write_text(SPEC.replace(line, f"plant: {plant}"), encoding="utf-8")
    for command in ("validate", "track"):  # validate imports user code only when asked
        res = cli(command, user / "spec.yaml",
                  *(["--import-user-code"] if command == "validate" else []))
        assert res.exit_code == 2, res.output
        assert expect in res.output, res.output
        assert f"{user / 'spec.yaml'}:2" in res.output
        assert "Traceback" not in res.output
    assert not (user / "out").exists()


def test_unknown_kind_lists_python_and_missing_target(user):
    (user / "spec.yaml").write_text(SPEC.replace("kind: python, target", "kind: pythn, target"),
                                    encoding="utf-8")
    res = cli("validate", user / "spec.yaml")
    assert res.exit_code == 2
    assert ("plant.kind: unknown kind 'pythn'; valid kinds: dea_twin, piezo_twin, "
            "hysteresis_twin, oscillator_twin, replay, rig, python (target:") in res.output
    (user / "spec.yaml").write_text(SPEC.replace(', target: "userparts:Stage"', ""),
                                    encoding="utf-8")
    res = cli("validate", user / "spec.yaml")
    assert res.exit_code == 2 and "give target:" in res.output


def test_a_load_on_a_commanded_input_or_a_missing_input_is_refused(user):
    text = SPEC.replace("  F: {kind: sine", "  u: {kind: sine")
    (user / "spec.yaml").write_text(text, encoding="utf-8")
    res = cli("validate", user / "spec.yaml", "--import-user-code")
    assert res.exit_code == 2 and "inputs.u: the controller commands it" in res.output
    text = SPEC.replace("  F: {kind: sine", "  G: {kind: sine")
    (user / "spec.yaml").write_text(text, encoding="utf-8")
    res = cli("validate", user / "spec.yaml", "--import-user-code")
    assert res.exit_code == 2 and "has no input 'G'; its inputs: u, F" in res.output
    text = SPEC.replace("amplitude: 15.0", "amplitude: 25.0")
    (user / "spec.yaml").write_text(text, encoding="utf-8")
    res = cli("validate", user / "spec.yaml", "--import-user-code")
    assert res.exit_code == 2 and "outside the plant's range [-20, 20] N" in res.output


def test_a_part_raising_mid_run_fails_the_run_and_keeps_the_samples(user):
    (user / "spec.yaml").write_text(SPEC.replace("{gain: 2.5}", "{gain: 2.5, fail_at: 12.0}"),
                                    encoding="utf-8")
    out = user / "out"
    res = cli("track", user / "spec.yaml", "--out", out, "--jobs", "1", "--quiet")
    assert res.exit_code == 1, res.output
    assert "RuntimeError: stage overheated" in res.output and "Traceback" not in res.output
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["status"] == "FAILED" and "stage overheated" in meta["error"]
    data = pd.read_csv(out / "000" / "data.csv")
    import userparts

    y = by_hand(userparts, 2000)[4]
    first = int(np.argmax(y > 12.0))  # the first sample whose state passed 12 um fails
    assert first > 0
    assert len(data) == meta["samples"] == first  # every sample before it is on disk
    assert f"sample {first} " in meta["error"]
    np.testing.assert_allclose(data["y"], y[:first], atol=1e-9)


# -- overrides of built-in parts are never bypassed ---------------------------------------------
class Offset(Feedforward):
    """A user's DIHC that adds 0.1 kV: its step() must run, not the parent's compiled step."""

    def step(self, r, y, state):
        u, state = super().step(r, y, state)
        return min(u + 0.1, self.limits[1]), state


def test_a_controller_overriding_step_runs_its_own_step():
    twin = DEATwin()
    nz = twin.normalization
    r = nz.y_from_n(0.5 - 0.4 * np.cos(2 * np.pi * np.arange(1500) * DT))
    parent = make_controller("feedforward", model=TABLE_I, normalization=nz)
    child = Offset(model=TABLE_I, normalization=nz)
    a, _ = simulate(twin, parent, r, DT, seed=3)
    b, _ = simulate(twin, child, r, DT, seed=3)
    assert a.path == "compiled" and b.path.startswith("python")
    assert "Offset" in b.path
    np.testing.assert_allclose(b.u, np.minimum(a.u + 0.1, 3.5), atol=1e-12)


class Leaky(DEATwin):
    """A user's twin whose update leaks 1 % of the creep state: its Python step must run."""

    def update(self, u, state, dt):
        s = super().update(u, state, dt)
        s[0] *= 0.99
        return s


def test_a_plant_overriding_update_runs_its_own_step():
    nz = DEATwin().normalization
    c = make_controller("pi", normalization=nz)
    r = nz.y_from_n(np.full(300, 0.5))
    a, _ = simulate(DEATwin(), c, r, DT, seed=1)
    b, _ = simulate(Leaky(), c, r, DT, seed=1)
    assert a.path == "compiled" and b.path.startswith("python") and "Leaky" in b.path
    assert np.abs(a.y - b.y).max() > 1e-6


def test_partial_run_carries_the_samples():
    class Boom(DEATwin):
        def output(self, state, noise):
            if state[1] > 0.3:
                raise FloatingPointError("boom")
            return super().output(state, noise)

    nz = DEATwin().normalization
    c = make_controller("none", normalization=nz)
    with pytest.raises(PartialRun) as info:
        simulate(Boom(), c, nz.y_from_n(np.full(2000, 0.6)), DT)
    part = info.value.result
    assert 0 < len(part) < 2000 and info.value.state.k == len(part)
    assert "boom" in str(info.value) and f"sample {len(part)}" in str(info.value)
