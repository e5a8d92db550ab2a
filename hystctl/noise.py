"""Seeded sensor noise that does not depend on how a run is cut into chunks.

The noise of sample ``i`` of a run depends only on the run's seed, the channel and ``i``:
the samples are cut into blocks of :data:`NOISE_BLOCK`, block ``b`` of channel 0 drawn from
``numpy.random.default_rng([seed, b])`` (channel ``c > 0``: ``[seed, b, c]``). So a run simulated
chunk by chunk, or served sample by sample by an emulator, sees exactly the noise of one call.

The draws are numpy's, bit for bit, computed by a compiled copy of them (:func:`normal_step`):
numpy's ``PCG64`` generator (128-bit linear congruential step, XSL-RR output), seeded by numpy
itself, and numpy's ziggurat ``standard_normal`` (``random_standard_normal`` of numpy's
``distributions.c``, with its tables). numpy draws each sample through a call into its bit
generator; the copy keeps the generator's state in registers (about a third of the time).
``tests/unit/test_noise.py`` checks the copy against ``default_rng(...).standard_normal`` over
millions of samples, through the ziggurat's rare branches.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numba.np.random._constants import (  # numpy's float64 ziggurat tables (numba's copy)
    fi_double,
    ki_double,
    wi_double,
    ziggurat_nor_inv_r,
    ziggurat_nor_r,
)

from hystctl.errors import InputError

__all__ = ["NOISE_BLOCK", "derive_seed", "sensor_noise", "noise_matrix", "block_state",
           "normal_step"]

#: samples per independently seeded noise block
NOISE_BLOCK = 65536

#: numpy's PCG64 multiplier (``PCG_DEFAULT_MULTIPLIER_128``)
_PCG64_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_KI = np.ascontiguousarray(ki_double, dtype=np.uint64)
_WI = np.ascontiguousarray(wi_double, dtype=np.float64)
_FI = np.ascontiguousarray(fi_double, dtype=np.float64)
_NOR_R = float(ziggurat_nor_r)
_NOR_INV_R = float(ziggurat_nor_inv_r)


@intrinsic
def _pcg64_step(typingctx, hi, lo, inc_hi, inc_lo):
    """numpy's ``pcg64_next64``: ``s = s * M + inc`` (mod 2**128), then the XSL-RR output of the
    new state; returns ``(s_hi, s_lo, output)``, all uint64."""
    u64 = types.uint64
    sig = types.UniTuple(u64, 3)(u64, u64, u64, u64)

    def codegen(context, builder, signature, args):
        i128, i64 = ir.IntType(128), ir.IntType(64)

        def joined(h, low):
            return builder.or_(builder.shl(builder.zext(h, i128), ir.Constant(i128, 64)),
                               builder.zext(low, i128))

        s = builder.add(builder.mul(joined(args[0], args[1]), ir.Constant(i128, _PCG64_MULT)),
                        joined(args[2], args[3]))
        s_hi = builder.trunc(builder.lshr(s, ir.Constant(i128, 64)), i64)
        s_lo = builder.trunc(s, i64)
        x = builder.xor(s_hi, s_lo)
        rot = builder.lshr(s_hi, ir.Constant(i64, 58))
        left = builder.and_(builder.sub(ir.Constant(i64, 0), rot), ir.Constant(i64, 63))
        out = builder.or_(builder.lshr(x, rot), builder.shl(x, left))  # rotate right by rot
        return context.make_tuple(builder, signature.return_type, [s_hi, s_lo, out])

    return sig, codegen


@njit(inline="always", cache=True)
def _next_double(hi, lo, inc_hi, inc_lo):
    # numpy's next_double: the top 53 bits of a draw, in [0, 1)
    hi, lo, r = _pcg64_step(hi, lo, inc_hi, inc_lo)
    return np.float64(r >> np.uint64(11)) * (1.0 / 9007199254740992.0), hi, lo


@njit(inline="always", cache=True)
def normal_step(hi, lo, inc_hi, inc_lo):
    """One standard-normal draw of numpy's ``Generator.standard_normal`` on ``PCG64``.

    ``(hi, lo)`` is the generator's 128-bit state, ``(inc_hi, inc_lo)`` its increment (uint64
    halves, :func:`block_state`). Returns ``(x, hi, lo)``: the draw and the state after it.
    The ziggurat of numpy's ``random_standard_normal``, step for step (one draw of 64 bits in
    99 % of the samples; the wedges and the tail draw more).
    """
    while True:
        hi, lo, r = _pcg64_step(hi, lo, inc_hi, inc_lo)
        idx = np.intp(r & np.uint64(0xFF))
        r = r >> np.uint64(8)
        rabs = (r >> np.uint64(1)) & np.uint64(0x000FFFFFFFFFFFFF)
        x = np.float64(rabs) * _WI[idx]
        if r & np.uint64(1):
            x = -x
        if rabs < _KI[idx]:
            return x, hi, lo
        if idx == 0:
            # the tail beyond the base layer (1 - U: never log(0))
            while True:
                u1, hi, lo = _next_double(hi, lo, inc_hi, inc_lo)
                xx = -_NOR_INV_R * np.log1p(-u1)
                u2, hi, lo = _next_double(hi, lo, inc_hi, inc_lo)
                yy = -np.log1p(-u2)
                if yy + yy > xx * xx:
                    if (rabs >> np.uint64(8)) & np.uint64(1):
                        return -(_NOR_R + xx), hi, lo
                    return _NOR_R + xx, hi, lo
        else:
            u, hi, lo = _next_double(hi, lo, inc_hi, inc_lo)
            if (_FI[idx - 1] - _FI[idx]) * u + _FI[idx] < np.exp(-0.5 * x * x):
                return x, hi, lo


@njit(cache=True)
def _fill(g, skip, out):
    # skip `skip` draws of the generator g = [hi, lo, inc_hi, inc_lo], then fill out
    hi, lo, inc_hi, inc_lo = g[0], g[1], g[2], g[3]
    for _ in range(skip):
        _, hi, lo = normal_step(hi, lo, inc_hi, inc_lo)
    for k in range(out.shape[0]):
        x, hi, lo = normal_step(hi, lo, inc_hi, inc_lo)
        out[k] = x


def block_state(seed: int, block: int, channel: int = 0) -> np.ndarray:
    """The generator of noise block ``block`` of a channel, as numpy seeds it.

    Returns
    -------
    state : ndarray of uint64, shape (4,)
        ``[state_hi, state_lo, inc_hi, inc_lo]`` of ``numpy.random.PCG64([seed, block])``
        (channel ``c > 0``: ``[seed, block, c]``), the bit generator of
        ``default_rng([seed, block])``.
    """
    key = [seed, block] if channel == 0 else [seed, block, channel]
    st = np.random.PCG64(key).state["state"]
    mask = (1 << 64) - 1
    s, inc = int(st["state"]), int(st["inc"])
    return np.array([s >> 64, s & mask, inc >> 64, inc & mask], dtype=np.uint64)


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
        # default_rng([seed, b]).standard_normal(off + take)[off:], written in place
        _fill(block_state(seed, b, channel), off, out[k : k + take])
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
