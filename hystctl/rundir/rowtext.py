"""The text of ``data.csv``'s rows, compiled and without the interpreter lock.

Every number of a piece of rows is written one of two ways, chosen per piece (a piece is one
:meth:`hystctl.rundir.folder.DataWriter.append` of a simulated run, :data:`PIECE_ROWS` rows of
a paced rig run):

* **fixed point** (the usual case): ``q = floor(x * 10**d + 0.5)`` in float64, ``d`` =
  :data:`DATA_DECIMALS`, printed as ``q // 10**d`` ``.`` ``q % 10**d`` with the fraction's
  trailing zeros (and a bare point) dropped; ``nan`` as ``nan``; a value that rounds to zero
  (``|x| < 0.5e-9``) as ``0``, never ``-0``;
* **17 significant digits**, ``%.17g`` as Python prints it, when the piece holds an infinity or
  a number at or beyond :data:`FIXED_MAX` in magnitude (fixed point would need more than 18
  digits): the exact decimal value of the double (a big integer ``m 2**e`` or ``m 5**-e``
  in base ``1e9``) rounded half-even to 17 digits, then ``%g``'s layout (fixed for decimal
  exponents -4 to 16, else ``d.ddde+XX``; trailing zeros dropped); ``inf``, ``-inf``, ``nan``,
  ``-0``.

The kernels are numba functions compiled with ``nogil=True``: a writer thread formats its
rows while another thread (the paced loop of :mod:`hystctl.rig.paced`) keeps the interpreter.
They write into a caller's preallocated byte buffer (:func:`buffer_for`) and allocate nothing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DATA_DECIMALS", "FIXED_MAX", "PIECE_ROWS", "WIDTH", "buffer_for", "format_rows",
           "kernels"]

#: decimals of every number in data.csv: fixed-point, trailing zeros dropped (1e-9 mm, kV or
#: s: orders of magnitude below the sensor noise, and exact on a 1 ms time grid)
DATA_DECIMALS = 9
#: numbers at or beyond this magnitude (and infinities) put their piece in ``%.17g``
FIXED_MAX = 1e9
#: rows per piece of a paced rig run (each piece chooses its notation)
PIECE_ROWS = 200
#: bytes per number at most, its separator included (``-1.2345678901234567e-308,``: 25)
WIDTH = 32
#: values below this in magnitude are written as 0 (fixed point: no ``-0``)
_ZERO = 0.5 * 10.0**-DATA_DECIMALS
#: base-1e9 limbs of the exact value of a double (m 5**1074 < 10**770: 86 limbs)
_LIMBS = 96

_KERNELS = None


def kernels():
    """The compiled kernels (compiled or loaded from numba's cache on the first call).

    Returns
    -------
    types.SimpleNamespace
        ``format_pieces(block, piece, out, ends, limbs, digits) -> bytes written`` and
        ``put_g17(x, out, pos, limbs, digits) -> new pos`` (one number, ``%.17g``).
    """
    global _KERNELS
    if _KERNELS is None:
        _KERNELS = _build()
    return _KERNELS


def _build():
    import math
    import types

    from numba import njit

    scale = 10**DATA_DECIMALS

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
    def format_pieces(block, piece, out, ends, limbs, digits):  # pragma: no cover - compiled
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
                    if x == x and abs(x) >= FIXED_MAX:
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
                            if abs(x) < _ZERO:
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
                                nf = DATA_DECIMALS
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

    return types.SimpleNamespace(format_pieces=format_pieces, put_g17=put_g17)


class RowText:
    """Scratch space of the kernels, sized once: the text of up to ``rows`` rows of ``columns``
    numbers in pieces of ``piece`` rows (:meth:`format`)."""

    def __init__(self, rows: int, columns: int, piece: int) -> None:
        self.piece = max(1, int(piece))
        self.out = buffer_for(rows, columns)
        self.ends = np.zeros(-(-max(rows, 1) // self.piece), dtype=np.int64)
        self.limbs = np.zeros(_LIMBS, dtype=np.int64)
        self.digits = np.zeros(_LIMBS * 9 + 32, dtype=np.int64)
        self._k = kernels()

    def format(self, block: np.ndarray) -> int:
        """Write ``block``'s rows into :attr:`out`; the bytes written (:attr:`ends` holds the
        end of each piece). The interpreter lock is released while it runs."""
        return self._k.format_pieces(block, self.piece, self.out, self.ends, self.limbs,
                                     self.digits)


def buffer_for(rows: int, columns: int) -> np.ndarray:
    """A byte buffer large enough for the text of ``rows`` x ``columns`` numbers."""
    return np.empty(max(rows, 1) * max(columns, 1) * WIDTH, dtype=np.uint8)


def format_rows(block: np.ndarray, piece: int | None = None) -> bytes:
    """CSV rows of a 2-D float array (module docstring), each ``piece`` rows (default: all) one
    piece."""
    block = np.ascontiguousarray(block, dtype=float)
    if block.ndim != 2 or block.size == 0:
        return b""
    text = RowText(block.shape[0], block.shape[1], piece or block.shape[0])
    n = text.format(block)
    return text.out[:n].tobytes()
