"""The shipped examples (``examples/``) run as their READMEs say, and give the right numbers.

* ``examples/my_rig``: ``hystctl validate --import-user-code`` and ``hystctl track`` on the
  user's stage and PI. The reference is the closed loop solved by hand: both parts are linear
  while the command stays inside its limits, so after the transient the error is the
  reference through the sensitivity ``S = 1 / (1 + P C)`` plus the load through ``S P_F``,
  evaluated at the two frequencies (derived below from the equations in ``my_rig.py``'s
  docstrings, not from hystctl's loop).
* ``examples/rig``: ``hystctl track spec.yaml`` against a real ``hystctl emulate`` process on
  127.0.0.1 equals ``hystctl track twin.yaml`` (the same experiment on the simulated twin the
  emulator serves, with the same noise) to the rig frames' float32 rounding.

Every subprocess is bounded in time (``support.rigtools``).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from support.rigtools import HYSTCTL, RUN_S, EmulatorProcess

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def hystctl(*args, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``hystctl ARGS`` as a user runs it, from the repository root, bounded in time."""
    if not HYSTCTL.exists():
        pytest.skip("no .venv/bin/hystctl; run `make setup`")
    res = subprocess.run([str(HYSTCTL), *map(str, args)], cwd=cwd, capture_output=True,
                         text=True, timeout=RUN_S)
    assert res.returncode == 0, res.stdout + res.stderr
    return res


# -- examples/my_rig: a user's plant and controller --------------------------------------------
def _my_rig_error(t: np.ndarray, spec: dict) -> np.ndarray:
    """The steady-state tracking error ``e = r - y`` of my_rig's loop at the times ``t`` [s].

    The loop (docs/parts.md, "The loop"): ``y(k)`` is measured, the PI commands
    ``u(k) = kp e(k) + i(k)``, ``i(k) = i(k-1) + ki Ts e(k)``, and the stage advances,
    ``y(k+1) = a y(k) + (1 - a) (g u(k) - c F(k))``, ``a = exp(-Ts / tau)``. In z:

        P(z) = g (1 - a) / (z - a),  P_F(z) = c (1 - a) / (z - a),  C(z) = kp + ki Ts z / (z - 1)

    and ``e = S r + S P_F F`` with ``S = 1 / (1 + P C)``. ``S(1) = 0`` (the integrator), so the
    offsets give no error; each sine ``A sin(w t + phi)`` gives ``A |H| sin(w t + phi + arg H)``
    with ``H`` at ``z = exp(j w Ts)``.
    """
    plant, ctrl, ts = spec["plant"]["params"], spec["controller"]["params"], spec["dt"]
    g, c, tau = plant["gain"], 0.05, 0.02  # compliance, tau: the Stage's defaults (um/N, s)
    kp, ki = ctrl["kp"], 20.0  # ki: the PI's default (1/s)
    a = np.exp(-ts / tau)

    def sens(z):
        return 1.0 / (1.0 + g * (1 - a) / (z - a) * (kp + ki * ts * z / (z - 1)))

    # the closed loop's poles: z^2 - (1 + a) z + a + g (1 - a) (kp (z - 1) + ki Ts z) = 0;
    # inside the unit circle, and their transient gone long before the scored cycle
    poles = np.roots([1.0, -(1 + a) + g * (1 - a) * (kp + ki * ts), a - g * (1 - a) * kp])
    assert np.abs(poles).max() ** 1000 < 1e-15

    def through(h, sig):  # a spec's sine; phase: the spec's default (docs/spec.md)
        w = 2 * np.pi * sig["frequency"]
        hz = h(np.exp(1j * w * ts))
        return sig["amplitude"] * np.imag(hz * np.exp(1j * (w * t + sig.get("phase", -np.pi / 2))))

    load = spec["inputs"]["F"]
    return (through(sens, spec["reference"])
            + through(lambda z: sens(z) * c * (1 - a) / (z - a), load))


