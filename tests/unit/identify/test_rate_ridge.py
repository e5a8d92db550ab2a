"""RDPI rate slopes over several recordings, shrunk by leave-one-recording-out prediction.

References: planted RDPI parameters (a genuinely rate-dependent model is left alone), and the
static PI fitted on the same recordings with the same thresholds (rate terms that only fit a
static misfit are dropped, so the RDPI predicts a recording at five times the rate exactly as
the PI does, where the plain fit extrapolates its slopes).
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.errors import InputError
from hystctl.identify import Recording, fit_recordings, predict
from hystctl.models import MPIM, RDPIModel

DT = 1e-3
R = np.array([0.0, 8.0, 16.0, 24.0, 32.0])
PLANTED = RDPIModel(thresholds=R, weights=[0.9, 0.15, 0.12, -0.08, 0.3],
                    slopes=[2e-4, -1e-4, 5e-5, 1e-4, -2e-5], bias=1.5)

#: a static model that is not PI-shaped (a cubic term) and has no rate dependence at all
STATIC = MPIM(thresholds=np.array([0.0, 10.0, 20.0]), weights=[0.0, 0.2, 0.1],
              poly=[-4e-5, 0.9, 1.0])


def _drive(f: float, n: int, phase: float = 0.0) -> np.ndarray:
    t = np.arange(n) * DT
    return 45.0 + 40.0 * (0.6 + 0.4 * np.cos(2 * np.pi * t / (n * DT))) * np.sin(
        2 * np.pi * f * t + phase)


def _recordings(model, freqs, n=2000, warmup=400):
    """Each recording of ``model`` from its own zero state, a warm-up not fitted."""
    out = []
    for j, f in enumerate(freqs):
        u = _drive(f, n, phase=0.3 * j)
        y, _ = model.predict(u, dt=DT)
        out.append(Recording(u, y, DT, warmup, "zero", f"{f:g} Hz"))
    return out


def test_planted_rate_dependence_is_kept():
    res = fit_recordings("rdpi", _recordings(PLANTED, (1.0, 4.0)), thresholds=R)
    np.testing.assert_allclose(res.model_.slopes, PLANTED.slopes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.model_.weights, PLANTED.weights, rtol=0, atol=1e-10)
    assert "unpenalized" in res.notes


def test_slopes_that_fit_a_static_misfit_are_dropped():
    train, held = _recordings(STATIC, (1.0, 2.5)), _recordings(STATIC, (12.5,))[0]

    def held_out(res):
        return predict(res.model_, held.u, held.y, dt=DT, warmup=held.warmup).errors["rms_pct"]

    plain = fit_recordings("rdpi", train, thresholds=R, rate_ridge="none")
    auto = fit_recordings("rdpi", train, thresholds=R)
    pi = fit_recordings("pi", train, thresholds=R)
    # the plain fit's slopes lower its in-sample error and are extrapolated 5x held out
    assert plain.rms_pct < pi.rms_pct and held_out(plain) > 1.5 * held_out(pi)
    # shrunk to zero, the RDPI is the static PI with the same thresholds
    assert np.all(auto.model_.slopes == 0.0)
    np.testing.assert_allclose(auto.model_.weights, pi.model_.weights, rtol=0, atol=1e-9)
    assert held_out(auto) == pytest.approx(held_out(pi), rel=1e-9)
    assert "slopes zero" in auto.notes


def test_rate_ridge_choice_is_checked():
    with pytest.raises(InputError, match="rate_ridge: .gcv. is not valid; use auto"):
        fit_recordings("rdpi", _recordings(PLANTED, (1.0, 4.0)), thresholds=R,
                       rate_ridge="gcv")


def test_compare_says_when_the_rates_are_extrapolated():
    """Recommended on held-out data five times faster than its training data, an RDPI is
    said to extrapolate its slopes there (planted rate dependence: it predicts them)."""
    from hystctl.identify.compare import compare_recordings

    train = _recordings(PLANTED, (1.0, 2.5))
    fast = compare_recordings(["rdpi"], train, _recordings(PLANTED, (12.5,)), dt=DT)
    assert fast.recommended.kind == "rdpi"
    (w,) = [w for w in fast.warnings if w.startswith("rdpi: the held-out input moves up to")]
    ratio = float(w.split("up to ")[1].split("x")[0])
    assert 4.5 < ratio < 5.5  # 12.5 Hz against 2.5 Hz, the same envelope
    same = compare_recordings(["rdpi"], train, _recordings(PLANTED, (2.0,)), dt=DT)
    assert same.recommended.kind == "rdpi" and not same.warnings
