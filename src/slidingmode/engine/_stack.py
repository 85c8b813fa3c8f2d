"""Stack-allocated work arrays for the fused loop.

The loop's signals, Runge–Kutta stages, state copies and input buffers are
small and live for one run. On the stack (an ``alloca`` viewed as a NumPy
array without a memory manager) LLVM knows they alias nothing else, keeps
their elements in registers once the kernels are inlined, and no allocation
is made per run. The arithmetic is unchanged: the trajectory is the same bits
as with heap arrays.
"""

from __future__ import annotations

import numba
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from slidingmode._jit import njit

__all__ = ["stack_array", "STACK_BUDGET"]

#: Most float64 values one run keeps on the stack (128 KiB); larger buffers stay on the heap.
STACK_BUDGET = 16384


@intrinsic
def _stack_pointer(typingctx, size):
    if not isinstance(size, types.IntegerLiteral):
        return None
    n = max(int(size.literal_value), 1)

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=n, zfill=True)

    return types.CPointer(types.float64)(size), codegen


@njit(cache=True, inline="always")
def stack_array(n):
    """A zeroed float64 array of literal length ``n`` on the caller's stack (valid until it returns)."""
    return numba.carray(_stack_pointer(n), n)
