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
They write into a caller's preallocated byte buffer (:func:`buffer_for`; :class:`RowText` holds
one with the kernels' scratch arrays).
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
#: values below this in magnitude are written as 0 (fixed point: no ``-0``)
_ZERO = 0.5 * 10.0**-DATA_DECIMALS
#: bytes per number at most, its separator included (``-1.2345678901234567e-308,``: 25)
WIDTH = 32
#: base-1e9 limbs of the exact value of a double (m 5**1074 < 10**770: 86 limbs)
_LIMBS = 96


def kernels():
    """The compiled kernels (:mod:`hystctl.rundir.rowkernels`: numba is imported, and they are
    compiled or loaded from its cache, on the first call).

    Returns
    -------
    module
        ``format_pieces(block, piece, decimals, zero, fixed_max, out, ends, limbs, digits) ->
        bytes written`` and ``put_g17(x, out, pos, limbs, digits) -> new pos`` (one number).
    """
    from hystctl.rundir import rowkernels

    return rowkernels


class RowText:
    """Scratch space of the kernels, sized once: the text of up to ``rows`` rows of ``columns``
    numbers in pieces of ``piece`` rows (:meth:`format`)."""

    def __init__(self, rows: int, columns: int, piece: int) -> None:
        self.piece = max(1, int(piece))
        self.rows, self.columns = max(rows, 1), max(columns, 1)
        self.out = buffer_for(rows, columns)
        self.ends = np.zeros(-(-max(rows, 1) // self.piece), dtype=np.int64)
        self.limbs = np.zeros(_LIMBS, dtype=np.int64)
        self.digits = np.zeros(_LIMBS * 9 + 32, dtype=np.int64)
        self._k = kernels()

    def format(self, block: np.ndarray) -> int:
        """Write ``block``'s rows into :attr:`out`; the bytes written (:attr:`ends` holds the
        end of each piece). The interpreter lock is released while it runs.

        Raises
        ------
        ValueError
            A block larger than the space (the kernels check no bounds), or not a C-ordered
            2-D float array.
        """
        if block.ndim != 2 or block.dtype != np.float64 or not block.flags.c_contiguous:
            raise ValueError("rows of numbers are a C-ordered 2-D float64 array")
        if block.shape[0] > self.rows or block.shape[1] > self.columns:
            raise ValueError(f"{block.shape[0]} x {block.shape[1]} numbers: this RowText has "
                             f"room for {self.rows} x {self.columns}")
        return self._k.format_pieces(block, self.piece, DATA_DECIMALS, _ZERO, FIXED_MAX,
                                     self.out, self.ends, self.limbs, self.digits)


def buffer_for(rows: int, columns: int) -> np.ndarray:
    """A byte buffer large enough for the text of ``rows`` x ``columns`` numbers."""
    return np.empty(max(rows, 1) * max(columns, 1) * WIDTH, dtype=np.uint8)


def format_rows(block: np.ndarray, piece: int | None = None) -> bytes:
    """CSV rows of a 2-D float array (module docstring), each ``piece`` rows (default: all) one
    piece."""
    block = np.ascontiguousarray(block, dtype=float)
    if block.ndim != 2:
        raise ValueError(f"rows of numbers are a 2-D array, not {block.ndim}-D")
    if block.size == 0:
        return b""
    text = RowText(block.shape[0], block.shape[1], piece or block.shape[0])
    n = text.format(block)
    return text.out[:n].tobytes()
