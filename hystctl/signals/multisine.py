"""Random-phase multisine and linear sine sweep, as the Bouc–Wen benchmark builds them.

The multisine (Noël and Schoukens 2016, the benchmark's ``BoucWen_ExampleIntegration.m``):
one period of ``N`` samples at the rate ``fs`` is built on the integration grid
(``N up`` points at ``fs up``), frequency resolution ``fs / N``; every line ``l`` with
``floor(f_min / f_res) <= l <= ceil(f_max / f_res)`` gets unit amplitude and a phase uniform on
``[0, 2 pi)``; the signal ``2 Re(ifft(U))`` is scaled to the rms asked for and repeated. Its
samples at ``fs`` are every ``up``-th fine sample.
"""

from __future__ import annotations

import math

import numpy as np

from hystctl.errors import InputError

__all__ = ["random_phase_multisine", "linear_sweep"]


def random_phase_multisine(n_period: int, fs: float, f_min: float, f_max: float, rms: float,
                           *, periods: int = 1, up: int = 1, rng=None) -> np.ndarray:
    """A random-phase multisine on the fine grid (module docstring).

    Parameters
    ----------
    n_period : int
        Samples per period at ``fs``.
    fs : float
        Sample rate [Hz].
    f_min, f_max : float
        Excited band [Hz].
    rms : float
        RMS value of the signal (input units, e.g. N).
    periods : int
        Periods returned.
    up : int
        Fine points per sample (the integration grid): ``n_period * up * periods`` returned.
    rng : numpy.random.Generator, optional
        Draws the phases (default ``default_rng(0)``).

    Returns
    -------
    ndarray, shape (n_period * up * periods,)
    """
    if not (n_period >= 2 and up >= 1 and periods >= 1):
        raise InputError("multisine: need n_period >= 2, up >= 1, periods >= 1")
    if not (0.0 <= f_min < f_max <= fs / 2.0 and rms > 0.0):
        raise InputError(f"multisine: need 0 <= f_min < f_max <= fs/2 and rms > 0, got "
                         f"[{f_min}, {f_max}] Hz at {fs} Hz, rms {rms}")
    rng = np.random.default_rng(0) if rng is None else rng
    n_fine = n_period * up
    f_res = fs / n_period
    lines = np.arange(max(1, math.floor(f_min / f_res)), math.ceil(f_max / f_res) + 1)
    U = np.zeros(n_fine, dtype=complex)
    U[lines] = np.exp(2j * np.pi * rng.random(lines.size))
    u = 2.0 * np.real(np.fft.ifft(U))
    u *= rms / np.std(u, ddof=1)
    return np.tile(u, periods)


def linear_sweep(n: int, fs: float, f0: float, f1: float, amplitude: float, *,
                 duration: float | None = None, up: int = 1) -> np.ndarray:
    """``amplitude sin(2 pi (f0 t + (f1 - f0) t^2 / (2 duration)))`` at ``n * up`` points of
    the fine grid ``fs * up`` from ``t = 0``; the frequency reaches ``f1`` at ``duration``
    (default ``n / fs``; a longer record runs past it)."""
    duration = n / fs if duration is None else float(duration)
    t = np.arange(int(n) * up) / (fs * up)
    return amplitude * np.sin(2.0 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / duration))
