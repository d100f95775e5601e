"""Software prefetch of array rows for the lockstep driver's particle loop.

A lockstep step reads each particle's ~15 cache lines of state, coefficients and tet
data once per step, from L2/L3 or memory (the fused driver keeps them in registers and
L1 across a particle's steps); the loads of one particle depend on its tet index, so the
CPU's own prefetchers do not fetch them ahead.  ``prefetch_row`` issues LLVM's prefetch
for a row of a later particle while the current one is computed.
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, arr, idx, offset):
    """Hint the CPU to load the cache line at byte offset of row idx of the array arr
    (a hint only: no effect on results, no fault for an address out of range)."""
    if not (isinstance(arr, types.Array) and isinstance(idx, types.Integer)
            and isinstance(offset, types.Integer)):
        return None
    sig = types.void(arr, idx, offset)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], signature.args[1], types.intp)
        stride0 = cgutils.unpack_tuple(builder, ary.strides, aryty.ndim)[0]
        base = builder.ptrtoint(ary.data, cgutils.intp_t)
        off = context.cast(builder, args[2], signature.args[2], types.intp)
        addr = builder.add(builder.add(base, builder.mul(i, stride0)), off)
        ptr = builder.inttoptr(addr, cgutils.voidptr_t)
        fnty = ir.FunctionType(ir.VoidType(), [cgutils.voidptr_t, ir.IntType(32),
                                               ir.IntType(32), ir.IntType(32)])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [ptr, ir.Constant(ir.IntType(32), 0), ir.Constant(ir.IntType(32), 3),
                          ir.Constant(ir.IntType(32), 1)])
        return context.get_dummy_value()

    return sig, codegen
