"""compare gives one honest ranking: hysteresis + dynamics and RDPI beside the static PI.

Planted answers: recordings of a PI followed by a first-order lag (20 ms), fitted at 2 Hz and
held out at 10 Hz, where the lag matters: the Hammerstein model (PI + ARX) is ranked first and
recommended, at well under half the static PI's held-out error. Recordings of a static PI
whose training record carries a rate-proportional sensor artefact: RDPI fits the artefact
and extrapolates it; the static PI, scored beside it although not named, is recommended,
with a warning.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from hystctl.identify.compare import compare
from hystctl.identify.result import errors
from hystctl.models.pi import PIModel

DT = 1e-3
TRUE = PIModel(thresholds=np.array([0.0, 0.1, 0.2, 0.3]), weights=np.array([1.0, 0.5, 0.3, 0.2]))
POLE = np.exp(-DT / 0.02)  # a 20 ms lag, 8 Hz corner
NOISE = 1e-3


def _record(f, periods, seed, *, lag=True, artefact=0.0):
    t = np.arange(int(round(periods / f / DT))) * DT
    u = 0.5 - 0.5 * np.cos(2 * np.pi * f * t)
    w, _ = TRUE.predict(u)
    y = lfilter([0.0, 1.0 - POLE], [1.0, -POLE], w) if lag else w
    y = y + artefact * np.gradient(u, DT) / (2 * np.pi * f)
    return u, y + NOISE * np.random.default_rng(seed).standard_normal(t.size), w


def test_hysteresis_with_dynamics_is_ranked_first_where_the_lag_matters():
    u, y, _ = _record(2.0, 3, 1)
    uv, yv, wv = _record(10.0, 6, 2)
    # the planted order (auto's choice on the training data: test_hammerstein_recordings)
    c = compare(["pi", "rdpi", "hammerstein"], u, y, dt=DT, validate=(uv, yv), warmup=0.1,
                options={"hammerstein": {"dynamics": "arx:1,1"}})
    by = {x.kind: x for x in c.candidates}
    assert c.best.kind == "hammerstein" and c.recommended is c.best and not c.warnings
    # independent reference: the lag itself is what the static PI misses; the true static
    # part alone (no lag) is off by about as much as the fitted PI
    w0 = int(round(0.1 / DT))
    static_truth = errors(yv[w0:], wv[w0:])["rms_pct"]
    assert by["pi"].held["rms_pct"] > 0.5 * static_truth
    assert by["hammerstein"].held["rms_pct"] < 0.5 * by["pi"].held["rms_pct"]
    assert by["rdpi"].held["rms_pct"] > by["hammerstein"].held["rms_pct"]


def test_a_family_worse_than_the_static_pi_is_never_recommended_silently():
    u, y, _ = _record(2.0, 3, 1, lag=False, artefact=0.05)  # the artefact: training only
    uv, yv, wv = _record(10.0, 6, 2, lag=False)
    c = compare(["rdpi"], u, y, dt=DT, validate=(uv, yv), warmup=0.1)
    assert c.reference is not None and c.reference.kind == "pi"
    assert [x.kind for x in c.candidates if x.status == "ok"][0] == c.best.kind
    assert c.best.held["rms_pct"] > c.reference.held["rms_pct"]
    assert c.recommended is c.reference
    assert len(c.warnings) == 1 and "static pi" in c.warnings[0]
    # the PI recovers the planted static model: its held-out error is near the noise floor
    w0 = int(round(0.1 / DT))
    floor = errors(yv[w0:], wv[w0:])["rms_pct"]
    assert c.reference.held["rms_pct"] < floor + 1.0
    # named among the families, it is ranked, first, and the others are said to be worse
    c2 = compare(["pi", "rdpi"], u, y, dt=DT, validate=(uv, yv), warmup=0.1)
    assert c2.reference is None and c2.best.kind == "pi" and c2.recommended is c2.best
    assert "none of the other families" in c2.warnings[0]
