"""Small arrays on the stack of a compiled loop, whose elements the compiler keeps in registers.

The inputs, outputs and commands a generic loop hands its steps from one to the next are
arrays (the part interface of :mod:`hystctl.loop.template`). Allocated on the heap, every value
makes a round trip through memory on the loop's serial path (the controller stores the command,
the limits load it, store it, the plant loads it again), and the compiler cannot keep any of
them in a register: for all it knows the plant's state or the result arrays overlap them.

:func:`local_array` is a float array of a size fixed when the loop is compiled (the length of a
tuple type), allocated in the calling function's frame. Its memory cannot overlap any other
array, and when the loop only ever indexes it by constants (its loops over its fixed size are
unrolled), LLVM's scalar replacement turns every element into a register value: no load, no
store, no memory latency. Like a :func:`hystctl.loop.borrow.borrow` view it owns nothing (its
memory-info pointer is null): it lives only as long as the calling function's frame, so a
function never returns one (it copies the values out).
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["local_array"]


@intrinsic
def local_array(typingctx, size):
    """A C-contiguous float64 array of ``len(size)`` zeros in the caller's frame.

    ``size`` is a tuple whose *length* (a compile-time constant) is the array's length; its
    items are not read. One allocation per call site, made once at the function's entry
    (never in a loop).
    """
    if not isinstance(size, types.BaseTuple):
        return None
    n = len(size)
    arrty = types.Array(types.float64, 1, "C")
    sig = arrty(size)

    def codegen(context, builder, signature, args):
        dbl = context.get_value_type(types.float64)
        buf = cgutils.alloca_once(builder, ir.ArrayType(dbl, max(n, 1)), zfill=True)
        data = cgutils.gep(builder, buf, 0, 0)
        ary = make_array(arrty)(context, builder)
        intp = context.get_value_type(types.intp)
        populate_array(ary, data=data, shape=[ir.Constant(intp, n)],
                       strides=[ir.Constant(intp, 8)], itemsize=ir.Constant(intp, 8),
                       meminfo=None)
        return ary._getvalue()

    return sig, codegen
