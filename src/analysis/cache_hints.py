"""Software prefetch for the Numba kernels (``llvm.prefetch``): hints only, no effect on results.

The analysis accumulator and the EDMD event loop both touch per-tracer / per-particle
state scattered over megabytes, one event at a time; each asks for the state of the
events ahead with these two intrinsics.  ``arr`` is a C array of 1 or 2 dimensions:
the hint is for ``arr[i, j]`` (``arr[i]`` for a 1-d array, where ``j`` is ignored).
Indices must be in range (no wrap-around of negative indices, no bounds check).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["prefetch", "prefetch_for_write"]


def _hint(arr, i, j, write):
    if not (isinstance(arr, types.Array) and arr.ndim in (1, 2)):
        return None
    sig = types.void(arr, i, j)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, args[k], signature.args[k], types.intp)
               for k in range(1, 1 + aryty.ndim)]
        ptr = cgutils.get_item_pointer2(context, builder, ary.data,
                                        cgutils.unpack_tuple(builder, ary.shape),
                                        cgutils.unpack_tuple(builder, ary.strides),
                                        aryty.layout, idx, wraparound=False, boundscheck=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # (address, rw, locality 3 = keep in all levels, data cache)
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, int(write)),
                          ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, i, j):
    """Hint that ``arr[i, j]`` (``arr[i]`` if 1-d) will be read soon."""
    return _hint(arr, i, j, write=False)


@intrinsic
def prefetch_for_write(typingctx, arr, i, j):
    """Hint that ``arr[i, j]`` (``arr[i]`` if 1-d) will be written soon (``prefetchw``)."""
    return _hint(arr, i, j, write=True)
