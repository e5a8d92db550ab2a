"""``hammerstein_ff`` in a spec with a Hammerstein model file, end to end (validate, track).

The spec check used to refuse every Hammerstein model ("numerical_inverse: unsupported model
kind 'hammerstein'"): the reach of a model is checked on its exact inverse, which a Hammerstein
model has only through its static part (its dynamics have unit static gain).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from typer.testing import CliRunner

from hystctl.cli import app

SPEC = """\
experiment: hff
plant: {kind: dea_twin}
seed: 5
dt: 0.001
model: {kind: file, path: ham.yaml}
controller: {kind: hammerstein_ff}
reference: {kind: sine, units: normalized, amplitude: 0.4, offset: 0.5, frequency: 1.0,
            phase: -1.5707963267948966}
preroll: {ramp: 2.0, hold: 5.0}
duration: 10.0
score: {cycles: last}
"""


def test_hammerstein_feedforward_runs_from_a_model_file_and_compensates(tmp_path):
    from hystctl.files.modelfile import save_model
    from hystctl.identify.hammerstein import fit_hammerstein
    from hystctl.plants import DEATwin
    from hystctl.signals import waveforms

    dt = 1e-3
    plant = DEATwin()
    nz = plant.normalization
    _, one = waveforms.staircase(0.1, dt)
    _, sweep = waveforms.log_sweep(0.1, 8.0, 30.0, dt, amplitude=1.5, offset=2.0)
    u = np.concatenate([one, one, sweep])
    y, _ = plant.respond(u, dt, seed=1)
    ham = fit_hammerstein("mpim", nz.u_to_n(u), nz.y_to_n(y), "arx:2,2", dt=dt,
                          thresholds=[0, 0.1, 0.2, 0.4, 0.9], warmup=one.size)
    save_model(ham.model_, tmp_path / "ham.yaml")
    spec = tmp_path / "hff.yaml"
    spec.write_text(SPEC)
    runner = CliRunner()
    res = runner.invoke(app, ["validate", str(spec)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["track", str(spec), "--out", str(tmp_path / "runs"), "--jobs",
                              "1", "--quiet"])
    assert res.exit_code == 0, res.output
    s = pd.read_csv(tmp_path / "runs" / "summary.csv")
    assert s["status"].tolist() == ["COMPLETED"]
    # a working inverse feedforward: one that fell back to its base (u = u_zero) gives about
    # 29 %, the uncompensated map about 28 %. Measured: 2.59 %, level with the DIHC's 2.59 % at
    # 1 Hz on this twin (Table II's golden); on the earlier twin (6 % creep) it was 1.82 %
    # against DIHC's 2.65 %: its ARX(2,2) misses the creep pole, which is now larger.
    assert s["e_rms_pct"].iloc[0] < 4.0