def test_my_rig_validates_and_tracks_as_the_analytic_loop(tmp_path):
    folder = EXAMPLES / "my_rig"
    spec_file = folder / "spec.yaml"
    spec = yaml.safe_load(spec_file.read_text())
    # the module beside the spec is what docs/parts.md shows (the spec names its classes)
    assert spec["plant"]["target"] == "my_rig:Stage" and (folder / "my_rig.py").exists()

    res = hystctl("validate", "--import-user-code", spec_file.relative_to(ROOT))
    assert "OK" in res.stdout
    out = tmp_path / "runs"
    hystctl("track", spec_file.relative_to(ROOT), "--out", out, "--quiet")

    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["status"]) == ["COMPLETED"]
    meta = json.loads((out / "000" / "meta.json").read_text())
    assert meta["loop"].startswith("python")  # the user's classes, in the Python loop
    data = pd.read_csv(out / "000" / "data.csv")
    t = data["t"].to_numpy()
    n = len(t)
    assert n == round(spec["cycles"] / spec["reference"]["frequency"] / spec["dt"])
    ref = spec["reference"]
    r = ref["offset"] + ref["amplitude"] * np.sin(2 * np.pi * ref["frequency"] * t - np.pi / 2)
    assert np.max(np.abs(data["r"] - r)) < 1e-8  # data.csv holds 10 significant digits
    lo, hi = (0.0, 10.0)  # the Stage's input_limits["u"] (V): never reached, so it is linear
    assert lo < data["u"].min() and data["u"].max() < hi

    # the scored cycle (the last): every sample's error is the analytic one
    scored = slice(n - round(1 / ref["frequency"] / spec["dt"]), n)
    e = _my_rig_error(t, spec)
    e_run = (data["r"] - data["y"]).to_numpy()
    assert np.max(np.abs(e_run[scored] - e[scored])) < 1e-8  # um; data.csv's rounding
    span = np.ptp(r[scored])
    e_rms = 100 * np.sqrt(np.mean(e[scored] ** 2)) / span  # DEA eq. 6, % of r's range
    e_m = 100 * np.max(np.abs(e[scored])) / span  # eq. 7
    assert meta["score"]["n_samples"] == scored.stop - scored.start
    assert meta["score"]["e_rms_pct"] == pytest.approx(e_rms, rel=1e-7)
    assert meta["score"]["e_m_pct"] == pytest.approx(e_m, rel=1e-7)


# -- examples/rig: a rig served by hystctl emulate on loopback ---------------------------------
def test_the_rig_example_on_an_emulated_rig_equals_the_twin(tmp_path):
    folder = EXAMPLES / "rig"
    rig_spec = yaml.safe_load((folder / "spec.yaml").read_text())
    twin_spec = yaml.safe_load((folder / "twin.yaml").read_text())
    # twin.yaml is spec.yaml with the twin in place of the rig, nothing else
    assert {k: v for k, v in rig_spec.items() if k != "plant"} == \
        {k: v for k, v in twin_spec.items() if k != "plant"}
    assert rig_spec["plant"]["kind"] == "rig" and twin_spec["plant"] == {"kind": "dea_twin"}
    url = rig_spec["plant"]["params"]["url"]
    assert url.startswith("socket://127.0.0.1:")

    hystctl("validate", (folder / "spec.yaml").relative_to(ROOT))  # without opening the port
    # the README's `hystctl emulate --plant dea_twin --port 5555`, on a free port here (a
    # fixed port may be taken on a shared machine): the spec is copied with that port
    emu = EmulatorProcess("--plant", "dea_twin")
    try:
        spec = tmp_path / "spec.yaml"
        spec.write_text((folder / "spec.yaml").read_text().replace(url, emu.wait_ready()))
        hystctl("track", spec, "--out", tmp_path / "rig", "--quiet")
    finally:
        emu.stop()
    hystctl("track", (folder / "twin.yaml").relative_to(ROOT), "--out", tmp_path / "twin",
            "--quiet")

    rig = pd.read_csv(tmp_path / "rig" / "summary.csv")
    twin = pd.read_csv(tmp_path / "twin" / "summary.csv")
    assert list(rig["status"]) == list(twin["status"]) == ["COMPLETED"]
    meta = json.loads((tmp_path / "rig" / "000" / "meta.json").read_text())
    assert meta["loop"].startswith("paced") and meta["timing"]["lost_samples"] == 0
    a = pd.read_csv(tmp_path / "twin" / "000" / "data.csv")
    b = pd.read_csv(tmp_path / "rig" / "000" / "data.csv")
    assert len(a) == len(b) == 2000
    # the same compiled plant, the same noise: the frames' float32 rounding is all that
    # differs (1e-7 of the values), far inside the sensor noise (0.05 % of 5 mm)
    assert np.max(np.abs(a["y"] - b["y"])) < 1e-5  # mm
    assert np.max(np.abs(a["u"] - b["u"])) < 1e-5  # kV
    for col in ("e_rms_pct", "e_m_pct"):
        assert rig[col][0] == pytest.approx(twin[col][0], abs=1e-3), col
