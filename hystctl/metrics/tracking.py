"""Tracking and modelling errors: e_rms, e_m (DEA eqs. 6-7) and absolute errors (piezo Table 3).

The DEA paper normalizes both errors by the reference's range over the scored samples:

.. math::

    e_{rms} = \\frac{\\sqrt{\\frac1N \\sum_i (y_{d,i} - y_i)^2}}{\\max y_d - \\min y_d} 100\\%,
    \\qquad
    e_m = \\frac{\\max_i |y_{d,i} - y_i|}{\\max y_d - \\min y_d} 100\\%

Eq. 7 is printed without the absolute value; a maximum *tracking error* only makes sense as
``max |y_d - y|``, which is what :func:`e_m` computes. ``N`` is "the sampling
quantity within one cycle": the paper scores a stable cycle, so :func:`score` takes the cycles
to score (:func:`cycle_window`) and says which ones it used.

Periodic steady state
---------------------
The paper scores a *stable* cycle: one after the creep transient. :func:`score` measures,
rather than assumes, that the scored cycle is there (:func:`settling`): it takes e_rms of every
complete cycle and finds the first cycle from which every later cycle's e_rms stays within a
band around the last cycle's (``rel`` of it plus ``abs_pp`` percentage points, default 2 % +
0.01 pp: above the cycle-to-cycle jitter of the sensor noise, measured 0.3–0.4 % on the DEA
twin, and below the creep's drift); the run is in steady state when that band holds for at
least ``min_cycles`` cycles and ``min_seconds`` seconds before the end (default 3 cycles and
10 s: two DEA-twin creep time constants). A run whose last cycles still drift is flagged
(``steady: False``), not silently scored.

Cycle numbering
---------------
Cycles are numbered from 0, like columns: cycle ``k`` holds the samples with
``k/f <= t - t[0] < (k+1)/f``. Only complete cycles count (a trailing partial cycle is never
scored). ``cycles`` may be ``"last"``, ``"all"``, an integer, a Python-style slice string
(``"2:"``, ``"-2:"``, ``"1:3"``) or a list of integers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hystctl.errors import InputError

__all__ = [
    "e_rms",
    "e_m",
    "abs_errors",
    "cycle_indices",
    "cycle_window",
    "cycle_errors",
    "Settling",
    "SETTLING",
    "settling",
    "stable_region",
    "score",
]


def _pair(r, y) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(r, dtype=float)
    y = np.asarray(y, dtype=float)
    if r.ndim != 1 or r.shape != y.shape or r.size == 0:
        raise InputError(
            f"metrics: reference and output must be 1-D of the same non-zero length, "
            f"got shapes {r.shape} and {y.shape}"
        )
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(y))):
        raise InputError("metrics: reference and output must not contain NaN or infinite values")
    return r, y


def _span(r: np.ndarray) -> float:
    span = float(np.max(r) - np.min(r))
    if span <= 0.0:
        raise InputError(
            "metrics: the reference is constant over the scored window; e_rms and e_m are "
            "normalized by its range max(r) - min(r) and need a range > 0"
        )
    return span


def e_rms(r, y) -> float:
    """Root-mean-square error in % of the reference's range (DEA eq. 6).

    Parameters
    ----------
    r : array_like, shape (n,)
        Reference (desired output) ``y_d``, e.g. in mm.
    y : array_like, shape (n,)
        Actual output, same unit.

    Returns
    -------
    float
        ``100 * rms(r - y) / (max(r) - min(r))`` in %.
    """
    r, y = _pair(r, y)
    return float(100.0 * np.sqrt(np.mean((r - y) ** 2)) / _span(r))


def e_m(r, y) -> float:
    """Maximum absolute error in % of the reference's range (DEA eq. 7, with ``|r - y|``).

    Parameters and returns as :func:`e_rms`.
    """
    r, y = _pair(r, y)
    return float(100.0 * np.max(np.abs(r - y)) / _span(r))


def abs_errors(r, y) -> dict[str, float]:
    """Maximum, minimum and mean of ``|r - y|`` in the signals' unit (piezo Table 3).

    Returns
    -------
    dict
        ``{"max": ..., "min": ..., "mean": ...}`` (e.g. um).
    """
    r, y = _pair(r, y)
    err = np.abs(r - y)
    return {"max": float(err.max()), "min": float(err.min()), "mean": float(err.mean())}


def _cycle_numbers(t: np.ndarray, frequency: float) -> tuple[np.ndarray, int]:
    if not np.isfinite(frequency) or frequency <= 0:
        raise InputError(f"metrics: frequency must be a number > 0 Hz, got {frequency!r}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError("metrics: t must be a 1-D array of at least 2 sample times")
    dt = float(np.median(np.diff(t)))
    # rounding guards a boundary sample computed as 0.99999999 cycles
    k = np.floor(np.round((t - t[0]) * frequency, 9)).astype(np.int64)
    # the record covers up to t[-1] + dt: that is when its last sample interval ends
    n_complete = int(np.floor(np.round((t[-1] - t[0] + dt) * frequency, 9)))
    return k, n_complete


def cycle_indices(t, frequency: float, cycles: str | int | Sequence[int] = "last") -> list[int]:
    """The (0-based) numbers of the complete cycles selected by ``cycles``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times in s.
    frequency : float
        Frequency of the periodic reference in Hz.
    cycles : {"last", "all"}, int, slice string or sequence of int
        See the module docstring.

    Returns
    -------
    list of int

    Raises
    ------
    InputError
        No complete cycle, a cycle number out of range, or an unreadable selection.
    """
    _, n = _cycle_numbers(np.asarray(t, dtype=float), float(frequency))
    if n < 1:
        raise InputError(
            f"metrics: the record holds no complete cycle of {frequency} Hz "
            f"({1.0 / frequency:g} s); score a longer record"
        )
    allc = list(range(n))
    where = f"metrics: cycles={cycles!r}"
    if isinstance(cycles, str):
        text = cycles.strip().lower()
        if text == "last":
            return [n - 1]
        if text == "all":
            return allc
        if ":" in text:
            parts = text.split(":")
            try:
                bounds = [int(p) if p.strip() else None for p in parts]
            except ValueError:
                raise InputError(f"{where}: expected 'start:stop' with integers") from None
            if len(bounds) > 3:
                raise InputError(f"{where}: expected 'start:stop' or 'start:stop:step'")
            sel = allc[slice(*bounds)]
            if not sel:
                raise InputError(f"{where}: selects no cycle; the record has cycles 0..{n - 1}")
            return sel
        try:
            cycles = int(text)
        except ValueError:
            raise InputError(
                f"{where}: use 'last', 'all', a cycle number, 'start:stop' or a list"
            ) from None
    if isinstance(cycles, (int, np.integer)):
        cycles = [int(cycles)]
    try:
        sel = [int(c) for c in cycles]
    except (TypeError, ValueError):
        raise InputError(
            f"{where}: use 'last', 'all', a cycle number, 'start:stop' or a list"
        ) from None
    if not sel:
        raise InputError(f"{where}: the list of cycles is empty")
    bad = [c for c in sel if not -n <= c < n]
    if bad:
        raise InputError(f"{where}: cycle(s) {bad} out of range; the record has cycles 0..{n - 1}")
    return sorted({c % n for c in sel})


def cycle_window(t, frequency: float, cycles: str | int | Sequence[int] = "last") -> np.ndarray:
    """Boolean mask of the samples in the selected complete cycles.

    Parameters as :func:`cycle_indices`.

    Returns
    -------
    mask : ndarray of bool, shape (n,)
    """
    t = np.asarray(t, dtype=float)
    sel = cycle_indices(t, frequency, cycles)
    k, _ = _cycle_numbers(t, float(frequency))
    return np.isin(k, sel)


def cycle_errors(t, r, y, frequency: float) -> dict[str, np.ndarray]:
    """e_rms and e_m (DEA eqs. 6-7) and the mean error of every complete cycle.

    Returns
    -------
    dict
        ``e_rms_pct``, ``e_m_pct`` (% of each cycle's reference range; NaN for a cycle whose
        reference is constant) and ``mean`` (mean of ``r - y`` in the signals' unit), arrays of
        one value per complete cycle.
    """
    t = np.asarray(t, dtype=float)
    r, y = _pair(r, y)
    k, n = _cycle_numbers(t, float(frequency))
    rms = np.full(n, np.nan)
    em = np.full(n, np.nan)
    mean = np.full(n, np.nan)
    order = np.argsort(k, kind="stable")
    ks = k[order]
    bounds = np.searchsorted(ks, np.arange(n + 1))
    for c in range(n):
        idx = order[bounds[c]:bounds[c + 1]]
        if idx.size:
            rc, yc = r[idx], y[idx]
            mean[c] = float(np.mean(rc - yc))
            if np.ptp(rc) > 0.0:  # a cycle whose reference holds still has no e_rms (NaN)
                rms[c] = e_rms(rc, yc)
                em[c] = e_m(rc, yc)
    return {"e_rms_pct": rms, "e_m_pct": em, "mean": mean}


@dataclass(frozen=True)
class Settling:
    """The steady-state test of :func:`settling` (module docstring)."""

    rel: float = 0.02
    abs_pp: float = 0.01
    min_cycles: int = 3
    min_seconds: float = 10.0

    def band(self, final: float) -> float:
        """Half-width of the band around the final cycle's e_rms, in percentage points."""
        return self.rel * abs(final) + self.abs_pp


#: the default steady-state test
SETTLING = Settling()


def settling(per_cycle_rms, frequency: float, test: Settling = SETTLING) -> dict[str, object]:
    """When a run's per-cycle e_rms settles (module docstring: periodic steady state).

    Parameters
    ----------
    per_cycle_rms : array_like, shape (n_cycles,)
        e_rms of every complete cycle in % (:func:`cycle_errors`).
    frequency : float
        Reference frequency in Hz (for ``min_seconds``).
    test : Settling

    Returns
    -------
    dict
        ``settled_cycle`` (first cycle of the final band, or None), ``steady`` (bool: the band
        holds long enough), ``band_pp`` (its half-width), ``drift_pp`` (largest distance of a
        cycle in the band's last ``min_cycles`` from the final value).
    """
    e = np.asarray(per_cycle_rms, dtype=float)
    if e.size == 0 or not np.isfinite(e[-1]):
        return {"settled_cycle": None, "steady": False, "band_pp": float("nan"),
                "drift_pp": float("nan")}
    band = test.band(float(e[-1]))
    inside = np.abs(e - e[-1]) <= band
    c = e.size - 1
    while c > 0 and inside[c - 1]:
        c -= 1
    held = e.size - c
    steady = bool(held >= test.min_cycles and held / frequency >= test.min_seconds - 1e-9)
    tail = e[max(c, e.size - test.min_cycles):]
    return {"settled_cycle": int(c), "steady": steady, "band_pp": float(band),
            "drift_pp": float(np.max(np.abs(tail - e[-1])))}


def stable_region(y, period: int, *, drift_tol: float = 5e-4) -> dict[str, object]:
    """Where the response to a repeated excitation stops drifting (DEA Sec. II.C, Fig. 5B).

    The record is cut into repetitions of ``period`` samples; repetition ``j`` is compared
    with ``j - 1``: its *drift* is the mean of ``y_j - y_(j-1)`` over the repetition, in parts
    of the response's range (the creep moves the mean; the sensor noise averages out of it:
    its contribution is about ``sqrt(2) sigma / sqrt(period)``, 1e-5 of the range on the DEA
    twin's 0.1 Hz staircase). The stable region starts at the first repetition from which every
    drift is within ``drift_tol``; the repetitions before it are the transition region.

    Parameters
    ----------
    y : array_like, shape (n,)
        The response (any unit).
    period : int
        Samples per repetition of the excitation.
    drift_tol : float
        Largest |drift| of a stable repetition, as a fraction of ``max(y) - min(y)``.

    Returns
    -------
    dict
        ``repetitions`` (complete ones), ``first_stable`` (index, or None when the last
        repetitions still drift or there is only one), ``drift`` (per repetition, the first is
        NaN), ``rms_change`` (rms of ``y_j - y_(j-1)`` per repetition, same unit as drift).

    Raises
    ------
    InputError
        Fewer than one complete repetition, or a constant response.
    """
    y = np.asarray(y, dtype=float).ravel()
    period = int(period)
    if period < 1 or y.size < period:
        raise InputError(f"metrics: the record ({y.size} samples) holds no repetition of "
                         f"{period} samples")
    span = float(np.ptp(y))
    if not span > 0:
        raise InputError("metrics: the response is constant; no stable region to find")
    reps = y.size // period
    blocks = y[: reps * period].reshape(reps, period)
    drift = np.full(reps, np.nan)
    rms = np.full(reps, np.nan)
    d = np.diff(blocks, axis=0) / span
    drift[1:] = d.mean(axis=1)
    rms[1:] = np.sqrt((d ** 2).mean(axis=1))
    # drift[j] small: repetition j repeats j - 1, so j - 1 was already settled
    first = None
    if reps >= 2 and abs(drift[-1]) <= drift_tol:
        j = reps - 1
        while j > 1 and abs(drift[j - 1]) <= drift_tol:
            j -= 1
        first = j - 1
    return {"repetitions": int(reps), "first_stable": None if first is None else int(first),
            "drift": drift, "rms_change": rms, "drift_tol": float(drift_tol)}


def score(
    t, r, y, *, frequency: float, cycles: str | int | Sequence[int] = "last",
    settle: Settling = SETTLING,
) -> dict[str, object]:
    """All errors of a periodic tracking run over the selected cycles.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times in s.
    r, y : array_like, shape (n,)
        Reference and output (same unit, e.g. mm or normalized).
    frequency : float
        Reference frequency in Hz.
    cycles : see :func:`cycle_indices`
        Default ``"last"``: the last complete cycle (the stable region).
    settle : Settling
        The steady-state test whose verdict is returned with the errors.

    Returns
    -------
    dict
        ``e_rms_pct``, ``e_m_pct`` (% of the reference range in the window), ``max_abs``,
        ``min_abs``, ``mean_abs`` (signal units), ``n_samples`` (N, the scored samples),
        ``cycles`` (the cycle numbers), ``window``, a one-line description such as
        ``"cycle 4 of 0-4 (t 40-50 s, 10000 samples)"``, and the steady-state verdict of
        :func:`settling`: ``steady``, ``settled_cycle``, ``band_pp``, ``drift_pp`` (``steady``
        is False also when a scored cycle lies before ``settled_cycle``).
    """
    t = np.asarray(t, dtype=float)
    r, y = _pair(r, y)
    if t.shape != r.shape:
        raise InputError(f"metrics: t has {t.size} samples but r and y have {r.size}")
    sel = cycle_indices(t, frequency, cycles)
    k, n = _cycle_numbers(t, float(frequency))
    mask = np.isin(k, sel)
    rw, yw = r[mask], y[mask]
    ab = abs_errors(rw, yw)
    t0 = t[0] + sel[0] / frequency
    t1 = t[0] + (sel[-1] + 1) / frequency
    contiguous = sel == list(range(sel[0], sel[-1] + 1))
    if len(sel) == 1:
        which = f"cycle {sel[0]}"
    elif contiguous:
        which = f"cycles {sel[0]}-{sel[-1]}"
    else:
        which = "cycles " + ",".join(str(c) for c in sel)
    window = f"{which} of 0-{n - 1} (t {t0:g}-{t1:g} s, {int(mask.sum())} samples)"
    verdict = settling(cycle_errors(t, r, y, frequency)["e_rms_pct"], frequency, settle)
    if verdict["settled_cycle"] is not None and min(sel) < verdict["settled_cycle"]:
        verdict = {**verdict, "steady": False}
    return {
        **verdict,
        "e_rms_pct": e_rms(rw, yw),
        "e_m_pct": e_m(rw, yw),
        "max_abs": ab["max"],
        "min_abs": ab["min"],
        "mean_abs": ab["mean"],
        "n_samples": int(mask.sum()),
        "cycles": sel,
        "window": window,
    }
