"""data.csv's number text (hystctl.rundir.rowtext) against Python's own formatting, per value.

The references are written here in plain Python, one number at a time: the fixed-point rule
(``floor(x 1e9 + 0.5)`` in float64, integer digits, trailing zeros dropped, no ``-0``) and, for
a piece that holds an infinity or a number of magnitude 1e9 or more, ``'%.17g' % x`` (Python's
correctly rounded printing), which must also read back as the very same double.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hystctl.rundir.folder import format_block
from hystctl.rundir.rowtext import FIXED_MAX, RowText, format_rows, kernels


def fixed(x: float) -> str:
    if x != x:
        return "nan"
    if abs(x) < 0.5 * 10.0**-9:
        x = 0.0
    sign = "-" if x < 0 else ""
    q = math.floor(abs(x) * 10**9 + 0.5)
    ip, fp = divmod(q, 10**9)
    return sign + (f"{ip}.{fp:09d}".rstrip("0") if fp else str(ip))


def g17(x: float) -> str:
    """Python's ``%.17g`` (what numpy.savetxt wrote, the earlier writer's wide notation)."""
    return "%.17g" % x  # noqa: UP031 - the printf form on purpose


def rows(block, fmt) -> bytes:
    return "".join(",".join(fmt(x) for x in row) + "\n" for row in block.tolist()).encode()


def random_bits(rng, n: int) -> np.ndarray:
    """Doubles of every exponent (subnormals, NaNs and infinities included)."""
    return rng.integers(0, 2**64, size=n, dtype=np.uint64).view(np.float64)


def everyday(rng, shape) -> np.ndarray:
    """What a run records: magnitudes 1e-12 .. 1e8, zeros of both signs, NaN, values on the
    rounding edge of the 9th decimal."""
    x = np.clip(rng.normal(size=shape), -9, 9) * 10.0 ** rng.integers(-12, 9, size=shape)
    x[rng.random(shape) < 0.03] = np.nan
    x[rng.random(shape) < 0.03] = -0.0
    edge = rng.random(shape) < 0.05
    x[edge] = rng.integers(-10**6, 10**6, size=edge.sum()) * 1e-9 + 5e-10
    x[rng.random(shape) < 0.02] = 4.9e-10 * rng.choice([-1, 1])
    return x


def test_fixed_point_equals_the_rule_written_per_value():
    block = everyday(np.random.default_rng(0), (3000, 7))
    assert format_rows(block, 200) == rows(block, fixed)
    assert format_block(block) == rows(block, fixed)


SPECIAL = [0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, -2.2250738585072014e-308,
           1.7976931348623157e308, 1e22, 1e16, 1e17, 99999999999999999.0, 1e-4, 1e-5, 0.1,
           1234567890123456.25,  # an exact tie at the 17th digit: half-even
           1e9, -999999999.9999999, 123456789.123456789]


def test_seventeen_digits_equal_python_and_read_back_exactly():
    rng = np.random.default_rng(1)
    x = np.concatenate([random_bits(rng, 4000), SPECIAL, everyday(rng, 1000)])
    block = x[: x.size // 5 * 5].reshape(-1, 5)  # one piece: it holds an infinity
    text = format_rows(block)
    assert text == rows(block, g17)
    back = np.array([[float(s) for s in line.split(",")] for line in text.decode().split()])
    same = (back == block) | (np.isnan(back) & np.isnan(block))
    assert same.all() and (np.signbit(back) == np.signbit(block))[~np.isnan(block)].all()


def test_each_piece_chooses_its_notation():
    rng = np.random.default_rng(2)
    block = everyday(rng, (500, 4))
    block[250, 1] = 2.5 * FIXED_MAX  # only the second piece of 200 rows goes to %.17g
    want = rows(block[:200], fixed) + rows(block[200:400], g17) + \
        rows(block[400:], fixed)
    assert format_rows(block, 200) == want
    assert format_rows(np.zeros((0, 3))) == b""


def test_the_kernels_release_the_interpreter_lock():
    k = kernels()
    for fn in (k.format_pieces, k.put_g17, k.times):
        assert fn.targetoptions.get("nogil") is True


@pytest.mark.parametrize("x", [1e300, 3e-310, -7.5e15])
def test_one_value_in_seventeen_digits(x):
    out = np.zeros(64, dtype=np.uint8)
    n = kernels().put_g17(x, out, 0, np.zeros(96, dtype=np.int64), np.zeros(900, dtype=np.int64))
    assert out[:n].tobytes().decode() == g17(x)


def test_a_block_larger_than_the_space_is_refused_not_written_past():
    text = RowText(2, 3, 200)
    for bad in (np.zeros((3, 3)), np.zeros((2, 4)), np.zeros((2, 3), dtype=np.float32),
                np.zeros((3, 2)).T):
        with pytest.raises(ValueError):
            text.format(bad)
    assert text.format(np.ones((2, 3))) == len(b"1,1,1\n1,1,1\n")
