"""A cycle counter for Numba kernels: how long each thread's block of a force pass takes.

The force pass balances its blocks on measured time (:func:`soilbin.dem.kernels_cpu.force_blocks`):
an estimate of the work from contact counts left one of two threads idle for 10-18 % of
the pass on the settling bed (2026-12-21), since it misses the walls' and the late
particles' cost and how the memory behaves. Timing changes only the schedule, never the
result. ``llvm.readcyclecounter`` reads the time-stamp counter on x86 (constant rate,
kept by the hypervisor on a VM); where the target has no counter it returns 0 and the
balancing falls back to the estimate.
"""

from llvmlite import ir

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)

from numba.core import cgutils, types  # noqa: E402  isort: skip
from numba.extending import intrinsic  # noqa: E402  isort: skip


@intrinsic
def cycle_counter(typingctx):
    """The processor's cycle counter [ticks, uint64]; 0 where the target has none."""
    signature = types.uint64()

    def codegen(context, builder, sig, args):
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(64), []), "llvm.readcyclecounter")
        return builder.call(function, [])

    return signature, codegen
