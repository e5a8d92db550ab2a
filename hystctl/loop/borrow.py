"""Borrowed array views for compiled loops: the same data, no reference counting.

Numba counts references to every array it passes around: each time an array is bound to a
new variable (as when an ``inline="always"`` step function receives it as an argument) it
increments and later decrements a counter with an *atomic* instruction. A generic loop that
calls a plant step and a controller step per sample binds a dozen arrays per sample, and those
atomic operations cost more than the steps themselves (measured on the DEA twin + DIHC + PI:
3.8e6 samples/s with plain arrays against 1.3e7 with borrowed ones, the hand-written kernel
being 1.4e7).

:func:`borrow` returns a view of an array whose memory-info pointer is null, so that numba's
reference counting skips it (its increment and decrement test the pointer first).
:func:`borrow_tuple` does the same for every array in a tuple of parameters. A borrowed view
owns nothing: it is valid only while the array it was taken from is alive, so a compiled loop
takes its views *after* binding the owning arrays to its own local variables and never returns
a view.
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

__all__ = ["borrow", "borrow_tuple"]


def _unowned(builder, value):
    # an array's data model starts with (meminfo, parent): null both (no count, no Python owner)
    for index in (0, 1):
        field = value.type.elements[index]
        value = builder.insert_value(value, ir.Constant(field, None), index)
    return value


@intrinsic
def borrow(typingctx, arr):
    """A view of ``arr`` that numba does not reference-count (valid while ``arr`` lives)."""
    if not isinstance(arr, types.Array):
        return None
    sig = arr(arr)

    def codegen(context, builder, signature, args):
        return _unowned(builder, args[0])

    return sig, codegen


def _borrow_items(context, builder, ty, value):
    """Every array in ``value`` (a tuple, nested tuples included) made unowned; every other
    reference-counted item gets the reference the caller now holds (an intrinsic's result is
    a new reference: without it a nested tuple's arrays would be released twice)."""
    for i, item_ty in enumerate(ty.types):
        item = builder.extract_value(value, i)
        if isinstance(item_ty, types.Array):
            item = _unowned(builder, item)
        elif isinstance(item_ty, types.BaseTuple):
            item = _borrow_items(context, builder, item_ty, item)
        elif context.enable_nrt:
            context.nrt.incref(builder, item_ty, item)
        value = builder.insert_value(value, item, i)
    return value


@intrinsic
def borrow_tuple(typingctx, tup):
    """``tup`` with every array (also in nested tuples) replaced by a :func:`borrow` view."""
    if not isinstance(tup, types.BaseTuple):
        return None
    sig = tup(tup)

    def codegen(context, builder, signature, args):
        return _borrow_items(context, builder, tup, args[0])

    return sig, codegen
