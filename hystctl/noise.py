"""Seeded sensor noise that does not depend on how a run is cut into chunks.

The noise of sample ``i`` of a run depends only on the run's seed, the channel and ``i``:
the samples are cut into blocks of :data:`NOISE_BLOCK`, block ``b`` of channel 0 drawn from
``numpy.random.default_rng([seed, b])`` (channel ``c > 0``: ``[seed, b, c]``). So a run simulated
chunk by chunk, or served sample by sample by an emulator, sees exactly the noise of one call.
"""

from __future__ import annotations

import numpy as np

from hystctl.errors import InputError

__all__ = ["NOISE_BLOCK", "derive_seed", "sensor_noise", "noise_matrix"]

#: samples per independently seeded noise block
NOISE_BLOCK = 65536


def derive_seed(seed: int, *key: int) -> int:
    """A 32-bit seed derived from ``seed`` and ``key`` (numpy ``SeedSequence`` spawn keys).

    Every seed of a spec comes from its ``seed:`` this way: key ``(0, ...)`` the model
    stages' runs, ``(1, i)`` run ``i``, ``(2,)`` a run's pre-roll, ``(3, j)`` learning
    iteration ``j``, ``(8, i)`` Monte-Carlo variation ``i``.
    """
    ss = np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def sensor_noise(seed: int, start: int, n: int, channel: int = 0, *,
                 out: np.ndarray | None = None) -> np.ndarray:
    """Standard-normal noise for samples ``start .. start+n-1`` of one channel of a run.

    Parameters
    ----------
    out : ndarray, shape (n,), optional
        A contiguous array to write into (returned).

    Returns
    -------
    noise : ndarray, shape (n,)
        Unit-variance samples (the plant scales them).
    """
    if n <= 0:
        return np.zeros(0)
    seed = int(seed)
    if seed < 0:
        raise InputError(f"seed: must be a non-negative integer, got {seed}")
    out = np.empty(n) if out is None else out
    k = 0
    while k < n:
        i = start + k
        b, off = divmod(i, NOISE_BLOCK)
        take = min(NOISE_BLOCK - off, n - k)
        rng = np.random.default_rng([seed, b] if channel == 0 else [seed, b, channel])
        if off == 0:
            # whole block prefix straight into the output (no temporary, no copy)
            rng.standard_normal(out=out[k : k + take])
        else:
            out[k : k + take] = rng.standard_normal(off + take)[off:]
        k += take
    return out


def noise_matrix(seed: int, start: int, n: int, channels: int) -> np.ndarray:
    """:func:`sensor_noise` of ``channels`` channels as columns, shape ``(n, channels)``.

    With no channel the result has one column of zeros (the compiled loop indexes a column).
    Several channels come column-major (each column contiguous, written in place: no
    temporary and no strided copy of every sample).
    """
    if channels <= 0:
        return np.zeros((n, 1))
    if channels == 1:
        return sensor_noise(seed, start, n).reshape(n, 1)
    out = np.empty((channels, n))
    for c in range(channels):
        sensor_noise(seed, start, n, c, out=out[c])
    return out.T
