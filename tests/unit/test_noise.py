"""The sensor noise is numpy's, bit for bit: the compiled ziggurat against ``default_rng``.

The reference is numpy itself, drawn as the noise contract states it (:mod:`hystctl.noise`):
block ``b`` of channel ``c`` is ``default_rng([seed, b])`` (``[seed, b, c]`` for ``c > 0``)
``.standard_normal``, sliced where a call starts or ends inside a block.
"""

from __future__ import annotations

import numpy as np
import pytest

from hystctl.noise import NOISE_BLOCK, noise_matrix, sensor_noise


def numpy_noise(seed: int, start: int, n: int, channel: int = 0) -> np.ndarray:
    """The contract, written with numpy's generator."""
    parts = []
    i = start
    while i < start + n:
        b, off = divmod(i, NOISE_BLOCK)
        take = min(NOISE_BLOCK - off, start + n - i)
        rng = np.random.default_rng([seed, b] if channel == 0 else [seed, b, channel])
        parts.append(rng.standard_normal(off + take)[off:])
        i += take
    return np.concatenate(parts)


def test_long_run_is_numpys_through_the_rare_branches():
    # 2M draws: about 1 % go through the ziggurat's wedges, and values beyond the base
    # layer's edge r = 3.654 come only from its tail branch (log1p draws)
    got = sensor_noise(5, 0, 2_000_000)
    want = numpy_noise(5, 0, 2_000_000)
    assert np.array_equal(got, want)
    assert np.sum(np.abs(want) > 3.6541528853610088) > 100


@pytest.mark.parametrize(("seed", "start", "n", "channel"), [
    (0, 0, 1, 0),
    (3, NOISE_BLOCK - 2, 5, 0),  # across a block boundary
    (7, 12345, 3 * NOISE_BLOCK, 0),  # starts and ends inside blocks
    (11, 5 * NOISE_BLOCK + 17, 1000, 2),  # a channel after the first
    (2**31 + 5, 40_000_000, 70_000, 1),  # a large seed, a late block
])
def test_any_slice_of_any_channel_is_numpys(seed, start, n, channel):
    assert np.array_equal(sensor_noise(seed, start, n, channel),
                          numpy_noise(seed, start, n, channel))


def test_channels_are_columns_of_numpys():
    m = noise_matrix(4, 100, 3000, 3)
    for c in range(3):
        assert np.array_equal(m[:, c], numpy_noise(4, 100, 3000, c))
