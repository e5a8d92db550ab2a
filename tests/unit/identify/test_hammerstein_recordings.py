"""A Hammerstein model from several recordings: planted parameters recovered, ranked by compare.

Recordings of a PI followed by a first-order lag (20 ms), each from rest with its own noise:
with the true order and thresholds the fit over the recordings returns the planted pole and
weights; in compare (order chosen on the last training recording, never on the held-out one)
the Hammerstein model ranks first at a higher held-out frequency, where the lag matters.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from hystctl.identify.compare import compare_recordings
from hystctl.identify.hammerstein_recordings import fit_hammerstein_recordings
from hystctl.identify.recordings import Recording
from hystctl.models.pi import PIModel

DT = 1e-3
TRUE = PIModel(thresholds=np.array([0.0, 0.1, 0.2, 0.3]), weights=np.array([1.0, 0.5, 0.3, 0.2]))
POLE = np.exp(-DT / 0.02)


def _rec(f, periods, seed, noise=1e-3, warmup=0):
    t = np.arange(int(round(periods / f / DT))) * DT
    u = 0.5 - 0.5 * np.cos(2 * np.pi * f * t)
    w, _ = TRUE.predict(u)
    y = lfilter([0.0, 1.0 - POLE], [1.0, -POLE], w)
    y = y + noise * np.random.default_rng(seed).standard_normal(t.size)
    return Recording(u, y, DT, warmup, "zero", f"{f:g} Hz")


def test_planted_lag_and_weights_are_recovered_over_recordings():
    recs = [_rec(2.0, 2, 1, noise=0.0), _rec(4.0, 3, 2, noise=0.0, warmup=50)]
    res = fit_hammerstein_recordings("pi", recs, ("arx", 1, 1), thresholds=TRUE.thresholds)
    m = res.model_
    np.testing.assert_allclose(m.a, [1.0, -POLE], atol=1e-8)
    np.testing.assert_allclose(m.static.weights, TRUE.weights, rtol=1e-7)
    assert res.rms_pct < 1e-6 and [r["n"] for r in res.recordings] == [1000, 700]


def test_compare_ranks_the_dynamics_over_recordings():
    train = [_rec(2.0, 2, 1), _rec(4.0, 3, 2)]
    held = [_rec(10.0, 6, 3, warmup=100)]
    c = compare_recordings(["pi", "rdpi", "hammerstein"], train, held, dt=DT,
                           options={"hammerstein": {"static": "pi", "nk": 1}})
    by = {x.kind: x for x in c.candidates}
    assert c.best.kind == "hammerstein" and c.recommended is c.best and not c.warnings
    assert by["hammerstein"].held["rms_pct"] < 0.5 * by["pi"].held["rms_pct"]
    assert "last training recording (4 Hz)" in by["hammerstein"].note


def test_identify_over_recordings_with_dynamics_is_the_same_fit():
    from hystctl.identify.fitrecording import fit_recording

    train = [_rec(2.0, 2, 1), _rec(4.0, 3, 2, warmup=50)]
    held = [_rec(10.0, 6, 3, warmup=100)]
    out = fit_recording("pi", train, validate=held, dynamics="arx:1,1",
                        thresholds=TRUE.thresholds)
    direct = fit_hammerstein_recordings("pi", train, ("arx", 1, 1), thresholds=TRUE.thresholds)
    np.testing.assert_array_equal(out.result.model_.a, direct.model_.a)
    assert out.block["dynamics"] == "arx:1,1" and out.block["static"]["kind"] == "pi"
    assert abs(out.result.model_.a[1] + POLE) < 1e-3  # the planted lag, through the noise
    # held out beside the static PI fitted on the same samples: better, no warning
    v = out.block["validation"]
    assert v["rms_pct"] < 0.5 * v["pi_rms_pct"] and not out.warnings
