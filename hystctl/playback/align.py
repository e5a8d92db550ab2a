"""Time alignment of a measured record with the waveform that was played: the lag.

A scope or a DAQ started before the trigger records the played waveform late by some samples
(the pre-trigger, the generator's and amplifier's delays). :func:`find_lag` finds that lag by
cross-correlation (:func:`scipy.signal.correlate`, lags from
:func:`scipy.signal.correlation_lags`): the record ``x`` (the measured input, or the measured
output) is compared with the reference ``ref`` (the command, or the response the twin
predicted) at every shift at which ``ref`` lies wholly inside ``x`` (mode ``"valid"``: the
record must cover the whole waveform), normalized by the spread of the record's window at
that shift (Pearson's coefficient per shift, the normalized cross-correlation of template
matching: the samples before and after the waveform, an actuator at rest, do not pull the
peak towards them as a plain correlation's would), and the shift with the largest coefficient
is the lag:

.. math:: \\hat\\ell = \\arg\\max_{\\ell \\ge 0} \\rho_\\ell, \\qquad
          \\rho_\\ell = \\frac{\\sum_k (x_{k+\\ell} - \\bar x_\\ell)(r_k - \\bar r)}
          {\\lVert x_{\\ell..\\ell+m} - \\bar x_\\ell \\rVert \\, \\lVert r - \\bar r \\rVert},
          \\qquad x_{k + \\hat\\ell} \\approx r_k

The lag is accepted only when the record and the reference at it are well correlated
(:math:`\\rho` at least ``min_correlation``): a record that is not the response to this
waveform (noise, another channel, a constant) has no lag.
Whole samples only; the lag is reported in samples and in seconds. A waveform that repeats
inside the record (a generator left in continuous mode) has a lag per repetition: play it once
per trigger (burst) and record from before the trigger to after its end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hystctl.errors import InputError

__all__ = ["Alignment", "find_lag", "MIN_CORRELATION"]

#: the least Pearson correlation of record and reference at the lag, by default
MIN_CORRELATION = 0.9


@dataclass(frozen=True)
class Alignment:
    """A lag found by :func:`find_lag`.

    Attributes
    ----------
    lag : int
        Samples the record is late: ``x[k + lag]`` goes with ``ref[k]``.
    correlation : float
        Pearson's coefficient of ``x[lag:lag + len(ref)]`` and ``ref``.
    searched : tuple of int
        The smallest and the largest lag searched.
    """

    lag: int
    correlation: float
    searched: tuple[int, int]

    def to_dict(self, dt: float) -> dict:
        """Plain data (``dt``: the record's sample time in s)."""
        return {"lag_samples": self.lag, "lag_s": self.lag * dt,
                "correlation": self.correlation, "searched_samples": list(self.searched)}


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    den = float(np.sqrt((a @ a) * (b @ b)))
    return float(a @ b) / den if den > 0 else float("nan")


def find_lag(x, ref, *, max_lag: int | None = None,
             min_correlation: float = MIN_CORRELATION) -> Alignment:
    """The lag of the record ``x`` behind the reference ``ref`` (module docstring).

    Parameters
    ----------
    x : array_like, shape (n,)
        The record, at the reference's sample rate.
    ref : array_like, shape (m,), m <= n
        What was played (or its predicted response).
    max_lag : int, optional
        Largest lag searched, in samples (default: every lag at which ``ref`` fits in ``x``).
    min_correlation : float
        The least correlation at the lag for it to be accepted.

    Returns
    -------
    Alignment

    Raises
    ------
    InputError
        The record is shorter than the reference, either is constant, or the best lag's
        correlation is below ``min_correlation`` (no lag can be found). The caller names the
        file and column.
    """
    from scipy.signal import correlate, correlation_lags

    x = np.asarray(x, dtype=float).ravel()
    ref = np.asarray(ref, dtype=float).ravel()
    if x.size < ref.size:
        raise InputError(f"the record has {x.size} samples, fewer than the {ref.size} of the "
                         "waveform it should contain; record from before the trigger until "
                         "after the waveform ends")
    if not np.ptp(ref) > 0:
        raise InputError("the waveform is constant; there is nothing to align on")
    if not np.ptp(x) > 0:
        raise InputError("the record is constant; there is nothing to align on (is it the "
                         "right column?)")
    x0 = x - x.mean()  # (the sliding sums below lose less to rounding about zero)
    r0 = ref - ref.mean()
    num = correlate(x0, r0, mode="valid", method="auto")
    lags = correlation_lags(x.size, ref.size, mode="valid")
    # Pearson's coefficient at every lag: the window's own mean and spread, by sliding sums
    m = ref.size
    c1 = np.concatenate([[0.0], np.cumsum(x0)])
    c2 = np.concatenate([[0.0], np.cumsum(x0 * x0)])
    s1 = c1[m:] - c1[:-m]
    var = np.maximum(c2[m:] - c2[:-m] - s1 * s1 / m, 0.0)
    den = np.sqrt(var * float(r0 @ r0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_all = np.where(den > 0, num / np.where(den > 0, den, 1.0), -np.inf)
    hi = int(lags[-1]) if max_lag is None else min(int(lags[-1]), int(max_lag))
    if hi < 0:
        raise InputError(f"max_lag: {max_lag} is negative")
    best = int(lags[int(np.argmax(rho_all[: hi + 1]))])
    rho = _pearson(x[best:best + ref.size], ref)
    if not (np.isfinite(rho) and rho >= min_correlation):
        shown = "undefined" if not np.isfinite(rho) else f"{rho:.3g}"
        raise InputError(
            f"no lag found: the best cross-correlation (lag {best} samples, searched 0..{hi}) "
            f"has a correlation of {shown}, below {min_correlation:g}; is the record the "
            "response to this waveform?")
    return Alignment(lag=best, correlation=rho, searched=(0, hi))
