"""Per-cycle selections and statistics for the report, on the one cycle counter of
:mod:`hystctl.metrics.tracking`.

A figure that shows "the last cycle" or "each cycle's mean" must cut the record where the
metrics cut it, or a figure and its table would describe different samples. Everything here
goes through :func:`hystctl.metrics.tracking.cycle_indices` and
:func:`hystctl.metrics.tracking.cycle_window`
(cycle ``k`` holds ``k/f <= t - t[0] < (k+1)/f``; only complete cycles count).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hystctl.metrics.tracking import cycle_indices, cycle_window

__all__ = ["cycle_labels", "last_cycle", "cycle_extrema", "cycle_means"]


def cycle_labels(t, frequency: float) -> np.ndarray:
    """The cycle number of every sample (``-1`` outside the complete cycles).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times in s.
    frequency : float
        Frequency of the periodic signal in Hz.

    Returns
    -------
    ndarray of int, shape (n,)
    """
    t = np.asarray(t, dtype=float)
    labels = np.full(t.size, -1, dtype=np.int64)
    for c in cycle_indices(t, frequency, "all"):
        labels[cycle_window(t, frequency, [c])] = c
    return labels


def last_cycle(data: pd.DataFrame, frequency: float) -> pd.DataFrame:
    """The rows of the last complete cycle of ``frequency`` [Hz] (``data["t"]`` in s)."""
    return data[cycle_window(data["t"].to_numpy(dtype=float), frequency, "last")]


def cycle_extrema(t, y, frequency: float):
    """Peak and trough of ``y`` in every complete cycle of ``frequency`` [Hz].

    Returns
    -------
    tc, peak, trough : ndarray, shape (k,)
        Cycle centres [s] and the maximum and minimum of ``y`` over each cycle.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    k = cycle_labels(t, frequency)
    n = int(k.max()) + 1
    keep = k >= 0
    peak = np.full(n, -np.inf)
    trough = np.full(n, np.inf)
    np.maximum.at(peak, k[keep], y[keep])
    np.minimum.at(trough, k[keep], y[keep])
    return t[0] + (np.arange(n) + 0.5) / frequency, peak, trough


def cycle_means(t, x, frequency: float):
    """Mean of ``x`` over every complete cycle of ``frequency`` [Hz]: ``(centres [s], means)``."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    k = cycle_labels(t, frequency)
    n = int(k.max()) + 1
    keep = k >= 0
    sums = np.bincount(k[keep], weights=x[keep], minlength=n)
    counts = np.bincount(k[keep], minlength=n)
    return t[0] + (np.arange(n) + 0.5) / frequency, sums / np.maximum(counts, 1)
