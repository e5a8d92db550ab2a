"""Inverse of a Hammerstein model for feedforward: the dynamics inverted with preview, then
the hysteresis.

For a desired output ``r`` the Hammerstein model ``y = B/A [H[u]]``
(:mod:`hystctl.models.hammerstein`) is inverted in two steps:

1. **the dynamics**, ``w_d = (A/B) r``, *non-causally*: over one period of a periodic
   reference, harmonic by harmonic, ``W_k = R_k / G(e^{j w_k})`` (:func:`numpy.fft.rfft`,
   :func:`scipy.signal.freqz`), which is the stable inverse whatever the zeros of ``B`` (a
   zero outside the unit circle, as the sampling zero near -1 often is, makes the causal
   inverse ``A/B`` unstable; the periodic one needs only ``G(e^{j w_k}) != 0``). The delay
   ``nk`` becomes a preview of ``nk`` samples. Harmonics above ``q_hz`` are dropped (an ideal
   zero-phase low-pass: the inverse's gain grows with frequency beyond the model's band);
2. **the hysteresis**, ``u = H^{-1}[w_d]``, the exact inverse of the static part
   (:func:`hystctl.inverse.invert`), run over ``periods`` periods from the zero state so that
   the last one is in periodic steady state (a rate-independent model's memory is wiped by the
   first period's extremes).
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError
from hystctl.signals.sampling import format_dts, same_dt

__all__ = ["dynamics_inverse_periodic", "hammerstein_feedforward"]


def dynamics_inverse_periodic(r, b, a, *, dt: float, q_hz: float | None = None) -> np.ndarray:
    """``(A/B) r`` for one period ``r`` of a periodic signal (module docstring, step 1).

    Parameters
    ----------
    r : array_like, shape (N,)
        One period of the desired output (model output units).
    b, a : array_like
        ``B`` and ``A`` in ``q^{-1}`` (:func:`scipy.signal.lfilter` convention).
    dt : float
        Sample time in s.
    q_hz : float, optional
        Harmonics above it are dropped (default: none).

    Returns
    -------
    ndarray, shape (N,)
        The input of the dynamics that gives ``r`` in periodic steady state.
    """
    from scipy.signal import freqz

    r = np.asarray(r, dtype=float)
    n = r.size
    k = np.arange(n // 2 + 1)
    _, g = freqz(np.asarray(b, dtype=float), np.asarray(a, dtype=float),
                 worN=2.0 * np.pi * k / n)
    spec = np.fft.rfft(r)
    keep = np.ones(k.size, dtype=bool) if q_hz is None else k / (n * dt) <= q_hz
    small = np.abs(g) <= 1e-12 * np.max(np.abs(g))
    if np.any(small & keep & (np.abs(spec) > 1e-12 * np.max(np.abs(spec)))):
        raise InputError("dynamics inverse: the model's dynamics block a harmonic of the "
                         "reference (G = 0 there); it cannot be reached")
    out = np.zeros_like(spec)
    ok = keep & ~small
    out[ok] = spec[ok] / g[ok]
    return np.fft.irfft(out, n=n)


def hammerstein_feedforward(model, r, *, dt: float, q_hz: float | None = None,
                            periods: int = 3) -> np.ndarray:
    """The input that makes a Hammerstein ``model`` follow one period ``r`` (module doc).

    Parameters
    ----------
    model : HammersteinModel
        Forward direction (input -> output).
    r : array_like, shape (N,)
        One period of the desired output, the model's output units.
    dt : float
        Sample time in s (must be the model's).
    q_hz : float, optional
        Drop the reference's harmonics above it in the dynamics inverse.
    periods : int
        Periods the hysteresis inverse runs over; the last is returned.

    Returns
    -------
    ndarray, shape (N,)
        The feedforward input over one period, the model's input units.
    """
    from hystctl.inverse import invert

    if getattr(model, "kind", None) != "hammerstein":
        raise InputError(f"hammerstein feedforward: expected a model of kind hammerstein, got "
                         f"{getattr(model, 'kind', type(model).__name__)!r}")
    if model.direction != "forward":
        raise InputError("hammerstein feedforward: the model must be forward (input -> output)")
    if not same_dt(dt, model.dt):
        a, b = format_dts(model.dt, dt)
        raise InputError(f"hammerstein feedforward: the model's dynamics are at Ts = "
                         f"{a} s, the loop runs at {b} s")
    w = dynamics_inverse_periodic(r, model.b, model.a, dt=dt, q_hz=q_hz)
    inv = invert(model.static, input_range=(float(w.min()), float(w.max())))
    v, _ = inv.predict(np.tile(w, int(periods)), dt=dt)
    return v[-w.size:]
