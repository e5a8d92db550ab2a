"""The compiled kernels of :mod:`hystctl.rundir.rowtext` (numba, ``nogil``): that module says
what text they write; the notation's constants are their arguments."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["format_pieces", "put_g17"]


@njit(cache=True, nogil=True)
def times(limbs, n, f):  # pragma: no cover - compiled
    """limbs[:n] *= f (f < 2**32), base 1e9; the new n."""
    carry = np.int64(0)
    for i in range(n):
        v = limbs[i] * f + carry
        carry = v // 1000000000
        limbs[i] = v - carry * 1000000000
    while carry > 0:
        c = carry // 1000000000
        limbs[n] = carry - c * 1000000000
        carry = c
        n += 1
    return n


@njit(cache=True, nogil=True)
def put_g17(x, out, pos, limbs, digits):  # pragma: no cover - compiled
    """One number in ``%.17g`` at ``out[pos:]``; the new ``pos``."""
    if x != x:
        out[pos] = 110  # "nan" (Python drops a NaN's sign)
        out[pos + 1] = 97
        out[pos + 2] = 110
        return pos + 3
    if x < 0 or (x == 0 and math.copysign(1.0, x) < 0):
        out[pos] = 45  # "-"
        pos += 1
        x = -x
    if x == 0:
        out[pos] = 48
        return pos + 1
    if x == np.inf:
        out[pos] = 105  # "inf"
        out[pos + 1] = 110
        out[pos + 2] = 102
        return pos + 3
    # x = mant 2**e exactly (frexp: 0.5 <= f < 1, 53 bits, subnormals included)
    f, ex = math.frexp(x)
    mant = np.int64(f * 9007199254740992.0)
    e = ex - 53
    while mant % 2 == 0:
        mant //= 2
        e += 1
    # the exact value as M 10**s, M in base-1e9 limbs (little-endian)
    hi = mant // 1000000000
    limbs[0] = mant - hi * 1000000000
    n = 1
    if hi > 0:
        limbs[1] = hi % 1000000000
        n = 2
        if hi >= 1000000000:
            limbs[2] = hi // 1000000000
            n = 3
    s = 0
    if e >= 0:
        k = e
        while k >= 29:
            n = times(limbs, n, np.int64(1) << 29)
            k -= 29
        n = times(limbs, n, np.int64(1) << k)
    else:
        k = -e
        s = e  # x = mant 5**-e 10**e
        while k >= 12:
            n = times(limbs, n, np.int64(244140625))  # 5**12
            k -= 12
        p5 = np.int64(1)
        for _ in range(k):
            p5 *= 5
        n = times(limbs, n, p5)
    # every decimal digit of M, most significant first
    top = limbs[n - 1]
    nd = 0
    while top > 0:
        digits[nd] = top % 10
        top //= 10
        nd += 1
    for a in range(nd // 2):
        digits[a], digits[nd - 1 - a] = digits[nd - 1 - a], digits[a]
    for i in range(n - 2, -1, -1):
        v = limbs[i]
        for d in range(8, -1, -1):
            digits[nd + d] = v % 10
            v //= 10
        nd += 9
    x10 = nd - 1 + s  # decimal exponent of the leading digit
    # round half-even to 17 significant digits
    if nd > 17:
        up = False
        if digits[17] > 5:
            up = True
        elif digits[17] == 5:
            rest = False
            for i in range(18, nd):
                if digits[i] != 0:
                    rest = True
                    break
            up = rest or digits[16] % 2 == 1
        nd = 17
        if up:
            i = 16
            while i >= 0 and digits[i] == 9:
                digits[i] = 0
                i -= 1
            if i >= 0:
                digits[i] += 1
            else:
                digits[0] = 1
                x10 += 1
    while nd > 1 and digits[nd - 1] == 0:
        nd -= 1
    if -4 <= x10 < 17:  # %g's fixed layout
        if x10 < 0:
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-x10 - 1):
                out[pos] = 48
                pos += 1
            for i in range(nd):
                out[pos] = 48 + digits[i]
                pos += 1
        else:
            for i in range(x10 + 1):
                out[pos] = 48 + (digits[i] if i < nd else 0)
                pos += 1
            if nd > x10 + 1:
                out[pos] = 46
                pos += 1
                for i in range(x10 + 1, nd):
                    out[pos] = 48 + digits[i]
                    pos += 1
        return pos
    out[pos] = 48 + digits[0]  # d.ddde+XX
    pos += 1
    if nd > 1:
        out[pos] = 46
        pos += 1
        for i in range(1, nd):
            out[pos] = 48 + digits[i]
            pos += 1
    out[pos] = 101  # "e"
    out[pos + 1] = 45 if x10 < 0 else 43
    pos += 2
    a = -x10 if x10 < 0 else x10
    if a >= 100:
        out[pos] = 48 + a // 100
        pos += 1
    out[pos] = 48 + (a // 10) % 10
    out[pos + 1] = 48 + a % 10
    return pos + 2


@njit(cache=True, nogil=True)
def format_pieces(block, piece, decimals, zero, fixed_max, out, ends, limbs,
                  digits):  # pragma: no cover - compiled
    """The rows of ``block`` at ``out``, in pieces of ``piece`` rows; the bytes written.

    Fixed point with ``decimals`` decimals (``|x| < zero`` written as 0); a piece holding an
    infinity or ``|x| >= fixed_max`` in ``%.17g``; ``ends[p]``: the end of piece ``p``.
    """
    scale = np.int64(10) ** decimals
    n, m = block.shape
    pos = 0
    p = 0
    small = np.empty(32, dtype=np.uint8)
    for a in range(0, n, piece):
        b = min(n, a + piece)
        wide = False  # an infinity or |x| >= FIXED_MAX: the piece in %.17g
        for i in range(a, b):
            for j in range(m):
                x = block[i, j]
                if x == x and abs(x) >= fixed_max:
                    wide = True
        if wide:
            for i in range(a, b):
                for j in range(m):
                    pos = put_g17(block[i, j], out, pos, limbs, digits)
                    out[pos] = 44 if j < m - 1 else 10  # "," or newline
                    pos += 1
        else:  # fixed point (written out here: as a called function it runs 1.6x slower)
            for i in range(a, b):
                for j in range(m):
                    x = block[i, j]
                    if x != x:
                        out[pos] = 110  # "nan"
                        out[pos + 1] = 97
                        out[pos + 2] = 110
                        pos += 3
                    else:
                        if abs(x) < zero:
                            x = 0.0  # no "-0"
                        if x < 0:
                            out[pos] = 45  # "-"
                            pos += 1
                            x = -x
                        q = np.int64(np.floor(x * scale + 0.5))
                        ip = q // scale
                        fp = q - ip * scale
                        nd = 0  # the integer part's digits, reversed
                        if ip == 0:
                            small[0] = 48
                            nd = 1
                        while ip > 0:
                            small[nd] = 48 + ip % 10
                            ip //= 10
                            nd += 1
                        for d in range(nd - 1, -1, -1):
                            out[pos] = small[d]
                            pos += 1
                        if fp > 0:  # the fraction without its trailing zeros
                            nf = decimals
                            while fp % 10 == 0:
                                fp //= 10
                                nf -= 1
                            out[pos] = 46  # "."
                            pos += 1
                            for d in range(nf - 1, -1, -1):
                                out[pos + d] = 48 + fp % 10
                                fp //= 10
                            pos += nf
                    out[pos] = 44 if j < m - 1 else 10
                    pos += 1
        ends[p] = pos
        p += 1
    return pos
