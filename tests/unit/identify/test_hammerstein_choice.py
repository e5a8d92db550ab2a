"""The Hammerstein model's static kind and input delay chosen on training recordings.

Reference: planted recordings of a modified PI (a cubic input term: no PI has its loops)
followed by a first-order lag behind a delay of three samples. Over two training
recordings the static kind and the delay are chosen by default (``static: auto``,
``nk: auto``): the planted kind and delay, on the last training recording, and the model
predicts a recording at five times the slower rate better than an explicit PI with one
sample of delay fitted on the same data (which is kept as given).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from hystctl.errors import InputError
from hystctl.identify import compare
from hystctl.identify.compare import compare_recordings
from hystctl.identify.recordings import Recording
from hystctl.models import MPIM

DT = 1e-3
STATIC = MPIM(thresholds=np.array([0.0, 10.0, 20.0]), weights=[0.0, 0.2, 0.1],
              poly=[-4e-5, 0.9, 1.0])
POLE = np.exp(-DT / 0.01)
NK = 3


def _rec(f, periods, seed, warmup=0):
    t = np.arange(int(round(periods / f / DT))) * DT
    u = 50.0 - 45.0 * np.cos(2 * np.pi * f * t)
    w, _ = STATIC.predict(u)
    y = lfilter([0.0] * NK + [1.0 - POLE], [1.0, -POLE], w)
    y = y + 1e-3 * np.random.default_rng(seed).standard_normal(t.size)
    return Recording(u, y, DT, warmup, "zero", f"{f:g} Hz")


def test_static_kind_and_delay_chosen_on_the_last_training_recording():
    train = [_rec(1.0, 2, 1, warmup=100), _rec(2.0, 3, 2, warmup=100)]
    held = [_rec(5.0, 4, 3, warmup=200)]
    # over two recordings the static kind and the delay are chosen by default
    c = compare_recordings(["hammerstein"], train, held, dt=DT,
                           options={"hammerstein": {"dynamics": "arx:1,1"}})
    h = c.best
    assert h.kind == "hammerstein" and h.model_.static.kind == "mpim"
    assert np.flatnonzero(h.model_.b)[0] == NK  # b starts with nk zeros
    np.testing.assert_allclose(h.model_.a, [1.0, -POLE], atol=2e-3)
    assert "static mpim, delay 3 sample(s) and arx:1,1 chosen among 18" in h.note
    # an explicit static kind and delay are kept
    plain = compare_recordings(["hammerstein"], train, held, dt=DT, options={
        "hammerstein": {"dynamics": "arx:1,1", "static": "pi", "nk": 1}}).best
    assert plain.model_.static.kind == "pi" and np.flatnonzero(plain.model_.b)[0] == 1
    assert "chosen among" not in plain.note
    assert h.held["rms_pct"] < 0.25 * plain.held["rms_pct"]


def test_auto_needs_recordings_at_several_rates():
    r = _rec(2.0, 3, 1)
    with pytest.raises(InputError, match="give two or more --data recordings at different"):
        compare(["hammerstein"], r.u, r.y, dt=DT, validate=(r.u, r.y),
                options={"hammerstein": {"static": "auto"}})


@pytest.mark.parametrize(("opts", "needle"), [
    ({"static": "preisach"}, "hammerstein.static: 'preisach'; valid: pi, mpim, rdpi, auto"),
    ({"nk": -1}, "hammerstein.nk: the delay must be an integer >= 0 samples or auto"),
    ({"nk": "soon"}, "hammerstein.nk: the delay must be an integer >= 0 samples or auto"),
])
def test_bad_choices(opts, needle):
    r = _rec(2.0, 3, 1)
    with pytest.raises(InputError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        compare(["hammerstein"], r.u, r.y, dt=DT, validate=(r.u, r.y),
                options={"hammerstein": opts})


def test_cli_compare_says_what_was_chosen_and_on_what(tmp_path):
    import pandas as pd
    from typer.testing import CliRunner

    from hystctl.cli import app

    files = []
    for j, (f, periods) in enumerate(((1.0, 2), (2.0, 3), (5.0, 4))):
        r = _rec(f, periods, j + 1)
        files.append(str(tmp_path / f"r{j}.csv"))
        pd.DataFrame({"t": np.arange(r.u.size) * DT, "u": r.u, "y": r.y}).to_csv(
            files[-1], index=False)
    res = CliRunner().invoke(app, [
        "compare", "--data", files[0], "--data", files[1], "--validate", files[2], "--input",
        "u", "--output", "y", "--time", "t", "--warmup", "0.1", "--models", "hammerstein",
        "--set", "hammerstein.dynamics=arx:1,1"])
    assert res.exit_code == 0, res.output
    out = " ".join(res.output.split())
    assert "hammerstein: static mpim, delay 3 sample(s) and arx:1,1 chosen among 18" in out
    assert "on the last training recording" in out
