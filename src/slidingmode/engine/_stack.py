"""Stack-allocated work arrays for the fused loop.

The loop's signals, Runge–Kutta stages, state copies and input buffers are
small and live for one run. On the stack (an ``alloca`` viewed as a NumPy
array without a memory manager) LLVM knows they alias nothing else, keeps
their elements in registers once the kernels are inlined, and no allocation
is made per run. The arithmetic is unchanged: the trajectory is the same bits
as with heap arrays.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

__all__ = ["stack_array", "STACK_BUDGET"]

#: Most float64 values one run keeps on the stack (128 KiB); larger buffers stay on the heap.
STACK_BUDGET = 16384


@intrinsic
def stack_array(typingctx, size):
    """A zeroed float64 array of literal length ``size`` on the caller's stack (valid until it returns).

    The memory is reserved once per call of the compiled function and zeroed
    where the array is made, so each run of a batch starts from zeros, as a
    run alone does. An intrinsic, so the array is built where it is called,
    without inlining a Python function at every call site (which costs the
    compiler's front end far more than the few instructions it emits).
    """
    if not isinstance(size, types.IntegerLiteral):
        return None
    n = int(size.literal_value)
    arrty = types.Array(types.float64, 1, "C")

    def codegen(context, builder, signature, args):
        f64 = context.get_value_type(types.float64)
        ptr = cgutils.alloca_once(builder, f64, size=max(n, 1))  # in the entry block: once per call of the loop
        intp = context.get_value_type(types.intp)
        item = context.get_abi_sizeof(f64)
        cgutils.memset(builder, ptr, intp(max(n, 1) * item), 0)  # here: zeroed wherever it is made (each run)
        ary = context.make_array(arrty)(context, builder)
        populate_array(ary, data=ptr, shape=[intp(n)], strides=[intp(item)], itemsize=intp(item), meminfo=None)
        return ary._getvalue()

    return arrty(size), codegen
