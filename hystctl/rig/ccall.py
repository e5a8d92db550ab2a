"""Calling a C function by its address from a compiled loop, cacheable on disk.

numba calls a ctypes function object from nopython code, but bakes the function's address
into the compiled code: such a loop cannot be cached (the address changes per process) and
is compiled again in every process (about 50 s for the DEA twin's loop on the loaded 2-core
machine). These intrinsics take the address as an ordinary integer argument instead and call
through it, so a loop that calls the generated controller's step (and the C library's
``clock_gettime``) is cached like any other (:mod:`hystctl.rig.device_template`).

Only for functions whose arguments are all pointers (``int f(void *, ...)``) or, for
:func:`call_clock`, ``int clock_gettime(clockid_t, struct timespec *)``; the caller passes the
right address (:func:`step_address`, :func:`clock_address`).
"""

from __future__ import annotations

import ctypes

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

__all__ = ["call_step", "call_clock", "step_address", "clock_address", "CLOCK_MONOTONIC"]

#: Linux's CLOCK_MONOTONIC (what Python's ``time.monotonic_ns`` reads)
CLOCK_MONOTONIC = 1


def _as_pointer(context, builder, ty, value):
    return builder.inttoptr(context.cast(builder, value, ty, types.intp),
                            ir.IntType(8).as_pointer())


@intrinsic
def call_step(typingctx, fn, st, r, y, u):
    """``((int (*)(void *, void *, void *, void *)) fn)(st, r, y, u)``: a generated
    ``NAME_step`` (every argument an address, as ``arr.ctypes.data`` gives it)."""
    if not all(isinstance(a, types.Integer) for a in (fn, st, r, y, u)):
        return None
    sig = types.int32(fn, st, r, y, u)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [i8p] * 4)
        f = builder.inttoptr(context.cast(builder, args[0], signature.args[0], types.intp),
                             fnty.as_pointer())
        ptrs = [_as_pointer(context, builder, t, a) for t, a in zip(signature.args[1:],
                                                                     args[1:], strict=True)]
        return builder.call(f, ptrs)

    return sig, codegen


@intrinsic
def call_clock(typingctx, fn, clock, ts):
    """``((int (*)(int, void *)) fn)(clock, ts)``: ``clock_gettime`` into ``ts`` (two int64:
    seconds, nanoseconds)."""
    if not all(isinstance(a, types.Integer) for a in (fn, clock, ts)):
        return None
    sig = types.int32(fn, clock, ts)

    def codegen(context, builder, signature, args):
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(i32, [i32, ir.IntType(8).as_pointer()])
        f = builder.inttoptr(context.cast(builder, args[0], signature.args[0], types.intp),
                             fnty.as_pointer())
        c = context.cast(builder, args[1], signature.args[1], types.int32)
        return builder.call(f, [c, _as_pointer(context, builder, signature.args[2], args[2])])

    return sig, codegen


def step_address(library) -> int:
    """The address of a :class:`hystctl.codegen.Library`'s ``NAME_step``."""
    fn = getattr(library._lib, f"{library.name}_step")
    return int(ctypes.cast(fn, ctypes.c_void_p).value)


def clock_address() -> int:
    """The address of the C library's ``clock_gettime`` (Linux)."""
    libc = ctypes.CDLL(None)
    return int(ctypes.cast(libc.clock_gettime, ctypes.c_void_p).value)
