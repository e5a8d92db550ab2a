"""The coupling network's sigmoids in SIMD lanes: an ``exp`` of plain IEEE operations.

The network of piezo eq. 8 evaluates one ``exp`` and one division per hidden unit every
sample. A call of the C library's ``exp`` cannot be vectorized and is not the same on every
machine; :func:`exp_lanes` is written so that LLVM (numba) evaluates :data:`LANES` of them
side by side in vector registers, and gives the same bits on every x86-64 (SSE2, AVX2 or
AVX-512 lanes): only IEEE double operations and integer bit moves, in a fixed order, no fused
multiply-add (numba does not contract without ``fastmath``, the generated C is built with
``-ffp-contract=off``). The generated C (``hystctl/codegen/templates/crpi.c.j2``) computes the
same operations in the same order from the constants of :func:`exp_constants`.

The method (Cody and Waite's range reduction, a polynomial, the exponent bits)::

    x   <- min(max(x, -746), 710)             beyond: exp is 0 or inf in double anyway
    k   = round(x / ln 2)                     by adding and subtracting 1.5 2^52
    r   = (x - k L_hi) - k L_lo               L_hi + L_lo = ln 2, k L_hi exact: |r| <= 0.3466
    e^r = 1 + (r + r^2 q(r))                  q: Taylor's 1/n!, n = 2..13 (Estrin's scheme)
    e^x = e^r 2^k1 2^k2                       k1 = round(k / 2), k2 = k - k1: both normal

The Taylor remainder is below 4.2e-18 relative on ``|r| <= 0.3466``; the rounding of the
last two additions dominates: within 1 ulp of the correctly rounded value over the whole
double range (tested against ``math.exp``: zero below -745.14, subnormals, inf above 709.79,
NaN through). The two-factor scaling gives the subnormal results one rounding and the
overflow to inf without a branch.

:func:`lanes` is a small float64 array on the stack of the compiled function (no allocation,
no reference count): the sigmoids are written into it in a loop of constant length, which
LLVM unrolls and vectorizes, and are summed from it in a fixed order.
"""

from __future__ import annotations

import math
import struct
from fractions import Fraction

from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["LANES", "exp_lanes", "exp_lanes_in_range", "lanes", "divide", "exp_constants"]

#: the width of :func:`lanes`: 8 doubles, one AVX-512 register or two AVX2 ones
LANES = 8


def _double(bits: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", bits))[0]


_LOG2E = 1.4426950408889634  # 1 / ln 2, rounded
_SHIFT = 6755399441055744.0  # 1.5 2^52: x + _SHIFT - _SHIFT rounds x to an integer
_L_HI = _double(0x3FE62E42FEE00000)  # ln 2, high part (21 trailing zero bits: k L_hi exact)
_L_LO = _double(0x3DEA39EF35793C76)  # ln 2 - L_hi
_LO = -746.0  # exp(-746) rounds to 0
_HI = 710.0  # exp(710) overflows
# Taylor's coefficients 1/n!, n = 2..13, each rounded once
_C = tuple(float(Fraction(1, math.factorial(n))) for n in range(2, 14))
C2, C3, C4, C5, C6, C7, C8, C9, C10, C11, C12, C13 = _C


def exp_constants() -> dict[str, float]:
    """The constants of :func:`exp_lanes` by name (what the generated C writes)."""
    return {"LOG2E": _LOG2E, "SHIFT": _SHIFT, "L_HI": _L_HI, "L_LO": _L_LO, "LO": _LO,
            "HI": _HI, **{f"C{n}": c for n, c in zip(range(2, 14), _C, strict=True)}}


@intrinsic
def _bits(typingctx, x):
    # the bits of a double as an int64 (a move, no conversion)
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(x), codegen


@intrinsic
def _double_of(typingctx, i):
    # the double whose bits are the int64 i
    if not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        v = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.bitcast(v, ir.DoubleType())

    return types.float64(i), codegen


@intrinsic
def _clamp(typingctx, x, lo, hi):
    # lo where x < lo, hi where x > hi, else x (a NaN passes): two selects, no branch
    if not all(t == types.float64 for t in (x, lo, hi)):
        return None

    def codegen(context, builder, signature, args):
        v, a, b = args
        v = builder.select(builder.fcmp_ordered("<", v, a), a, v)
        return builder.select(builder.fcmp_ordered(">", v, b), b, v)

    return types.float64(types.float64, types.float64, types.float64), codegen


@intrinsic
def divide(typingctx, a, b):
    """``a / b``, the IEEE division (inf or NaN where ``b`` is 0), without the zero check
    numba adds to ``/`` (a branch, which stops the vectorization of a loop)."""
    if not (a == types.float64 and b == types.float64):
        return None

    def codegen(context, builder, signature, args):
        return builder.fdiv(args[0], args[1])

    return types.float64(types.float64, types.float64), codegen


@intrinsic
def lanes(typingctx):
    """A pointer to :data:`LANES` doubles on the calling function's stack (module docstring;
    indexed as an array, uninitialized, no reference count; valid within that function)."""
    ptrty = types.CPointer(types.float64)

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, ir.DoubleType(), size=LANES)

    return ptrty(), codegen


@njit(inline="always", cache=True)
def exp_lanes(x):
    """``exp(x)`` to 1 ulp from IEEE double operations in a fixed order (module docstring);
    branch-free, so that LLVM vectorizes a loop of it."""
    return exp_lanes_in_range(_clamp(x, _LO, _HI))  # a NaN passes


@njit(inline="always", cache=True)
def exp_lanes_in_range(x):
    """:func:`exp_lanes` without its clamp to ``[-746, 710]``: the same operations and value
    where ``x`` is known to lie within (or is NaN), two selects fewer."""
    t = x * _LOG2E + _SHIFT
    kf = t - _SHIFT  # round(x / ln 2)
    r = (x - kf * _L_HI) - kf * _L_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    # q = sum_{n=2}^{13} r^(n-2) / n!, by Estrin's scheme (its rounding is scaled by r^2)
    q01 = C2 + C3 * r
    q23 = C4 + C5 * r
    q45 = C6 + C7 * r
    q67 = C8 + C9 * r
    q89 = C10 + C11 * r
    q1011 = C12 + C13 * r
    q03 = q01 + q23 * r2
    q47 = q45 + q67 * r2
    q811 = q89 + q1011 * r2
    q = (q03 + q47 * r4) + q811 * r8
    er = 1.0 + (r + r2 * q)
    # 2^k = 2^k1 2^k2 with k1 = round(k / 2): both factors normal for |k| <= 1077
    k = _bits(t) - _bits(_SHIFT)
    k1 = _bits(kf * 0.5 + _SHIFT) - _bits(_SHIFT)
    s1 = _double_of((k1 + 1023) << 52)
    s2 = _double_of((k - k1 + 1023) << 52)
    return er * s1 * s2
