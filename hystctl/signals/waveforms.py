"""References and excitations: sine, staircase (DEA eq. 1), sweep, multi-loop, triangles, ramps.

Every function returns float64 arrays; ``t`` is in s, the signal in whatever unit the caller
means by ``amplitude``/``offset`` (kV for the DEA voltage, V for the piezo voltage, um or mm for
a displacement reference).

Sampling convention
-------------------
:func:`time_vector` samples ``t_k = k dt``. A periodic signal is sampled on the half-open
interval ``[0, duration)`` (``endpoint=False``, the default), so one cycle of a signal of
frequency ``f`` is exactly ``N = 1 / (f dt)`` samples (the ``N`` of DEA eqs. 6-7) and cycles
tile without a repeated sample. Piecewise signals defined on closed intervals (the piezo
multi-loop and triangle) include their end point (``endpoint=True``) so they return to their
final value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hystctl.errors import InputError

__all__ = [
    "time_vector",
    "sine",
    "staircase",
    "log_sweep",
    "log_sweep_frequency",
    "multi_loop",
    "triangle",
    "piezo_triangle",
    "ramp",
    "PIEZO_TRIANGLE",
]

#: The piezo paper's compensation reference (Fig. 8): ``z = 480 t + 10`` on ``[0, 0.075]`` s
#: and ``z = -480 t + 82`` on ``[0.075, 0.15]`` s, in um. The paper prints ``+480 t + 82`` for
#: the second piece, which would jump from 46 to 118 um; only the falling branch is continuous
#: (both pieces give 46 um at 0.075 s), so the reference is a triangle 10 -> 46 -> 10 um.
PIEZO_TRIANGLE = {"low": 10.0, "high": 46.0, "period": 0.15}


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name}: must be a finite number > 0, got {value!r}")
    return value


def time_vector(duration: float, dt: float, *, endpoint: bool = False) -> np.ndarray:
    """Sample times ``t_k = k dt`` covering ``[0, duration)`` (or ``[0, duration]``).

    Parameters
    ----------
    duration : float
        Length in s (> 0). When it is not a whole number of samples the last partial sample
        interval is dropped.
    dt : float
        Sample time in s (> 0).
    endpoint : bool
        Include ``t = duration`` (when it falls on the grid).

    Returns
    -------
    t : ndarray, shape (n,)
        Times in s.
    """
    duration = _positive(duration, "duration")
    dt = _positive(dt, "dt")
    # the tolerance keeps e.g. 50 s / 1 ms at 50000 intervals despite 0.001's rounding
    n = int(math.floor(duration / dt + 1e-9))
    if n < 1:
        raise InputError(f"dt: {dt} s is longer than the duration {duration} s")
    return np.arange(n + 1 if endpoint else n, dtype=float) * dt


def sine(
    t, *, amplitude: float, offset: float = 0.0, frequency: float, phase: float = 0.0
) -> np.ndarray:
    """``offset + amplitude * sin(2 pi frequency t + phase)``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Times in s.
    amplitude, offset : float
        In the signal's unit.
    frequency : float
        In Hz (> 0).
    phase : float
        In rad; ``-pi/2`` starts the signal at its minimum ``offset - amplitude``.

    Returns
    -------
    v : ndarray, shape (n,)
    """
    frequency = _positive(frequency, "frequency")
    t = np.asarray(t, dtype=float)
    return offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def staircase(
    f: float,
    dt: float,
    *,
    amplitudes: Sequence[float] = (0.5, 0.75, 1.0, 1.25, 1.5),
    offsets: Sequence[float] = (1.0, 1.25, 1.5, 1.75, 2.0),
    phase: float = -np.pi / 2,
) -> tuple[np.ndarray, np.ndarray]:
    """The DEA paper's multi-amplitude voltage (eq. 1): one sine cycle per amplitude.

    .. math:: V(t) = A_k \\sin(2\\pi f t + \\varphi) + O_k, \\qquad k/f \\le t < (k+1)/f

    with the paper's ``A = (0.50, 0.75, 1.00, 1.25, 1.50)`` kV, ``O = (1.00, 1.25, 1.50, 1.75,
    2.00)`` kV and ``phase = -pi/2``: every cycle starts and ends at its minimum, ``O_k - A_k
    = 0.5`` kV, so the signal is continuous and grows from 0.5 kV to a 3.5 kV peak.

    Parameters
    ----------
    f : float
        Frequency in Hz; each cycle lasts ``1/f`` s.
    dt : float
        Sample time in s.
    amplitudes, offsets : sequence of float
        One per cycle, in the signal's unit (kV in the paper); same length.
    phase : float
        Phase in rad.

    Returns
    -------
    t : ndarray, shape (n,)
        ``n = len(amplitudes) / (f dt)`` samples on ``[0, len(amplitudes)/f)``, in s.
    v : ndarray, shape (n,)
    """
    f = _positive(f, "frequency")
    amp = np.asarray(amplitudes, dtype=float).ravel()
    off = np.asarray(offsets, dtype=float).ravel()
    if amp.size == 0 or amp.shape != off.shape:
        raise InputError(
            f"staircase: amplitudes and offsets need one value per cycle and the same length, "
            f"got {amp.size} and {off.size}"
        )
    t = time_vector(amp.size / f, dt)
    # cycle index from the sample grid; rounding guards t*f = 0.99999999 at a boundary
    k = np.minimum(np.floor(np.round(t * f, 9)).astype(np.int64), amp.size - 1)
    return t, off[k] + amp[k] * np.sin(2.0 * np.pi * f * t + phase)


def log_sweep_frequency(t, f0: float, f1: float, duration: float) -> np.ndarray:
    """Instantaneous frequency of :func:`log_sweep`: ``f0 (f1/f0)^(t/duration)`` in Hz."""
    t = np.asarray(t, dtype=float)
    return f0 * (f1 / f0) ** (t / duration)


def log_sweep(
    f0: float,
    f1: float,
    duration: float,
    dt: float,
    *,
    amplitude: float,
    offset: float,
    phase: float = -np.pi / 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Logarithmic (exponential) sine sweep from ``f0`` to ``f1`` Hz, as the DEA sweep test.

    The sweep law: the instantaneous frequency rises exponentially,
    ``f(t) = f0 (f1/f0)^(t/T)`` (:func:`log_sweep_frequency`), so every decade takes the same
    time; the phase is its integral

    .. math:: \\phi(t) = 2\\pi f_0 T \\frac{(f_1/f_0)^{t/T} - 1}{\\ln(f_1/f_0)}

    and ``v = offset + amplitude sin(phi(t) + phase)``. The default ``phase = -pi/2`` starts
    at the minimum ``offset - amplitude`` (as eq. 1), so a DEA is not stepped at t = 0.
    The DEA paper sweeps 0.01-10 Hz.

    Parameters
    ----------
    f0, f1 : float
        Start and end frequency in Hz (> 0; ``f1 > f0``).
    duration : float
        ``T`` in s.
    dt : float
        Sample time in s; keep ``f1 * dt`` well below 0.5.
    amplitude, offset : float
        In the signal's unit (kV for the DEA).
    phase : float
        In rad.

    Returns
    -------
    t, v : ndarray, shape (n,)
        On ``[0, T]`` (end point included).
    """
    f0 = _positive(f0, "f0")
    f1 = _positive(f1, "f1")
    if f1 <= f0:
        raise InputError(f"log_sweep: f1 ({f1} Hz) must be above f0 ({f0} Hz)")
    duration = _positive(duration, "duration")
    t = time_vector(duration, dt, endpoint=True)
    k = math.log(f1 / f0)
    phi = 2.0 * np.pi * f0 * duration * np.expm1(k * t / duration) / k
    return t, offset + amplitude * np.sin(phi + phase)


