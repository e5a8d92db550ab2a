"""A model file is accepted wherever a model is: a plant's ``params.model`` too (it had to be
inline), relative to the spec's folder, with a file:line message when it is missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from hystctl.cli import app

ROOT = Path(__file__).resolve().parents[3]
SPEC = """\
experiment: ht
plant: {kind: hysteresis_twin, params: {model: MODEL, u_min: -10, u_max: 60}}
seed: 1
dt: 0.001
drive: {kind: sine, amplitude: 20, offset: 25, frequency: 1.0}
duration: 2.0
"""


def test_a_plants_model_may_be_a_model_file(tmp_path):
    from hystctl.files.modelfile import load_model
    from hystctl.spec.builders import build_plant
    from hystctl.spec.load import load_spec

    runner = CliRunner()
    res = runner.invoke(app, ["identify", "--data", str(ROOT / "data" / "piezo_multiloop.csv"),
                              "--input", "u", "--output", "z", "--model", "pi", "--operators",
                              "6", "--out", str(tmp_path / "pi.yaml"), "--no-figures"])
    assert res.exit_code == 0, res.output
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC.replace("MODEL", "pi.yaml"))
    loaded = load_spec(spec)
    plant = build_plant(loaded.spec.plant, where="s.yaml:2", search=tmp_path)
    # the twin's physics is the file's model: the same output for the same input
    model = load_model(tmp_path / "pi.yaml")
    u = np.linspace(0, 50, 200)
    np.testing.assert_array_equal(plant.model.predict(u)[0], model.predict(u)[0])
    spec.write_text(SPEC.replace("MODEL", "nope.yaml"))
    res = runner.invoke(app, ["validate", str(spec)])
    assert res.exit_code == 2 and "s.yaml:2: plant:" in res.output and "nope.yaml" in res.output