def multi_loop(
    dt: float, *, amplitudes: Sequence[float] = (50.0, 30.0, 20.0), frequency: float = 5.0
) -> tuple[np.ndarray, np.ndarray]:
    """The piezo paper's multi-loop voltage (Fig. 4b): one positive half sine per amplitude.

    .. math:: u(t) = A_k \\sin(2\\pi f (t - k/(2f))), \\qquad k/(2f) \\le t \\le (k+1)/(2f)

    With the defaults: ``50 sin(10 pi t)`` on [0, 0.1] s, ``30 sin(10 pi (t - 0.1))`` on
    [0.1, 0.2] s and ``20 sin(10 pi (t - 0.2))`` on [0.2, 0.3] s, in V. Each piece rises from
    0 to ``A_k`` and back, giving nested minor loops.

    Parameters
    ----------
    dt : float
        Sample time in s.
    amplitudes : sequence of float
        Peak of each half sine (V).
    frequency : float
        Sine frequency in Hz; each piece lasts half a period.

    Returns
    -------
    t, v : ndarray, shape (n,)
        On ``[0, len(amplitudes) / (2 f)]`` (end point included).
    """
    frequency = _positive(frequency, "frequency")
    amp = np.asarray(amplitudes, dtype=float).ravel()
    if amp.size == 0:
        raise InputError("multi_loop: amplitudes must have at least one value")
    half = 0.5 / frequency
    t = time_vector(amp.size * half, dt, endpoint=True)
    k = np.minimum(np.floor(np.round(t / half, 9)).astype(np.int64), amp.size - 1)
    return t, amp[k] * np.sin(2.0 * np.pi * frequency * (t - k * half))


def triangle(
    dt: float, *, low: float, high: float, period: float, cycles: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric triangle: ``low`` -> ``high`` in ``period/2`` and back, ``cycles`` times.

    Parameters
    ----------
    dt : float
        Sample time in s.
    low, high : float
        Minimum and peak, in the signal's unit.
    period : float
        Length of one up-down cycle in s.
    cycles : int
        Number of cycles (>= 1).

    Returns
    -------
    t, v : ndarray, shape (n,)
        On ``[0, cycles * period]`` (end point included); starts and ends at ``low``.
    """
    period = _positive(period, "period")
    if int(cycles) != cycles or cycles < 1:
        raise InputError(f"triangle: cycles must be a whole number >= 1, got {cycles!r}")
    t = time_vector(cycles * period, dt, endpoint=True)
    phase = np.mod(t / period, 1.0)
    # 1 - |2 phase - 1| rises 0 -> 1 over the first half cycle and falls back over the second
    shape = 1.0 - np.abs(2.0 * phase - 1.0)
    shape[np.isclose(t, cycles * period)] = 0.0  # mod() maps the end point to phase 0 anyway
    return t, low + (high - low) * shape


def piezo_triangle(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The piezo paper's compensation reference (Fig. 8), in um: see :data:`PIEZO_TRIANGLE`.

    ``z = 480 t + 10`` on [0, 0.075] s and ``z = -480 t + 82`` on [0.075, 0.15] s.
    """
    return triangle(dt, **PIEZO_TRIANGLE)


def ramp(dt: float, *, start: float, stop: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Straight line from ``start`` to ``stop`` over ``duration`` s (end point included).

    Returns
    -------
    t, v : ndarray, shape (n,)
        ``v = start + (stop - start) t / duration``.
    """
    duration = _positive(duration, "duration")
    t = time_vector(duration, dt, endpoint=True)
    return t, start + (stop - start) * (t / duration)
